"""Spatial-aware feature aggregation (SAFA, Shi et al. 2019) as the paper's code builds it.

For a feature map f (B, C, HW): the mask m = max over channels (B, HW); per head d of ``heads``, two
linear maps HW -> HW/2 -> HW with no activation between give a spatial weighting w_d (B, HW); the
descriptor is f w (B, C, heads), flattened to C * heads. Weights N(0, 0.005), biases 0.1.
SAFA(98, 8) has 78,008 parameters.
"""

from __future__ import annotations

import torch
from torch import nn

WEIGHT_STD = 0.005
BIAS_INIT = 0.1


class SAFA(nn.Module):
    """features (B, C, h, w) or (B, C, HW) -> descriptor (B, C * heads), not normalised."""

    def __init__(self, positions: int, heads: int = 8) -> None:
        super().__init__()
        self.positions, self.heads = positions, heads
        hidden = positions // 2
        self.w1 = nn.Parameter(torch.empty(positions, hidden, heads).normal_(0.0, WEIGHT_STD))
        self.b1 = nn.Parameter(torch.full((1, hidden, heads), BIAS_INIT))
        self.w2 = nn.Parameter(torch.empty(hidden, positions, heads).normal_(0.0, WEIGHT_STD))
        self.b2 = nn.Parameter(torch.full((1, positions, heads), BIAS_INIT))

    def output_dim(self, channels: int) -> int:
        return channels * self.heads

    def spatial_weights(self, features: torch.Tensor) -> torch.Tensor:
        """(B, C, HW) -> (B, HW, heads)."""
        mask = features.amax(dim=1)  # (B, HW)
        hidden = torch.einsum("bi,ijd->bjd", mask, self.w1) + self.b1
        return torch.einsum("bjd,jid->bid", hidden, self.w2) + self.b2

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        flat = features.flatten(2)
        if flat.shape[-1] != self.positions:
            raise ValueError(f"SAFA({self.positions}) got a feature map of {flat.shape[-1]} positions")
        return torch.bmm(flat, self.spatial_weights(flat)).flatten(1)
