"""Point sampling: FPS is exact and covers better than random; short crops; the published normalisation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from geoloc.data.point_sampling import PointSampling, farthest_point_sample, pc_normalize, sample_points
from geoloc.errors import InputError


def reference_fps(xyz: np.ndarray, n: int, start: int) -> np.ndarray:
    """Farthest point sampling written from its definition."""
    chosen = [start]
    dist = np.full(len(xyz), np.inf)
    for _ in range(n - 1):
        dist = np.minimum(dist, ((xyz - xyz[chosen[-1]]) ** 2).sum(1))
        chosen.append(int(dist.argmax()))
    return np.array(chosen)


@pytest.fixture
def crop() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.uniform([-76, 0, -76], [76, 30, 76], size=(3000, 3)).astype(np.float32)


@pytest.mark.parametrize("quick", [True, False])
def test_fps_is_exact_farthest_point_sampling(crop, quick):
    idx = farthest_point_sample(crop, 256, np.random.default_rng(5), quick=quick)
    assert idx.dtype == np.int64 and len(set(idx.tolist())) == 256
    # whatever the start, the rest follows the definition
    np.testing.assert_array_equal(idx, reference_fps(crop.astype(np.float64), 256, int(idx[0])))


def test_fps_covers_the_crop_better_than_random(crop):
    def coverage(idx):  # the largest distance from a crop point to its nearest sample
        return cKDTree(crop[idx]).query(crop)[0].max()

    for n in (256, 512, 1024):
        rng = np.random.default_rng(n)
        fps = coverage(sample_points(crop, n, "farthest", rng)[0])
        rnd = coverage(sample_points(crop, n, "random", rng)[0])
        assert fps < 0.75 * rnd, (n, fps, rnd)


def test_random_sampling_draws_distinct_points(crop):
    idx, short = sample_points(crop, 1024, "random", np.random.default_rng(1))
    assert not short and len(set(idx.tolist())) == 1024


@pytest.mark.parametrize("method", ["farthest", "random"])
def test_a_short_crop_keeps_every_point_and_repeats_some(method):
    xyz = np.arange(30, dtype=np.float32).reshape(10, 3)
    idx, short = sample_points(xyz, 25, method, np.random.default_rng(2))
    assert short and idx.shape == (25,)
    assert set(idx[:10].tolist()) == set(range(10))
    assert set(idx[10:].tolist()) <= set(range(10))
    with pytest.raises(ValueError, match="empty crop"):
        sample_points(xyz[:0], 25, method, np.random.default_rng(2))


def test_same_generator_state_same_points(crop):
    a = sample_points(crop, 512, "farthest", np.random.default_rng(np.random.SeedSequence([0, 7])))[0]
    b = sample_points(crop, 512, "farthest", np.random.default_rng(np.random.SeedSequence([0, 7])))[0]
    c = sample_points(crop, 512, "farthest", np.random.default_rng(np.random.SeedSequence([0, 8])))[0]
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_pc_normalize_centres_and_scales_into_the_unit_ball():
    xyz = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [2.0, 0.0, 2.0], [2.0, 0.0, -2.0]], np.float32)
    out = pc_normalize(xyz)
    np.testing.assert_allclose(out, [[-1, 0, 0], [1, 0, 0], [0, 0, 1], [0, 0, -1]], atol=1e-7)
    assert out.dtype == np.float32
    np.testing.assert_array_equal(pc_normalize(np.ones((3, 3), np.float32)), np.zeros((3, 3)))


def test_sampling_config_is_checked():
    assert PointSampling.from_config({"method": "random", "num_points": "512"}) == PointSampling("random", 512)
    with pytest.raises(InputError, match="data.sampling.method: unknown 'grid'"):
        PointSampling.from_config({"method": "grid"})
    with pytest.raises(InputError, match=r"unknown key\(s\) \['points'\] in data.sampling"):
        PointSampling.from_config({"points": 3})
