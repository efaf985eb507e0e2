"""Point-to-pixel fusion (the paper's 3to2) with fusion-aware interpolation (Liu et al. 2022, CamLiFlow).

For every pixel of the (optionally x4 upsampled) tile feature map, the nearest projected point gives its
per-point feature, its 2-D offset from the pixel and a correlation (channel mean of the tile feature at
the pixel times the tile feature sampled at the point); [offset, correlation, feature] (P + 3) pass three
[Conv2d 1x1 (bias), BN, LeakyReLU 0.1] to P channels, are concatenated with the tile map and fused by
Conv2d 1x1 (C + P) -> C (bias) + LeakyReLU 0.1; SAFA(HW, 8) aggregates the result. At a 28 x 28 map:
792,576 + 524,800 + SAFA(784) 4,926,656 = 6,244,032 parameters.

The nearest point of each pixel is a chunked ``torch.cdist`` + ``topk`` (``neighbors.knn_indices``).
"""

from __future__ import annotations

import torch
from torch import nn

from geoloc.models.fusion.projection import TILE_EXTENT_M, pixel_grid, project_to_feature_map, sample_feature_map
from geoloc.models.point_encoders.neighbors import gather_points, knn_indices
from geoloc.models.safa import SAFA

NEGATIVE_SLOPE = 0.1


def conv_bn_relu(in_channels: int, out_channels: int) -> list[nn.Module]:
    return [nn.Conv2d(in_channels, out_channels, 1), nn.BatchNorm2d(out_channels), nn.LeakyReLU(NEGATIVE_SLOPE)]


class FusionAwareInterpolation(nn.Module):
    """tile map (B, C, H, W), point features (B, P, N), uv (B, N, 2) -> (B, P, H, W)."""

    def __init__(self, point_channels: int) -> None:
        super().__init__()
        self.mlp = nn.Sequential(
            *conv_bn_relu(point_channels + 3, point_channels),
            *conv_bn_relu(point_channels, point_channels),
            *conv_bn_relu(point_channels, point_channels),
        )

    def forward(self, tile_map: torch.Tensor, point_features: torch.Tensor, uv: torch.Tensor) -> torch.Tensor:
        batch, _, height, width = tile_map.shape
        grid = pixel_grid(height, width, tile_map.device).to(uv.dtype).expand(batch, -1, -1)  # (B, HW, 2)
        nearest = knn_indices(grid, uv, 1)  # (B, HW, 1)
        offset = gather_points(uv, nearest)[:, :, 0] - grid  # (B, HW, 2)
        tile_at_points = sample_feature_map(tile_map, uv).transpose(1, 2)  # (B, N, C)
        tile_at_nearest = gather_points(tile_at_points, nearest)[:, :, 0]  # (B, HW, C)
        correlation = (tile_at_nearest * tile_map.flatten(2).transpose(1, 2)).mean(-1, keepdim=True)  # (B, HW, 1)
        feature = gather_points(point_features.transpose(1, 2), nearest)[:, :, 0]  # (B, HW, P)
        stacked = torch.cat([offset, correlation, feature], dim=-1)  # (B, HW, P + 3)
        return self.mlp(stacked.transpose(1, 2).reshape(batch, -1, height, width))


class PointToPixelFusion(nn.Module):
    """tile map (B, C, H, W), point features (B, P, N), xyz (B, N, 3) metres -> (B, D).

    SAFA gives C * heads (4096); a Linear to ``embedding_dim`` follows only where the two differ.
    """

    def __init__(
        self,
        tile_channels: int,
        point_channels: int,
        map_size: tuple[int, int],
        embedding_dim: int,
        heads: int = 8,
        extent_m: float = TILE_EXTENT_M,
    ) -> None:
        super().__init__()
        self.extent_m = extent_m
        self.interpolation = FusionAwareInterpolation(point_channels)
        self.fuse = nn.Sequential(
            nn.Conv2d(tile_channels + point_channels, tile_channels, 1), nn.LeakyReLU(NEGATIVE_SLOPE)
        )
        self.safa = SAFA(map_size[0] * map_size[1], heads)
        safa_dim = self.safa.output_dim(tile_channels)
        self.projection = nn.Linear(safa_dim, embedding_dim) if safa_dim != embedding_dim else None

    def forward(self, tile_map: torch.Tensor, point_features: torch.Tensor, xyz: torch.Tensor) -> torch.Tensor:
        uv = project_to_feature_map(xyz, tile_map.shape[-2], tile_map.shape[-1], self.extent_m)
        interpolated = self.interpolation(tile_map, point_features, uv)
        out = self.safa(self.fuse(torch.cat([interpolated, tile_map], dim=1)))
        return out if self.projection is None else self.projection(out)
