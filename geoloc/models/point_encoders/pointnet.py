"""PointNet (Qi et al. 2017) as the paper uses it: shared 1x1 convolutions, no input transform.

Conv1d 3-64-64-64-128-E without bias, each followed by BN and ReLU: 283,456 parameters at E = 2048.
"""

from __future__ import annotations

import torch
from torch import nn

from geoloc.models.point_encoders.base import PointEncoder

WIDTHS = (64, 64, 64, 128)


class PointNet(PointEncoder):
    """points (B, N, 3) -> (B, E, N); keeps every point, in input order."""

    name = "pointnet"
    keeps_points = True

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        layers: list[nn.Module] = []
        last = self.in_channels
        for width in (*WIDTHS, self.embedding_channels):
            layers += [nn.Conv1d(last, width, kernel_size=1, bias=False), nn.BatchNorm1d(width), nn.ReLU()]
            last = width
        self.mlp = nn.Sequential(*layers)
        self._build_head()

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        return self.mlp(x.transpose(1, 2))
