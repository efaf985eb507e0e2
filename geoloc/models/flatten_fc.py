"""The aggregation of the ES baseline (Samano et al. 2020): flatten the feature map, then two FC layers.

BN1d(C h w) -> ReLU -> Linear(C h w, hidden) -> BN1d(hidden) -> ReLU -> Linear(hidden, D), with the
published hidden sizes 1024 (panorama) and 512 (tile). Linear weights start N(0, 0.02) with zero biases,
as published.
"""

from __future__ import annotations

import torch
from torch import nn

INIT_STD = 0.02


class FlattenFC(nn.Module):
    """features (B, C, h, w) -> (B, D), not normalised."""

    def __init__(self, in_features: int, hidden: int, out_features: int) -> None:
        super().__init__()
        self.in_features = in_features
        self.net = nn.Sequential(
            nn.BatchNorm1d(in_features),
            nn.ReLU(),
            nn.Linear(in_features, hidden),
            nn.BatchNorm1d(hidden),
            nn.ReLU(),
            nn.Linear(hidden, out_features),
        )
        for module in self.net:
            if isinstance(module, nn.Linear):
                nn.init.normal_(module.weight, 0.0, INIT_STD)
                nn.init.zeros_(module.bias)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        flat = features.flatten(1)
        if flat.shape[1] != self.in_features:
            raise ValueError(f"flatten + FC built for {self.in_features} features, got {flat.shape[1]}")
        return self.net(flat)
