"""Hand-built Worlds for the map-side tests (the OSM reader is tested on its own)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest

from geoloc.world.projection import LocalProjection
from geoloc.world.world import Feature, Locations, World


def world_of(features: Sequence[Feature]) -> World:
    """A World holding ``features`` and one location at the origin facing north."""
    locations = Locations(
        pano_id=np.array(["p0"]),
        xy=np.zeros((1, 2)),
        lat=np.array([40.0]),
        lon=np.array([-74.0]),
        heading=np.zeros(1),
        neighbor_ptr=np.zeros(2, np.int64),
        neighbor_idx=np.zeros(0, np.int64),
    )
    return World("testcity", Path("hand-built"), LocalProjection(40.0, -74.0), list(features), locations, [])


@pytest.fixture
def make_world() -> Callable[[Sequence[Feature]], World]:
    return world_of
