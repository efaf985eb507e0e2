"""Global fusion: the tile's SAFA vector and the points' max || avg vector, concatenated or added, then
one linear layer to the embedding size (the paper's "Concatenate" and "Add" rows)."""

from __future__ import annotations

import torch
from torch import nn

OPERATORS = ("concat", "add")


class GlobalFusion(nn.Module):
    """tile vector (B, T), point vector (B, P) -> (B, D); ``add`` needs T == P."""

    def __init__(self, operator: str, tile_dim: int, point_dim: int, embedding_dim: int) -> None:
        super().__init__()
        if operator not in OPERATORS:
            raise ValueError(f"global fusion operator must be one of {OPERATORS}, got {operator!r}")
        if operator == "add" and tile_dim != point_dim:
            raise ValueError(f"add fusion needs equal vectors, got tile {tile_dim} and points {point_dim}")
        self.operator = operator
        self.fc = nn.Linear(tile_dim + point_dim if operator == "concat" else tile_dim, embedding_dim)

    def forward(self, tile_vector: torch.Tensor, point_vector: torch.Tensor) -> torch.Tensor:
        if self.operator == "concat":  # points first, as published
            return self.fc(torch.cat([point_vector, tile_vector], dim=1))
        return self.fc(point_vector + tile_vector)
