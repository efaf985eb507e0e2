"""Building heights in metres from OSM tags (Simple 3D Buildings conventions).

For a building or building part, top ``height`` and bottom ``min_height`` (metres above ground):

- ``height`` (or ``building:height``) parsed with its unit: ``12``, ``12.5 m``, ``12 metres``,
  ``40 ft``, ``40'``, ``12'6"`` (feet and inches);
- else ``building:levels`` x ``level_height_m`` (3.0 m, the published data's rule), plus
  ``roof:levels`` x ``level_height_m``;
- else a **seeded default**: ``levels = default_levels_min + (h mod (max - min + 1))`` where ``h`` is
  the first 8 bytes of ``blake2b("{seed}/{osm_id}")``, so every building keeps its default however the
  file is ordered or cut, and a different seed gives a different city skyline;
- ``min_height`` from ``min_height``, else ``building:min_level`` x ``level_height_m``, else 0.

A value that does not parse (``tall``, ``5;7``, ``-3``, ``0``) is not guessed at: the next rule in
the list above is used and a warning names the element and the value. A ``min_height`` at or
above the height is dropped (0) with a warning. Heights above ``MAX_HEIGHT_M`` are not plausible
and count as unparseable.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass

FOOT_M = 0.3048
INCH_M = 0.0254
MAX_HEIGHT_M = 1000.0
MAX_LEVELS = 300.0

_NUMBER = r"(\d+(?:\.\d*)?|\.\d+)"
_METRES = re.compile(rf"^{_NUMBER}\s*(m|metres?|meters?)?$", re.IGNORECASE)
_FEET = re.compile(rf"^{_NUMBER}\s*(ft|feet|foot|'|′)$", re.IGNORECASE)
_FEET_INCHES = re.compile(rf"^{_NUMBER}\s*(?:'|′|ft)\s*{_NUMBER}\s*(?:\"|″|in)$", re.IGNORECASE)


def parse_length_m(text: str | None) -> float | None:
    """A length tag in metres; None when it is missing or not a single non-negative length."""
    if text is None:
        return None
    s = text.strip()
    if m := _METRES.match(s):
        value = float(m.group(1))
    elif m := _FEET.match(s):
        value = float(m.group(1)) * FOOT_M
    elif m := _FEET_INCHES.match(s):
        value = float(m.group(1)) * FOOT_M + float(m.group(2)) * INCH_M
    else:
        return None
    return value if value <= MAX_HEIGHT_M else None


def parse_levels(text: str | None) -> float | None:
    """A level count (``4``, ``2.5``); None when missing or not a single non-negative number."""
    if text is None:
        return None
    s = text.strip()
    if not re.fullmatch(_NUMBER, s):
        return None
    value = float(s)
    return value if value <= MAX_LEVELS else None


def default_levels(seed: int, osm_id: str, levels_min: int, levels_max: int) -> int:
    """The seeded level count of a building without height tags (see the module docstring)."""
    digest = hashlib.blake2b(f"{seed}/{osm_id}".encode(), digest_size=8).digest()
    return levels_min + int.from_bytes(digest, "little") % (levels_max - levels_min + 1)


@dataclass(frozen=True)
class HeightRules:
    """The knobs of the height rules: metres per level and the seeded default's level range."""

    seed: int = 0
    level_height_m: float = 3.0
    default_levels_min: int = 1
    default_levels_max: int = 4


@dataclass(frozen=True)
class Heights:
    """Top and bottom of a building (part) in metres, and where the top came from."""

    height: float
    min_height: float
    source: str  # "height", "levels" or "default"


def building_heights(tags: Mapping[str, str], osm_id: str, rules: HeightRules, warn: Callable[[str], None]) -> Heights:
    """Heights of one building or building part; ``warn`` receives a message per bad value."""
    lh = rules.level_height_m
    height: float | None = None
    source = "default"
    for key in ("height", "building:height"):
        raw = tags.get(key)
        if raw is None:
            continue
        value = parse_length_m(raw)
        if value is None or value <= 0.0:
            warn(f"{osm_id}: {key}={raw!r} is not a positive length; using the next height rule")
            continue
        height, source = value, "height"
        break
    if height is None and "building:levels" in tags:
        raw = tags["building:levels"]
        levels = parse_levels(raw)
        roof_raw = tags.get("roof:levels")
        roof = parse_levels(roof_raw) if roof_raw is not None else 0.0
        if roof is None:
            warn(f"{osm_id}: roof:levels={roof_raw!r} is not a level count; counted as 0")
            roof = 0.0
        if levels is None or levels + roof <= 0.0:
            warn(f"{osm_id}: building:levels={raw!r} is not a positive level count; using the seeded default")
        else:
            height, source = (levels + roof) * lh, "levels"

    min_height: float | None = None
    if "min_height" in tags:
        raw = tags["min_height"]
        min_height = parse_length_m(raw)
        if min_height is None:
            warn(f"{osm_id}: min_height={raw!r} is not a length; using building:min_level or 0")
    if min_height is None and "building:min_level" in tags:
        raw = tags["building:min_level"]
        levels = parse_levels(raw)
        if levels is None:
            warn(f"{osm_id}: building:min_level={raw!r} is not a level count; min_height 0")
        else:
            min_height = levels * lh
    min_height = min_height or 0.0

    if height is None:
        levels = default_levels(rules.seed, osm_id, rules.default_levels_min, rules.default_levels_max)
        height = levels * lh
        if height <= min_height:
            height = min_height + lh
    if min_height >= height:
        warn(f"{osm_id}: min_height {min_height:g} m is not below its height {height:g} m; min_height set to 0")
        min_height = 0.0
    return Heights(float(height), float(min_height), source)
