"""Fusion of the tile and point branches: global (concat / add), point-to-pixel, pixel-to-point."""

from geoloc.models.fusion.global_fusion import GlobalFusion
from geoloc.models.fusion.pixel_to_point import PixelToPointFusion
from geoloc.models.fusion.point_to_pixel import PointToPixelFusion

__all__ = ["GlobalFusion", "PixelToPointFusion", "PointToPixelFusion"]
