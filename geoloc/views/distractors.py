"""The gap between the map and the world: things a street photo shows and the map does not.

- **Parked cars** stand in kerbside slots every ``CAR_SLOT_M`` along drivable roads wide enough to
  park on; ``parked_cars`` is the share of slots occupied. Parked cars are part of the world (drawn
  per slot from the seed), so neighbouring panoramas see the same cars.
- **Street trees** stand in tree pits every ``TREE_SLOT_M`` along the sidewalks; ``street_trees`` is
  the share of pits planted (per slot, from the seed).
- **Scaffolding** wraps a share ``scaffolding`` of the buildings (per building, from the seed): a
  netted frame ``SCAFFOLD_OFFSET_M`` in front of every facade, up to a drawn height.
- **Pedestrians** come and go: for each panorama, every sidewalk slot (every ``PEDESTRIAN_SLOT_M``)
  near the camera holds a person with probability ``pedestrians``, drawn from that panorama's own
  random stream.

A slot's identity is its position (to the decimetre), so a slot's draws do not depend on the order
of the World's features. With every rate at zero nothing is added.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from scipy.spatial import cKDTree

from geoloc.views.hashing import hash_keys, hash_uniform
from geoloc.views.solids import CAR_BODY, CAR_CABIN, SCAFFOLD, Circles, Segments, SolidTable, box_walls
from geoloc.views.streets import Junctions, Street, points_along

CAR_SLOT_M = 6.5
MIN_PARKING_ROAD_M = 7.5
KERB_TO_CAR_M = 1.15
TREE_SLOT_M = 8.0
KERB_TO_TREE_M = 1.0
PEDESTRIAN_SLOT_M = 3.0
SCAFFOLD_OFFSET_M = 0.9
MIN_SCAFFOLD_WALL_M = 2.0


@dataclass
class Slots:
    """N places: ``xy`` (N, 2), ``direction`` (N, 2) unit road tangent, ``key`` (N,) uint64 identity."""

    xy: np.ndarray
    direction: np.ndarray
    key: np.ndarray

    def __len__(self) -> int:
        return int(self.xy.shape[0])

    def take(self, index: np.ndarray) -> Slots:
        return Slots(self.xy[index], self.direction[index], self.key[index])


def _slot_keys(xy: np.ndarray, salt: int) -> np.ndarray:
    q = np.round(xy * 10.0).astype(np.int64)
    return hash_keys(salt, q[:, 0], q[:, 1])


def kerb_slots(
    streets: list[Street], junctions: Junctions, offset_from_kerb: float, spacing: float, clear_m: float,
    min_width: float, salt: int, blocked: shapely.STRtree | None = None,
) -> Slots:
    """Slots every ``spacing`` m on both sides of each street, ``offset_from_kerb`` m from its kerb
    (negative: on the carriageway), not within ``clear_m`` of a junction's clear radius and not on
    anything in ``blocked``."""
    xys, dirs = [], []
    for street in streets:
        if street.width < min_width:
            continue
        for side in (-1.0, 1.0):
            xy, d, _, _ = points_along([street.line], spacing, side * (street.width / 2.0 + offset_from_kerb))
            xys.append(xy)
            dirs.append(d)
    if not xys:
        return Slots(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, np.uint64))
    xy, d = np.concatenate(xys), np.concatenate(dirs)
    keep = np.ones(xy.shape[0], bool)
    if junctions.xy.shape[0] and xy.shape[0]:
        tree = cKDTree(junctions.xy)
        dist, j = tree.query(xy)
        keep &= dist > junctions.radius[j] + clear_m
    if blocked is not None and xy.shape[0]:
        hit = blocked.query(shapely.points(xy), predicate="intersects")[0]
        keep[hit] = False
    xy, d = xy[keep], d[keep]
    return Slots(xy, d, _slot_keys(xy, salt))


def parked_cars(slots: Slots, rate: float, seed: int, solids: SolidTable) -> Segments:
    """Cars (body + cabin boxes) in the occupied share ``rate`` of the slots."""
    if rate <= 0.0 or len(slots) == 0:
        return Segments()
    key = hash_keys(seed, slots.key)
    taken = np.flatnonzero(hash_uniform(key, salt=1) < rate)
    if taken.size == 0:
        return Segments()
    key, d = key[taken], slots.direction[taken]
    u = [hash_uniform(key, salt=s) for s in range(2, 8)]
    van = u[0] < 0.18
    length = np.where(van, 5.0 + 0.6 * u[1], 4.2 + 0.7 * u[1])
    width = np.where(van, 1.95 + 0.1 * u[2], 1.75 + 0.15 * u[2])
    body_h = np.where(van, 1.9 + 0.4 * u[3], 0.95 + 0.15 * u[3])
    cabin_h = np.where(van, body_h, 1.42 + 0.1 * u[3])
    center = slots.xy[taken] + d * ((u[4] - 0.5) * 1.2)[:, None]
    flip = np.where(u[5] < 0.5, -1.0, 1.0)[:, None]  # the car's nose either way along the kerb
    d = d * flip
    body = solids.add(CAR_BODY, key, -1, body_h)
    walls = [box_walls(center, d, length, width, body_h, body)]
    cars = np.flatnonzero(~van)
    if cars.size:
        cabin = solids.add(CAR_CABIN, key[cars], -1, cabin_h[cars])
        walls.append(box_walls(center[cars] - d[cars] * 0.25, d[cars], length[cars] * 0.52, width[cars] - 0.12,
                               cabin_h[cars], cabin))
    return Segments.concatenate(walls)


def planted_trees(slots: Slots, rate: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Tree positions (T, 2) and identity keys (T,) of the planted share ``rate`` of tree pits."""
    if rate <= 0.0 or len(slots) == 0:
        return np.zeros((0, 2)), np.zeros(0, np.uint64)
    key = hash_keys(seed, slots.key)
    taken = hash_uniform(key, salt=11) < rate
    return slots.xy[taken], key[taken]


def scaffolds(
    walls: Segments, building_solids: np.ndarray, building_keys: np.ndarray, rate: float, seed: int,
    solids: SolidTable,
) -> Segments:
    """Netted frames in front of the facades of the share ``rate`` of buildings.

    ``walls`` are the buildings' wall segments (their ``solid`` among ``building_solids``, whose
    identity keys are ``building_keys``).
    """
    if rate <= 0.0 or len(walls) == 0 or building_solids.size == 0:
        return Segments()
    key = hash_keys(seed, building_keys)
    chosen = hash_uniform(key, salt=21) < rate
    if not np.any(chosen):
        return Segments()
    lookup = np.full(int(building_solids.max()) + 1, -1, np.int64)
    lookup[building_solids] = np.arange(building_solids.size)
    owner = lookup[walls.solid] if walls.solid.size else walls.solid
    e = walls.b - walls.a
    length = np.hypot(e[:, 0], e[:, 1])
    pick = (owner >= 0) & chosen[np.maximum(owner, 0)] & (length >= MIN_SCAFFOLD_WALL_M) & (walls.z_lo <= 0.0)
    if not np.any(pick):
        return Segments()
    idx = np.flatnonzero(pick)
    b_of = owner[idx]
    uniq, inverse = np.unique(b_of, return_inverse=True)
    frame = 6.0 + 12.0 * hash_uniform(key[uniq], salt=22)
    height = np.minimum(walls.z_hi[idx], frame[inverse])
    new = solids.add(SCAFFOLD, key[uniq], -1, frame)
    normal = np.stack([e[idx, 1], -e[idx, 0]], axis=1) / length[idx, None]
    shift = normal * SCAFFOLD_OFFSET_M
    return Segments(walls.a[idx] + shift, walls.b[idx] + shift, np.zeros(idx.size), height,
                    new[inverse].astype(np.int64), walls.u0[idx])


class Pedestrians:
    """Sidewalk slots, and the people a given panorama sees in them."""

    def __init__(self, slots: Slots, rate: float) -> None:
        self.slots = slots
        self.rate = float(rate)
        self.tree = cKDTree(slots.xy) if len(slots) and rate > 0 else None

    def near(self, xy: np.ndarray, radius: float, rng: np.random.Generator, first_solid: int
             ) -> tuple[Circles, np.ndarray]:
        """People within ``radius`` of ``xy`` for one panorama: (Circles, identity keys (P,) uint64).

        Their solids are numbered from ``first_solid`` in order. Draws from ``rng`` only (the
        panorama's pedestrian stream), in slot order, so the result is a pure function of it.
        """
        if self.tree is None:
            return Circles(), np.zeros(0, np.uint64)
        idx = np.sort(np.asarray(self.tree.query_ball_point(xy, radius), np.int64))
        draw = rng.random((idx.size, 5))
        take = draw[:, 0] < self.rate
        idx, draw = idx[take], draw[take]
        n = idx.size
        if n == 0:
            return Circles(), np.zeros(0, np.uint64)
        d = self.slots.direction[idx]
        left = np.stack([-d[:, 1], d[:, 0]], axis=1)
        center = self.slots.xy[idx] + d * ((draw[:, 1] - 0.5) * PEDESTRIAN_SLOT_M)[:, None] + left * (
            (draw[:, 2] - 0.5) * 1.2)[:, None]
        height = 1.55 + 0.35 * draw[:, 3]
        key = hash_keys(self.slots.key[idx], (draw[:, 4] * 2**31).astype(np.int64))
        circles = Circles(center, np.full(n, 0.26), np.zeros(n), height, np.zeros(n, bool),
                          first_solid + np.arange(n, dtype=np.int64))
        return circles, key

