"""No colour of the map tile's style encodes a category in the panorama."""

from __future__ import annotations

import numpy as np
import pytest

from geoloc.views import ground as g
from geoloc.views import solids as sk
from geoloc.views.renderer import PanoramaRenderer
from geoloc.world.categories import BY_NAME

tile_style = pytest.importorskip("geoloc.maps.tile_style")

ROAD_NAMES = [n for n in tile_style.PALETTE if "road" in n or n.split("-")[0] in
              ("motorway", "trunk", "primary", "secondary", "tertiary")]
# Each panorama class and the tile colours of the category (or, off the map, the land) it shows.
GROUPS = {
    "building": ["building", "building-outline"],
    "road": ROAD_NAMES,
    "land": ["background"],
    "vegetation": ["vegetation"],
    "forest": ["forest"],
    "trees": ["vegetation", "forest"],
    "water": ["water"],
    "footway": ["footway", "path-halo"],
}


def _groups(classes: dict[str, np.ndarray]) -> np.ndarray:
    kind, material = classes["kind"], classes["material"]
    out = np.full(kind.shape, "", dtype=object)
    out[kind == sk.BUILDING] = "building"
    out[np.isin(material, (g.ASPHALT, g.PAINT_WHITE, g.PAINT_YELLOW))] = "road"
    out[np.isin(material, (g.SIDEWALK, g.KERB, g.BACKGROUND))] = "land"
    out[material == g.GRASS] = "vegetation"
    out[(material == g.FOREST_FLOOR) | (kind == sk.TREELINE)] = "forest"
    out[material == g.WATER] = "water"
    out[material == g.FOOTWAY] = "footway"
    # Trees stand in parks (vegetation) and in woods (forest).
    out[np.isin(kind, (sk.CROWN, sk.TRUNK))] = "trees"
    return out


def test_tile_palette_colours_do_not_encode_categories(street_world):
    pixels: dict[str, list[np.ndarray]] = {name: [] for name in GROUPS}
    for seed in range(3):
        r = PanoramaRenderer(street_world, {"seed": seed})
        for i in range(len(street_world.locations)):
            image = r.render(i).astype(np.float64)
            groups = _groups(r.pixel_classes(i))
            for name in GROUPS:
                pixels[name].append(image[groups == name])
    checked = 0
    for name, palette_names in GROUPS.items():
        colours = np.concatenate(pixels[name])
        if colours.shape[0] < 200:
            continue
        checked += 1
        tile = np.array([tile_style.PALETTE_RGB[n] for n in palette_names], np.float64)
        dist = np.linalg.norm(colours[:, None, :] - tile[None, :, :], axis=2).min(axis=1)
        assert np.mean(dist < 16.0) < 0.02, f"{name}: {np.mean(dist < 16.0):.3f} of its pixels wear a tile colour"
        median = np.median(colours, axis=0)
        assert np.linalg.norm(tile - median, axis=1).min() > 40.0, f"{name}: median colour {median} is a tile colour"
    assert checked == len(GROUPS)


def test_buildings_look_different_from_each_other_whatever_their_category(street_world):
    r = PanoramaRenderer(street_world, {})
    base = r.scene.looks.colour[r.scene.kind == sk.BUILDING]
    # Seven buildings of one category, drawn from their own keys: at least four distinct materials.
    assert len({tuple(np.round(c, 1)) for c in base}) >= 4
    assert BY_NAME["buildings"].id in {f.category for f in street_world.features}
