"""Latitude/longitude <-> local metres: the one projection helper of geoloc.

A transverse Mercator projection centred on the world's origin (pyproj), so distances and
angles are true to well under a centimetre per kilometre over a city. Local axes: x = east,
y = north, in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pyproj import Transformer


@dataclass(frozen=True)
class LocalProjection:
    """Transverse Mercator about (``lat0``, ``lon0``) on WGS84."""

    lat0: float
    lon0: float
    _forward: Transformer = field(init=False, repr=False, compare=False)
    _inverse: Transformer = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (-90.0 <= self.lat0 <= 90.0 and -180.0 <= self.lon0 <= 180.0):
            raise ValueError(f"projection origin ({self.lat0}, {self.lon0}) is not a latitude/longitude")
        crs = f"+proj=tmerc +lat_0={self.lat0!r} +lon_0={self.lon0!r} +k=1 +x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs"
        object.__setattr__(self, "_forward", Transformer.from_crs("EPSG:4326", crs, always_xy=True))
        object.__setattr__(self, "_inverse", Transformer.from_crs(crs, "EPSG:4326", always_xy=True))

    def to_local(self, lat: np.ndarray | float, lon: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Latitude/longitude (degrees) -> (x east, y north) in metres, same shapes."""
        x, y = self._forward.transform(np.asarray(lon, np.float64), np.asarray(lat, np.float64))
        return np.asarray(x), np.asarray(y)

    def to_latlon(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """(x east, y north) in metres -> (latitude, longitude) in degrees, same shapes."""
        lon, lat = self._inverse.transform(np.asarray(x, np.float64), np.asarray(y, np.float64))
        return np.asarray(lat), np.asarray(lon)
