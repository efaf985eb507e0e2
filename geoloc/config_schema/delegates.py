"""The sections a stage owns a checked config of, checked at composition by that stage's own code.

The model's keys and scalar types come from its classes' signatures (``geoloc.models.build``), the world's from
``geoloc.world.config`` and the views' from ``geoloc.views.config``: one owner each, not repeated in a schema.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def check_model(section: Mapping[str, Any]) -> None:
    from geoloc.models.build import check_model_config

    check_model_config(section)


def check_world(section: Mapping[str, Any]) -> None:
    from geoloc.world.config import synthetic_city_config, world_config

    world_config(section)
    if section.get("kind") == "synthetic":
        synthetic_city_config(section)


def check_views(section: Mapping[str, Any]) -> None:
    from geoloc.views.config import ViewsConfig

    ViewsConfig.from_cfg(section)
