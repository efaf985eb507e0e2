"""Areas: disjoint named regions of locations for training, validation and testing.

Two layouts (``world.areas``):

- ``districts``: the file draws its areas as closed ways (or multipolygons) tagged
  ``geoloc:district=<area name>`` and ``geoloc:split=train|val|test`` (the synthetic city does; the
  tag table ignores them, so they are never features). An area holds the locations inside its
  district: a test or validation district with more than its target keeps the target locations
  nearest its centre, a training district keeps all of them unless ``train_locations`` is set. The
  names of the file's test districts must be exactly ``world.test_areas``. A location inside two
  districts goes to the test one, else the validation one (with a warning).
- ``auto`` (any other OSM file): test areas ``world.test_areas`` and then ``val`` are laid out one by
  one as compact clusters: each grows from the free location farthest from the areas placed so far
  (the first from the one farthest from the centre of all locations), taking the ``target`` free
  locations nearest to it. Locations within ``area_gap_m`` of a placed area are no longer free,
  so no two areas touch. ``train`` is every free location left (or, with ``train_locations``, that
  many nearest their centre).

Validation and test areas never share a location, and neither shares one with training. When
the city is too small (validation plus test targets above ``eval_share_max`` of its locations,
or a district smaller than its target) the targets are scaled down with a warning.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from scipy.spatial import cKDTree

from geoloc.errors import InputError
from geoloc.world.config import WorldConfig
from geoloc.world.osm_reader import District
from geoloc.world.warning_log import WarningLog
from geoloc.world.world import Area

SPLIT_ORDER = {"test": 0, "val": 1, "train": 2}


def nearest_to(xy: np.ndarray, candidates: np.ndarray, point: np.ndarray, k: int) -> np.ndarray:
    """The ``k`` rows of ``candidates`` (indices into ``xy`` (L, 2)) nearest ``point`` (2,), sorted."""
    if k >= len(candidates):
        return np.sort(candidates)
    d = np.linalg.norm(xy[candidates] - point, axis=1)
    return np.sort(candidates[np.argsort(d, kind="stable")[:k]])


def district_areas(xy: np.ndarray, districts: list[District], cfg: WorldConfig, log: WarningLog) -> list[Area]:
    """Areas from the file's ``geoloc:district`` outlines (see the module docstring)."""
    names = [d.name for d in districts]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise InputError(f"{log.source}: district names {dupes} are drawn more than once")
    tests = [d.name for d in districts if d.split == "test"]
    if sorted(tests) != sorted(cfg.test_areas):
        raise InputError(
            f"{log.source}: the file's test districts are {sorted(tests)} but world.test_areas is "
            f"{list(cfg.test_areas)}; make them agree (or set world.areas=auto)"
        )
    if not any(d.split == "val" for d in districts) or not any(d.split == "train" for d in districts):
        raise InputError(f"{log.source}: districts need a 'val' and a 'train' split; found {sorted(set(names))}")
    order = {n: i for i, n in enumerate(cfg.test_areas)}
    ranked = sorted(districts, key=lambda d: (SPLIT_ORDER[d.split], order.get(d.name, 0), d.name))
    taken = np.zeros(len(xy), bool)
    areas = []
    for d in ranked:
        inside = shapely.contains_xy(d.polygon, xy[:, 0], xy[:, 1])
        overlap = int(np.count_nonzero(inside & taken))
        if overlap:
            log.add(
                "district_overlap",
                f"district {d.name!r} overlaps an earlier one at {overlap} locations; "
                "they stay with the earlier (test before val before train)",
            )
        cand = np.flatnonzero(inside & ~taken)
        if not len(cand):
            raise InputError(f"{log.source}: district {d.name!r} ({d.osm_id}) contains no locations")
        target = {"test": cfg.test_locations, "val": cfg.val_locations, "train": cfg.train_locations}[d.split]
        if target is not None and len(cand) < target:
            log.add(
                "area_size",
                f"district {d.name!r} has {len(cand)} locations, fewer than its target {target}; "
                "the area keeps all of them",
            )
        centre = np.asarray(d.polygon.centroid.coords[0])
        chosen = cand if target is None else nearest_to(xy, cand, centre, target)
        taken[chosen] = True
        areas.append(Area(d.name, d.split, chosen.astype(np.int64)))  # type: ignore[arg-type]
    return areas


def auto_areas(xy: np.ndarray, cfg: WorldConfig, log: WarningLog) -> list[Area]:
    """Areas laid out over the locations ``xy`` (L, 2) (see the module docstring)."""
    n = len(xy)
    plan = [(name, "test", cfg.test_locations) for name in cfg.test_areas] + [("val", "val", cfg.val_locations)]
    need = sum(t for _, _, t in plan)
    cap = math.floor(cfg.eval_share_max * n)
    if need > cap:
        scale = cap / need
        plan = [(name, split, max(1, math.floor(t * scale))) for name, split, t in plan]
        log.add(
            "area_size",
            f"the city has {n} locations: validation and test targets scaled from "
            f"{cfg.test_locations}/{cfg.val_locations} to {plan[0][2]}/{plan[-1][2]} "
            f"(at most {cfg.eval_share_max:.0%} of the locations go to validation and test)",
        )
    tree = cKDTree(xy)
    free = np.ones(n, bool)
    placed: list[np.ndarray] = []
    areas = []
    centre = xy.mean(axis=0)
    for name, split, target in plan:
        cand = np.flatnonzero(free)
        if not len(cand):
            raise InputError(
                f"{log.source}: no locations left for area {name!r}; the city is too small "
                "(lower world.area_gap_m or the area targets)"
            )
        if len(cand) < target:
            log.add("area_size", f"area {name!r} gets {len(cand)} locations, fewer than its target {target}")
        if placed:
            dist, _ = cKDTree(xy[np.concatenate(placed)]).query(xy[cand])
        else:
            dist = np.linalg.norm(xy[cand] - centre, axis=1)
        seed = cand[int(np.argmax(dist))]
        region = nearest_to(xy, cand, xy[seed], target)
        placed.append(region)
        free[region] = False
        if cfg.area_gap_m > 0:
            near = tree.query_ball_point(xy[region], r=cfg.area_gap_m)
            free[np.unique(np.concatenate([np.asarray(v, np.int64) for v in near]))] = False
        areas.append(Area(name, split, region.astype(np.int64)))  # type: ignore[arg-type]
    cand = np.flatnonzero(free)
    if not len(cand):
        raise InputError(
            f"{log.source}: no locations left for training; the city is too small "
            "(lower world.area_gap_m, world.eval_share_max or the area targets)"
        )
    if cfg.train_locations is not None:
        if len(cand) < cfg.train_locations:
            message = f"area 'train' gets {len(cand)} locations, fewer than its target {cfg.train_locations}"
            log.add("area_size", message)
        cand = nearest_to(xy, cand, xy[cand].mean(axis=0), cfg.train_locations)
    areas.append(Area("train", "train", cand.astype(np.int64)))
    return areas


def layout_areas(xy: np.ndarray, districts: list[District], cfg: WorldConfig, log: WarningLog) -> list[Area]:
    """The areas of a world: from its districts or laid out automatically (``cfg.areas``)."""
    if cfg.areas == "districts":
        if not districts:
            raise InputError(
                f"{log.source}: world.areas=districts but the file draws no geoloc:district outlines; "
                "use world.areas=auto"
            )
        return district_areas(xy, districts, cfg, log)
    return auto_areas(xy, cfg, log)
