"""The validation layer: an app's composed config against its schema, as one ``InputError`` line.

OmegaConf checks the types of a structured config but not ranges, and runs no ``__post_init__`` on merge, so
this layer (hand-written: neither Hydra nor OmegaConf has one) does what the schema's metadata asks, in order:

1. unknown keys (a section with a ``_target_`` also takes its target's own arguments, ``OPEN_TO_TARGET``);
2. types: the config merged into the schema by OmegaConf, interpolated values resolved and checked too;
3. the ``Rule`` of each field (bounds, choices, required);
4. the sections a stage owns (``DELEGATES``: model, world, views), by that stage's own checker.

Every refusal reads ``<key>=<value>: <what is allowed>``. The composed config itself is not changed: the
merged copy is only read. ``SchemaCheck`` runs it as a Hydra callback before Hydra creates the run folder.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import sys
import traceback
import types
import typing
from collections.abc import Collection, Mapping
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, open_dict
from omegaconf.errors import (
    InterpolationResolutionError,
    InterpolationValidationError,
    MissingMandatoryValue,
    OmegaConfBaseException,
    ValidationError,
)

from geoloc.config_schema.fields import Rule, rule_of
from geoloc.errors import InputError


def shown(value: Any) -> str:
    """A value as it is typed on the command line: null, true, [1, 2], abc."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list | tuple):
        return "[" + ", ".join(shown(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k}: {shown(v)}" for k, v in value.items()) + "}"
    return str(value)


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _schema_of(hint: Any) -> type | None:
    """The dataclass a field's annotation names (through ``Optional``), else None."""
    for candidate in (hint, *typing.get_args(hint)):
        if dataclasses.is_dataclass(candidate):
            return candidate
    return None


_NAMES = {int: "an integer", float: "a number", bool: "true or false", str: "a string"}


def describe_type(hint: Any) -> str:
    """``an integer``, ``a number or null``, ``a list of integers``, ``a mapping``."""
    args = typing.get_args(hint)
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        text = " or ".join(describe_type(a) for a in inner)
        return f"{text} or null" if type(None) in args else text
    if origin is list:
        item = describe_type(args[0]) if args else "values"
        return f"a list of {item.removeprefix('an ').removeprefix('a ')}s" if args and args[0] in _NAMES else "a list"
    if origin is dict or hint is dict or dataclasses.is_dataclass(hint):
        return "a mapping"
    return _NAMES.get(hint, "a value")


def _field(cls: type, path: list[str]) -> tuple[type | None, dataclasses.Field | None, Any]:
    """(owning dataclass, field, annotation) of a dotted key below ``cls`` (list indices dropped)."""
    owner: type | None = cls
    cls_at: type | None = None
    found: dataclasses.Field | None = None
    hint: Any = None
    for name in path:
        if owner is None:
            return None, None, None
        fields = {f.name: f for f in dataclasses.fields(owner)}
        if name not in fields:
            return None, None, None
        found, hint = fields[name], _hints(owner)[name]
        cls_at, owner = owner, _schema_of(hint)
    return cls_at if found else None, found, hint


def allowed(cls: type, key: str) -> str:
    """What the schema ``cls`` allows at ``key``: its type, then its rule."""
    _, found, hint = _field(cls, _split(key))
    if found is None:
        return "a known key"
    rule = rule_of(found)
    if rule is not None and (rule.choices or hint is Any):
        return rule.describe()
    text = describe_type(hint)
    if rule is not None and (rule.ge, rule.gt, rule.le, rule.lt) != (None,) * 4:
        text = f"{text.removesuffix(' or null')} {rule.describe()}"
    elif rule is not None and rule.note:
        text = f"{text} ({rule.note})"
    return text


def _split(key: str) -> list[str]:
    return [part.split("[")[0] for part in str(key).split(".") if part.split("[")[0]]


def _target_takes(target: Any, key: str) -> bool:
    """Whether the ``_target_`` callable takes ``key`` (True where it takes ``**kwargs`` or cannot be read)."""
    from hydra.utils import get_object

    try:
        params = inspect.signature(get_object(str(target))).parameters
    except Exception:  # noqa: BLE001 - a target that does not import fails where it is built, with its own message
        return True
    return key in params or any(p.kind is p.VAR_KEYWORD for p in params.values())


def _unknown_keys(cls: type, values: Any, path: str) -> None:
    """Raise for the first key of ``values`` that ``cls`` does not name (nor its target takes)."""
    if not isinstance(values, Mapping):
        return
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = _hints(cls)
    open_to = getattr(cls, "OPEN_TO_TARGET", False)
    for key, value in values.items():
        where = f"{path}{key}"
        if key not in fields:
            target = values.get("_target_")
            if open_to and target and _target_takes(target, key):
                continue
            names = ", ".join(k for k in fields if not k.startswith("_"))
            more = f" or an argument of {target}" if open_to and target else ""
            raise InputError(f"{where}={shown(value)}: unknown key; {path.rstrip('.') or 'the config'} takes "
                             f"{names}{more}")
        inner = _schema_of(hints[key])
        if inner is not None and isinstance(value, Mapping):
            _unknown_keys(inner, value, f"{where}.")


def _without_target_extras(cls: type, values: Any) -> Any:
    """``values`` without the keys an open section's target takes beyond the schema (they are its target's to
    check), so that OmegaConf's merge sees only the schema's keys."""
    if not isinstance(values, Mapping):
        return values
    fields = {f.name for f in dataclasses.fields(cls)}
    hints = _hints(cls)
    out = {}
    for key, value in values.items():
        if key not in fields:
            continue
        inner = _schema_of(hints[key])
        out[key] = _without_target_extras(inner, value) if inner is not None else value
    return out


def _merged(cls: type, values: dict[str, Any]) -> DictConfig:
    try:
        return OmegaConf.merge(OmegaConf.structured(cls), _without_target_extras(cls, values))
    except ValidationError as e:
        key = str(e.full_key or "")
        value = e.value if key else None
        if not key:  # a section given as a scalar: OmegaConf names no key, the message names the class
            bad = next((k for k, v in values.items() if _schema_of(_hints(cls).get(k)) and not isinstance(v, Mapping)
                        and v is not None), "config")
            raise InputError(f"{bad}={shown(values.get(bad))}: must be a mapping (of {bad}'s keys)") from None
        raise InputError(f"{key}={shown(value)}: must be {allowed(cls, key)}") from None


def _leaves(cls: type, prefix: str = "") -> list[tuple[str, dataclasses.Field]]:
    out = []
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        inner = _schema_of(hints[f.name])
        out += _leaves(inner, f"{prefix}{f.name}.") if inner is not None else [(f"{prefix}{f.name}", f)]
    return out


def _under(key: str, keys: Collection[str]) -> bool:
    return any(key == k or key.startswith(f"{k}.") or k.startswith(f"{key}.") for k in keys)


def _check_rules(cls: type, merged: DictConfig, skip: Collection[str], given: Mapping[str, Any]) -> None:
    for key, f in _leaves(cls):
        if _under(key, skip):
            continue
        try:
            value = OmegaConf.select(merged, key, throw_on_missing=True)
        except InterpolationValidationError as e:
            raise InputError(f"{key}={shown(e.value)}: must be {allowed(cls, key)}") from None
        except (InterpolationResolutionError, MissingMandatoryValue):
            continue  # resolved only in the job (${hydra:runtime.output_dir}) or given there (???): not checkable yet
        rule = rule_of(f)
        if rule is None:
            continue
        value = OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value
        _apply(rule, key, value, cls, given.get(key, value))


def _given(values: Any, prefix: str = "") -> dict[str, Any]:
    """The leaves of the config as written (before the schema converts ``0`` to ``0.0``), for the messages."""
    out: dict[str, Any] = {}
    for key, value in (values.items() if isinstance(values, Mapping) else ()):
        if isinstance(value, Mapping):
            out.update(_given(value, f"{prefix}{key}."))
        if not (isinstance(value, str) and "${" in value):
            out[f"{prefix}{key}"] = value
    return out


def _apply(rule: Rule, key: str, value: Any, cls: type, written: Any) -> None:
    if value is None and not rule.null:
        raise InputError(f"{key} is required: {rule.note}" if rule.note and not rule.choices and rule.ge is None
                         and rule.gt is None else f"{key}=null: must be {allowed(cls, key)}")
    items = value if rule.each and isinstance(value, list | tuple) else [value]
    element = dataclasses.replace(rule, null=rule.null or not rule.each)
    for item in items:
        if (item is not None or not rule.null) and not element.accepts(item):
            raise InputError(f"{key}={shown(written)}: must be {allowed(cls, key)}")


def _delegate(cls: type, cfg: DictConfig, skip: Collection[str]) -> None:
    for key, where in getattr(cls, "DELEGATES", {}).items():
        if key not in cfg or cfg[key] is None or _under(key, skip):
            continue
        module, _, name = where.partition(":")
        checker = getattr(importlib.import_module(module), name)
        try:
            section = OmegaConf.to_container(cfg[key], resolve=True)
        except (InterpolationResolutionError, MissingMandatoryValue):
            continue
        except ValidationError as e:
            raise InputError(f"{key}.{e.full_key}={shown(e.value)}: cannot be read ({e.msg})") from None
        checker(section)


def check_config(cfg: DictConfig, schema: type, skip: Collection[str] = ()) -> None:
    """Raise the InputError of the first key of ``cfg`` (its ``hydra`` node left out) that ``schema`` refuses;
    keys in or under ``skip`` (a multirun's swept keys, set per job) are not checked for their values."""
    values = OmegaConf.to_container(cfg, resolve=False)
    values.pop("hydra", None)
    _unknown_keys(schema, values, "")
    merged = _merged(schema, values)
    # the merged copy resolves its interpolations against the app's own config
    if "hydra" in cfg:
        with open_dict(merged):
            merged.hydra = cfg.hydra
    _check_rules(schema, merged, skip, _given(values))
    _delegate(schema, cfg, skip)


def swept_keys(cfg: DictConfig) -> set[str]:
    """The keys a multirun sets per job: its sweep overrides and its sweeper's params (``experiment`` rows too)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    keys: set[str] = set()
    task = [str(o) for o in OmegaConf.select(cfg, "hydra.overrides.task", default=[]) or []]
    for override in OverridesParser.create().parse_overrides(task):
        if override.is_sweep_override():
            keys.add(override.key_or_group)
    params = OmegaConf.select(cfg, "hydra.sweeper.params", default=None)
    keys.update(str(k) for k in (params or {}))
    return keys


class SchemaCheck(Callback):
    """Hydra callback (conf/hydra/default.yaml): the app's config against ``schema/<config name>`` before the run
    folder exists (a single run) or before the sweep starts (a multirun, its swept keys left to each job).

    Hydra turns an exception of a callback into a warning and runs on, so a refusal is printed here, as the
    apps print bad input (``geoloc-<app>: error: <line>``, its traceback only under ``HYDRA_FULL_ERROR=1``), and
    ends the process with status 2 (``SystemExit`` is not an ``Exception``: it passes through Hydra)."""

    def on_run_start(self, config: DictConfig, config_name: str | None = None, **kwargs: Any) -> None:
        _check_app(config, config_name, ())

    def on_multirun_start(self, config: DictConfig, config_name: str | None = None, **kwargs: Any) -> None:
        _check_app(config, config_name, swept_keys(config))


def _check_app(config: DictConfig, config_name: str | None, skip: Collection[str]) -> None:
    from hydra.core.hydra_config import HydraConfig

    from geoloc.config_schema import schema_for

    schema = schema_for(config_name)
    if schema is None:
        return
    HydraConfig.instance().set_config(config)  # what run_job does next: ${hydra:...} resolves in the check too
    try:
        try:
            check_config(config, schema, skip)
        except OmegaConfBaseException as e:  # anything OmegaConf says about a key is the user's to fix
            raise InputError(f"{e.full_key or 'config'}: {str(e.msg or e).splitlines()[0]}") from None
    except InputError as error:
        from geoloc.apps.runtime import user_wants_traceback

        if user_wants_traceback():
            traceback.print_exc()
        print(f"geoloc-{config_name}: error: {error}", file=sys.stderr)
        raise SystemExit(2) from None
