"""The drivable streets of a World as the views see them: carriageways, lanes and junctions.

Lane markings, crosswalks, kerbside parking, street trees and pedestrians are all laid out
relative to the drivable roads (the categories a survey car drives, ``Category.drivable``), so
they are analysed once here. A road's width is its category's ``width_m``, the same ribbon the
map tile and the point cloud draw, so the asphalt in a panorama is exactly as wide as on the map.

A *junction* is a road vertex where three or more road segments meet (two or more ways crossing,
or a T); its clear radius is half the widest incident road plus a margin, the box in which no
lane line is painted and beyond which crosswalks start. Written by hand over shapely geometries (the
world stage's street graph links locations, not road vertices).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString

from geoloc.views.hashing import string_key
from geoloc.world.categories import category
from geoloc.world.world import Feature

LANE_WIDTH_M = 3.5
JUNCTION_MARGIN_M = 1.0
_ONEWAY = {"yes", "true", "1", "-1", "reverse"}
_ONEWAY_CATEGORIES = {"roads_motorway"}


@dataclass
class Street:
    """One drivable way: ``line`` (world metres), ``width`` (m), ``lanes``, ``oneway``, ``key`` (identity)."""

    line: LineString
    width: float
    lanes: int
    oneway: bool
    key: int


@dataclass
class Junctions:
    """J junctions: ``xy`` (J, 2), ``radius`` (J,) clear radius (m); the incident road ends as
    ``end_junction`` (E,), ``end_street`` (E,) index into the streets, ``end_direction`` (E, 2)
    unit vector from the junction along the road, ``end_width`` (E,)."""

    xy: np.ndarray
    radius: np.ndarray
    end_junction: np.ndarray
    end_street: np.ndarray
    end_direction: np.ndarray
    end_width: np.ndarray


def _lanes(feature: Feature, width: float) -> int:
    text = str(feature.tags.get("lanes", "")).split(";")[0].strip()
    if text.isdigit() and int(text) > 0:
        return int(text)
    return max(1, int(round(width / LANE_WIDTH_M)))


def _oneway(feature: Feature) -> bool:
    tag = str(feature.tags.get("oneway", "")).strip().lower()
    if tag in _ONEWAY:
        return True
    if tag == "no":
        return False
    return category(feature.category).name in _ONEWAY_CATEGORIES


def drivable_streets(features: list[Feature]) -> list[Street]:
    """Every drivable line (a MultiLineString gives one Street per part), with at least 2 points."""
    streets = []
    for f in features:
        cat = category(f.category)
        if not cat.drivable:
            continue
        parts = getattr(f.geometry, "geoms", [f.geometry])
        for k, part in enumerate(parts):
            if part.geom_type != "LineString" or len(part.coords) < 2 or part.length <= 0:
                continue
            key = string_key(f"{f.osm_id}/{k}")
            streets.append(Street(LineString(part.coords), cat.width_m, _lanes(f, cat.width_m), _oneway(f), key))
    return streets


def find_junctions(streets: list[Street]) -> Junctions:
    """Vertices where three or more street segments meet, with their incident road ends."""
    coords, street_of, position, count_of = [], [], [], []
    for s, street in enumerate(streets):
        xy = np.asarray(street.line.coords)[:, :2]
        coords.append(xy)
        street_of.append(np.full(xy.shape[0], s))
        position.append(np.arange(xy.shape[0]))
        count_of.append(np.full(xy.shape[0], xy.shape[0]))
    if not coords:
        z = np.zeros((0,), np.int64)
        return Junctions(np.zeros((0, 2)), np.zeros(0), z, z, np.zeros((0, 2)), np.zeros(0))
    xy = np.concatenate(coords)
    street_of, position, count_of = np.concatenate(street_of), np.concatenate(position), np.concatenate(count_of)
    # A vertex shared by several ways is the same OSM node: identical coordinates (to the centimetre).
    keys = np.round(xy * 100.0).astype(np.int64)
    vertex = np.unique(keys, axis=0, return_inverse=True)[1].reshape(-1)
    degree_each = np.where((position == 0) | (position == count_of - 1), 1, 2)
    degree = np.bincount(vertex, weights=degree_each)
    is_junction = degree[vertex] >= 3
    occ = np.flatnonzero(is_junction)
    junction_ids, junction_of_occ = np.unique(vertex[occ], return_inverse=True)
    # Road ends: from each junction occurrence towards the previous and the next vertex of its way.
    ends_j, ends_s, ends_d, ends_w = [], [], [], []
    widths = np.array([s.width for s in streets])
    for step in (-1, 1):
        nb = position[occ] + step
        ok = (nb >= 0) & (nb < count_of[occ])
        src = occ[ok]
        vec = xy[src + step] - xy[src]
        length = np.hypot(vec[:, 0], vec[:, 1])
        good = length > 1e-6
        ends_j.append(junction_of_occ[ok][good])
        ends_s.append(street_of[src][good])
        ends_d.append(vec[good] / length[good, None])
        ends_w.append(widths[street_of[src][good]])
    end_junction = np.concatenate(ends_j)
    end_width = np.concatenate(ends_w)
    first_occ = np.zeros(junction_ids.shape[0], np.int64)
    first_occ[junction_of_occ[::-1]] = occ[::-1]
    radius = np.zeros(junction_ids.shape[0])
    np.maximum.at(radius, end_junction, end_width / 2.0)
    return Junctions(
        xy=xy[first_occ], radius=radius + JUNCTION_MARGIN_M, end_junction=end_junction,
        end_street=np.concatenate(ends_s), end_direction=np.concatenate(ends_d), end_width=end_width,
    )


def points_along(
    lines: list[LineString], spacing: float, offset: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Points every ``spacing`` m along each line, ``offset`` m to its left (negative: right).

    Returns (xy (N, 2), direction (N, 2) unit tangent, line index (N,), arc position (N,)).
    """
    xys, dirs, owners, arcs = [], [], [], []
    for k, line in enumerate(lines):
        length = line.length
        if length < spacing:
            continue
        s = np.arange(spacing / 2.0, length, spacing)
        p0 = shapely.get_coordinates(shapely.line_interpolate_point(line, np.maximum(s - 0.5, 0.0)))
        p1 = shapely.get_coordinates(shapely.line_interpolate_point(line, np.minimum(s + 0.5, length)))
        tangent = p1 - p0
        norm = np.hypot(tangent[:, 0], tangent[:, 1])
        ok = norm > 1e-9
        tangent = tangent[ok] / norm[ok, None]
        mid = shapely.get_coordinates(shapely.line_interpolate_point(line, s[ok]))
        left = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
        xys.append(mid + left * offset)
        dirs.append(tangent)
        owners.append(np.full(tangent.shape[0], k))
        arcs.append(s[ok])
    if not xys:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0)
    return np.concatenate(xys), np.concatenate(dirs), np.concatenate(owners), np.concatenate(arcs)
