"""Typed configs: a structured-config schema (dataclasses) per app root and group, held by Hydra's ConfigStore.

``geoloc.config_schema.roots`` has one root schema per app (``conf/<app>.yaml``: train, eval, prepare, routes,
localize, summary, export, demo, report); the sections are in ``training`` (trainer, optimizer, scheduler,
loss, finetune, paths, extras), ``data`` and ``evaluation``. Importing this package stores each root as
``schema/<app>`` in the ConfigStore. ``check`` is the validation layer that holds a composed config against
its schema (keys, types, ranges, choices) and ``SchemaCheck`` the Hydra callback that runs it before Hydra
creates a run folder, so a bad value fails at once with one line and writes nothing.
"""

from __future__ import annotations

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from geoloc.config_schema.roots import ROOTS

GROUP = "schema"

for _app, _schema in ROOTS.items():
    ConfigStore.instance().store(group=GROUP, name=_app, node=_schema)


def schema_for(config_name: str | None) -> type | None:
    """The root schema of ``conf/<config_name>.yaml`` from the ConfigStore (None for a config without one)."""
    if not config_name:
        return None
    try:
        stored = ConfigStore.instance().load(f"{GROUP}/{config_name}.yaml")
    except Exception:  # noqa: BLE001 - ConfigStore raises its own ConfigLoadError for an unknown name
        return None
    return OmegaConf.get_type(stored.node)


def check_app_config(cfg: DictConfig, config_name: str, skip: tuple[str, ...] = ()) -> None:
    """Raise the one-line InputError of the first key of ``cfg`` that ``conf/<config_name>.yaml``'s schema refuses."""
    from geoloc.config_schema.check import check_config

    schema = schema_for(config_name)
    if schema is not None:
        check_config(cfg, schema, skip)
