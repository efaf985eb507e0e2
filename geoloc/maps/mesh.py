"""The 2.5D city as triangle meshes (trimesh), one mesh per semantic category, in world metres.

Vertices are (x east, y north, z up); faces are wound so their normals point out of a building
and up from the ground. How each kind of category (``geoloc.world.categories``) becomes a surface:

- **building**: each footprint extruded from ``min_height`` to ``height`` with a flat roof
  (``trimesh.creation.extrude_polygon``): walls (inner courtyards included) and roof. The floor is
  left out by default: a footprint standing on the ground has its floor hidden under it, and the
  published meshes sample only what a 2.5D map shows. ``floor=True`` keeps it (e.g. the underside
  of a raised part, ``min_height > 0``, for a renderer that looks up at it).
- **area** (parks, water, pedestrian areas, ...): the union of the category's polygons, flat at
  height 0, triangulated with earcut (``trimesh.creation.triangulate_polygon``).
- **line** (roads, paths, railways, coastline): a flat ribbon of the category's ``width_m``: each
  line buffered with flat caps (shapely), the ribbons of the category merged into one surface, so
  where two roads of a class cross or overlap the ground is meshed once; then as an area.

Categories do not merge with each other: a footway across a park is meshed as path *and* park,
one surface per label, as in the published clouds.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import shapely
import trimesh
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry
from tqdm.auto import tqdm

from geoloc.maps.features import as_features
from geoloc.world.categories import CATEGORIES, category
from geoloc.world.world import Feature, World

# Footprint parts smaller than this (m^2) are slivers of digitisation, not surfaces.
MIN_PART_AREA_M2 = 1e-6


def polygon_parts(geometry: BaseGeometry) -> list[Polygon]:
    """The non-degenerate polygons of a (Multi)Polygon, repaired with ``make_valid`` when invalid."""
    if not geometry.is_valid:
        geometry = shapely.make_valid(geometry)
    parts = shapely.get_parts(geometry)
    polys: list[Polygon] = []
    for part in parts:
        if isinstance(part, MultiPolygon):
            polys.extend(polygon_parts(part))
        elif isinstance(part, Polygon) and part.area > MIN_PART_AREA_M2:
            polys.append(part)
        elif part.geom_type == "GeometryCollection":
            polys.extend(polygon_parts(part))
    return polys


def _mesh(vertices: Sequence[np.ndarray], faces: Sequence[np.ndarray]) -> trimesh.Trimesh:
    """One mesh from lists of (V_i, 3) vertices and (F_i, 3) faces indexing them."""
    if not vertices:
        return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), process=False)
    offsets = np.cumsum([0] + [v.shape[0] for v in vertices[:-1]])
    v = np.concatenate(vertices).astype(np.float64)
    f = np.concatenate([fi + o for fi, o in zip(faces, offsets, strict=True)]).astype(np.int64)
    return trimesh.Trimesh(v, f, process=False)


def building_mesh(
    footprint: Polygon | MultiPolygon, height: float, min_height: float = 0.0, floor: bool = False
) -> trimesh.Trimesh:
    """Walls and flat roof of a footprint extruded from ``min_height`` to ``height`` metres (and the floor if asked).

    Raises ValueError when the heights are not finite with ``0 <= min_height < height``.
    """
    if not (np.isfinite(height) and np.isfinite(min_height) and 0.0 <= min_height < height):
        raise ValueError(f"a building needs 0 <= min_height < height, got min_height={min_height}, height={height}")
    vertices, faces = [], []
    for part in polygon_parts(footprint):
        m = trimesh.creation.extrude_polygon(part, float(height - min_height))
        f = m.faces if floor else m.faces[m.face_normals[:, 2] > -0.5]  # the floor is the only downward face
        v = m.vertices.copy()
        v[:, 2] += min_height
        vertices.append(v)
        faces.append(f)
    return _mesh(vertices, faces)


def flat_mesh(surface: Polygon | MultiPolygon, z: float = 0.0) -> trimesh.Trimesh:
    """A flat polygonal surface at height ``z``, triangulated (earcut), normals up."""
    vertices, faces = [], []
    for part in polygon_parts(surface):
        v2, f = trimesh.creation.triangulate_polygon(part, engine="earcut")
        vertices.append(np.column_stack([v2, np.full(v2.shape[0], float(z))]))
        faces.append(f)  # trimesh orients the exterior counter-clockwise, so the normals point up
    return _mesh(vertices, faces)


def ribbon(lines: BaseGeometry | Sequence[BaseGeometry], width_m: float) -> BaseGeometry:
    """The ground a set of lines covers as ribbons ``width_m`` wide (flat caps), merged into one surface."""
    if not width_m > 0:
        raise ValueError(f"a ribbon needs a width > 0 m, got {width_m}")
    geoms = np.atleast_1d(np.asarray(lines, dtype=object))
    return shapely.union_all(shapely.buffer(geoms, width_m / 2.0, cap_style="flat"))


def category_surface(features: Sequence[Feature], category_id: int) -> BaseGeometry:
    """The merged flat surface of an area or line category's features (world metres, a polygonal geometry)."""
    cat = category(category_id)
    geoms = [f.geometry for f in features if f.category == cat.id]
    if cat.kind == "building":
        raise ValueError(f"{cat.name} are extruded, not flat: use building_mesh")
    if cat.kind == "line":
        return ribbon(geoms, cat.width_m)
    return shapely.union_all(np.asarray([shapely.make_valid(g) for g in geoms], dtype=object))


def category_mesh(
    features: Sequence[Feature], category_id: int, floor: bool = False, progress: bool = False
) -> trimesh.Trimesh:
    """The mesh of one category: all its buildings, or its merged flat surface. Empty when it has no features.

    ``progress`` shows a bar over the buildings (the one category meshed feature by feature).
    """
    cat = category(category_id)
    mine = [f for f in features if f.category == cat.id]
    if not mine:
        return _mesh([], [])
    if cat.kind != "building":
        return flat_mesh(category_surface(mine, cat.id))
    vertices, faces = [], []
    for f in tqdm(mine, desc="buildings", unit="building", leave=False, disable=not progress):
        try:
            m = building_mesh(f.geometry, f.height, f.min_height, floor=floor)
        except ValueError as err:
            raise ValueError(f"building {f.osm_id}: {err}") from None
        vertices.append(m.vertices)
        faces.append(m.faces)
    return _mesh(vertices, faces)


def city_meshes(
    world_or_features: World | Iterable[Feature], floor: bool = False, progress: bool = True
) -> dict[int, trimesh.Trimesh]:
    """One mesh per semantic id that has features, world frame (x east, y north, z up)."""
    features = as_features(world_or_features)
    present = sorted({f.category for f in features})
    meshes: dict[int, trimesh.Trimesh] = {}
    bar = tqdm(present, desc="meshing", unit="category", disable=not progress)
    for cid in bar:
        bar.set_postfix_str(CATEGORIES[cid].name)
        meshes[cid] = category_mesh(features, cid, floor=floor)
    return meshes
