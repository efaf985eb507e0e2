"""The coordinate frames of geoloc and the one heading rotation every stage uses.

- **World frame** (shapely geometries, locations): x = east, y = north, metres; heights are "up".
- **Cloud frame** (the published city cloud ``{city}U.npy``): axis 0 = east, 1 = up, 2 = -north.
- **Heading frame** of a location: the world rotated about the location so that the heading
  (degrees clockwise from north, StreetLearn's yaw) points "ahead". In cloud-frame axes the
  rotated cloud has x = right, z = -ahead, so that on a heading-up tile x grows to the right and z
  grows downwards, exactly as the pixel-to-point projection ``u = (x - cx + 76)(W - 1)/151``,
  ``v = (z - cz + 76)(H - 1)/151`` expects (a point ahead lands above the tile's centre).

The published loader rotates the cloud by ``R = expm([y]x (2 pi - heading))`` applied as ``p @ R``;
``heading_rotation`` is that rotation written out.
"""

from __future__ import annotations

import numpy as np


def cloud_from_world(x_east: np.ndarray, y_north: np.ndarray, z_up: np.ndarray) -> np.ndarray:
    """World coordinates -> cloud frame. Three (N,) arrays -> (N, 3) [east, up, -north]."""
    return np.stack([x_east, z_up, -np.asarray(y_north)], axis=-1)


def world_from_cloud(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cloud frame (N, 3) -> (x east, y north, z up), three (N,) arrays."""
    return points[..., 0], -points[..., 2], points[..., 1]


def heading_rotation(heading_deg: float) -> np.ndarray:
    """(3, 3) matrix R such that ``(p - c) @ R`` turns cloud-frame offsets into the heading frame.

    With h the heading: x' = x cos h + z sin h, y' = y, z' = -x sin h + z cos h.
    """
    h = np.deg2rad(heading_deg)
    c, s = np.cos(h), np.sin(h)
    # Row-vector convention: column j of R gives output axis j.
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def cloud_to_heading_frame(points: np.ndarray, center: np.ndarray, heading_deg: float) -> np.ndarray:
    """Rotate cloud-frame points about ``center`` into the heading frame, keeping the centre.

    ``points`` (N, 3) cloud frame, ``center`` (3,) cloud frame -> (N, 3), where
    ``out - center`` has x = right, y = up, z = -ahead.
    """
    center = np.asarray(center, dtype=points.dtype)
    return (points - center) @ heading_rotation(heading_deg).astype(points.dtype) + center


def world_to_heading_frame(
    x_east: np.ndarray, y_north: np.ndarray, center_xy: tuple[float, float], heading_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    """World-frame positions -> (right, ahead) metres relative to a location facing ``heading_deg``."""
    h = np.deg2rad(heading_deg)
    de = np.asarray(x_east) - center_xy[0]
    dn = np.asarray(y_north) - center_xy[1]
    right = de * np.cos(h) - dn * np.sin(h)
    ahead = de * np.sin(h) + dn * np.cos(h)
    return right, ahead


def bearing_deg(dx_east: np.ndarray, dy_north: np.ndarray) -> np.ndarray:
    """Compass bearing (degrees clockwise from north, in [0, 360)) of a direction."""
    return np.mod(np.rad2deg(np.arctan2(dx_east, dy_north)), 360.0)
