"""The street graph on a hand-made network with known answers: placement, headings, links, pano ids."""

from __future__ import annotations

import re

import numpy as np
import pytest

from geoloc.world.categories import BY_NAME
from geoloc.world.osm_reader import RoadWay
from geoloc.world.projection import LocalProjection
from geoloc.world.street_graph import build_street_graph, pano_ids, place_locations

PROJ = LocalProjection(40.0, -74.0)
RES = BY_NAME["roads_residential"].id


def _road(osm_id, refs, xy, oneway=0):
    return RoadWay(osm_id, RES, np.asarray(refs, np.int64), np.asarray(xy, np.float64), oneway, {})


@pytest.fixture
def network():
    """A two-way street A (west -> east) crossed at its middle node by a one-way street B (north),
    a oneway=-1 street C drawn northwards (so travel goes south) and a square loop D."""
    roads = [
        _road("way/1", [1, 2, 3], [[0, 0], [50, 0], [100, 0]]),
        _road("way/2", [4, 2, 5], [[50, -50], [50, 0], [50, 50]], oneway=1),
        _road("way/3", [6, 7], [[200, 0], [200, 100]], oneway=-1),
        _road("way/4", [10, 11, 12, 13, 10], [[300, 0], [340, 0], [340, 40], [300, 40], [300, 0]]),
    ]
    return build_street_graph(roads, 10.0, "testcity", PROJ)


def _at(loc, x, y):
    d = np.linalg.norm(loc.xy - [x, y], axis=1)
    i = int(np.argmin(d))
    assert d[i] < 1e-6, (x, y)
    return i


def test_locations_every_spacing_half_a_spacing_from_junctions(network):
    loc = network.locations
    assert len(loc) == 10 + 10 + 10 + 16
    a = np.sort(loc.xy[network.way == "way/1"][:, 0])
    np.testing.assert_allclose(a, [5, 15, 25, 35, 45, 55, 65, 75, 85, 95])
    b = np.sort(loc.xy[network.way == "way/2"][:, 1])
    np.testing.assert_allclose(b, np.arange(-45, 50, 10))


def test_headings_follow_the_road_and_its_direction_of_travel(network):
    loc = network.locations
    np.testing.assert_allclose(loc.heading[network.way == "way/1"], 90.0)
    np.testing.assert_allclose(loc.heading[network.way == "way/2"], 0.0)
    np.testing.assert_allclose(loc.heading[network.way == "way/3"], 180.0)  # oneway=-1: travel south
    d = loc.heading[network.way == "way/4"]
    assert sorted(set(np.round(d).tolist())) == [0.0, 90.0, 180.0, 270.0]


def test_links_along_two_way_one_way_and_reversed_streets(network):
    loc = network.locations
    n = {i: set(loc.neighbors(i).tolist()) for i in range(len(loc))}
    a15, a25 = _at(loc, 15, 0), _at(loc, 25, 0)
    assert a25 in n[a15] and a15 in n[a25]  # two-way
    b15, b25 = _at(loc, 50, 15), _at(loc, 50, 25)
    assert b25 in n[b15] and b15 not in n[b25]  # one-way north
    c25, c35 = _at(loc, 200, 25), _at(loc, 200, 35)
    assert c25 in n[c35] and c35 not in n[c25]  # oneway=-1: links against the node order
    assert n[_at(loc, 95, 0)] == {_at(loc, 85, 0)}  # a dead end


def test_junction_links_respect_one_way_entry_and_exit(network):
    loc = network.locations
    n = {i: set(loc.neighbors(i).tolist()) for i in range(len(loc))}
    w, e = _at(loc, 45, 0), _at(loc, 55, 0)
    s, nn = _at(loc, 50, -5), _at(loc, 50, 5)
    assert n[w] == {_at(loc, 35, 0), e, nn}  # not onto B southwards, against its one-way
    assert n[e] == {_at(loc, 65, 0), w, nn}
    assert n[s] == {w, e, nn}  # arriving from the south: straight on or turn
    assert n[nn] == {_at(loc, 50, 15)}  # B's first location north of the junction only goes on


def test_a_closed_way_is_a_ring(network):
    loc = network.locations
    ring = np.flatnonzero(network.way == "way/4")
    for i in ring:
        assert len(loc.neighbors(i)) == 2 and set(loc.neighbors(i).tolist()) <= set(ring.tolist())
    assert _at(loc, 300, 5) in loc.neighbors(_at(loc, 305, 0))  # across the closing node


def test_links_are_valid_and_never_self_links(network):
    loc = network.locations
    loc.validate()
    src = np.repeat(np.arange(len(loc)), np.diff(loc.neighbor_ptr))
    assert np.all(src != loc.neighbor_idx)
    assert len({(a, b) for a, b in zip(src, loc.neighbor_idx, strict=True)}) == len(src)
    # along an edge 10 m apart; across a junction or a corner at most half + half a spacing
    d = np.linalg.norm(loc.xy[src] - loc.xy[loc.neighbor_idx], axis=1)
    assert d.max() <= 10.0 + 1e-9 and d.min() >= np.hypot(5, 5) - 1e-9


def test_placement_on_a_bent_polyline_is_even_and_exact():
    verts = np.array([[0.0, 0.0], [30.0, 0.0], [30.0, 40.0], [30.0, 40.0], [0.0, 0.0], [0.0, 8.0]])
    first = np.array([0, 3, 6])  # two polylines: an L of 70 m, a 50 m diagonal + 8 m
    xy, bearing, edge, count = place_locations(verts, first, 10.0)
    assert count.tolist() == [7, 6]
    np.testing.assert_allclose(xy[:4], [[5, 0], [15, 0], [25, 0], [30, 5]], atol=1e-9)
    np.testing.assert_allclose(bearing[:3], 90.0)
    np.testing.assert_allclose(bearing[3:7], 0.0)
    s = (np.arange(6) + 0.5) * 58.0 / 6  # along the second polyline
    on_diag = s < 50.0
    np.testing.assert_allclose(xy[7:][on_diag], np.stack([30 - 0.6 * s[on_diag], 40 - 0.8 * s[on_diag]], 1))
    assert np.all(edge[:7] == 0) and np.all(edge[7:] == 1)


def test_locations_carry_lat_lon_of_their_position(network):
    loc = network.locations
    lat, lon = PROJ.to_latlon(loc.xy[:, 0], loc.xy[:, 1])
    np.testing.assert_allclose(loc.lat, lat)
    np.testing.assert_allclose(loc.lon, lon)


def test_pano_ids_are_streetlearn_like_unique_and_deterministic():
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 0.0], [0.001, 0.0]])  # a repeated position, and one 1 mm away
    ids = pano_ids("city", xy)
    assert all(re.fullmatch(r"[A-Za-z0-9_-]{22}", p) for p in ids)
    assert len(set(ids)) == 4
    assert pano_ids("city", xy).tolist() == ids.tolist()
    assert pano_ids("other", xy)[0] != ids[0]
