"""The polar transform follows FACTS.md's formula: the centre column looks ahead, 3W/4 to the right."""

from __future__ import annotations

import math

import torch

from geoloc.models.polar import PolarTransform, polar_sample_points

S, H, W = 32, 32, 64


def test_sample_points_follow_the_formula():
    row, col = polar_sample_points(S, H, W)
    i, j = 5, 11
    r = (S / 2) * (H - 1 - i) / H
    assert math.isclose(row[i, j].item(), S / 2 + r * math.cos(2 * math.pi * j / W))
    assert math.isclose(col[i, j].item(), S / 2 - r * math.sin(2 * math.pi * j / W))
    # the bottom row is the location, every column of it samples the tile centre
    assert torch.all(row[-1] == S / 2) and torch.all(col[-1] == S / 2)


def test_upper_half_of_the_tile_fills_the_centre_column():
    tile = torch.zeros(1, 1, S, S)
    tile[..., : S // 2, :] = 1.0  # the half ahead of the location (heading-up tile)
    polar = PolarTransform(S, H, W)(tile)[0, 0]
    assert polar.shape == (H, W)
    # ahead (centre column): rows with r >= 1 pixel lie in the upper half; r = 0.5 straddles the border
    # (bilinear: half and half) and r = 0 sits on the border row S/2, which is the lower half
    assert torch.allclose(polar[: H - 2, W // 2], torch.ones(H - 2))
    assert torch.allclose(polar[H - 2 :, W // 2], torch.tensor([0.5, 0.0]))
    # behind (column 0): the lower half, zero
    assert torch.allclose(polar[:, 0], torch.zeros(H))


def test_a_point_ahead_maps_to_the_centre_column_and_one_right_to_three_quarters():
    distance = 8  # pixels from the tile's centre
    ahead = torch.zeros(1, 1, S, S)
    ahead[..., S // 2 - distance, S // 2] = 1.0
    right = torch.zeros(1, 1, S, S)
    right[..., S // 2, S // 2 + distance] = 1.0
    polar = PolarTransform(S, H, W)
    row_expected = H - 1 - distance * H / (S / 2)  # r = distance
    for image, column in ((ahead, W // 2), (right, 3 * W // 4)):
        out = polar(image)[0, 0]
        flat = int(out.argmax())
        assert (flat // W, flat % W) == (int(row_expected), column)
        assert math.isclose(out.max().item(), 1.0, abs_tol=1e-5)


def test_defaults_are_s_by_2s_and_batches_are_transformed_alike():
    polar = PolarTransform(S)
    assert (polar.height, polar.width) == (S, 2 * S)
    tiles = torch.rand(3, 3, S, S)
    out = polar(tiles)
    assert out.shape == (3, 3, S, 2 * S)
    assert torch.allclose(out[1:2], polar(tiles[1:2]))
