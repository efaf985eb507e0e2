"""DGCNN (Wang et al. 2019): four EdgeConv layers on a graph rebuilt in feature space at each layer.

EdgeConv: for each point i and its k = 20 nearest neighbours j (in the current features), a 1x1 Conv2d
without bias on (x_j - x_i, x_i), BN, LeakyReLU 0.2, max over j. Widths 64, 64, 128, 256; their
concatenation (512) -> Conv1d E without bias + BN + LeakyReLU 0.2. 1,144,192 parameters at E = 2048.
``edge_widths`` changes the four widths (the paper's by default; the demo scale may narrow them).

The convolution is linear, so W [x_j - x_i; x_i] = W_a x_j + (W_b - W_a) x_i: it is computed on the N
points and the result gathered, which gives the same numbers as convolving the (B, 2C, N, k) edge tensor
without building it (k times less memory and arithmetic); the weights keep the Conv2d(2C, C') layout.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from geoloc.errors import InputError
from geoloc.models.point_encoders.base import PointEncoder
from geoloc.models.point_encoders.neighbors import knn_indices

EDGE_WIDTHS = (64, 64, 128, 256)


class EdgeConv(nn.Module):
    """x (B, C, N) -> (B, C', N): max over the k nearest neighbours (in x) of BN(W [x_j - x_i; x_i])."""

    def __init__(self, in_channels: int, out_channels: int, k: int) -> None:
        super().__init__()
        self.k = k
        self.conv = nn.Conv2d(2 * in_channels, out_channels, kernel_size=1, bias=False)
        self.bn = nn.BatchNorm2d(out_channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        batch, channels, n = x.shape
        idx = knn_indices(x.transpose(1, 2), x.transpose(1, 2), min(self.k, n))  # (B, N, k)
        k = idx.shape[-1]
        weight = self.conv.weight.flatten(1)  # (C', 2C)
        w_neighbour, w_centre = weight[:, :channels], weight[:, channels:]
        neighbour = torch.einsum("oc,bcn->bon", w_neighbour, x)  # (B, C', N)
        centre = torch.einsum("oc,bcn->bon", w_centre - w_neighbour, x)
        # Laid out (B, C', k, N): the N points innermost, so the centre's broadcast over the k neighbours, BN and
        # the max over k run as whole rows of N (with k innermost, k = 4 to 20 elements, they ran 2-3x slower).
        at = idx.transpose(1, 2).reshape(batch, 1, k * n)
        gathered = torch.gather(neighbour, 2, at.expand(-1, neighbour.shape[1], -1))
        edge = gathered.view(batch, -1, k, n) + centre.unsqueeze(2)
        return F.leaky_relu(self.bn(edge), 0.2).amax(dim=2)


class DGCNN(PointEncoder):
    """points (B, N, 3) -> (B, E, N); keeps every point, in input order."""

    name = "dgcnn"
    keeps_points = True

    def __init__(self, k: int = 20, edge_widths: Sequence[int] = EDGE_WIDTHS, **kwargs) -> None:
        super().__init__(**kwargs)
        self.k = k
        widths = tuple(int(w) for w in edge_widths)
        if len(widths) < 1 or min(widths) < 1:
            raise InputError(f"model.point_encoder.edge_widths={list(edge_widths)}: give one or more positive widths")
        convs = []
        last = self.in_channels
        for width in widths:
            convs.append(EdgeConv(last, width, k))
            last = width
        self.edge_convs = nn.ModuleList(convs)
        self.fuse = nn.Sequential(
            nn.Conv1d(sum(widths), self.embedding_channels, kernel_size=1, bias=False),
            nn.BatchNorm1d(self.embedding_channels),
            nn.LeakyReLU(0.2),
        )
        self._build_head()

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        x = x.transpose(1, 2)  # (B, C, N)
        levels = []
        for conv in self.edge_convs:
            x = conv(x)
            levels.append(x)
        return self.fuse(torch.cat(levels, dim=1))
