"""OSM file -> World: the one entry point of the world stage.

``load_world(osm_path, cfg)`` reads any ``.osm``, ``.osm.bz2``, ``.osm.gz`` or ``.osm.pbf`` (a real
extract or one the synthetic city generator wrote) with ``osm_reader``, places the locations and
links with ``street_graph``, lays out the areas with ``areas`` and draws each test area's routes
with ``routes``. ``cfg`` is the ``world`` config node (``conf/world/*.yaml``), a mapping, or a
``WorldConfig``.

An extract without drivable roads has no locations and is an ``InputError``; one without buildings
gives a flat world, with a warning.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from geoloc.errors import InputError
from geoloc.world.areas import layout_areas
from geoloc.world.categories import BUILDINGS, CATEGORIES
from geoloc.world.config import WorldConfig, world_config
from geoloc.world.osm_reader import read_osm
from geoloc.world.routes import area_routes
from geoloc.world.street_graph import build_street_graph
from geoloc.world.world import World

_CITY = re.compile(r"^[a-z0-9_]+$")


def city_name(osm_path: Path) -> str:
    """A city name for the published layout from a file name: ``Helsinki.osm.pbf`` -> ``helsinki``."""
    stem = Path(osm_path).name.split(".")[0].lower()
    return re.sub(r"[^a-z0-9_]+", "_", stem).strip("_") or "city"


def load_world(osm_path: Path, cfg: Mapping[str, Any] | DictConfig | WorldConfig | None = None) -> World:
    """Read ``osm_path`` and build its World (features, locations and links, areas, routes)."""
    wc = cfg if isinstance(cfg, WorldConfig) else world_config(cfg)
    osm_path = Path(osm_path)
    city = wc.city or city_name(osm_path)
    if not _CITY.match(city):
        raise InputError(f"world.city={city!r}: use lower-case letters, digits and '_' (it names dataset folders)")
    extract = read_osm(osm_path, wc.height_rules)
    log = extract.warnings
    drivable = ", ".join(c.name for c in CATEGORIES if c.drivable)
    if not extract.roads:
        raise InputError(f"{osm_path}: no drivable roads ({drivable}), so no locations can be placed")
    if not any(f.category == BUILDINGS for f in extract.features):
        log.add("no_buildings", "the extract has no buildings; its 2.5D map is flat")
    graph = build_street_graph(extract.roads, wc.location_spacing_m, city, extract.projection, extract.bounds_lonlat)
    if graph.dropped_outside:
        log.add("outside", f"{graph.dropped_outside} locations on roads running past the file's bounds were dropped")
    locations = graph.locations
    if len(locations) == 0:
        raise InputError(f"{osm_path}: the drivable roads lie outside the file's bounds; no locations")
    locations.validate()
    areas = layout_areas(locations.xy, extract.districts, wc, log)
    for area in areas:
        if area.split == "test":
            area.routes = area_routes(
                locations, area.indices, wc.routes_per_area, wc.route_length, wc.seed, area.name,
                warn=lambda message: log.add("routes", message),
            )
    return World(
        city=city,
        source=osm_path,
        projection=extract.projection,
        features=extract.features,
        locations=locations,
        areas=areas,
        warnings=log.messages(),
    )
