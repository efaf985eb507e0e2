"""Areas (automatic layout and districts) and evaluation routes, on inputs with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree
from shapely.geometry import box

from geoloc.errors import InputError
from geoloc.world.areas import auto_areas, district_areas
from geoloc.world.config import world_config
from geoloc.world.osm_reader import District
from geoloc.world.routes import area_graph, area_routes, random_walks
from geoloc.world.warning_log import WarningLog
from geoloc.world.world import Locations


def _lattice(n: int, step: float = 10.0) -> np.ndarray:
    g = np.arange(n) * step
    x, y = np.meshgrid(g, g)
    return np.stack([x.ravel(), y.ravel()], axis=1)


def _min_distance(xy, a, b):
    return float(cKDTree(xy[a]).query(xy[b])[0].min())


def test_auto_areas_are_disjoint_sized_and_kept_apart():
    xy = _lattice(60)  # 3600 locations, 590 m square
    cfg = world_config({"test_locations": 300, "val_locations": 250, "area_gap_m": 40.0})
    log = WarningLog("grid")
    areas = auto_areas(xy, cfg, log)
    assert [a.name for a in areas] == ["test_1", "test_2", "test_3", "val", "train"]
    assert [a.split for a in areas] == ["test", "test", "test", "val", "train"]
    assert [len(a.indices) for a in areas[:4]] == [300, 300, 300, 250]
    assert log.count() == 0
    for i, a in enumerate(areas):
        assert np.all(np.diff(a.indices) > 0)  # sorted rows, no repeats
        for b in areas[i + 1 :]:
            assert not set(a.indices.tolist()) & set(b.indices.tolist())
            assert _min_distance(xy, a.indices, b.indices) > 40.0
    # training takes every location not within the gap of the others
    used = np.concatenate([a.indices for a in areas])
    rest = np.setdiff1d(np.arange(len(xy)), used)
    assert _min_distance(xy, np.concatenate([a.indices for a in areas[:4]]), rest) <= 40.0


def test_auto_areas_scale_down_in_a_small_city_with_a_warning():
    xy = _lattice(30)  # 900 locations: 3 x 500 + 500 test/val would not fit
    log = WarningLog("small.osm")
    areas = auto_areas(xy, world_config({"area_gap_m": 20.0}), log)
    sizes = [len(a.indices) for a in areas]
    assert sizes[:4] == [112, 112, 112, 112]  # floor(500 * 450 / 2000)
    assert sum(sizes[:4]) <= 450 and sizes[4] > 0
    assert any("scaled" in m and "small.osm" in m for m in log.messages())


def test_auto_areas_fail_clearly_when_nothing_is_left():
    xy = _lattice(12)  # 110 m square: opposite corners 155.6 m apart
    one = {"test_areas": ["t"], "test_locations": 1, "val_locations": 1}
    with pytest.raises(InputError, match=r"x\.osm: no locations left for area 'val'"):
        auto_areas(xy, world_config({**one, "area_gap_m": 160.0}), WarningLog("x.osm"))
    with pytest.raises(InputError, match=r"x\.osm: no locations left for training"):
        auto_areas(xy, world_config({**one, "area_gap_m": 150.0}), WarningLog("x.osm"))


def _districts():
    return [
        District("test_a", "test", box(-5, -5, 95, 95), "way/1"),  # 10 x 10 lattice points
        District("val", "val", box(195, -5, 295, 95), "way/2"),
        District("train", "train", box(-5, 145, 295, 295), "way/3"),
    ]


def test_district_areas_take_the_target_nearest_the_centre():
    xy = _lattice(30)
    cfg = world_config({"areas": "districts", "test_areas": ["test_a"], "test_locations": 25, "val_locations": 200})
    log = WarningLog("d.osm")
    areas = {a.name: a for a in district_areas(xy, _districts(), cfg, log)}
    test = areas["test_a"].indices
    inside = np.flatnonzero((xy[:, 0] <= 95) & (xy[:, 1] <= 95))
    d = np.linalg.norm(xy - 45.0, axis=1)
    assert len(test) == 25 and d[test].max() <= d[np.setdiff1d(inside, test)].min()
    assert len(areas["val"].indices) == 100  # the whole district, fewer than its target: a warning
    assert any("'val' has 100 locations" in m for m in log.messages())
    assert len(areas["train"].indices) == 30 * 15  # every location in it (no train target)
    assert {a.split for a in areas.values()} == {"test", "val", "train"}


def test_district_names_must_match_the_config():
    cfg = world_config({"areas": "districts", "test_areas": ["test_b"]})
    with pytest.raises(InputError, match=r"test_a.*test_b"):
        district_areas(_lattice(30), _districts(), cfg, WarningLog("d.osm"))


def _chain_graph(n: int, ring: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """A one-way chain 0 -> 1 -> ... -> n-1 (-> 0 when a ring)."""
    targets = [[i + 1] if i + 1 < n else ([0] if ring else []) for i in range(n)]
    ptr = np.concatenate([[0], np.cumsum([len(t) for t in targets])])
    return ptr, np.asarray([j for t in targets for j in t], np.int64)


def test_routes_are_walks_without_revisits():
    ptr, idx = _chain_graph(50, ring=True)
    routes = random_walks(ptr, idx, 30, 40, seed=3, area="ring")
    assert routes.shape == (30, 40)
    for r in routes:
        assert len(set(r.tolist())) == 40
        np.testing.assert_array_equal(r[1:], (r[:-1] + 1) % 50)  # the only way round the ring
    again = random_walks(ptr, idx, 30, 40, seed=3, area="ring")
    np.testing.assert_array_equal(routes, again)
    assert not np.array_equal(routes, random_walks(ptr, idx, 30, 40, seed=4, area="ring"))


def test_a_stuck_walk_restarts_and_an_area_that_cannot_hold_routes_is_an_error():
    # a one-way chain of 50: only walks starting in the first 11 locations reach 40 steps
    ptr, idx = _chain_graph(50)
    routes = random_walks(ptr, idx, 20, 40, seed=0, area="chain")
    assert np.all(routes[:, 0] <= 10) and np.all(np.diff(routes, axis=1) == 1)
    ptr, idx = _chain_graph(39, ring=True)
    with pytest.raises(InputError, match="'tiny' has 39 locations"):
        random_walks(ptr, idx, 5, 40, seed=0, area="tiny")
    ptr, idx = _chain_graph(100)
    ptr[:] = 0  # no links at all
    idx = idx[:0]
    with pytest.raises(InputError, match="'islands'.*0 of 5 walks"):
        random_walks(ptr, idx, 5, 40, seed=0, area="islands")


def test_an_area_too_small_for_full_routes_gets_shorter_ones_with_a_warning():
    # a ring of 25 holds no 40-step walk; the longest halving that fits is 20 steps
    ptr, idx = _chain_graph(25, ring=True)
    loc = Locations(
        np.array([f"p{i}" for i in range(25)], dtype=object), np.zeros((25, 2)), np.zeros(25), np.zeros(25),
        np.zeros(25), ptr, idx,
    )
    warnings: list[str] = []
    routes = area_routes(loc, np.arange(25), 10, 40, seed=0, area="ring", warn=warnings.append)
    assert routes.shape == (10, 20)
    assert len(warnings) == 1 and "from 40 to 20 steps" in warnings[0] and "'ring'" in warnings[0]
    # a graph without links cannot hold even 2-step routes: the error stands
    loc.neighbor_ptr = np.zeros(26, np.int64)
    loc.neighbor_idx = np.zeros(0, np.int64)
    with pytest.raises(InputError, match="'islands' has 25 locations.*not even 2-step routes fit"):
        area_routes(loc, np.arange(25), 5, 40, seed=0, area="islands")


def test_area_graph_keeps_links_inside_the_area_in_its_own_rows():
    # 0 -> 1 -> 2 -> 3 -> 4, and 4 -> 0
    ptr, idx = _chain_graph(5, ring=True)
    loc = Locations(
        np.array(list("abcde"), dtype=object), np.zeros((5, 2)), np.zeros(5), np.zeros(5), np.zeros(5), ptr, idx
    )
    p, i = area_graph(loc, np.array([1, 2, 4]))
    # rows 0, 1, 2 = locations 1, 2, 4: 1 -> 2 stays (0 -> 1), 2 -> 3 and 4 -> 0 leave the area
    assert p.tolist() == [0, 1, 1, 1] and i.tolist() == [1]


def test_routes_of_the_default_city(default_city):
    w = default_city.world
    for area in w.areas:
        if area.split != "test":
            assert area.routes is None
            continue
        assert area.routes.shape == (500, 40)
        ptr, idx = area_graph(w.locations, area.indices)
        for r in area.routes[:100]:
            assert len(set(r.tolist())) == 40
            for a, b in zip(r[:-1], r[1:], strict=True):
                assert b in idx[ptr[a] : ptr[a + 1]]
