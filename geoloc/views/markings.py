"""Road markings as world geometry: centre lines, lane dividers, stop lines and crosswalks.

Painted once per World from the street analysis (``geoloc.views.streets``), then rasterised into
the ground raster like any other ground material. US-style: a double yellow centre line on
two-way roads, dashed white lines between lanes of one direction (3 m paint, 9 m gap), a white
stop line and a "continental" crosswalk (bars along the road) before junctions. Nothing is painted
inside a junction's clear radius. Whether a junction has crosswalks is drawn per junction from the
seed (``crosswalk_rate``), so neighbouring panoramas agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString
from shapely.geometry.base import BaseGeometry

from geoloc.views.hashing import hash_keys, hash_uniform
from geoloc.views.streets import Junctions, Street

DASH_M = 3.0
GAP_M = 9.0
LINE_WIDTH_M = 0.12
CENTRE_GAP_M = 0.12
CROSSWALK_LENGTH_M = 3.0
CROSSWALK_BAR_M = 0.6
STOP_LINE_M = 0.4


@dataclass
class Markings:
    """Painted lines and bars: ``white``, ``yellow`` lists of (Multi)LineStrings with their paint
    width in metres (``white_width``, ``yellow_width``), and ``bars``: white polygons (crosswalk bars,
    stop lines)."""

    white: list[BaseGeometry]
    white_width: list[float]
    yellow: list[BaseGeometry]
    yellow_width: list[float]
    bars: list[BaseGeometry]


def dashes(line: LineString, dash: float = DASH_M, gap: float = GAP_M) -> BaseGeometry:
    """The painted pieces of a dashed line along ``line``: a MultiLineString of chords ``dash`` m long."""
    length = line.length
    if length < dash:
        return shapely.MultiLineString()
    start = np.arange(gap / 2.0, length - dash, dash + gap)
    if start.size == 0:
        return shapely.MultiLineString()
    a = shapely.get_coordinates(shapely.line_interpolate_point(line, start))
    b = shapely.get_coordinates(shapely.line_interpolate_point(line, start + dash))
    return shapely.multilinestrings(shapely.linestrings(np.stack([a, b], axis=1)))


def _offset(line: LineString, distance: float) -> BaseGeometry:
    if abs(distance) < 1e-9:
        return line
    return shapely.offset_curve(line, distance, quad_segs=4, join_style="round")


def road_markings(streets: list[Street], junctions: Junctions, seed: int, crosswalk_rate: float) -> Markings:
    """Paint every street (see the module docstring)."""
    white, white_w, yellow, yellow_w, bars = [], [], [], [], []
    clear = shapely.MultiPolygon()
    if junctions.xy.shape[0]:
        # Lane lines stop before the crosswalk zone of every junction.
        discs = shapely.buffer(shapely.points(junctions.xy), junctions.radius + CROSSWALK_LENGTH_M + 0.5, quad_segs=4)
        clear = shapely.union_all(discs)
    clear_tree = shapely.STRtree([clear]) if not clear.is_empty else None
    for street in streets:
        line = street.line
        near_junction = clear_tree is not None and len(clear_tree.query(line)) > 0
        half = street.width / 2.0
        pieces_white, pieces_yellow = [], []
        if street.oneway:
            lane_w = street.width / street.lanes
            for k in range(1, street.lanes):
                pieces_white.append(dashes(_offset(line, -half + k * lane_w)))
        else:
            per_side = max(1, street.lanes // 2)
            lane_w = half / per_side
            if street.lanes >= 2:
                pieces_yellow += [_offset(line, CENTRE_GAP_M), _offset(line, -CENTRE_GAP_M)]
            for k in range(1, per_side):
                pieces_white += [dashes(_offset(line, k * lane_w)), dashes(_offset(line, -k * lane_w))]
        for pieces, out, widths in ((pieces_white, white, white_w), (pieces_yellow, yellow, yellow_w)):
            for g in pieces:
                if g.is_empty:
                    continue
                if near_junction:
                    g = shapely.difference(g, clear)
                if not g.is_empty:
                    out.append(g)
                    widths.append(LINE_WIDTH_M)
    bars += _crosswalks(streets, junctions, seed, crosswalk_rate)
    return Markings(white, white_w, yellow, yellow_w, bars)


def _crosswalks(streets: list[Street], junctions: Junctions, seed: int, rate: float) -> list[BaseGeometry]:
    """Crosswalk bars and stop lines on every road end of the junctions that have crosswalks."""
    if junctions.xy.shape[0] == 0 or rate <= 0.0:
        return []
    jkey = hash_keys(seed, np.round(junctions.xy * 10.0).astype(np.int64)[:, 0],
                     np.round(junctions.xy * 10.0).astype(np.int64)[:, 1])
    painted = hash_uniform(jkey, salt=71) < rate
    polygons = []
    for e in np.flatnonzero(painted[junctions.end_junction]):
        j = junctions.end_junction[e]
        origin, d = junctions.xy[j], junctions.end_direction[e]
        half = junctions.end_width[e] / 2.0
        left = np.array([-d[1], d[0]])
        near, far = junctions.radius[j], junctions.radius[j] + CROSSWALK_LENGTH_M
        # Bars along the road, spaced across it: a bar and a gap of CROSSWALK_BAR_M each.
        n = max(1, int((2.0 * half - CROSSWALK_BAR_M) // (2 * CROSSWALK_BAR_M)) + 1)
        across = -half + CROSSWALK_BAR_M / 2.0 + np.arange(n) * 2 * CROSSWALK_BAR_M
        for a in across:
            c0 = origin + d * near + left * (a - CROSSWALK_BAR_M / 2.0)
            c1 = origin + d * near + left * (a + CROSSWALK_BAR_M / 2.0)
            polygons.append(shapely.Polygon([c0, c1, c1 + d * (far - near), c0 + d * (far - near)]))
        # A stop line across the approaching half: traffic towards the junction drives along -d,
        # on the right of -d, which is the left of d.
        s0 = origin + d * (far + 0.6)
        s1 = s0 + left * half
        polygons.append(shapely.Polygon([s0, s1, s1 + d * STOP_LINE_M, s0 + d * STOP_LINE_M]))
    return polygons
