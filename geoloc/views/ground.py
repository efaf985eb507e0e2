"""The ground a panorama looks down on: a raster of ground *materials* of a World.

The panorama's ground pixels look up what lies at their ground point. Materials are what a
camera sees (asphalt, kerb, sidewalk, paint, grass, water, pavers, ...), not map categories: a
category may show several materials (a road is asphalt with paint on it) and the appearance of
each material is decided in ``geoloc.views.appearance``, never by a map colour.

Painting order (later wins): urban background, land areas, sidewalks beside drivable roads,
water and coastline, paths, railways, kerbs, roads, markings, building footprints.

The raster is cut into square chunks (``chunk_cells`` cells of ``cell_m`` metres) rasterised on
first use with Pillow (polygons with holes through a mask), so a city-sized World costs memory
only where panoramas look. Each chunk is a pure function of the World, so the render of a
location never depends on which chunks another render built first. ``prepare(xy)`` builds the
chunks around given locations ahead of time (before forking workers, to share them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from PIL import Image, ImageDraw
from shapely.geometry.base import BaseGeometry

from geoloc.views.markings import Markings
from geoloc.views.streets import Street
from geoloc.world.categories import BY_NAME, category
from geoloc.world.world import Feature

# Ground materials (uint8 codes of the raster).
BACKGROUND, SIDEWALK, KERB, ASPHALT, SERVICE, PAINT_WHITE, PAINT_YELLOW, GRASS = range(8)
FOREST_FLOOR, WATER, PAVERS, FOOTWAY, CYCLEWAY, STEPS, DIRT, GRAVEL, RAIL, FLOOR, STONE = range(8, 19)
MATERIAL_NAMES = (
    "background", "sidewalk", "kerb", "asphalt", "service", "paint_white", "paint_yellow", "grass",
    "forest_floor", "water", "pavers", "footway", "cycleway", "steps", "dirt", "gravel", "rail", "floor", "stone",
)
NUM_MATERIALS = len(MATERIAL_NAMES)

# The material each non-drivable category paints on the ground (drivable roads are ASPHALT).
AREA_MATERIAL = {
    "areas_footway": PAVERS, "areas_pedestrian": PAVERS, "areas_railways": GRAVEL, "areas_service": SERVICE,
    "forest": FOREST_FLOOR, "vegetation": GRASS,
}
PATH_MATERIAL = {
    "paths_footway": FOOTWAY, "paths_cycleway": CYCLEWAY, "paths_steps": STEPS, "paths_bridleway": DIRT,
    "roads_track": DIRT, "roads_pedestrian": PAVERS, "roads_service": SERVICE,
}
KERB_M = 0.3
RAIL_GAUGE_M = 1.435


@dataclass
class _Layer:
    geometry: BaseGeometry
    material: int
    line_width: float  # 0 for polygons; metres of paint for lines


def _polygons(geometry: BaseGeometry):
    if geometry.geom_type == "Polygon":
        yield geometry
    elif hasattr(geometry, "geoms"):
        for g in geometry.geoms:
            yield from _polygons(g)


def _lines(geometry: BaseGeometry):
    if geometry.geom_type in ("LineString", "LinearRing"):
        yield geometry
    elif hasattr(geometry, "geoms"):
        for g in geometry.geoms:
            yield from _lines(g)


def ground_layers(
    features: list[Feature], streets: list[Street], markings: Markings, sidewalk_width: float
) -> list[_Layer]:
    """The painting list of a World, in painting order."""
    layers: list[_Layer] = []
    by_cat: dict[str, list[Feature]] = {}
    for f in features:
        by_cat.setdefault(category(f.category).name, []).append(f)
    # Land areas (water comes after the sidewalks, so a quay's edge stays water).
    for name in ("areas_service", "areas_railways", "areas_footway", "areas_pedestrian", "vegetation", "forest"):
        layers += [_Layer(f.geometry, AREA_MATERIAL[name], 0.0) for f in by_cat.get(name, [])]
    lines = [s.line for s in streets]
    half = np.array([s.width / 2.0 for s in streets])
    if lines:
        for g in shapely.buffer(lines, half + sidewalk_width, quad_segs=4):
            layers.append(_Layer(g, SIDEWALK, 0.0))
    layers += [_Layer(f.geometry, WATER, 0.0) for f in by_cat.get("water", [])]
    for f in by_cat.get("coastlines", []):
        layers.append(_Layer(f.geometry.buffer(category(f.category).width_m / 2.0, quad_segs=4), STONE, 0.0))
    for name in ("roads_service", "roads_pedestrian", "roads_track", "paths_bridleway", "paths_cycleway",
                 "paths_footway", "paths_steps"):
        width = BY_NAME[name].width_m
        layers += [_Layer(f.geometry.buffer(width / 2.0, quad_segs=4), PATH_MATERIAL[name], 0.0)
                   for f in by_cat.get(name, [])]
    for f in by_cat.get("railways", []):
        layers.append(_Layer(f.geometry.buffer(BY_NAME["railways"].width_m / 2.0, quad_segs=4), GRAVEL, 0.0))
        for line in _lines(f.geometry):
            for side in (-1.0, 1.0):
                layers.append(_Layer(shapely.offset_curve(line, side * RAIL_GAUGE_M / 2.0), RAIL, 0.08))
    if lines:
        for g in shapely.buffer(lines, half + KERB_M, quad_segs=4):
            layers.append(_Layer(g, KERB, 0.0))
        for g in shapely.buffer(lines, half, quad_segs=4):
            layers.append(_Layer(g, ASPHALT, 0.0))
    layers += [_Layer(g, PAINT_YELLOW, w) for g, w in zip(markings.yellow, markings.yellow_width, strict=True)]
    layers += [_Layer(g, PAINT_WHITE, w) for g, w in zip(markings.white, markings.white_width, strict=True)]
    layers += [_Layer(g, PAINT_WHITE, 0.0) for g in markings.bars]
    layers += [_Layer(f.geometry, FLOOR, 0.0) for f in by_cat.get("buildings", [])]
    return [layer for layer in layers if layer.geometry is not None and not layer.geometry.is_empty]


class GroundRaster:
    """Ground materials of a World on a grid of ``cell_m`` metres, built chunk by chunk.

    The grid covers ``bounds`` = (xmin, ymin, xmax, ymax) world metres; outside it the ground is
    BACKGROUND.
    """

    def __init__(self, layers: list[_Layer], bounds: tuple[float, float, float, float], cell_m: float,
                 chunk_cells: int) -> None:
        if cell_m <= 0 or chunk_cells < 8 or chunk_cells & (chunk_cells - 1):
            raise ValueError(
                f"ground raster needs cell_m > 0 and chunk_cells a power of two >= 8, got {cell_m}, {chunk_cells}")
        self.layers = layers
        self.cell = float(cell_m)
        self.n = int(chunk_cells)
        self.shift = self.n.bit_length() - 1
        self.mask = self.n - 1
        self.chunk_m = self.cell * self.n
        self.x0, self.y0 = float(bounds[0]), float(bounds[1])
        self.nx = max(1, int(np.ceil((bounds[2] - self.x0) / self.chunk_m)))
        self.ny = max(1, int(np.ceil((bounds[3] - self.y0) / self.chunk_m)))
        self.slot = np.full((self.ny, self.nx), -1, np.int32)
        self.store = np.zeros((0, self.n, self.n), np.uint8)
        self.used = 0
        geoms = [layer.geometry for layer in layers]
        self.tree = shapely.STRtree(geoms)

    def prepare(self, xy: np.ndarray, radius: float) -> None:
        """Build every chunk within ``radius`` m (a square) of the points ``xy`` (N, 2)."""
        xy = np.atleast_2d(np.asarray(xy, np.float64))
        lo = np.floor((xy - radius - [self.x0, self.y0]) / self.chunk_m).astype(np.int64)
        hi = np.floor((xy + radius - [self.x0, self.y0]) / self.chunk_m).astype(np.int64)
        lo[:, 0], hi[:, 0] = np.clip(lo[:, 0], 0, self.nx - 1), np.clip(hi[:, 0], 0, self.nx - 1)
        lo[:, 1], hi[:, 1] = np.clip(lo[:, 1], 0, self.ny - 1), np.clip(hi[:, 1], 0, self.ny - 1)
        needed = set()
        for (ax, ay), (bx, by) in zip(lo, hi, strict=True):
            for cy in range(ay, by + 1):
                for cx in range(ax, bx + 1):
                    if self.slot[cy, cx] < 0:
                        needed.add((cy, cx))
        for cy, cx in sorted(needed):
            self._build(cy, cx)

    def lookup(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Material at world points (built chunks only; callers ``prepare`` first). (N,) -> (N,) uint8."""
        inv = 1.0 / self.cell
        fx = (np.asarray(x, np.float64) - self.x0) * inv
        fy = (np.asarray(y, np.float64) - self.y0) * inv
        inside = (fx >= 0) & (fx < self.nx * self.n) & (fy >= 0) & (fy < self.ny * self.n)
        # Clipped first, so every index below is valid; points outside are masked at the end.
        ix = np.clip(fx, 0, self.nx * self.n - 1).astype(np.int64)
        iy = np.clip(fy, 0, self.ny * self.n - 1).astype(np.int64)
        slot = self.slot[iy >> self.shift, ix >> self.shift].astype(np.int64)
        cell = (np.maximum(slot, 0) << (2 * self.shift)) + ((iy & self.mask) << self.shift) + (ix & self.mask)
        out = self.store.reshape(-1)[cell]
        out[~inside | (slot < 0)] = BACKGROUND
        return out

    def _build(self, cy: int, cx: int) -> None:
        x0, y0 = self.x0 + cx * self.chunk_m, self.y0 + cy * self.chunk_m
        image = Image.new("L", (self.n, self.n), BACKGROUND)
        draw = ImageDraw.Draw(image)
        box = (x0 - self.cell, y0 - self.cell, x0 + self.chunk_m + self.cell, y0 + self.chunk_m + self.cell)
        for k in np.sort(self.tree.query(shapely.box(*box))):
            layer = self.layers[k]
            clipped = shapely.clip_by_rect(layer.geometry, *box)
            if clipped.is_empty:
                continue
            if layer.line_width > 0:
                width = max(1, int(round(layer.line_width / self.cell)))
                for line in _lines(clipped):
                    draw.line(self._pixels(np.asarray(line.coords), x0, y0), fill=layer.material, width=width)
                continue
            for poly in _polygons(clipped):
                outline = self._pixels(np.asarray(poly.exterior.coords), x0, y0)
                if len(outline) < 3:
                    continue
                if not poly.interiors:
                    draw.polygon(outline, fill=layer.material)
                    continue
                mask = Image.new("L", (self.n, self.n), 0)
                mask_draw = ImageDraw.Draw(mask)
                mask_draw.polygon(outline, fill=255)
                for ring in poly.interiors:
                    hole = self._pixels(np.asarray(ring.coords), x0, y0)
                    if len(hole) >= 3:
                        mask_draw.polygon(hole, fill=0)
                image.paste(layer.material, (0, 0, self.n, self.n), mask)
        if self.used == self.store.shape[0]:
            grown = np.zeros((max(4, 2 * self.used), self.n, self.n), np.uint8)
            grown[: self.used] = self.store[: self.used]
            self.store = grown
        self.store[self.used] = np.asarray(image)
        self.slot[cy, cx] = self.used
        self.used += 1

    def _pixels(self, coords: np.ndarray, x0: float, y0: float) -> list[tuple[float, float]]:
        # Pillow truncates coordinates: pixel i covers [i, i + 1), like the cell lookup; row j grows northwards.
        u = (coords[:, 0] - x0) / self.cell
        v = (coords[:, 1] - y0) / self.cell
        return list(zip(u.tolist(), v.tolist(), strict=True))
