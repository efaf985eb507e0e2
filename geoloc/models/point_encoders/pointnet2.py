"""PointNet++ with single-scale grouping (Qi et al. 2017), as the paper configures it.

SA(512 centres, radius 0.2, 32 samples, [64, 64, 128]) -> SA(128, 0.4, 64, [128, 128, 256]) ->
SA(all points, [256, 512, E]); every MLP layer a 1x1 Conv2d with bias + BN + ReLU, max over each group.
Radii are in the normalised [-1, 1] units of ``points``. 1,335,104 parameters at E = 2048. The encoder
downsamples (its feature volume has one point), so it only takes part in global fusion.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from geoloc.models.point_encoders.base import PointEncoder
from geoloc.models.point_encoders.neighbors import ball_query, farthest_point_sample, gather_points


def shared_mlp(in_channels: int, widths: Sequence[int]) -> nn.Sequential:
    """1x1 Conv2d (bias) + BN + ReLU per width, over (B, C, K, S) groups."""
    layers: list[nn.Module] = []
    for width in widths:
        layers += [nn.Conv2d(in_channels, width, kernel_size=1), nn.BatchNorm2d(width), nn.ReLU()]
        in_channels = width
    return nn.Sequential(*layers)


class SetAbstraction(nn.Module):
    """Sample centres by FPS, group a ball around each, run a shared MLP, max over the group.

    xyz (B, N, 3), features (B, N, D) | None -> centres (B, S, 3), features (B, S, C'); ``centres=None``
    groups all points around the origin into one (the last level).
    """

    def __init__(
        self, centres: int | None, radius: float | None, nsample: int | None, in_channels: int, widths: Sequence[int]
    ) -> None:
        super().__init__()
        self.centres, self.radius, self.nsample = centres, radius, nsample
        self.mlp = shared_mlp(in_channels, widths)

    def forward(self, xyz: torch.Tensor, features: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        if self.centres is None:
            grouped = xyz.unsqueeze(1)  # (B, 1, N, 3): offsets from the origin
            if features is not None:
                grouped = torch.cat([grouped, features.unsqueeze(1)], dim=-1)
            new_xyz = xyz.new_zeros(xyz.shape[0], 1, 3)
        else:
            # Fewer input points than centres: every point becomes a centre.
            count = min(self.centres, xyz.shape[1])
            new_xyz = gather_points(xyz, farthest_point_sample(xyz, count))  # (B, S, 3)
            idx = ball_query(new_xyz, xyz, self.radius, self.nsample)  # (B, S, K)
            grouped = gather_points(xyz, idx) - new_xyz.unsqueeze(2)  # (B, S, K, 3)
            if features is not None:
                grouped = torch.cat([grouped, gather_points(features, idx)], dim=-1)
        out = self.mlp(grouped.permute(0, 3, 2, 1))  # (B, C', K, S)
        return new_xyz, out.amax(dim=2).transpose(1, 2)


class PointNet2(PointEncoder):
    """points (B, N, 3) -> (B, E, 1)."""

    name = "pointnet2"
    keeps_points = False

    def __init__(
        self,
        centres: Sequence[int] = (512, 128),
        radii: Sequence[float] = (0.2, 0.4),
        nsamples: Sequence[int] = (32, 64),
        **kwargs,
    ) -> None:
        super().__init__(**kwargs)
        extra = self.in_channels - 3  # the label code rides along as features
        self.sa1 = SetAbstraction(centres[0], radii[0], nsamples[0], 3 + extra, (64, 64, 128))
        self.sa2 = SetAbstraction(centres[1], radii[1], nsamples[1], 128 + 3, (128, 128, 256))
        self.sa3 = SetAbstraction(None, None, None, 256 + 3, (256, 512, self.embedding_channels))
        self._build_head()

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        xyz, features = x[..., :3], (x[..., 3:] if x.shape[-1] > 3 else None)
        xyz, features = self.sa1(xyz, features)
        xyz, features = self.sa2(xyz, features)
        _, features = self.sa3(xyz, features)
        return features.transpose(1, 2)  # (B, E, 1)
