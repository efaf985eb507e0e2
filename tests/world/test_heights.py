"""Building heights from tags: units, levels, parts, the seeded default, and bad values."""

from __future__ import annotations

import hashlib

import pytest

from geoloc.world.heights import HeightRules, building_heights, default_levels, parse_length_m, parse_levels


@pytest.mark.parametrize(
    ("text", "metres"),
    [
        ("12", 12.0),
        ("12.5", 12.5),
        ("12.5 m", 12.5),
        ("12.5m", 12.5),
        ("7 metres", 7.0),
        ("40 ft", 40 * 0.3048),
        ("40ft", 40 * 0.3048),
        ("40'", 40 * 0.3048),
        ("12'6\"", 12 * 0.3048 + 6 * 0.0254),
        ("12' 6\"", 12 * 0.3048 + 6 * 0.0254),
        (" 3 ", 3.0),
        ("0", 0.0),
    ],
)
def test_lengths_with_units(text, metres):
    assert parse_length_m(text) == pytest.approx(metres, abs=1e-12)


@pytest.mark.parametrize("text", ["tall", "5;7", "-3", "", "12,5", "12 furlongs", "1e3", "5000"])
def test_unparseable_lengths(text):
    assert parse_length_m(text) is None


def test_levels():
    assert parse_levels("4") == 4.0
    assert parse_levels("2.5") == 2.5
    assert parse_levels("four") is None
    assert parse_levels("-1") is None
    assert parse_levels("3;4") is None


def _heights(tags, rules=None, osm_id="way/7"):
    rules = rules or HeightRules()
    warnings: list[str] = []
    return building_heights(tags, osm_id, rules, warnings.append), warnings


def test_height_tag_wins_over_levels():
    h, w = _heights({"building": "yes", "height": "31.5 m", "building:levels": "4"})
    assert (h.height, h.min_height, h.source, w) == (31.5, 0.0, "height", [])


def test_levels_times_three_plus_roof_levels():
    h, w = _heights({"building": "yes", "building:levels": "4", "roof:levels": "1"})
    assert (h.height, h.source, w) == (15.0, "levels", [])
    h, _ = _heights({"building": "yes", "building:levels": "4"}, HeightRules(level_height_m=3.5))
    assert h.height == 14.0


def test_parts_take_min_height_or_min_level():
    h, w = _heights({"building:part": "yes", "height": "60", "min_height": "12"})
    assert (h.height, h.min_height, w) == (60.0, 12.0, [])
    h, w = _heights({"building:part": "yes", "building:levels": "20", "building:min_level": "5"})
    assert (h.height, h.min_height, w) == (60.0, 15.0, [])


def test_the_seeded_default_follows_the_documented_formula():
    rules = HeightRules(seed=11, default_levels_min=2, default_levels_max=6)
    h, w = _heights({"building": "yes"}, rules, "way/123")
    digest = hashlib.blake2b(b"11/way/123", digest_size=8).digest()
    levels = 2 + int.from_bytes(digest, "little") % 5
    assert (h.height, h.source, w) == (3.0 * levels, "default", [])
    assert default_levels(11, "way/123", 2, 6) == levels
    # seeded by (seed, element): another seed or element draws again, the same one never changes
    drawn = {default_levels(s, f"way/{i}", 1, 4) for s in range(3) for i in range(50)}
    assert drawn == {1, 2, 3, 4}
    assert _heights({"building": "yes"}, rules, "way/123")[0] == h


@pytest.mark.parametrize("bad", ["tall", "5;7", "-3", "0"])
def test_bad_heights_fall_back_to_levels_with_a_warning_naming_the_element(bad):
    h, w = _heights({"building": "yes", "height": bad, "building:levels": "3"}, osm_id="way/42")
    assert (h.height, h.source) == (9.0, "levels")
    assert len(w) == 1 and "way/42" in w[0] and repr(bad) in w[0]


def test_bad_heights_without_levels_take_the_seeded_default():
    rules = HeightRules(seed=5)
    h, w = _heights({"building": "yes", "height": "tall"}, rules, "way/9")
    assert h.source == "default" and h.height == 3.0 * default_levels(5, "way/9", 1, 4)
    assert "way/9" in w[0] and "'tall'" in w[0]


def test_bad_levels_and_min_heights_are_warned_about():
    h, w = _heights({"building": "yes", "building:levels": "many"}, osm_id="way/3")
    assert h.source == "default" and any("building:levels='many'" in m for m in w)
    h, w = _heights({"building:part": "yes", "height": "10", "min_height": "10"}, osm_id="way/4")
    assert (h.height, h.min_height) == (10.0, 0.0) and "way/4" in w[0]
    h, w = _heights({"building:part": "yes", "height": "10", "min_height": "low"}, osm_id="way/5")
    assert (h.height, h.min_height) == (10.0, 0.0) and "min_height='low'" in w[0]
