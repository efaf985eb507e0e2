"""Map tiles: heading-up geometry, exact road widths, the palette, determinism, processes."""

from __future__ import annotations

import io
import multiprocessing
import pickle
import re

import numpy as np
import pytest
from PIL import Image
from shapely.geometry import LineString, box

from geoloc.maps.tile_style import LOOKS, PALETTE, PALETTE_RGB, DashLook, LineLook, RoadLook, tile_colors
from geoloc.maps.tiles import TileRenderer
from geoloc.world.categories import BY_NAME, CATEGORIES
from geoloc.world.world import Feature

BUILDING = BY_NAME["buildings"].id
WATER = BY_NAME["water"].id
PX_PER_M = 256 / 152.0
BACKGROUND = np.array(PALETTE_RGB["background"])
HEADINGS = (0.0, 30.0, 90.0, 135.0, 180.0, 251.0, 333.0)


def _unit(heading_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """World (east, north) unit vectors of 'ahead' and 'right' for a heading."""
    h = np.deg2rad(heading_deg)
    return np.array([np.sin(h), np.cos(h)]), np.array([np.cos(h), -np.sin(h)])


def _square(center: np.ndarray, half: float) -> box:
    return box(center[0] - half, center[1] - half, center[0] + half, center[1] + half)


def _pixels_of(tile: np.ndarray, colour: str) -> tuple[np.ndarray, np.ndarray]:
    rows, cols = np.nonzero(np.all(tile[:, :, :3] == PALETTE_RGB[colour], axis=2))
    return rows, cols


@pytest.mark.parametrize("heading", HEADINGS)
def test_a_building_right_of_the_heading_is_on_the_right_and_one_ahead_at_the_top(heading):
    center = np.array([250.0, -120.0])
    ahead, right = _unit(heading)
    right_building = Feature("right", BUILDING, _square(center + 45 * right, 6.0), height=10.0)
    ahead_building = Feature("ahead", WATER, _square(center + 45 * ahead, 6.0))
    tile = TileRenderer([right_building, ahead_building]).render(tuple(center), heading)
    rows, cols = _pixels_of(tile, "building")
    assert rows.size > 200
    assert cols.mean() == pytest.approx(128 + 45 * PX_PER_M, abs=1.5)
    assert rows.mean() == pytest.approx(128, abs=1.5)
    rows, cols = _pixels_of(tile, "water")
    assert rows.size > 200
    assert rows.mean() == pytest.approx(128 - 45 * PX_PER_M, abs=1.5)
    assert cols.mean() == pytest.approx(128, abs=1.5)


def test_a_point_76_m_ahead_is_the_top_edge():
    # a strip from 66 m to 76 m ahead fills the top 10 m of the tile and nothing below
    tile = TileRenderer([Feature("w", WATER, box(-100, 66, 100, 76))]).render((0.0, 0.0), 0.0)
    water = np.all(tile[:, :, :3] == PALETTE_RGB["water"], axis=2)
    assert water[1:16].all() and not water[18:].any()


def _measured_width(row: np.ndarray, casing: str) -> float:
    """Width in pixels of a cased road crossing a row: interior pixels plus the edges' anti-aliased coverage."""
    diff = np.abs(row[:, :3].astype(float) - BACKGROUND).sum(1)
    touched = np.nonzero(diff > 0)[0]
    full = np.abs(np.array(PALETTE_RGB[casing], float) - BACKGROUND).sum()
    first, last = touched.min(), touched.max()
    assert touched.size == last - first + 1, "one contiguous road"
    return (last - first - 1) + diff[first] / full + diff[last] / full


@pytest.mark.parametrize(
    ("name", "heading"), [("roads_residential", 0.0), ("roads_residential", 37.0), ("roads_motorway", 200.0)]
)
def test_a_road_of_known_width_has_the_right_pixel_width(name, heading):
    cat = BY_NAME[name]
    look = LOOKS[cat.id]
    assert isinstance(look, RoadLook)
    center = np.array([3.0, 5.0])
    ahead, _ = _unit(heading)
    road = Feature("r", cat.id, LineString([tuple(center - 300 * ahead), tuple(center + 300 * ahead)]))
    tile = TileRenderer([road]).render(tuple(center), heading)
    casing = next(k for k, v in PALETTE.items() if v == look.casing)
    for r in (20, 128, 230):  # the road runs up the tile, centred
        assert _measured_width(tile[r], casing) == pytest.approx(cat.width_m * PX_PER_M, abs=0.25)


def test_tiles_are_256_rgba_opaque_and_deterministic(make_world):
    features = [
        Feature("b", BUILDING, box(5, 5, 30, 25), height=12.0),
        Feature("r", BY_NAME["roads_primary"].id, LineString([(-100, 0), (100, 3)])),
        Feature("f", BY_NAME["paths_footway"].id, LineString([(-50, -40), (60, 50)])),
        Feature("t", BY_NAME["railways"].id, LineString([(-80, -70), (90, -20)])),
        Feature("p", BY_NAME["vegetation"].id, box(-70, 20, -10, 70)),
    ]
    renderer = TileRenderer(make_world(features))
    tile = renderer.render((1.0, 2.0), 17.0)
    assert tile.shape == (256, 256, 4) and tile.dtype == np.uint8
    assert np.all(tile[:, :, 3] == 255)
    png = renderer.render_png((1.0, 2.0), 17.0)
    assert png == renderer.render_png((1.0, 2.0), 17.0) == TileRenderer(features).render_png((1.0, 2.0), 17.0)
    decoded = Image.open(io.BytesIO(png))
    assert decoded.mode == "RGBA" and decoded.size == (256, 256)
    np.testing.assert_array_equal(np.asarray(decoded), tile)
    np.testing.assert_array_equal(renderer.render((1.0, 2.0), 17.0), tile)
    assert not np.array_equal(renderer.render((1.0, 2.0), 18.0), tile)


def test_empty_neighbourhood_renders_the_background():
    far = [Feature("b", BUILDING, box(5000, 5000, 5030, 5025), height=12.0)]
    for renderer in (TileRenderer(far), TileRenderer([])):
        tile = renderer.render((0.0, 0.0), 45.0)
        assert np.all(tile[:, :, :3] == BACKGROUND) and np.all(tile[:, :, 3] == 255)
        assert Image.open(io.BytesIO(renderer.render_png((0.0, 0.0), 45.0))).size == (256, 256)


def test_every_category_is_drawn_in_its_look():
    # each category alone across the tile centre: its fill under the centre, or its dashes along the line
    for c in CATEGORIES:
        geom = LineString([(-100, 0), (100, 0)]) if c.kind == "line" else box(-30, -30, 30, 30)
        height = 10.0 if c.kind == "building" else 0.0
        tile = TileRenderer([Feature("f", c.id, geom, height=height)]).render((0.0, 0.0), 0.0)
        look = LOOKS[c.id]
        if isinstance(look, DashLook):
            row = tile[128, :, :3]
            dashes = np.all(row == _rgb(look.dash), axis=1)
            assert 0.2 < dashes.mean() < 0.8, c.name  # dashes and gaps alternate along the line
        else:
            main = look.colour if isinstance(look, LineLook) else look.fill
            window = tile[127:129, 118:138] if c.kind == "line" else tile[118:138, 118:138]
            assert np.all(window[:, :, :3] == _rgb(main)), c.name


def _rgb(hex_colour: str) -> np.ndarray:
    return np.array([int(hex_colour[i : i + 2], 16) for i in (1, 3, 5)])


def test_palette_is_written_down_and_importable():
    assert all(re.fullmatch(r"#[0-9a-f]{6}", v) for v in PALETTE.values())
    assert PALETTE_RGB["background"] == (242, 239, 233) and PALETTE_RGB["building"] == (217, 208, 201)
    assert tile_colors() == frozenset(PALETTE_RGB.values())


def _render_in_child(renderer: TileRenderer, queue) -> None:
    queue.put(renderer.render_png((10.0, -4.0), 77.0))


def test_renderer_made_before_fork_renders_the_same_in_a_worker():
    features = [Feature("b", BUILDING, box(5, 5, 30, 25), height=12.0)]
    renderer = TileRenderer(features)
    expected = renderer.render_png((10.0, -4.0), 77.0)  # the parent's Mapnik map exists before the fork
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_render_in_child, args=(renderer, queue))
    child.start()
    got = queue.get(timeout=60)
    child.join(timeout=60)
    assert child.exitcode == 0 and got == expected
    assert pickle.loads(pickle.dumps(renderer)).render_png((10.0, -4.0), 77.0) == expected


def test_bad_input_is_refused():
    renderer = TileRenderer([])
    with pytest.raises(ValueError, match="finite"):
        renderer.render((float("nan"), 0.0), 0.0)
    with pytest.raises(ValueError, match="size_px"):
        TileRenderer([], size_px=0)
    with pytest.raises(ValueError, match=r"way/9 \(buildings\)"):
        TileRenderer([Feature("way/9", BUILDING, LineString([(0, 0), (1, 1)]))])


def test_features_are_rotated_into_the_heading_frame_exactly():
    road = Feature("r", BY_NAME["roads_residential"].id, LineString([(110, 50), (120, 50)]))
    far = Feature("far", BUILDING, box(900, 900, 910, 910), height=5.0)
    geoms, cats = TileRenderer([far, road]).heading_frame_features((100.0, 50.0), 90.0)  # facing east
    assert cats.tolist() == [road.category]
    np.testing.assert_allclose(np.asarray(geoms[0].coords), [[0, 10], [0, 20]], atol=1e-9)
