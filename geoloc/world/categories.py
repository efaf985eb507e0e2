"""The one registry of semantic categories: the 25 ids of the published 2.5D-map dataset.

Every stage reads this table: the OSM parser (which tags give which id), the mesher (how a
category becomes a surface: extruded building, flat area, ribbon of a width), the street graph
(which roads a survey car drives), the point-cloud colours of the published ``color_map.yaml``,
and the network's 24-D one-hot.

The published one-hot is fitted on the ids that occur in the released clouds: 24 of the 25,
coastline (5) never occurs there. geoloc keeps that 24-D input (so the semantic-label models stay
parameter-exact) by folding coastline into the water slot; every other id has its own slot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

Kind = Literal["building", "area", "line"]


@dataclass(frozen=True)
class Category:
    """One semantic category.

    ``kind`` says how it is meshed: ``building`` extruded with a flat roof, ``area`` a flat polygon,
    ``line`` a flat ribbon ``width_m`` wide. ``drivable`` marks the roads along which locations
    (panoramas) are placed, like the StreetLearn survey car.
    """

    id: int
    name: str
    kind: Kind
    width_m: float
    drivable: bool
    color: tuple[int, int, int]


CATEGORIES: tuple[Category, ...] = (
    Category(0, "areas_footway", "area", 0.0, False, (100, 149, 237)),
    Category(1, "areas_pedestrian", "area", 0.0, False, (30, 144, 255)),
    Category(2, "areas_railways", "area", 0.0, False, (135, 206, 250)),
    Category(3, "areas_service", "area", 0.0, False, (240, 230, 140)),
    Category(4, "buildings", "building", 0.0, False, (255, 215, 0)),
    Category(5, "coastlines", "line", 2.0, False, (0, 0, 0)),
    Category(6, "forest", "area", 0.0, False, (46, 139, 87)),
    Category(7, "paths_cycleway", "line", 2.5, False, (50, 205, 50)),
    Category(8, "paths_footway", "line", 2.0, False, (124, 252, 0)),
    Category(9, "paths_steps", "line", 2.0, False, (107, 142, 35)),
    Category(10, "roads_motorway", "line", 20.0, True, (255, 182, 193)),
    Category(11, "roads_pedestrian", "line", 6.0, False, (220, 20, 60)),
    Category(12, "roads_primary", "line", 14.0, True, (255, 105, 180)),
    Category(13, "roads_residential", "line", 8.0, True, (199, 21, 133)),
    Category(14, "roads_secondary", "line", 12.0, True, (218, 112, 214)),
    Category(15, "roads_service", "line", 5.0, False, (139, 0, 139)),
    Category(16, "roads_trunk", "line", 16.0, True, (148, 0, 211)),
    Category(17, "roads_unclassified", "line", 7.0, True, (105, 105, 105)),
    Category(18, "vegetation", "area", 0.0, False, (0, 100, 0)),
    Category(19, "water", "area", 0.0, False, (0, 0, 255)),
    Category(20, "paths_bridleway", "line", 2.5, False, (154, 205, 50)),
    Category(21, "railways", "line", 3.0, False, (128, 128, 0)),
    Category(22, "roads_tertiary", "line", 10.0, True, (255, 165, 0)),
    Category(23, "roads_track", "line", 3.0, False, (255, 255, 0)),
    Category(24, "roads_other", "line", 6.0, True, (192, 192, 192)),
)

NUM_CATEGORIES = len(CATEGORIES)
BY_NAME: dict[str, Category] = {c.name: c for c in CATEGORIES}

BUILDINGS = BY_NAME["buildings"].id
COASTLINE = BY_NAME["coastlines"].id
WATER = BY_NAME["water"].id

# The 24 one-hot slots: every id but coastline, in id order; coastline shares water's slot.
ONEHOT_IDS: tuple[int, ...] = tuple(c.id for c in CATEGORIES if c.id != COASTLINE)
NUM_ONEHOT = len(ONEHOT_IDS)
_SLOT = np.array([ONEHOT_IDS.index(WATER if c.id == COASTLINE else c.id) for c in CATEGORIES], np.int64)


def category(name_or_id: str | int) -> Category:
    """The category with this name or id; a clear error for an unknown one."""
    if isinstance(name_or_id, str):
        if name_or_id not in BY_NAME:
            raise KeyError(f"unknown semantic category {name_or_id!r}; known: {', '.join(BY_NAME)}")
        return BY_NAME[name_or_id]
    if not 0 <= int(name_or_id) < NUM_CATEGORIES:
        raise KeyError(f"semantic id {name_or_id} outside 0..{NUM_CATEGORIES - 1}")
    return CATEGORIES[int(name_or_id)]


def onehot_slot(labels: np.ndarray) -> np.ndarray:
    """Slot in the 24-D one-hot of each semantic id. ``labels`` (N,) int -> (N,) int64."""
    labels = np.asarray(labels, dtype=np.int64)
    if labels.size and (labels.min() < 0 or labels.max() >= NUM_CATEGORIES):
        raise ValueError(f"semantic ids must lie in 0..{NUM_CATEGORIES - 1}, got {labels.min()}..{labels.max()}")
    return _SLOT[labels]


def onehot(labels: np.ndarray) -> np.ndarray:
    """24-D one-hot of semantic ids. ``labels`` (N,) int -> (N, 24) float32."""
    slots = onehot_slot(labels)
    out = np.zeros((slots.shape[0], NUM_ONEHOT), np.float32)
    out[np.arange(slots.shape[0]), slots] = 1.0
    return out


def colors(labels: np.ndarray) -> np.ndarray:
    """Published point-cloud colour of each semantic id. (N,) int -> (N, 3) uint8."""
    table = np.array([c.color for c in CATEGORIES], np.uint8)
    return table[np.asarray(labels, dtype=np.int64)]
