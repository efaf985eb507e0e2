"""The OSM tag table: every rule, the precedence between rules, ignored elements, one-way directions."""

from __future__ import annotations

import pytest

from geoloc.world.categories import BY_NAME, CATEGORIES
from geoloc.world.tag_rules import (
    HIGHWAY_CLASSES,
    LINE_RULES,
    POLYGON_RULES,
    classify,
    oneway_direction,
    unknown_highway,
)


def _name(tags: dict, closed: bool) -> tuple[str, str] | None:
    m = classify(tags, closed)
    return None if m is None else (CATEGORIES[m.category].name, m.shape)


@pytest.mark.parametrize("rule", POLYGON_RULES, ids=lambda r: f"{r.key}={'|'.join(sorted(r.values or ['*']))}")
def test_every_polygon_rule_gives_its_category_on_a_closed_way(rule):
    for value in sorted(rule.values or {"yes"}):
        tags = {rule.key: value, **dict(rule.requires)}
        assert _name(tags, closed=True) == (rule.category, "polygon")
        # on an unclosed way a polygon rule never applies
        got = _name(tags, closed=False)
        assert got is None or got[1] == "line"


@pytest.mark.parametrize("rule", LINE_RULES, ids=lambda r: f"{r.key}={'|'.join(sorted(r.values or ['*']))}")
def test_every_line_rule_gives_its_category_on_open_and_closed_ways(rule):
    for value in sorted(rule.values):
        assert _name({rule.key: value}, closed=False) == (rule.category, "line")
        assert _name({rule.key: value}, closed=True) == (rule.category, "line")


@pytest.mark.parametrize(
    ("tags", "closed", "expected"),
    [
        ({"building": "yes"}, True, ("buildings", "polygon")),
        ({"building": "apartments", "amenity": "parking"}, True, ("buildings", "polygon")),
        ({"building:part": "yes"}, True, ("buildings", "polygon")),
        ({"building": "no", "amenity": "parking"}, True, ("areas_service", "polygon")),
        ({"highway": "pedestrian", "area": "yes"}, True, ("areas_pedestrian", "polygon")),
        ({"highway": "pedestrian"}, True, ("roads_pedestrian", "line")),  # a closed loop of street
        ({"highway": "pedestrian"}, False, ("roads_pedestrian", "line")),
        ({"highway": "footway", "area": "yes"}, True, ("areas_footway", "polygon")),
        ({"highway": "service", "area": "yes"}, True, ("areas_service", "polygon")),
        ({"highway": "residential"}, True, ("roads_residential", "line")),  # a ring road stays a line
        ({"amenity": "parking"}, True, ("areas_service", "polygon")),
        ({"amenity": "parking", "parking": "underground"}, True, None),
        ({"landuse": "railway"}, True, ("areas_railways", "polygon")),
        ({"natural": "water"}, True, ("water", "polygon")),
        ({"waterway": "riverbank"}, True, ("water", "polygon")),
        ({"leisure": "park", "natural": "water"}, True, ("water", "polygon")),  # water before vegetation
        ({"natural": "coastline"}, False, ("coastlines", "line")),
        ({"natural": "coastline"}, True, ("coastlines", "line")),  # an island's coastline is still a line
        ({"landuse": "forest"}, True, ("forest", "polygon")),
        ({"natural": "wood"}, True, ("forest", "polygon")),
        ({"leisure": "park"}, True, ("vegetation", "polygon")),
        ({"landuse": "grass"}, True, ("vegetation", "polygon")),
        ({"natural": "scrub"}, True, ("vegetation", "polygon")),
        ({"landuse": "grass", "area": "no"}, True, None),
        ({"landuse": "grass"}, False, None),  # polygon tags on an open way
        ({"railway": "rail"}, False, ("railways", "line")),
        ({"railway": "abandoned"}, False, None),
        ({"railway": "rail", "tunnel": "yes"}, False, None),
        ({"highway": "primary", "tunnel": "yes"}, False, None),
        ({"highway": "primary", "tunnel": "building_passage"}, False, ("roads_primary", "line")),
        ({"highway": "primary", "bridge": "yes"}, False, ("roads_primary", "line")),
        ({"highway": "motorway_link"}, False, ("roads_motorway", "line")),
        ({"highway": "living_street"}, False, ("roads_residential", "line")),
        ({"highway": "road"}, False, ("roads_other", "line")),
        ({"highway": "steps"}, False, ("paths_steps", "line")),
        ({"highway": "bridleway"}, False, ("paths_bridleway", "line")),
        ({"highway": "track"}, False, ("roads_track", "line")),
        ({"highway": "construction"}, False, None),
        ({"highway": "proposed"}, False, None),
        ({"geoloc:district": "test_grid", "landuse": "grass"}, True, None),  # district outlines are not features
        ({"name": "nothing"}, True, None),
    ],
)
def test_known_answers(tags, closed, expected):
    assert _name(tags, closed) == expected


def test_every_highway_class_maps_to_a_road_or_path():
    for value, name in HIGHWAY_CLASSES.items():
        assert name.startswith(("roads_", "paths_")), value
    drivable = {c.name for c in CATEGORIES if c.drivable}
    assert {
        HIGHWAY_CLASSES[v]
        for v in ("motorway", "trunk", "primary", "secondary", "tertiary", "unclassified", "residential", "road")
    } <= drivable
    for value in ("service", "pedestrian", "footway", "cycleway", "steps", "track", "bridleway"):
        assert HIGHWAY_CLASSES[value] not in drivable


def test_every_category_has_a_rule():
    ruled = {r.category for r in POLYGON_RULES + LINE_RULES}
    assert ruled == set(BY_NAME)


def test_unknown_highway_values_are_reported_ignored_ones_not():
    assert unknown_highway({"highway": "spaceway"}) == "spaceway"
    assert unknown_highway({"highway": "proposed"}) is None
    assert unknown_highway({"highway": "primary"}) is None
    assert unknown_highway({"building": "yes"}) is None


@pytest.mark.parametrize(
    ("tags", "direction"),
    [
        ({"highway": "residential"}, 0),
        ({"highway": "residential", "oneway": "yes"}, 1),
        ({"highway": "residential", "oneway": "1"}, 1),
        ({"highway": "residential", "oneway": "-1"}, -1),
        ({"highway": "residential", "oneway": "reverse"}, -1),
        ({"highway": "motorway"}, 1),
        ({"highway": "motorway", "oneway": "no"}, 0),
        ({"highway": "primary", "junction": "roundabout"}, 1),
    ],
)
def test_oneway_direction(tags, direction):
    assert oneway_direction(tags) == direction
