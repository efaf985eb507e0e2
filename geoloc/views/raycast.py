"""Visibility in an equirectangular panorama of a 2.5D scene: one ray per column, exact occlusion.

Everything standing in the scene is a *vertical span*: a wall segment or a vertical circle
(cylinder, or an ellipsoid seen as a billboard) that covers the heights [z_lo, z_hi]. Each column
casts one horizontal ray; a hit of that ray at horizontal distance t covers, in that column, the
elevations ``atan2(z_lo - cam_h, t) .. atan2(z_hi - cam_h, t)``.

Composition, per column:

1. Ground-anchored spans (z_lo = 0: walls, cars, trunks, people) by a *skyline* sweep: sorted by
   distance, span k is visible exactly between ``max(bottom_k, highest top of the nearer spans)``
   and its own top (a nearer ground-anchored span always reaches lower, so the nearer spans cover
   a contiguous band above any farther span's bottom). The visible parts of all columns are
   disjoint row ranges, filled with one ``np.repeat``.
2. Floating spans (tree crowns, building parts with min_height > 0) by a depth test against the
   result of 1 (ground pixels at their ground distance, sky at infinity).

A back-face hit (the ray meets a wall from inside its solid) that stays visible is the roof of a
solid lower than the camera, or the underside of one above it. Written by hand: no library casts
rays against 2-D segments per panorama column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geoloc.views.camera import column_coordinate, row_elevation, row_span, wrap_degrees

# Rays start this far from the camera, so a wall through the camera's position is not "hit" at 0.
MIN_DISTANCE_M = 0.05
# The running-maximum trick offsets each column's elevations (radians, |e| <= pi / 2) by this.
_COLUMN_STRIDE = 8.0


@dataclass
class Hits:
    """K ray hits, one per (column, span) crossing.

    ``column`` (K,) int64; ``depth`` (K,) float64 horizontal distance (m); ``z_lo``, ``z_hi`` (K,)
    heights covered (m); ``solid`` (K,) int64 index of the solid the span belongs to; ``u`` (K,)
    coordinate along the surface (m: along the wall ring, or around the circle); ``nx``, ``ny``
    (K,) horizontal unit normal of the surface at the hit (east, north); ``back`` (K,) bool, the
    ray met the surface from inside.
    """

    column: np.ndarray
    depth: np.ndarray
    z_lo: np.ndarray
    z_hi: np.ndarray
    solid: np.ndarray
    u: np.ndarray
    nx: np.ndarray
    ny: np.ndarray
    back: np.ndarray

    def __len__(self) -> int:
        return int(self.column.shape[0])

    @staticmethod
    def empty() -> Hits:
        f, i = np.zeros(0, np.float64), np.zeros(0, np.int64)
        return Hits(i, f, f, f, i, f, f, f, np.zeros(0, bool))

    @staticmethod
    def concatenate(parts: list[Hits]) -> Hits:
        parts = [p for p in parts if len(p)]
        if not parts:
            return Hits.empty()
        return Hits(*[np.concatenate([getattr(p, name) for p in parts]) for name in Hits.__dataclass_fields__])


def column_directions(width: int, heading_deg: float) -> np.ndarray:
    """Unit ground-plane direction (east, north) of each column's ray. -> (W, 2) float64."""
    bearing = np.deg2rad(heading_deg + (np.arange(width) + 0.5) / width * 360.0 - 180.0)
    return np.stack([np.sin(bearing), np.cos(bearing)], axis=1)


def _expand(first: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For N ranges [first, first + count): (owner (M,), value (M,)) of their M members, in order."""
    count = np.maximum(count, 0)
    owner = np.repeat(np.arange(first.shape[0]), count)
    offset = np.arange(owner.shape[0]) - np.repeat(np.cumsum(count) - count, count)
    return owner, first[owner] + offset


def _columns_between(fa: np.ndarray, fb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First column and count of the columns whose centres lie between the fractional columns fa, fb."""
    lo, hi = np.minimum(fa, fb), np.maximum(fa, fb)
    first = np.ceil(lo).astype(np.int64)
    return first, np.floor(hi).astype(np.int64) - first + 1


def segment_hits(
    a: np.ndarray,
    b: np.ndarray,
    z_lo: np.ndarray,
    z_hi: np.ndarray,
    solid: np.ndarray,
    u0: np.ndarray,
    width: int,
    heading_deg: float,
    directions: np.ndarray,
    max_distance: float,
) -> Hits:
    """Hits of every column's ray with wall segments.

    ``a``, ``b`` (S, 2) segment ends relative to the camera (east, north metres); ``z_lo``, ``z_hi``,
    ``u0`` (S,) heights and the ring coordinate at ``a``; ``solid`` (S,) owner; ``directions``
    (W, 2) from ``column_directions``. A wall's outward normal is the right-hand side of a -> b
    (rings oriented counter-clockwise outside, clockwise around holes).
    """
    if a.shape[0] == 0:
        return Hits.empty()
    fa = column_coordinate(wrap_degrees(np.rad2deg(np.arctan2(a[:, 0], a[:, 1])) - heading_deg), width)
    fb = column_coordinate(wrap_degrees(np.rad2deg(np.arctan2(b[:, 0], b[:, 1])) - heading_deg), width)
    # The segment covers the shorter arc between its ends (it cannot surround the camera).
    fb = fa + np.mod(fb - fa + width / 2.0, width) - width / 2.0
    first, count = _columns_between(fa, fb)
    seg, col = _expand(first, count)
    col = np.mod(col, width)
    d = directions[col]
    e = b[seg] - a[seg]
    p = a[seg]
    den = d[:, 0] * e[:, 1] - d[:, 1] * e[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (p[:, 0] * e[:, 1] - p[:, 1] * e[:, 0]) / den
        s = (p[:, 0] * d[:, 1] - p[:, 1] * d[:, 0]) / den
    keep = (np.abs(den) > 1e-12) & (s >= 0.0) & (s <= 1.0) & (t > MIN_DISTANCE_M) & (t <= max_distance)
    seg, col, t, s, e = seg[keep], col[keep], t[keep], s[keep], e[keep]
    length = np.hypot(e[:, 0], e[:, 1])
    nx, ny = e[:, 1] / length, -e[:, 0] / length
    back = directions[col, 0] * nx + directions[col, 1] * ny > 0.0
    return Hits(
        column=col, depth=t, z_lo=z_lo[seg].astype(np.float64), z_hi=z_hi[seg].astype(np.float64),
        solid=solid[seg].astype(np.int64), u=u0[seg] + s * length, nx=nx, ny=ny, back=back,
    )


def circle_hits(
    center: np.ndarray,
    radius: np.ndarray,
    z_lo: np.ndarray,
    z_hi: np.ndarray,
    ellipsoid: np.ndarray,
    solid: np.ndarray,
    width: int,
    heading_deg: float,
    directions: np.ndarray,
    max_distance: float,
) -> Hits:
    """Hits of every column's ray with vertical circles (cylinders and billboard ellipsoids).

    ``center`` (C, 2) relative to the camera; ``radius``, ``z_lo``, ``z_hi`` (C,); ``ellipsoid`` (C,)
    bool: the span shrinks towards the silhouette as ``sqrt(1 - (p / r)^2)`` about its middle, where
    p is the ray's offset from the centre (a crown); otherwise it is a cylinder. Circles that
    contain the camera are skipped (a billboard cannot be seen from inside).
    """
    dist = np.hypot(center[:, 0], center[:, 1])
    ok = dist > radius + MIN_DISTANCE_M
    if not np.any(ok):
        return Hits.empty()
    center, radius, dist = center[ok], radius[ok], dist[ok]
    z_lo, z_hi, ellipsoid, solid = z_lo[ok], z_hi[ok], ellipsoid[ok], solid[ok]
    fc = column_coordinate(wrap_degrees(np.rad2deg(np.arctan2(center[:, 0], center[:, 1])) - heading_deg), width)
    half = np.rad2deg(np.arcsin(radius / dist)) / 360.0 * width
    first, count = _columns_between(fc - half, fc + half)
    owner, col = _expand(first, count)
    col = np.mod(col, width)
    d = directions[col]
    c = center[owner]
    r = radius[owner]
    along = c[:, 0] * d[:, 0] + c[:, 1] * d[:, 1]
    offset = d[:, 0] * c[:, 1] - d[:, 1] * c[:, 0]
    inside = np.abs(offset) < r
    t = along - np.sqrt(np.maximum(r * r - offset * offset, 0.0))
    keep = inside & (t > MIN_DISTANCE_M) & (t <= max_distance)
    owner, col, t, offset, r, d = owner[keep], col[keep], t[keep], offset[keep], r[keep], d[keep]
    hit = d * t[:, None] - center[owner]
    nx, ny = hit[:, 0] / r, hit[:, 1] / r
    lo, hi = z_lo[owner].astype(np.float64), z_hi[owner].astype(np.float64)
    shrink = np.where(ellipsoid[owner], np.sqrt(np.maximum(1.0 - (offset / r) ** 2, 0.0)), 1.0)
    mid, half_h = (lo + hi) / 2.0, (hi - lo) / 2.0
    is_ellipsoid = ellipsoid[owner]
    lo = np.where(is_ellipsoid, mid - half_h * shrink, lo)
    hi = np.where(is_ellipsoid, mid + half_h * shrink, hi)
    return Hits(
        column=col, depth=t, z_lo=lo, z_hi=hi, solid=solid[owner].astype(np.int64),
        u=np.arctan2(nx, ny) * r, nx=nx, ny=ny, back=np.zeros(t.shape[0], bool),
    )


@dataclass
class Trace:
    """What each pixel of an (H, W) panorama sees, stored column by column (pixel = c * H + r).

    ``hit_cm`` (W * H,) int32: index into ``hits`` of the visible span, -1 for ground or sky;
    ``depth_cm`` (W * H,) float32: horizontal distance of the visible surface (ground pixels their
    ground distance, sky inf); ``hits`` the spans; ``camera_height`` metres. ``hit`` and ``depth``
    are the same as (H, W) views.
    """

    hit_cm: np.ndarray
    depth_cm: np.ndarray
    width: int
    height: int
    hits: Hits
    camera_height: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.height, self.width

    @property
    def hit(self) -> np.ndarray:
        """(H, W) int32 hit index per pixel (-1: ground or sky)."""
        return self.hit_cm.reshape(self.width, self.height).T

    @property
    def depth(self) -> np.ndarray:
        """(H, W) float32 horizontal distance per pixel (inf: sky)."""
        return self.depth_cm.reshape(self.width, self.height).T

    def sky(self) -> np.ndarray:
        """(H, W) bool: nothing in the way, above the horizon."""
        return (self.hit < 0) & ~np.isfinite(self.depth)

    def ground(self) -> np.ndarray:
        """(H, W) bool: the ground plane is seen."""
        return (self.hit < 0) & np.isfinite(self.depth)

    def solid(self) -> np.ndarray:
        """(H, W) int64: the solid each pixel sees, -1 for ground or sky."""
        if not len(self.hits):
            return np.full(self.shape, -1, np.int64)
        return np.where(self.hit >= 0, self.hits.solid[np.maximum(self.hit, 0)], -1)


def ground_distance(height: int, camera_height: float) -> np.ndarray:
    """Horizontal distance at which each row meets the ground plane, inf at or above the horizon. (H,)"""
    elevation = np.deg2rad(row_elevation(height))
    with np.errstate(divide="ignore"):
        return np.where(elevation < 0.0, camera_height / np.tan(-np.minimum(elevation, 0.0)), np.inf)


def compose(hits: Hits, width: int, height: int, camera_height: float) -> Trace:
    """Resolve occlusion of all hits into a Trace (see the module docstring)."""
    ground_d = ground_distance(height, camera_height).astype(np.float32)
    depth = np.tile(ground_d, width)  # column-major: pixel = c * H + r
    label = np.full(width * height, -1, np.int32)
    if len(hits):
        anchored = np.flatnonzero(hits.z_lo <= 0.0)
        floating = np.flatnonzero(hits.z_lo > 0.0)
        if anchored.size:
            _skyline(hits, anchored, width, height, camera_height, label, depth)
        if floating.size:
            _depth_test(hits, floating, height, camera_height, label, depth)
    return Trace(hit_cm=label, depth_cm=depth, width=width, height=height, hits=hits, camera_height=camera_height)


def _skyline(
    hits: Hits, idx: np.ndarray, width: int, height: int, cam_h: float, label: np.ndarray, depth: np.ndarray
) -> None:
    col, t = hits.column[idx], hits.depth[idx]
    # One sort by column, then distance (distances are far below the column stride).
    order = np.argsort(col * 1.0e6 + t, kind="stable")
    idx, col, t = idx[order], col[order], t[order]
    top = np.arctan2(hits.z_hi[idx] - cam_h, t)
    bottom = np.arctan2(-cam_h, t)
    running = np.maximum.accumulate(top + col * _COLUMN_STRIDE) - col * _COLUMN_STRIDE
    before = np.empty_like(running)
    before[0] = -np.inf
    before[1:] = running[:-1]
    before[1:][col[1:] != col[:-1]] = -np.inf
    lo = np.maximum(bottom, before)
    start, stop = row_span(lo, top, height)
    _fill(idx, col, start, stop - start, t, height, label, depth)


def _depth_test(
    hits: Hits, idx: np.ndarray, height: int, cam_h: float, label: np.ndarray, depth: np.ndarray
) -> None:
    col, t = hits.column[idx], hits.depth[idx]
    start, stop = row_span(np.arctan2(hits.z_lo[idx] - cam_h, t), np.arctan2(hits.z_hi[idx] - cam_h, t), height)
    owner, row = _expand(start, stop - start)
    if owner.size == 0:
        return
    pixel = col[owner] * height + row
    d = t[owner].astype(np.float32)
    nearest = depth.copy()
    np.minimum.at(nearest, pixel, d)
    win = nearest[pixel] == d
    win &= d < depth[pixel]
    label[pixel[win]] = idx[owner[win]]
    depth[pixel[win]] = d[win]


def _fill(
    idx: np.ndarray, col: np.ndarray, start: np.ndarray, count: np.ndarray, t: np.ndarray, height: int,
    label: np.ndarray, depth: np.ndarray,
) -> None:
    owner, row = _expand(start, count)
    pixel = col[owner] * height + row
    label[pixel] = idx[owner]
    depth[pixel] = t[owner]
