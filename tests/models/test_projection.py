"""The parallel projection of metric points onto the tile feature map (the paper's eq. 1, FACTS.md)."""

from __future__ import annotations

import torch

from geoloc.models.fusion.projection import pixel_grid, project_to_feature_map, sample_feature_map

H = W = 28


def test_location_projects_to_the_centre_and_76m_ahead_to_the_top_edge():
    xyz = torch.tensor([[[0.0, 5.0, 0.0], [0.0, 0.0, -76.0], [-76.0, 0.0, 0.0], [75.0, 0.0, 75.0]]])
    uv = project_to_feature_map(xyz, H, W, 152.0)[0]
    # the published formula maps [-76, 75] m onto [0, W - 1]: the location lands 76/151 of the way
    assert torch.allclose(uv[0], torch.full((2,), 76 * (W - 1) / 151))
    assert torch.all((uv[0] - (W - 1) / 2).abs() < 0.1)  # the centre pixel of the map
    assert uv[1, 1].item() == 0.0  # 76 m ahead (z = -76): the top row
    assert uv[1, 0].item() == uv[0, 0].item()  # straight ahead: the centre column
    assert uv[2, 0].item() == 0.0  # 76 m to the left: the left column
    assert torch.allclose(uv[3], torch.full((2,), W - 1.0))  # 75 m right and behind: the far corner


def test_sampling_reads_the_feature_map_bilinearly():
    rows = torch.arange(H, dtype=torch.float32).view(H, 1).expand(H, W)
    cols = torch.arange(W, dtype=torch.float32).view(1, W).expand(H, W)
    features = torch.stack([rows, cols]).unsqueeze(0)  # channel 0 = row index, 1 = column index
    uv = torch.tensor([[[3.25, 7.5], [0.0, 0.0], [27.0, 27.0]]])
    sampled = sample_feature_map(features, uv)[0]  # (2, N)
    assert torch.allclose(sampled[0], uv[0, :, 1], atol=1e-5)  # row = v
    assert torch.allclose(sampled[1], uv[0, :, 0], atol=1e-5)  # column = u


def test_pixel_grid_is_row_major_column_row():
    grid = pixel_grid(2, 3)
    assert grid.tolist() == [[0, 0], [1, 0], [2, 0], [0, 1], [1, 1], [2, 1]]
