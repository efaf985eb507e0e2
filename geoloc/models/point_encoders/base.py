"""What every point encoder shares: the optional label input, the global vector and the per-point form.

An encoder maps points (B, N, 3) in [-1, 1] (and optionally labels (B, N, 24)) to a feature volume
(B, E, N'), E = ``embedding_channels`` (2048 in the paper). Its two forms:
- global (global fusion): max-pool || avg-pool over the points -> (B, 2E);
- per-point (point-level fusion): the projection module of the paper, Conv1d E -> 1024 (no bias) + BN
  + LeakyReLU 0.1 + Dropout 0.5 + Conv1d 1024 -> P (bias) -> (B, P, N'), P = ``per_point_channels``.
Encoders that keep every input point (``keeps_points``: PointNet, DGCNN) give per-point features in the
order of the input points, which the pixel-to-point and point-to-pixel fusions need.
"""

from __future__ import annotations

from typing import ClassVar

import torch
from torch import nn

from geoloc.errors import InputError
from geoloc.models.point_encoders.semantic_labels import LABEL_CODE_DIM, SemanticLabelCode


class PerPointHead(nn.Module):
    """(B, E, N) -> (B, P, N): the paper's projection module before point-level fusion."""

    def __init__(self, in_channels: int, out_channels: int = 512, hidden: int = 1024, dropout: float = 0.5) -> None:
        super().__init__()
        self.out_channels = out_channels
        self.net = nn.Sequential(
            nn.Conv1d(in_channels, hidden, kernel_size=1, bias=False),
            nn.BatchNorm1d(hidden),
            nn.LeakyReLU(0.1),
            nn.Dropout(dropout),
            nn.Conv1d(hidden, out_channels, kernel_size=1, bias=True),
        )

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        return self.net(features)


class PointEncoder(nn.Module):
    """Base of the four encoders; subclasses implement ``encode``."""

    name: ClassVar[str] = ""
    keeps_points: ClassVar[bool] = False

    def __init__(
        self,
        embedding_channels: int = 2048,
        semantic_labels: bool = False,
        per_point: bool = False,
        per_point_channels: int = 512,
        per_point_hidden: int = 1024,
        dropout: float = 0.5,
    ) -> None:
        super().__init__()
        self.embedding_channels = embedding_channels
        self.semantic_labels = semantic_labels
        self.label_code = SemanticLabelCode() if semantic_labels else None
        self.in_channels = 3 + (LABEL_CODE_DIM if semantic_labels else 0)
        # Built by the subclass (it knows E); None in the global form.
        self._head_args = (per_point_channels, per_point_hidden, dropout) if per_point else None
        self.head: PerPointHead | None = None

    def _build_head(self) -> None:
        if self._head_args is not None:
            channels, hidden, dropout = self._head_args
            self.head = PerPointHead(self.embedding_channels, channels, hidden, dropout)

    @property
    def global_dim(self) -> int:
        return 2 * self.embedding_channels

    @property
    def per_point_dim(self) -> int | None:
        return None if self.head is None else self.head.out_channels

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, N, 3 + label code) with xyz first -> feature volume (B, E, N')."""
        raise NotImplementedError(f"{type(self).__name__} must implement encode()")

    def forward(self, points: torch.Tensor, labels: torch.Tensor | None = None) -> torch.Tensor:
        """points (B, N, 3), labels (B, N, 24) | None -> feature volume (B, E, N')."""
        if points.dim() != 3 or points.shape[-1] != 3:
            raise InputError(f"points must be (B, N, 3), got {tuple(points.shape)}")
        x = points
        if self.label_code is not None:
            if labels is None:
                raise InputError("model.semantic_labels=true needs the batch's 'labels' (B, N, 24); none given")
            if labels.shape[:2] != points.shape[:2]:
                raise InputError(f"labels {tuple(labels.shape)} do not match points {tuple(points.shape)}")
            x = torch.cat([points, self.label_code(labels.to(points.dtype))], dim=-1)
        return self.encode(x)

    def global_vector(self, features: torch.Tensor) -> torch.Tensor:
        """Feature volume (B, E, N') -> max || avg (B, 2E)."""
        return torch.cat([features.amax(dim=-1), features.mean(dim=-1)], dim=1)

    def per_point_features(self, features: torch.Tensor) -> torch.Tensor:
        """Feature volume (B, E, N') -> (B, P, N') through the projection module."""
        if self.head is None:
            raise RuntimeError(f"{self.name} was built in its global form (per_point=False)")
        return self.head(features)
