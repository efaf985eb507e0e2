"""Neighbourhoods of points, batched and chunked: kNN, ball query, farthest point sampling, gathering.

torch has the pairwise distances (``torch.cdist``) and the k smallest (``torch.topk``); what it lacks is
written here by hand: chunking the queries so that the (B, M, N) distance matrix never exists whole
(N = 2048 points at batch 32 would need 512 MB for one matrix), the PointNet++ ball query (first
``nsample`` points within a radius, in index order, padded with the first one found) and a batched
farthest point sampling that runs on the model's device (``fpsample`` is a NumPy/CPU library for the
data loader, not for tensors inside a network).
"""

from __future__ import annotations

import torch

# Elements of one distance chunk (B x rows x N floats): 2^24 floats = 64 MB.
CHUNK_ELEMENTS = 1 << 24


def _row_chunk(batch: int, n_ref: int, budget: int = CHUNK_ELEMENTS) -> int:
    return max(1, budget // max(1, batch * n_ref))


def knn_indices(query: torch.Tensor, reference: torch.Tensor, k: int, budget: int = CHUNK_ELEMENTS) -> torch.Tensor:
    """Indices of the ``k`` nearest reference points of every query point, nearest first.

    query (B, M, C), reference (B, N, C) -> (B, M, k) int64. A query point that is also a reference
    point finds itself first (distance 0), as DGCNN and Point Transformer expect.
    """
    batch, n_query, _ = query.shape
    n_ref = reference.shape[1]
    if k > n_ref:
        raise ValueError(f"kNN with k={k} needs at least {k} points, got {n_ref}")
    rows = _row_chunk(batch, n_ref, budget)
    out = []
    with torch.no_grad():  # indices only: no graph through the distances
        query, reference = query.detach(), reference.detach()
        for start in range(0, n_query, rows):
            dist = torch.cdist(query[:, start : start + rows], reference)
            out.append(dist.topk(k, dim=-1, largest=False, sorted=True).indices)
    return torch.cat(out, dim=1)


def ball_query(
    centres: torch.Tensor, points: torch.Tensor, radius: float, nsample: int, budget: int = CHUNK_ELEMENTS
) -> torch.Tensor:
    """The first ``nsample`` points (in index order) within ``radius`` of every centre.

    centres (B, S, 3), points (B, N, 3) -> (B, S, nsample) int64. Where fewer than ``nsample`` points
    lie within the radius the first one found is repeated (PointNet++'s rule); every centre must be
    one of the points (farthest point sampling guarantees it), so each ball holds at least one.
    """
    batch, n_centres, _ = centres.shape
    n_points = points.shape[1]
    take = min(nsample, n_points)
    order = torch.arange(n_points, device=points.device)
    rows = _row_chunk(batch, n_points, budget)
    out = []
    with torch.no_grad():
        centres, points = centres.detach(), points.detach()
        for start in range(0, n_centres, rows):
            dist2 = torch.cdist(centres[:, start : start + rows], points).square()
            candidate = torch.where(dist2 <= radius * radius, order, n_points)
            idx = candidate.topk(take, dim=-1, largest=False, sorted=True).values
            first = idx[..., :1].expand_as(idx)
            idx = torch.where(idx == n_points, first, idx)
            if take < nsample:  # fewer points than nsample at all: pad with the first one found
                idx = torch.cat([idx, first[..., :1].expand(-1, -1, nsample - take)], dim=-1)
            out.append(idx)
    return torch.cat(out, dim=1)


def farthest_point_sample(points: torch.Tensor, n_samples: int) -> torch.Tensor:
    """Indices of ``n_samples`` points chosen by farthest point sampling, starting from point 0.

    points (B, N, 3) -> (B, n_samples) int64, n_samples <= N. The start is point 0 so that evaluation is
    deterministic; training shuffles the points in the data loader, which makes the start random.
    """
    batch, n_points, _ = points.shape
    if n_samples > n_points:
        raise ValueError(f"farthest point sampling of {n_samples} from {n_points} points")
    chosen = torch.zeros(batch, n_samples, dtype=torch.long, device=points.device)
    nearest = torch.full((batch, n_points), float("inf"), device=points.device, dtype=points.dtype)
    farthest = torch.zeros(batch, dtype=torch.long, device=points.device)
    rows = torch.arange(batch, device=points.device)
    points = points.detach()
    for i in range(n_samples):
        chosen[:, i] = farthest
        centre = points[rows, farthest].unsqueeze(1)
        nearest = torch.minimum(nearest, (points - centre).square().sum(-1))
        farthest = nearest.argmax(-1)
    return chosen


def gather_points(values: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """values (B, N, C) indexed by idx (B, *S) -> (B, *S, C)."""
    batch = values.shape[0]
    flat = idx.reshape(batch, -1)
    out = torch.gather(values, 1, flat.unsqueeze(-1).expand(-1, -1, values.shape[-1]))
    return out.reshape(*idx.shape, values.shape[-1])
