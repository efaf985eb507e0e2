"""Sampling a fixed number of points from a crop, and the published centring and scaling.

- ``farthest``: farthest point sampling by fpsample from a start drawn from the caller's generator
  (random in training; seeded per sample in evaluation, so every evaluation sees the same points).
  The default ``quick`` variant is fpsample's bucket (KD-line) FPS, ~10x faster than the vanilla
  loop on a 14k-point crop and exact: it returns the same points as vanilla FPS. Its one quirk
  (fpsample 1.0.2) is that ``start_idx`` is read in its internal KD order, so the first sample is
  the drawn index mapped through a fixed permutation, still uniform over the crop and still a
  deterministic function of the generator.
- ``random``: N distinct points drawn uniformly.

A crop with fewer points than N keeps all its points (in random order) and repeats randomly drawn
ones to fill N (sampling with replacement, as the published random sampler does); the caller is
told so and counts it. An empty crop is the caller's error to report (it knows the location).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import fpsample
import numpy as np

from geoloc.errors import InputError

Method = Literal["farthest", "random"]
METHODS: tuple[str, ...] = ("farthest", "random")
# fpsample's bucket FPS: KD-tree height (buckets of 2**h points); 5 was fastest on 3k-30k point crops
BUCKET_HEIGHT = 5


def farthest_point_sample(xyz: np.ndarray, n: int, rng: np.random.Generator, quick: bool = True) -> np.ndarray:
    """Indices (n,) int64 of ``n`` points of ``xyz`` (M, 3), M >= n, by farthest point sampling."""
    m = xyz.shape[0]
    start = int(rng.integers(m))
    pc = np.ascontiguousarray(xyz, dtype=np.float32)
    if quick and m >= 2**BUCKET_HEIGHT:
        return fpsample.bucket_fps_kdline_sampling(pc, n, h=BUCKET_HEIGHT, start_idx=start).astype(np.int64)
    return fpsample.fps_sampling(pc, n, start_idx=start).astype(np.int64)


def random_point_sample(m: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """Indices (n,) int64 of ``n`` distinct points out of ``m`` >= n, uniformly."""
    return rng.choice(m, size=n, replace=False).astype(np.int64)


def sample_points(
    xyz: np.ndarray, n: int, method: Method, rng: np.random.Generator, quick: bool = True
) -> tuple[np.ndarray, bool]:
    """Indices (n,) int64 into ``xyz`` (M, 3), M >= 1, and whether the crop was short (M < n).

    A short crop gives all M points in random order followed by n - M repeats drawn with replacement.
    """
    m = xyz.shape[0]
    if m == 0:
        raise ValueError("cannot sample points from an empty crop")
    if m < n:
        fill = rng.integers(m, size=n - m)
        return np.concatenate([rng.permutation(m), fill]).astype(np.int64), True
    if method == "farthest":
        return farthest_point_sample(xyz, n, rng, quick=quick), False
    if method == "random":
        return random_point_sample(m, n, rng), False
    raise ValueError(f"unknown point sampling method {method!r}; known: {', '.join(METHODS)}")


def pc_normalize(xyz: np.ndarray) -> np.ndarray:
    """Centre on the centroid and divide by the largest radius: (N, 3) -> (N, 3) within the unit ball.

    The published ``pc_normalize``. A crop of one repeated point (radius 0) is only centred.
    """
    centred = xyz - xyz.mean(axis=0, dtype=np.float64)
    radius = float(np.sqrt((centred**2).sum(axis=1)).max()) if centred.shape[0] else 0.0
    if radius > 0.0:
        centred /= radius
    return centred.astype(np.float32)


@dataclass(frozen=True)
class PointSampling:
    """How a crop becomes N points: ``method`` farthest | random, ``num_points`` N, ``quick`` bucket FPS."""

    method: Method = "farthest"
    num_points: int = 1024
    quick: bool = True

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"data.sampling.method: unknown {self.method!r}; known: {', '.join(METHODS)}")
        if int(self.num_points) < 1:
            raise InputError(f"data.sampling.num_points must be positive, got {self.num_points}")

    @staticmethod
    def from_config(cfg: Mapping | PointSampling | None) -> PointSampling:
        if isinstance(cfg, PointSampling):
            return cfg
        cfg = dict(cfg or {})
        unknown = set(cfg) - {"method", "num_points", "quick"}
        if unknown:
            raise InputError(f"unknown key(s) {sorted(unknown)} in data.sampling; known: method, num_points, quick")
        return PointSampling(**{k: (int(v) if k == "num_points" else v) for k, v in cfg.items()})
