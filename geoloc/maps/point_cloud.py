"""The 2.5D city point cloud: the category meshes sampled uniformly by area, one label per point.

Each triangle of a category's mesh (``geoloc.maps.mesh``) receives points in proportion to its
**true area** ``|(v2 - v1) x (v3 - v1)| / 2`` at ``density`` points per m^2, placed barycentrically
with ``p = (1 - sqrt(r1)) v1 + sqrt(r1) (1 - r2) v2 + sqrt(r1) r2 v3`` (uniform on the triangle).

Points per triangle: ``floor(density * area)`` plus one more with probability equal to the
fractional part (stochastic rounding), so the expected count of every triangle, and therefore the
expected density of every surface, is exactly ``density``. The published code used
``ceil(density * |cross|)``: ``|cross|`` is twice the area (its 0.1 became 0.2 points/m^2), and
``ceil`` adds on average half a point per triangle on top, which over-samples small triangles
(a 2 m^2 wall triangle at 0.1/m^2 gets 1 point instead of 0.2 expected). To match the published
clouds' real density, ask for ``density=0.2``; nothing here doubles it silently.

The numpy sampling is written here (trimesh's ``sample_surface`` draws a fixed total by weighted
choice, which cannot give each triangle an exact expectation); it is vectorised over triangles,
in chunks so a large city's memory stays bounded. Each category draws from its own generator
``SeedSequence([seed, category_id])``: a cloud is a function of (features, density, seed), and
one category's points do not change when another category changes.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from tqdm.auto import tqdm

from geoloc.maps.features import as_features
from geoloc.maps.mesh import category_mesh
from geoloc.world.categories import CATEGORIES
from geoloc.world.frames import cloud_from_world
from geoloc.world.world import Feature, World

# Points drawn per vectorised chunk (bounds the float64 temporaries to ~100 MB).
CHUNK_POINTS = 1 << 22


def triangle_areas(triangles: np.ndarray) -> np.ndarray:
    """True areas of triangles. ``triangles`` (T, 3, 3) vertices -> (T,) m^2."""
    t = np.asarray(triangles, dtype=np.float64)
    return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)


def points_per_triangle(areas: np.ndarray, density: float, rng: np.random.Generator) -> np.ndarray:
    """Stochastically rounded counts with expectation ``density * area``. (T,) m^2 -> (T,) int64."""
    expected = density * np.asarray(areas, dtype=np.float64)
    whole = np.floor(expected)
    return (whole + (rng.random(expected.shape[0]) < expected - whole)).astype(np.int64)


def barycentric_points(triangles: np.ndarray, r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """Points ``(1 - sqrt(r1)) v1 + sqrt(r1) (1 - r2) v2 + sqrt(r1) r2 v3``. (P, 3, 3), (P,), (P,) -> (P, 3)."""
    s = np.sqrt(r1)[:, None]
    r2 = r2[:, None]
    return (1.0 - s) * triangles[:, 0] + s * (1.0 - r2) * triangles[:, 1] + s * r2 * triangles[:, 2]


def sample_triangles(triangles: np.ndarray, density: float, rng: np.random.Generator) -> np.ndarray:
    """Sample triangles uniformly by true area at ``density`` points/m^2. (T, 3, 3) -> (P, 3) float64."""
    if not (np.isfinite(density) and density > 0):
        raise ValueError(f"density must be a positive number of points per m^2, got {density}")
    triangles = np.asarray(triangles, dtype=np.float64)
    counts = points_per_triangle(triangle_areas(triangles), density, rng)
    out = np.empty((int(counts.sum()), 3), np.float64)
    # Triangle chunks whose points fit CHUNK_POINTS (a single huge triangle is its own chunk).
    ends = np.cumsum(counts)
    start_t, start_p = 0, 0
    while start_t < triangles.shape[0]:
        stop_t = max(int(np.searchsorted(ends, start_p + CHUNK_POINTS, side="right")), start_t + 1)
        n = int(ends[stop_t - 1]) - start_p
        idx = np.repeat(np.arange(start_t, stop_t), counts[start_t:stop_t])
        r = rng.random((2, n))
        out[start_p : start_p + n] = barycentric_points(triangles[idx], r[0], r[1])
        start_t, start_p = stop_t, start_p + n
    return out


def sample_city_cloud(
    world_or_features: World | Iterable[Feature], density: float = 0.1, seed: int = 0, progress: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """The city point cloud of a World (or of its features).

    Every category is meshed (``geoloc.maps.mesh.category_mesh``, buildings without floors) and
    sampled at ``density`` points per m^2 of true surface. Returns ``xyz`` (P, 3) float32 in the
    cloud frame [east, up, -north] and ``labels`` (P,) uint8 semantic ids, category by category in
    id order. Deterministic for a given ``seed``.
    """
    if not (np.isfinite(density) and density > 0):
        raise ValueError(f"density must be a positive number of points per m^2, got {density}")
    features = as_features(world_or_features)
    present = sorted({f.category for f in features})
    clouds, labels = [], []
    total = 0
    bar = tqdm(present, desc="city cloud", unit="category", disable=not progress)
    for cid in bar:
        bar.set_postfix_str(f"{CATEGORIES[cid].name}, {total:,} points")
        mesh = category_mesh(features, cid, progress=progress)
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), cid]))
        pts = sample_triangles(mesh.triangles, density, rng) if len(mesh.faces) else np.zeros((0, 3))
        clouds.append(cloud_from_world(pts[:, 0], pts[:, 1], pts[:, 2]).astype(np.float32))
        labels.append(np.full(pts.shape[0], cid, np.uint8))
        total += pts.shape[0]
    bar.set_postfix_str(f"{total:,} points")
    bar.close()
    if not clouds:
        return np.zeros((0, 3), np.float32), np.zeros(0, np.uint8)
    return np.concatenate(clouds), np.concatenate(labels)
