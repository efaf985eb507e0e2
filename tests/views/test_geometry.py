"""Exact panorama geometry on scenes with known answers: box extents, heading shifts, occlusion."""

from __future__ import annotations

import numpy as np
import pytest

from geoloc.views.camera import (
    column_azimuth,
    column_coordinate,
    row_coordinate,
    row_elevation,
    row_span,
)
from geoloc.views.renderer import PanoramaRenderer

CAM_H = 2.5


def test_pixel_directions_follow_the_architecture_formulas():
    w, h = 448, 224
    c = np.arange(w)
    r = np.arange(h)
    np.testing.assert_allclose(column_azimuth(w), (c + 0.5) / w * 360 - 180)
    np.testing.assert_allclose(row_elevation(h), 90 - (r + 0.5) / h * 180)
    # The heading (relative azimuth 0) sits between the two centre columns; column coordinate inverts.
    assert column_azimuth(w)[w // 2] == pytest.approx(180.0 / w)
    np.testing.assert_allclose(column_coordinate(column_azimuth(w), w), c, atol=1e-9)
    np.testing.assert_allclose(row_coordinate(np.deg2rad(row_elevation(h)), h), r, atol=1e-9)


def test_row_span_covers_exactly_the_rows_whose_centres_lie_inside():
    h = 224
    elev = np.deg2rad(row_elevation(h))
    lo, hi = np.deg2rad(-10.3), np.deg2rad(25.1)
    start, stop = row_span(np.array([lo]), np.array([hi]), h)
    inside = np.flatnonzero((elev > lo) & (elev <= hi))
    assert (start[0], stop[0]) == (inside[0], inside[-1] + 1)
    # Two spans sharing a boundary tile the rows with neither gap nor overlap.
    mid = np.deg2rad(7.7)
    s1, e1 = row_span(np.array([lo]), np.array([mid]), h)
    s2, e2 = row_span(np.array([mid]), np.array([hi]), h)
    assert e2[0] == s1[0] and s2[0] == start[0] and e1[0] == stop[0]


@pytest.mark.parametrize("h,d,half_w,width", [(20.0, 30.0, 6.0, 448), (7.0, 12.0, 3.0, 448), (60.0, 80.0, 25.0, 1024)])
def test_box_building_spans_its_elevation_rows_and_corner_columns(h, d, half_w, width, make_world, building, views_cfg):
    # Heading north; the box's near face lies d metres ahead, from x = -half_w to +half_w.
    world = make_world([building("way/box", -half_w, d, half_w, d + 10.0, h)], [(0.0, 0.0)], [0.0])
    trace = PanoramaRenderer(world, views_cfg(width=width, height=width // 2)).trace(0)
    H, W = trace.shape
    solid = trace.solid()
    seen = solid >= 0
    # Columns: exactly those whose centre azimuth lies between the near corners' azimuths.
    corner = np.rad2deg(np.arctan2(half_w, d))
    cols = np.flatnonzero(seen.any(axis=0))
    assert cols[0] == np.ceil(column_coordinate(-corner, W)) and cols[-1] == np.floor(column_coordinate(corner, W))
    # Rows of the centre column: from the top edge atan((h - cam) / d) down to the foot atan(-cam / d).
    centre = W // 2
    rows = np.flatnonzero(seen[:, centre])
    az = np.deg2rad(column_azimuth(W)[centre])
    t = d / np.cos(az)  # horizontal distance along that column's ray to the near face
    top, foot = np.arctan((h - CAM_H) / t), np.arctan(-CAM_H / t)
    assert rows[0] == np.ceil(row_coordinate(top, H)) and rows[-1] + 1 == np.ceil(row_coordinate(foot, H))
    # ... which is the elevation row of atan((h - camera height) / d) to within a row.
    assert abs(rows[0] - (90.0 - np.rad2deg(np.arctan((h - CAM_H) / d))) / 180.0 * H) <= 1.0
    assert np.all(np.diff(rows) == 1)
    # Nothing but this box: sky above, ground below, at their own distances.
    assert np.all(np.isinf(trace.depth[: rows[0], centre]))
    ground = trace.ground()[rows[-1] + 1 :, centre]
    assert ground.all()
    np.testing.assert_allclose(trace.depth[rows, centre], t, rtol=1e-5)


@pytest.mark.parametrize("k", [1, 37, 224, -100])
def test_heading_change_of_k_columns_rolls_the_panorama_by_k(street_world, k, make_world, views_cfg):
    w = 448
    theta = k * 360.0 / w
    moved = make_world(street_world.features, street_world.locations.xy, street_world.locations.heading + theta)
    a, b = PanoramaRenderer(street_world, views_cfg()), PanoramaRenderer(moved, views_cfg())
    for i in range(len(street_world.locations)):
        sa, sb = a.trace(i).solid(), b.trace(i).solid()
        np.testing.assert_array_equal(np.roll(sa, -k, axis=1), sb)
        ia, ib = a.render(i).astype(int), b.render(i).astype(int)
        shifted = np.roll(ia, -k, axis=1)
        # The colours too (rays differ in the last bits only: a texel edge could flip a rare pixel).
        assert np.mean(np.all(shifted == ib, axis=2)) > 0.999


def test_near_low_building_hides_a_far_tall_one_only_below_its_top(make_world, building, views_cfg):
    near = building("way/near", -8.0, 15.0, 8.0, 25.0, 10.0)
    far = building("way/far", -30.0, 60.0, 30.0, 80.0, 90.0)
    hidden = building("way/hidden", -20.0, 40.0, 20.0, 50.0, 12.0)  # lower, in angle, than the near one
    world = make_world([near, far, hidden], [(0.0, 0.0)], [0.0])
    r = PanoramaRenderer(world, views_cfg())
    trace = r.trace(0)
    solid = trace.solid()
    ids = {int(r.scene.feature[s]): s for s in range(r.scene.num_static)}
    s_near, s_far, s_hidden = ids[0], ids[1], ids[2]
    H, W = trace.shape
    c = W // 2
    col = solid[:, c]
    t_near = 15.0 / np.cos(np.deg2rad(column_azimuth(W)[c]))
    near_top = int(np.ceil(row_coordinate(np.arctan((10.0 - CAM_H) / t_near), H)))
    assert col[near_top] == s_near and col[near_top - 1] == s_far
    assert np.all(col[near_top:][col[near_top:] >= 0] == s_near)  # below the near top: only the near one
    assert s_far in col[:near_top]
    assert not np.any(solid == s_hidden)
    # The far one is visible right down to the near one's top, in every column the near one covers.
    for cc in np.flatnonzero((solid == s_near).any(axis=0)):
        rows_near = np.flatnonzero(solid[:, cc] == s_near)
        above = solid[: rows_near[0], cc]
        if (solid[:, cc] == s_far).any():
            assert above[-1] == s_far


def test_floating_part_shows_ground_below_and_a_low_roof_is_seen_from_above(make_world, building, views_cfg):
    # A bridge-like part from 6 to 9 m and a 1.5 m shed (below the camera: its roof is visible).
    bridge = building("way/bridge", -10.0, 20.0, 10.0, 24.0, 9.0, min_height=6.0)
    shed = building("way/shed", -3.0, -12.0, 3.0, -6.0, 1.5)
    world = make_world([bridge, shed], [(0.0, 0.0)], [0.0])
    r = PanoramaRenderer(world, views_cfg())
    trace = r.trace(0)
    H, W = trace.shape
    c = W // 2
    col = trace.solid()[:, c]
    bridge_rows = np.flatnonzero(col >= 0)
    t = 20.0 / np.cos(np.deg2rad(column_azimuth(W)[c]))
    # Its front face from 6 m to 9 m, and its underside (back face of the far side at 24 m) below.
    assert bridge_rows[0] == np.ceil(row_coordinate(np.arctan((9.0 - CAM_H) / t), H))
    t_back = 24.0 / np.cos(np.deg2rad(column_azimuth(W)[c]))
    assert bridge_rows[-1] + 1 == np.ceil(row_coordinate(np.arctan((6.0 - CAM_H) / t_back), H))
    below = trace.ground()[bridge_rows[-1] + 1 :, c]
    assert below[: np.argmax(~below) if not below.all() else below.size].all()
    assert trace.sky()[: bridge_rows[0], c].all()
    # The shed behind the camera (column 0 looks south): its roof is seen from above, from the near
    # wall's top to the far wall's top, as the far wall's back face.
    hits = trace.hits
    col0 = trace.hit[:, 0]
    rows0 = np.flatnonzero(col0 >= 0)
    back = hits.back[col0[rows0]]
    assert back.any() and (~back).any()
    assert np.all(np.diff(back.astype(int)) <= 0)  # roof (back faces) above, front wall below
    t_front, t_far = 6.0, 12.0
    az0 = np.deg2rad(column_azimuth(W)[0] + 180.0)
    roof_top = np.arctan((1.5 - CAM_H) / (t_far / np.cos(az0)))
    wall_top = np.arctan((1.5 - CAM_H) / (t_front / np.cos(az0)))
    assert rows0[0] == np.ceil(row_coordinate(roof_top, H))
    assert rows0[np.argmin(back)] == np.ceil(row_coordinate(wall_top, H))
