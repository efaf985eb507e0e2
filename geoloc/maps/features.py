"""The features the map side draws and meshes: a World's, or any sequence of them, checked once.

A feature's geometry must suit its category's kind (``geoloc.world.categories``): buildings and
areas are polygonal, lines (roads, paths, railways, coastlines) are lineal. The World's reader
guarantees this; a feature that breaks it is reported by its OSM id rather than drawn wrongly.
"""

from __future__ import annotations

from collections.abc import Iterable

from shapely.geometry.base import BaseGeometry

from geoloc.world.categories import category
from geoloc.world.world import Feature, World

POLYGONAL = ("Polygon", "MultiPolygon")
LINEAL = ("LineString", "MultiLineString", "LinearRing")


def geometry_fits(kind: str, geometry: BaseGeometry) -> bool:
    """Whether ``geometry`` is of the type the category ``kind`` (building, area, line) needs."""
    return geometry.geom_type in (LINEAL if kind == "line" else POLYGONAL)


def as_features(world_or_features: World | Iterable[Feature]) -> list[Feature]:
    """The non-empty features of a World (or of a sequence of Features), checked.

    Raises ValueError naming the feature when a category id is unknown or a geometry does not fit
    its category's kind (e.g. a road given as a polygon).
    """
    source = world_or_features.features if isinstance(world_or_features, World) else world_or_features
    features = []
    for f in source:
        try:
            cat = category(f.category)
        except KeyError as err:
            raise ValueError(f"feature {f.osm_id}: {err.args[0]}") from None
        if f.geometry is None or f.geometry.is_empty:
            continue
        if not geometry_fits(cat.kind, f.geometry):
            want = "a (Multi)LineString" if cat.kind == "line" else "a (Multi)Polygon"
            raise ValueError(f"feature {f.osm_id} ({cat.name}) has a {f.geometry.geom_type}; {cat.kind}s need {want}")
        features.append(f)
    return features
