"""The World: what every later stage (maps, views, the dataset writer) is built from.

A World is read from an OSM file (a real extract, or one the synthetic city generator wrote) and
holds, in local metres of its ``projection`` (x = east, y = north):

- ``features``: every mapped object with its semantic category and, for buildings, its heights;
- ``locations``: the panorama positions every ~10 m along drivable roads, each with a heading and
  directed links to its neighbours (StreetLearn's ``nodes.txt`` / ``links.txt``);
- ``areas``: disjoint named regions of locations for training, validation and testing, test areas
  with their evaluation routes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from shapely.geometry.base import BaseGeometry

from geoloc.world.projection import LocalProjection

Split = Literal["train", "val", "test"]


@dataclass(frozen=True)
class Feature:
    """One mapped object.

    ``geometry`` is a shapely geometry in world metres: Polygon / MultiPolygon for buildings and
    areas, LineString / MultiLineString for roads, paths, railways and coastlines. ``height`` and
    ``min_height`` (metres above ground) are the top and bottom of a building (part); other
    categories lie on the ground (both 0).
    """

    osm_id: str
    category: int
    geometry: BaseGeometry
    height: float = 0.0
    min_height: float = 0.0
    tags: Mapping[str, str] = field(default_factory=dict)


@dataclass
class Locations:
    """The panorama locations and their directed street graph (L locations, E links).

    - ``pano_id`` (L,) str, unique;
    - ``xy`` (L, 2) float64 world metres (east, north);
    - ``lat``, ``lon`` (L,) float64 degrees;
    - ``heading`` (L,) float64, degrees clockwise from north in [0, 360), along the road;
    - ``neighbor_ptr`` (L + 1,) int64 and ``neighbor_idx`` (E,) int64: CSR links, the neighbours of
      location i are ``neighbor_idx[neighbor_ptr[i]:neighbor_ptr[i + 1]]``.
    """

    pano_id: np.ndarray
    xy: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    heading: np.ndarray
    neighbor_ptr: np.ndarray
    neighbor_idx: np.ndarray

    def __len__(self) -> int:
        return int(self.xy.shape[0])

    def neighbors(self, i: int) -> np.ndarray:
        """Indices of the locations that location ``i`` links to."""
        return self.neighbor_idx[self.neighbor_ptr[i] : self.neighbor_ptr[i + 1]]

    def validate(self) -> None:
        """Raise ValueError when the arrays disagree in length or a link points outside."""
        n = len(self)
        for name in ("pano_id", "lat", "lon", "heading"):
            if getattr(self, name).shape[0] != n:
                raise ValueError(f"Locations.{name} has {getattr(self, name).shape[0]} rows, xy has {n}")
        if self.neighbor_ptr.shape != (n + 1,) or self.neighbor_ptr[0] != 0:
            raise ValueError("Locations.neighbor_ptr must have L + 1 entries starting at 0")
        if self.neighbor_ptr[-1] != self.neighbor_idx.shape[0] or np.any(np.diff(self.neighbor_ptr) < 0):
            raise ValueError("Locations.neighbor_ptr is not a valid CSR pointer into neighbor_idx")
        if self.neighbor_idx.size and (self.neighbor_idx.min() < 0 or self.neighbor_idx.max() >= n):
            raise ValueError("Locations.neighbor_idx refers to a location that does not exist")
        if len(set(self.pano_id.tolist())) != n:
            raise ValueError("Locations.pano_id values are not unique")


@dataclass
class Area:
    """A named region of locations used for one split.

    ``indices`` (K,) int64 are rows of the World's ``locations`` (the area's row order in its
    csv files). ``routes`` (R, T) int64, test areas only, are evaluation routes as rows of
    ``indices`` (0..K-1): random walks along the street graph without revisits.
    """

    name: str
    split: Split
    indices: np.ndarray
    routes: np.ndarray | None = None


@dataclass
class World:
    """Everything the map side and the views are made from (see the module docstring)."""

    city: str
    source: Path
    projection: LocalProjection
    features: list[Feature]
    locations: Locations
    areas: list[Area]
    warnings: list[str] = field(default_factory=list)

    def area(self, name: str) -> Area:
        for a in self.areas:
            if a.name == name:
                return a
        raise KeyError(f"world {self.city!r} has no area {name!r}; it has {[a.name for a in self.areas]}")

    def features_of(self, *categories: int) -> list[Feature]:
        """The features whose category is one of ``categories``."""
        wanted = set(categories)
        return [f for f in self.features if f.category in wanted]
