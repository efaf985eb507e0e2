"""Point cloud encoders: PointNet, PointNet++ (SSG), DGCNN and Point Transformer, in plain torch."""

from geoloc.models.point_encoders.base import PerPointHead, PointEncoder
from geoloc.models.point_encoders.dgcnn import DGCNN
from geoloc.models.point_encoders.point_transformer import PointTransformer
from geoloc.models.point_encoders.pointnet import PointNet
from geoloc.models.point_encoders.pointnet2 import PointNet2

__all__ = ["DGCNN", "PerPointHead", "PointEncoder", "PointNet", "PointNet2", "PointTransformer"]
