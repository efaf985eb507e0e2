"""The city point cloud: true-area density, labels, frame, determinism, points on the right surfaces."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point, Polygon, box

from geoloc.maps.point_cloud import (
    barycentric_points,
    points_per_triangle,
    sample_city_cloud,
    sample_triangles,
    triangle_areas,
)
from geoloc.world.categories import BY_NAME, CATEGORIES
from geoloc.world.frames import world_from_cloud
from geoloc.world.world import Feature

BUILDING = BY_NAME["buildings"].id
WATER = BY_NAME["water"].id
RESIDENTIAL = BY_NAME["roads_residential"].id


def test_triangle_area_is_half_the_cross_product():
    tri = np.array([[[0, 0, 0], [3, 0, 0], [0, 4, 0]], [[0, 0, 0], [0, 2, 0], [0, 0, 5]]], float)
    assert triangle_areas(tri).tolist() == [6.0, 5.0]


def test_barycentric_formula_reaches_the_corners():
    tri = np.array([[[1.0, 2, 3], [4, 5, 6], [7, 8, 10]]] * 3)
    p = barycentric_points(tri, np.array([0.0, 1.0, 1.0]), np.array([0.3, 0.0, 1.0]))
    np.testing.assert_allclose(p, tri[0])


def test_small_triangles_get_their_expected_share_not_a_ceil():
    # 20,000 triangles of 2 m^2 at 0.1 /m^2: 4,000 points expected (ceil would give 20,000)
    counts = points_per_triangle(np.full(20_000, 2.0), 0.1, np.random.default_rng(0))
    assert set(np.unique(counts).tolist()) <= {0, 1}
    assert counts.sum() == pytest.approx(4_000, rel=0.03)
    # whole expectations are exact
    assert points_per_triangle(np.array([30.0, 50.0]), 0.1, np.random.default_rng(0)).tolist() == [3, 5]


def test_points_are_uniform_over_a_triangle():
    tri = np.array([[[0.0, 0, 0], [10, 0, 0], [0, 10, 0]]])
    pts = sample_triangles(tri, 200.0, np.random.default_rng(1))  # 10,000 points
    assert pts.shape == (10_000, 3)
    assert np.all(pts[:, 0] >= 0) and np.all(pts[:, 1] >= 0) and np.all(pts.sum(1) <= 10 + 1e-9)
    # the sub-triangle x + y < 5 is a quarter of the area
    assert np.mean(pts[:, 0] + pts[:, 1] < 5) == pytest.approx(0.25, abs=0.015)


def test_density_on_a_large_polygon_is_within_3_percent(make_world):
    lake = Polygon([(0, 0), (400, 0), (400, 250), (150, 320), (0, 250)], [[(100, 100), (160, 100), (130, 150)]])
    xyz, labels = sample_city_cloud(make_world([Feature("way/1", WATER, lake)]), density=0.1, progress=False)
    assert len(xyz) == pytest.approx(0.1 * lake.area, rel=0.03)
    assert np.all(labels == WATER)
    x, y, z = world_from_cloud(xyz.astype(np.float64))
    assert np.all(z == 0)
    inside = shapely.contains_xy(lake.buffer(1e-3), x, y)
    assert inside.all()
    # uniform: the western half of the bounding box holds its share of the area
    west = lake.intersection(box(0, 0, 200, 400)).area / lake.area
    assert np.mean(x < 200) == pytest.approx(west, abs=0.02)


def test_density_on_walls_and_roof_is_by_true_area():
    footprint = Polygon([(0, 0), (40, 0), (40, 10), (10, 10), (10, 30), (0, 30)])  # an L
    height, min_height = 24.0, 4.0
    f = Feature("way/2", BUILDING, footprint, height=height, min_height=min_height)
    xyz, labels = sample_city_cloud([f], density=0.5, seed=3, progress=False)
    walls = footprint.length * (height - min_height)
    x, y, z = world_from_cloud(xyz.astype(np.float64))
    on_roof = np.abs(z - height) < 1e-4
    assert on_roof.sum() == pytest.approx(0.5 * footprint.area, rel=0.03)
    assert (~on_roof).sum() == pytest.approx(0.5 * walls, rel=0.03)
    assert np.all(labels == BUILDING)


def test_box_building_points_lie_on_walls_or_roof_between_its_heights():
    footprint = box(10, 20, 30, 35)
    f = Feature("way/3", BUILDING, footprint, height=18.0, min_height=6.0)
    xyz, _ = sample_city_cloud([f], density=1.0, progress=False)
    x, y, z = world_from_cloud(xyz.astype(np.float64))
    assert np.all((z >= 6.0 - 1e-4) & (z <= 18.0 + 1e-4))
    on_roof = np.abs(z - 18.0) < 1e-4
    assert np.all(shapely.contains_xy(footprint.buffer(1e-3), x[on_roof], y[on_roof]))
    d_wall = shapely.distance(footprint.exterior, shapely.points(x[~on_roof], y[~on_roof]))
    assert np.all(d_wall < 1e-3)
    # no floor: nothing at min_height inside the footprint
    floor = (np.abs(z - 6.0) < 1e-3) & shapely.contains_xy(footprint.buffer(-0.5), x, y)
    assert not floor.any()
    # walls are covered all round: each of the four walls has points in proportion to its length
    west = np.abs(x - 10) < 1e-3
    south = np.abs(y - 20) < 1e-3
    assert west.sum() / south.sum() == pytest.approx(15 / 20, rel=0.2)


def test_cloud_frame_is_east_up_minus_north():
    f = Feature("way/4", BUILDING, box(100, 200, 110, 210), height=10.0)
    xyz, _ = sample_city_cloud([f], density=2.0, progress=False)
    assert xyz.dtype == np.float32 and xyz.shape[1] == 3
    assert xyz[:, 0].min() >= 100 - 1e-3 and xyz[:, 0].max() <= 110 + 1e-3
    assert xyz[:, 1].min() >= 0 and xyz[:, 1].max() <= 10 + 1e-4
    assert xyz[:, 2].min() >= -210 - 1e-3 and xyz[:, 2].max() <= -200 + 1e-3


def test_every_category_gets_its_own_label_on_its_own_ground():
    features, cells = [], {}
    for c in CATEGORIES:
        x0 = 100.0 * c.id
        cells[c.id] = box(x0 - 10, -10, x0 + 60, 60)
        geom = LineString([(x0, 0), (x0 + 50, 0), (x0 + 50, 50)]) if c.kind == "line" else box(x0, 0, x0 + 50, 50)
        features.append(Feature(f"f{c.id}", c.id, geom, height=12.0 if c.kind == "building" else 0.0))
    xyz, labels = sample_city_cloud(features, density=0.5, progress=False)
    assert labels.dtype == np.uint8
    assert sorted(np.unique(labels).tolist()) == [c.id for c in CATEGORIES]
    x, y, _ = world_from_cloud(xyz.astype(np.float64))
    for c in CATEGORIES:
        mine = labels == c.id
        assert shapely.contains_xy(cells[c.id], x[mine], y[mine]).all(), c.name
        if c.kind == "line":  # a ribbon: every point within half the width of the line
            line = features[c.id].geometry
            assert np.all(shapely.distance(line, shapely.points(x[mine], y[mine])) <= c.width_m / 2 + 1e-3)
            assert mine.sum() == pytest.approx(0.5 * ribbon_area(line, c.width_m), rel=0.1)


def ribbon_area(line: LineString, width: float) -> float:
    return line.buffer(width / 2, cap_style="flat").area


def test_same_seed_same_cloud_other_seed_other_cloud():
    features = [
        Feature("a", BUILDING, box(0, 0, 20, 20), height=15.0),
        Feature("b", RESIDENTIAL, LineString([(-50, -5), (50, -5)])),
        Feature("c", WATER, Point(80, 80).buffer(20)),
    ]
    xyz1, lab1 = sample_city_cloud(features, seed=7, progress=False)
    xyz2, lab2 = sample_city_cloud(features, seed=7, progress=False)
    assert xyz1.tobytes() == xyz2.tobytes() and lab1.tobytes() == lab2.tobytes()
    xyz3, _ = sample_city_cloud(features, seed=8, progress=False)
    assert xyz3.shape != xyz1.shape or not np.array_equal(xyz3, xyz1)
    # a category's points do not depend on the other categories
    xyz4, lab4 = sample_city_cloud(features[:1], seed=7, progress=False)
    np.testing.assert_array_equal(xyz4, xyz1[lab1 == BUILDING])


def test_empty_world_and_bad_density(make_world):
    xyz, labels = sample_city_cloud(make_world([]), progress=False)
    assert xyz.shape == (0, 3) and labels.shape == (0,)
    for bad in (0.0, -0.1, float("nan")):
        with pytest.raises(ValueError, match="density"):
            sample_city_cloud([], density=bad, progress=False)


def test_chunked_sampling_keeps_every_point_on_its_triangle(monkeypatch):
    import geoloc.maps.point_cloud as pc

    rng = np.random.default_rng(5)
    corners = rng.uniform(0, 1, (40, 3, 2)) + np.arange(40)[:, None, None] * 2.0  # disjoint unit-ish triangles
    tri = np.concatenate([corners, np.zeros((40, 3, 1))], axis=2)
    whole = pc.sample_triangles(tri, 300.0, np.random.default_rng(9))
    monkeypatch.setattr(pc, "CHUNK_POINTS", 7)
    chunked = pc.sample_triangles(tri, 300.0, np.random.default_rng(9))
    assert chunked.shape == whole.shape  # the counts are drawn before the chunks
    polys = shapely.polygons(corners).tolist()
    owner = np.floor(chunked[:, 0] / 2.0).astype(int)  # a triangle never leaves its 2 m slot in x
    assert np.all(shapely.contains_xy(shapely.buffer(np.array(polys)[owner], 1e-9), chunked[:, 0], chunked[:, 1]))
    counts = np.bincount(owner, minlength=40)
    np.testing.assert_array_equal(counts, np.bincount(np.floor(whole[:, 0] / 2.0).astype(int), minlength=40))
