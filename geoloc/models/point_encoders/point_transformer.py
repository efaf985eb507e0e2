"""Point Transformer (Zhao et al. 2021), the classification backbone as the paper configures it.

fc 3-32-32 -> block(32) -> 3 x [TransitionDown to N/4, N/16, N/64 points at 64, 128, 256 channels,
block] -> Conv1d 256 -> E (no bias) + BN + ReLU. A block (d_model 512, k = 16 nearest neighbours in xyz)
is vector self-attention: gamma(q_i - k_j + delta_ij) softmax-weighted over j applied to v_j + delta_ij,
delta = MLP(p_i - p_j), with a residual connection. 7,462,464 parameters at E = 2048. The encoder
downsamples (N/64 points), so it only takes part in global fusion.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from geoloc.models.point_encoders.base import PointEncoder
from geoloc.models.point_encoders.neighbors import farthest_point_sample, gather_points, knn_indices
from geoloc.models.point_encoders.pointnet2 import shared_mlp


class PointTransformerBlock(nn.Module):
    """xyz (B, N, 3), features (B, N, d) -> (B, N, d)."""

    def __init__(self, channels: int, d_model: int = 512, k: int = 16) -> None:
        super().__init__()
        self.k = k
        self.d_model = d_model
        self.fc_in = nn.Linear(channels, d_model)
        self.fc_out = nn.Linear(d_model, channels)
        self.position = nn.Sequential(nn.Linear(3, d_model), nn.ReLU(), nn.Linear(d_model, d_model))
        self.attention = nn.Sequential(nn.Linear(d_model, d_model), nn.ReLU(), nn.Linear(d_model, d_model))
        self.query = nn.Linear(d_model, d_model, bias=False)
        self.key = nn.Linear(d_model, d_model, bias=False)
        self.value = nn.Linear(d_model, d_model, bias=False)

    def forward(self, xyz: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        idx = knn_indices(xyz, xyz, min(self.k, xyz.shape[1]))  # (B, N, k)
        x = self.fc_in(features)
        q = self.query(x)
        k = gather_points(self.key(x), idx)  # (B, N, k, d)
        v = gather_points(self.value(x), idx)
        delta = self.position(xyz.unsqueeze(2) - gather_points(xyz, idx))
        weights = F.softmax(self.attention(q.unsqueeze(2) - k + delta) / math.sqrt(self.d_model), dim=2)
        out = (weights * (v + delta)).sum(dim=2)
        return self.fc_out(out) + features


class TransitionDown(nn.Module):
    """FPS to N/4 points, kNN groups of (xyz offset || features), shared MLP, max over the group."""

    def __init__(self, in_channels: int, out_channels: int, k: int = 16) -> None:
        super().__init__()
        self.k = k
        self.mlp = shared_mlp(in_channels + 3, (out_channels, out_channels))

    def forward(self, xyz: torch.Tensor, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        count = max(1, xyz.shape[1] // 4)
        new_xyz = gather_points(xyz, farthest_point_sample(xyz, count))  # (B, S, 3)
        idx = knn_indices(new_xyz, xyz, min(self.k, xyz.shape[1]))  # (B, S, k)
        grouped = torch.cat([gather_points(xyz, idx) - new_xyz.unsqueeze(2), gather_points(features, idx)], dim=-1)
        out = self.mlp(grouped.permute(0, 3, 2, 1))  # (B, C, k, S)
        return new_xyz, out.amax(dim=2).transpose(1, 2)


class PointTransformer(PointEncoder):
    """points (B, N, 3) -> (B, E, N/64)."""

    name = "point_transformer"
    keeps_points = False

    def __init__(self, k: int = 16, d_model: int = 512, stages: int = 3, **kwargs) -> None:
        super().__init__(**kwargs)
        self.fc_in = nn.Sequential(nn.Linear(self.in_channels, 32), nn.ReLU(), nn.Linear(32, 32))
        self.block_in = PointTransformerBlock(32, d_model, k)
        self.downs = nn.ModuleList()
        self.blocks = nn.ModuleList()
        channels = 32
        for _ in range(stages):
            self.downs.append(TransitionDown(channels, 2 * channels, k))
            self.blocks.append(PointTransformerBlock(2 * channels, d_model, k))
            channels *= 2
        self.project = nn.Sequential(
            nn.Conv1d(channels, self.embedding_channels, kernel_size=1, bias=False),
            nn.BatchNorm1d(self.embedding_channels),
            nn.ReLU(),
        )
        self._build_head()

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        xyz = x[..., :3]
        features = self.block_in(xyz, self.fc_in(x))
        for down, block in zip(self.downs, self.blocks, strict=True):
            xyz, features = down(xyz, features)
            features = block(xyz, features)
        return self.project(features.transpose(1, 2))
