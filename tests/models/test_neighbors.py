"""kNN, ball query and farthest point sampling against brute force; chunking changes nothing."""

from __future__ import annotations

import torch

from geoloc.models.point_encoders.neighbors import ball_query, farthest_point_sample, gather_points, knn_indices


def points(batch=2, n=200, seed=0):
    return torch.rand(batch, n, 3, generator=torch.Generator().manual_seed(seed)) * 2 - 1


def test_knn_matches_brute_force_and_chunks_agree():
    x = points()
    dist = ((x[:, :, None] - x[:, None]) ** 2).sum(-1)
    expected = dist.argsort(dim=-1)[..., :8]
    whole = knn_indices(x, x, 8)
    chunked = knn_indices(x, x, 8, budget=2 * 200 * 7)  # 7 query rows per chunk
    assert torch.equal(whole, expected)
    assert torch.equal(chunked, expected)
    assert torch.equal(whole[..., 0], torch.arange(200).expand(2, -1))  # every point finds itself first


def test_ball_query_takes_the_first_points_in_the_radius_and_pads_with_the_first():
    line = torch.tensor([[[0.0, 0, 0], [0.5, 0, 0], [0.1, 0, 0], [0.15, 0, 0], [3.0, 0, 0]]])
    centres = line[:, [0, 4]]
    idx = ball_query(centres, line, radius=0.2, nsample=4, budget=5)
    assert idx[0, 0].tolist() == [0, 2, 3, 0]  # within 0.2 of x=0: points 0, 2, 3 in index order, then padding
    assert idx[0, 1].tolist() == [4, 4, 4, 4]  # alone in its ball


def test_ball_query_matches_brute_force_on_random_points():
    x = points(n=300, seed=1)
    centres = x[:, :40]
    idx = ball_query(centres, x, radius=0.4, nsample=16)
    dist = ((centres[:, :, None] - x[:, None]) ** 2).sum(-1)
    for b in range(2):
        for s in range(40):
            inside = torch.nonzero(dist[b, s] <= 0.16).flatten()[:16].tolist()
            assert idx[b, s].tolist() == inside + [inside[0]] * (16 - len(inside))


def test_farthest_point_sampling_spreads_the_samples():
    corners = torch.tensor([[[0.0, 0, 0], [0.01, 0, 0], [1, 0, 0], [1, 1, 0], [0.02, 0.01, 0], [0, 1, 0]]])
    idx = farthest_point_sample(corners, 4)
    assert idx[0, 0].item() == 0  # deterministic start
    assert sorted(idx[0].tolist()) == [0, 2, 3, 5]  # the four corners, not the near-duplicates
    x = points(n=500)
    chosen = farthest_point_sample(x, 64)
    assert all(len(set(row.tolist())) == 64 for row in chosen)


def test_gather_points_indexes_per_batch():
    values = torch.arange(2 * 5 * 2, dtype=torch.float32).view(2, 5, 2)
    idx = torch.tensor([[[4, 0]], [[1, 1]]])
    out = gather_points(values, idx)
    assert out.shape == (2, 1, 2, 2)
    assert out[0, 0].tolist() == [values[0, 4].tolist(), values[0, 0].tolist()]
    assert out[1, 0].tolist() == [values[1, 1].tolist()] * 2


def test_distances_are_chunked_to_the_budget(monkeypatch):
    from geoloc.models.point_encoders import neighbors

    # the paper's worst case, batch 32 x 2048 points: 256 query rows per chunk, 64 MB of distances
    assert neighbors._row_chunk(32, 2048) * 32 * 2048 <= neighbors.CHUNK_ELEMENTS
    shapes = []
    real = torch.cdist
    monkeypatch.setattr(torch, "cdist", lambda a, b: shapes.append(a.shape[1]) or real(a, b))
    x = points(n=100)
    knn_indices(x, x, 4, budget=2 * 100 * 16)
    ball_query(x[:, :50], x, 0.3, 8, budget=2 * 100 * 16)
    assert shapes and max(shapes) <= 16
