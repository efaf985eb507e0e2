"""City meshes: extruded buildings, flat areas and merged ribbons have exactly the expected surfaces."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import LineString, MultiLineString, Polygon, box

from geoloc.maps.mesh import building_mesh, category_mesh, category_surface, city_meshes, flat_mesh, ribbon
from geoloc.world.categories import BY_NAME, CATEGORIES
from geoloc.world.world import Feature

BUILDING = BY_NAME["buildings"].id
RESIDENTIAL = BY_NAME["roads_residential"].id
PARK = BY_NAME["vegetation"].id


def test_box_building_has_walls_and_roof_but_no_floor():
    m = building_mesh(box(0, 0, 20, 10), height=30.0, min_height=5.0)
    walls, roof = 2 * (20 + 10) * 25.0, 20 * 10
    assert m.area == pytest.approx(walls + roof)
    assert m.vertices[:, 2].min() == pytest.approx(5.0) and m.vertices[:, 2].max() == pytest.approx(30.0)
    assert np.all(m.face_normals[:, 2] > -0.5)  # nothing faces down
    with_floor = building_mesh(box(0, 0, 20, 10), height=30.0, min_height=5.0, floor=True)
    assert with_floor.area == pytest.approx(walls + 2 * roof)
    assert with_floor.is_watertight


def test_courtyard_building_has_inner_walls_and_outward_normals():
    footprint = Polygon([(0, 0), (30, 0), (30, 30), (0, 30)], [[(10, 10), (20, 10), (20, 20), (10, 20)]])
    m = building_mesh(footprint, height=12.0)
    assert m.area == pytest.approx((120 + 40) * 12.0 + (900 - 100))
    # an inner wall's normal points into the courtyard (away from the building's mass)
    centers, normals = m.triangles_center, m.face_normals
    inner = (np.abs(centers[:, 0] - 10) < 1e-9) & (centers[:, 1] > 10) & (centers[:, 1] < 20)
    assert inner.any() and np.allclose(normals[inner], [1, 0, 0])


@pytest.mark.parametrize(("height", "min_height"), [(5.0, 5.0), (3.0, 8.0), (float("nan"), 0.0), (10.0, -1.0)])
def test_building_heights_must_make_sense(height, min_height):
    with pytest.raises(ValueError, match="min_height"):
        building_mesh(box(0, 0, 5, 5), height=height, min_height=min_height)


def test_bad_building_is_named_by_its_osm_id():
    with pytest.raises(ValueError, match="way/77"):
        category_mesh([Feature("way/77", BUILDING, box(0, 0, 5, 5), height=0.0)], BUILDING)


def test_flat_mesh_is_the_polygon_at_ground_level_with_upward_normals():
    park = Polygon([(0, 0), (50, 0), (50, 40), (0, 40)], [[(5, 5), (15, 5), (15, 15)]])
    m = flat_mesh(park)
    assert m.area == pytest.approx(park.area)
    assert np.all(m.vertices[:, 2] == 0.0)
    assert np.allclose(m.face_normals[:, 2], 1.0)


def test_ribbon_has_flat_caps_and_the_exact_width():
    surface = ribbon([LineString([(0, 0), (100, 0)])], 8.0)
    assert surface.area == pytest.approx(800.0)
    assert surface.bounds == pytest.approx((0.0, -4.0, 100.0, 4.0))


def test_crossing_ribbons_are_merged_not_counted_twice():
    roads = [
        Feature("a", RESIDENTIAL, LineString([(-50, 0), (50, 0)])),
        Feature("b", RESIDENTIAL, MultiLineString([[(0, -50), (0, 50)]])),
        Feature("c", RESIDENTIAL, LineString([(-50, 0), (50, 0)])),  # a duplicate way adds nothing
    ]
    w = BY_NAME["roads_residential"].width_m
    assert category_surface(roads, RESIDENTIAL).area == pytest.approx(2 * 100 * w - w * w)
    assert category_mesh(roads, RESIDENTIAL).area == pytest.approx(2 * 100 * w - w * w)


def test_overlapping_areas_of_a_category_are_merged():
    parks = [Feature("p1", PARK, box(0, 0, 20, 20)), Feature("p2", PARK, box(10, 10, 30, 30))]
    assert category_mesh(parks, PARK).area == pytest.approx(800 - 100)


def test_every_category_is_meshed():
    features = []
    for c in CATEGORIES:
        x0 = 60.0 * c.id
        if c.kind == "line":
            features.append(Feature(f"f{c.id}", c.id, LineString([(x0, 0), (x0 + 40, 0)])))
        else:
            height = 10.0 if c.kind == "building" else 0.0
            features.append(Feature(f"f{c.id}", c.id, box(x0, 0, x0 + 40, 40), height=height))
    meshes = city_meshes(features, progress=False)
    assert sorted(meshes) == [c.id for c in CATEGORIES]
    for c in CATEGORIES:
        expected = 40 * c.width_m if c.kind == "line" else 1600.0 + (160 * 10.0 if c.kind == "building" else 0.0)
        assert meshes[c.id].area == pytest.approx(expected), c.name


def test_geometry_must_fit_the_category_kind():
    with pytest.raises(ValueError, match=r"way/5 \(roads_residential\).*Polygon"):
        city_meshes([Feature("way/5", RESIDENTIAL, box(0, 0, 5, 5))], progress=False)
    with pytest.raises(ValueError, match="way/6"):
        city_meshes([Feature("way/6", PARK, LineString([(0, 0), (5, 5)]))], progress=False)
