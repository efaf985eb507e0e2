"""Pixel-to-point fusion (the paper's 2to3, its best model).

Each point is projected onto the (optionally x4 upsampled) tile feature map and the map bilinearly
sampled there (512 x N); three [Conv1d 512 -> 512, BN, LeakyReLU 0.1] refine the samples, which are
concatenated with the points' own 512-D features and fused by Conv1d 1024 -> D (bias) + LeakyReLU 0.1;
a max pool over the points gives the map embedding. 4,989,440 parameters at D = 4096.
"""

from __future__ import annotations

import torch
from torch import nn

from geoloc.models.fusion.projection import TILE_EXTENT_M, project_to_feature_map, sample_feature_map

MLP_LAYERS = 3
NEGATIVE_SLOPE = 0.1


class PixelToPointFusion(nn.Module):
    """tile map (B, C, H, W), point features (B, P, N), xyz (B, N, 3) metres -> (B, D)."""

    def __init__(
        self, tile_channels: int, point_channels: int, embedding_dim: int, extent_m: float = TILE_EXTENT_M
    ) -> None:
        super().__init__()
        self.extent_m = extent_m
        layers: list[nn.Module] = []
        for _ in range(MLP_LAYERS):
            layers += [
                nn.Conv1d(tile_channels, tile_channels, 1),
                nn.BatchNorm1d(tile_channels),
                nn.LeakyReLU(NEGATIVE_SLOPE),
            ]
        self.mlp = nn.Sequential(*layers)
        self.fuse = nn.Sequential(
            nn.Conv1d(tile_channels + point_channels, embedding_dim, 1), nn.LeakyReLU(NEGATIVE_SLOPE)
        )

    def forward(self, tile_map: torch.Tensor, point_features: torch.Tensor, xyz: torch.Tensor) -> torch.Tensor:
        uv = project_to_feature_map(xyz, tile_map.shape[-2], tile_map.shape[-1], self.extent_m)
        sampled = self.mlp(sample_feature_map(tile_map, uv))  # (B, C, N)
        fused = self.fuse(torch.cat([sampled, point_features], dim=1))  # (B, D, N)
        return fused.amax(dim=-1)
