"""Streets, junctions, markings and the ground raster, at points with known materials."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import LineString

from geoloc.views import ground as g
from geoloc.views.config import ViewsConfig
from geoloc.views.scene import Scene
from geoloc.views.streets import drivable_streets, find_junctions
from geoloc.world.categories import BY_NAME
from geoloc.world.world import Feature


def test_junctions_are_where_three_or_more_road_segments_meet(street_world):
    streets = drivable_streets(street_world.features)
    assert len(streets) == 2
    avenue = next(s for s in streets if s.width == BY_NAME["roads_primary"].width_m)
    assert avenue.lanes == 4 and not avenue.oneway  # 14 m / 3.5 m, two-way by default
    j = find_junctions(streets)
    # The avenue crosses the street at (0, 100) only if they share a vertex: they do not, so no junction...
    assert j.xy.shape[0] == 0
    # ... until the crossing is a node of both ways, as in OSM.
    crossing = [
        Feature("a", BY_NAME["roads_primary"].id, LineString([(0, -150), (0, 100), (0, 250)])),
        Feature("b", BY_NAME["roads_residential"].id, LineString([(-200, 100), (0, 100), (200, 100)]),
                tags={"oneway": "yes", "lanes": "2"}),
        Feature("c", BY_NAME["roads_residential"].id, LineString([(0, -150), (-50, -150)])),  # an L, not a junction
        Feature("d", BY_NAME["paths_footway"].id, LineString([(0, 100), (5, 130)])),  # not drivable
    ]
    streets = drivable_streets(crossing)
    assert [s.oneway for s in streets] == [False, True, False] and streets[1].lanes == 2
    j = find_junctions(streets)
    np.testing.assert_allclose(j.xy, [[0.0, 100.0]])
    assert j.radius[0] == pytest.approx(14.0 / 2 + 1.0)
    assert sorted(map(tuple, np.round(j.end_direction).astype(int).tolist())) == [(-1, 0), (0, -1), (0, 1), (1, 0)]


@pytest.fixture
def crossing_scene(street_world, make_world):
    features = [f for f in street_world.features if f.osm_id not in ("way/avenue", "way/street")]
    features += [
        Feature("way/avenue", BY_NAME["roads_primary"].id, LineString([(0, -150), (0, 100), (0, 250)])),
        Feature("way/street", BY_NAME["roads_residential"].id, LineString([(-200, 100), (0, 100), (200, 100)])),
    ]
    world = make_world(features, street_world.locations.xy, street_world.locations.heading)
    scene = Scene(world, ViewsConfig(appearance=ViewsConfig().appearance.__class__(crosswalk_rate=1.0)))
    scene.ground.prepare(np.array([[0.0, 0.0], [0.0, 100.0], [60.0, -60.0], [-60.0, 0.0]]), 60.0)
    return scene


@pytest.mark.parametrize("x,y,material", [
    (3.0, -100.0, g.ASPHALT),       # in a lane of the avenue (14 m wide: kerbs at +-7 m)
    (9.0, -100.0, g.SIDEWALK),       # 3.5 m of sidewalk beyond the kerb
    (-60.0, 0.0, g.GRASS),           # the park
    (70.0, -60.0, g.WATER),          # the pond
    (20.0, 0.0, g.FLOOR),            # under building b0
    (-80.0, -40.0, g.FOOTWAY),       # the park's footway (2 m wide)
    (0.0, 100.0, g.ASPHALT),         # inside the junction: no paint
    (-4.3, 90.5, g.PAINT_WHITE),     # a crosswalk bar 8-11 m south of the junction centre
    (-3.7, 90.5, g.ASPHALT),         # ... and the gap beside it
    (200.0, -140.0, g.BACKGROUND),   # nothing mapped here
])
def test_ground_raster_material_at_known_points(crossing_scene, x, y, material):
    got = crossing_scene.ground.lookup(np.array([x]), np.array([y]))[0]
    assert g.MATERIAL_NAMES[got] == g.MATERIAL_NAMES[material]


def test_across_the_avenue_sidewalk_kerb_asphalt_and_a_yellow_centre_line(crossing_scene):
    # Cells are 0.25 m and Pillow fills every cell a polygon touches: bands are exact to a cell.
    xs = np.arange(-11.0, 11.0, 0.05) + 0.01
    m = crossing_scene.ground.lookup(xs, np.full(xs.shape, -100.0))
    runs = [int(m[0])] + [int(b) for a, b in zip(m[:-1], m[1:], strict=True) if a != b]
    assert runs == [g.BACKGROUND, g.SIDEWALK, g.KERB, g.ASPHALT, g.PAINT_YELLOW, g.ASPHALT, g.KERB, g.SIDEWALK,
                    g.BACKGROUND]
    cell = crossing_scene.ground.cell
    yellow = xs[m == g.PAINT_YELLOW]
    assert -0.12 - cell <= yellow.min() and yellow.max() <= 0.12 + cell
    for side in (-1, 1):
        kerb = np.abs(xs[(m == g.KERB) & (np.sign(xs) == side)])
        assert 7.0 - cell <= kerb.min() and kerb.max() <= 7.3 + cell
        sidewalk = np.abs(xs[(m == g.SIDEWALK) & (np.sign(xs) == side)])
        assert sidewalk.max() == pytest.approx(7.0 + 3.5, abs=cell + 0.05)  # 3.5 m of sidewalk


def test_lane_lines_are_dashed_and_stop_before_junctions(crossing_scene):
    # The avenue has two lanes per direction: dashed white lines 3.5 m either side of the centre.
    ys = np.arange(-140.0, 80.0, 0.25)
    line = crossing_scene.ground.lookup(np.full(ys.shape, 3.5), ys)
    painted = line == g.PAINT_WHITE
    assert 0.15 < painted.mean() < 0.4  # 3 m of paint every 12 m
    near_junction = crossing_scene.ground.lookup(np.full(40, 3.5), np.linspace(96.0, 104.0, 40))
    assert not np.any(near_junction == g.PAINT_WHITE)
    # Chunks are pure functions of the World: rebuilding one gives the same cells.
    before = crossing_scene.ground.store[: crossing_scene.ground.used].copy()
    slot = crossing_scene.ground.slot.copy()
    crossing_scene.ground.used = 0
    crossing_scene.ground.slot[:] = -1
    for cy, cx in zip(*np.nonzero(slot >= 0), strict=True):
        crossing_scene.ground._build(int(cy), int(cx))
    ground = crossing_scene.ground
    for cy, cx in zip(*np.nonzero(slot >= 0), strict=True):
        np.testing.assert_array_equal(before[slot[cy, cx]], ground.store[ground.slot[cy, cx]])

