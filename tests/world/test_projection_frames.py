"""The projection helper and the heading frame, on inputs with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from geoloc.world.frames import (
    bearing_deg,
    cloud_from_world,
    cloud_to_heading_frame,
    heading_rotation,
    world_from_cloud,
    world_to_heading_frame,
)
from geoloc.world.projection import LocalProjection


def test_projection_origin_and_round_trip():
    proj = LocalProjection(40.7348, -73.9907)
    x, y = proj.to_local(40.7348, -73.9907)
    assert abs(float(x)) < 1e-6 and abs(float(y)) < 1e-6
    lat = 40.7348 + np.linspace(-0.01, 0.01, 7)
    lon = -73.9907 + np.linspace(-0.01, 0.01, 7)
    x, y = proj.to_local(lat, lon)
    lat2, lon2 = proj.to_latlon(x, y)
    np.testing.assert_allclose(lat2, lat, atol=1e-10)
    np.testing.assert_allclose(lon2, lon, atol=1e-10)


def test_projection_distances_are_metres():
    proj = LocalProjection(60.17, 24.94)
    # one arc-second of latitude is about 30.9 m at 60 N; a degree of longitude is cos(lat) * 111.4 km
    _, y = proj.to_local(60.17 + 1 / 3600, 24.94)
    assert float(y) == pytest.approx(30.93, abs=0.05)
    x, _ = proj.to_local(60.17, 24.94 + 0.001)
    assert float(x) == pytest.approx(55.5, abs=0.2)


def test_projection_rejects_a_bad_origin():
    with pytest.raises(ValueError, match="latitude"):
        LocalProjection(123.0, 0.0)


def test_heading_rotation_equals_the_published_matrix():
    for heading in (0.0, 37.0, 90.0, 217.0, 359.0):
        theta = 2 * np.pi - np.pi * heading / 180
        axis = np.array([0.0, 1.0, 0.0])
        published = expm(np.cross(np.eye(3), axis * theta))
        np.testing.assert_allclose(heading_rotation(heading), published, atol=1e-12)


@pytest.mark.parametrize(
    ("heading", "east", "north", "right", "ahead"),
    [
        (0.0, 0.0, 10.0, 0.0, 10.0),  # facing north, a point north is ahead
        (90.0, 10.0, 0.0, 0.0, 10.0),  # facing east, a point east is ahead
        (90.0, 0.0, -10.0, 10.0, 0.0),  # facing east, south is to the right
        (180.0, 10.0, 0.0, -10.0, 0.0),  # facing south, east is to the left
    ],
)
def test_heading_frame_directions(heading, east, north, right, ahead):
    r, a = world_to_heading_frame(np.array([east]), np.array([north]), (0.0, 0.0), heading)
    assert float(r[0]) == pytest.approx(right, abs=1e-9)
    assert float(a[0]) == pytest.approx(ahead, abs=1e-9)
    # the cloud-frame rotation agrees: x' = right, z' = -ahead
    center = np.array([5.0, 0.0, -3.0])
    p = cloud_from_world(np.array([east]), np.array([north]), np.array([2.0])) + center
    q = cloud_to_heading_frame(p, center, heading) - center
    np.testing.assert_allclose(q[0], [right, 2.0, -ahead], atol=1e-9)


def test_cloud_world_round_trip_and_bearing():
    e, n, u = np.array([1.0, -2.0]), np.array([3.0, 4.0]), np.array([0.5, 9.0])
    back = world_from_cloud(cloud_from_world(e, n, u))
    for a, b in zip(back, (e, n, u), strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(bearing_deg(np.array([0, 1, 0, -1]), np.array([1, 0, -1, 0])), [0, 90, 180, 270])
