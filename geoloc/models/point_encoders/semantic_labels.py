"""The optional semantic-label input of the point encoders.

The paper projects each point's 24-D one-hot label (``geoloc.world.categories.onehot``) to a learned
3-D code with a fully connected layer (a 1x1 Conv1d without bias, 72 parameters) and concatenates it
with the point's xyz, so the first layer of every encoder sees 6 channels instead of 3.
"""

from __future__ import annotations

import torch
from torch import nn

from geoloc.world.categories import NUM_ONEHOT

LABEL_CODE_DIM = 3


class SemanticLabelCode(nn.Module):
    """labels (B, N, 24) one-hot -> (B, N, 3) learned code."""

    def __init__(self, num_labels: int = NUM_ONEHOT, code_dim: int = LABEL_CODE_DIM) -> None:
        super().__init__()
        self.num_labels = num_labels
        self.proj = nn.Conv1d(num_labels, code_dim, kernel_size=1, bias=False)

    def forward(self, labels: torch.Tensor) -> torch.Tensor:
        if labels.shape[-1] != self.num_labels:
            raise ValueError(f"labels must be (B, N, {self.num_labels}) one-hot, got {tuple(labels.shape)}")
        return self.proj(labels.transpose(1, 2)).transpose(1, 2)
