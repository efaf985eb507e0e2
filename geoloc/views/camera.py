"""Equirectangular panorama geometry: which direction each pixel looks, and back.

The conventions of ``docs/architecture.md`` ("Frames"), as pure functions so they can be tested
exactly. A panorama of W columns and H rows covers 360 x 180 degrees:

- column c looks at azimuth ``(c + 0.5) / W * 360 - 180`` degrees relative to the heading (the
  heading at the centre column, azimuth growing to the right, i.e. clockwise seen from above);
- row r looks at elevation ``90 - (r + 0.5) / H * 180`` degrees (row 0 = straight up).

A pixel is "covered" by a surface spanning the elevations [lo, hi] when the elevation of its
centre lies in (lo, hi]; ``row_span`` turns such an interval into a half-open row range so that
surfaces sharing a boundary elevation tile a column without gaps or overlaps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Camera:
    """A panoramic camera: position (world metres, x = east, y = north), height above the ground
    (metres) and heading (degrees clockwise from north) shown at the centre column."""

    x: float
    y: float
    height: float
    heading: float


def column_azimuth(width: int) -> np.ndarray:
    """Azimuth of each column relative to the heading, degrees in (-180, 180). -> (W,) float64."""
    return (np.arange(width, dtype=np.float64) + 0.5) / width * 360.0 - 180.0


def row_elevation(height: int) -> np.ndarray:
    """Elevation of each row, degrees in (-90, 90), row 0 at the top. -> (H,) float64."""
    return 90.0 - (np.arange(height, dtype=np.float64) + 0.5) / height * 180.0


def column_bearing(width: int, heading_deg: float) -> np.ndarray:
    """Compass bearing (degrees clockwise from north) each column looks at. -> (W,) float64."""
    return np.mod(heading_deg + column_azimuth(width), 360.0)


def column_coordinate(relative_azimuth_deg: np.ndarray, width: int) -> np.ndarray:
    """Fractional column of a relative azimuth: column c's centre is at c (inverse of column_azimuth)."""
    return (np.asarray(relative_azimuth_deg) + 180.0) / 360.0 * width - 0.5


def row_coordinate(elevation_rad: np.ndarray, height: int) -> np.ndarray:
    """Fractional row of an elevation in radians: row r's centre is at r (inverse of row_elevation)."""
    return (0.5 - np.asarray(elevation_rad) / np.pi) * height - 0.5


def row_span(lo_rad: np.ndarray, hi_rad: np.ndarray, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows whose centre elevation lies in (lo, hi]: the half-open range [start, stop), clipped to 0..H.

    ``lo_rad``, ``hi_rad`` (N,) elevations in radians -> two (N,) int64 arrays; stop <= start means
    that no row centre falls inside.
    """
    start = np.ceil(row_coordinate(hi_rad, height))
    stop = np.ceil(row_coordinate(lo_rad, height))
    return np.clip(start, 0, height).astype(np.int64), np.clip(stop, 0, height).astype(np.int64)


def wrap_degrees(angle_deg: np.ndarray) -> np.ndarray:
    """Angles wrapped into [-180, 180)."""
    return np.mod(np.asarray(angle_deg) + 180.0, 360.0) - 180.0
