"""Polar transform of a heading-up map tile into a panorama-like strip (Shi et al. 2019).

For an S x S tile and an H x W output, row i and column j sample the tile at
    r = (S/2)(H - 1 - i)/H,  row = S/2 + r cos(2 pi j/W),  col = S/2 - r sin(2 pi j/W),
bilinearly, zeros outside (the published code's ``signal[x, y]`` with x the row index). Column 0 looks
behind the location, the centre column W/2 ahead and column 3W/4 to the right, so the strip has the
panorama's layout (heading at the centre, azimuth growing to the right); the top row is the tile's rim,
the bottom row its centre. The transform runs inside the model, batched, on the model's device.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def polar_sample_points(tile_size: int, height: int, width: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(row, col) tile pixel coordinates sampled by each output pixel, each (height, width) float64."""
    i = torch.arange(height, dtype=torch.float64).view(-1, 1)
    j = torch.arange(width, dtype=torch.float64).view(1, -1)
    half = tile_size / 2.0
    r = half * (height - 1 - i) / height
    angle = 2.0 * math.pi * j / width
    return half + r * torch.cos(angle), half - r * torch.sin(angle)


class PolarTransform(nn.Module):
    """tile (B, C, S, S) -> polar strip (B, C, H, W); defaults H = S, W = 2S."""

    def __init__(self, tile_size: int, height: int | None = None, width: int | None = None) -> None:
        super().__init__()
        self.tile_size = tile_size
        self.height = height or tile_size
        self.width = width or 2 * tile_size
        row, col = polar_sample_points(tile_size, self.height, self.width)
        # grid_sample's (x, y) in [-1, 1] with align_corners=True: pixel centres at integer coordinates.
        grid = torch.stack([2.0 * col / (tile_size - 1) - 1.0, 2.0 * row / (tile_size - 1) - 1.0], dim=-1)
        self.register_buffer("grid", grid.float().unsqueeze(0), persistent=False)

    def forward(self, tile: torch.Tensor) -> torch.Tensor:
        if tile.shape[-2:] != (self.tile_size, self.tile_size):
            raise ValueError(
                f"polar transform built for {self.tile_size}x{self.tile_size} tiles, got {tuple(tile.shape)}"
            )
        grid = self.grid.to(tile.dtype).expand(tile.shape[0], -1, -1, -1)
        return F.grid_sample(tile, grid, mode="bilinear", padding_mode="zeros", align_corners=True)
