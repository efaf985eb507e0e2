"""``build_model``: the one builder of a model from its config (conf/model/<name>.yaml, or a checkpoint's).

Before Hydra's instantiate runs, every ``_target_`` class of the config (the family, its backbones, its
point encoder) has its keys checked against its arguments and its scalar values against their annotations,
so a key it does not take, one a family needs and lacks, or ``model.width=abc`` is one line naming the model
and the key (Hydra alone would end a traceback with "unexpected keyword argument" or an error from torch).
A family's refusal of a value (an InputError) passes on unwrapped. A ``_target_`` that is no family (a
test's stand-in) must build a torch module with the model API, ``MODEL_API``. Model configs that
checkpoints saved before the families existed (one ``geoloc.models.geoloc_model.GeolocModel`` class and a
``fusion`` key) are translated to their family first, so those checkpoints still load.
"""

from __future__ import annotations

import inspect
import types
import typing
from collections.abc import Mapping
from typing import Any

from torch import nn

from geoloc.errors import InputError
from geoloc.models.families import (
    FAMILIES,
    GeolocModel,
    GlobalFusionModel,
    PixelToPointModel,
    PointToPixelModel,
    TwoDModel,
)

MODEL_API = ("embed_panorama", "embed_map", "embedding_dim", "uses_points")
HYDRA_KEYS = frozenset({"_target_", "_partial_", "_recursive_", "_convert_", "_args_"})
# The one class of the models before the families, and the family of each of its ``fusion`` values.
SINGLE_CLASS_TARGET = "geoloc.models.geoloc_model.GeolocModel"
SINGLE_CLASS_FAMILIES = {None: TwoDModel, "concat": GlobalFusionModel, "add": GlobalFusionModel,
                         "point_to_pixel": PointToPixelModel, "pixel_to_point": PixelToPointModel}


def _target(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def accepted_keys(cls: type) -> tuple[list[str], list[str]] | None:
    """(keys, required keys) of ``cls(...)``, following ``**kwargs`` up the base classes; None where the chain
    ends open (in a class outside geoloc, e.g. ``nn.Module``), so its keys cannot be known."""
    keys: list[str] = []
    required: list[str] = []
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        if not klass.__module__.startswith("geoloc."):
            return None
        params = list(inspect.signature(init).parameters.values())[1:]  # without self
        for param in params:
            if param.kind in (param.POSITIONAL_OR_KEYWORD, param.KEYWORD_ONLY) and param.name not in keys:
                keys.append(param.name)
                if param.default is param.empty:
                    required.append(param.name)
        if not any(param.kind is param.VAR_KEYWORD for param in params):
            return keys, required
    return None


# Scalar annotations checked before the build (a YAML value of another type would fail deep inside torch).
SCALARS = {int: (int,), float: (int, float), bool: (bool,), str: (str,)}


def _scalar_check(hint: Any) -> tuple[tuple[type, ...], bool] | None:
    """(types allowed, None allowed) of a scalar annotation (``int``, ``float | None`` ...); None for any other."""
    members = typing.get_args(hint) if typing.get_origin(hint) in (typing.Union, types.UnionType) else (hint,)
    allowed: list[type] = []
    for member in members:
        if member is not type(None) and member not in SCALARS:
            return None
        allowed += SCALARS.get(member, ())
    return tuple(allowed), type(None) in members


def _wrong_scalar(cls: type, node: Mapping[str, Any]) -> tuple[str, Any, str] | None:
    """(key, value, what is allowed) of the first value of ``node`` that its scalar annotation in ``cls``'s
    constructor chain refuses."""
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None or not klass.__module__.startswith("geoloc."):
            continue
        try:
            hints = typing.get_type_hints(init)
        except (NameError, TypeError):  # an annotation that cannot be resolved here: not checked
            continue
        for key, hint in hints.items():
            check = _scalar_check(hint) if key in node and key != "return" else None
            if check is None:
                continue
            allowed, nullable = check
            value = node[key]
            if value is None and nullable:
                continue
            if value is None or not isinstance(value, allowed) or (isinstance(value, bool) and bool not in allowed):
                what = " or ".join(dict.fromkeys(t.__name__ for t in allowed)) + (" or null" if nullable else "")
                return key, value, what
    return None


def _families_taking(key: str) -> list[str]:
    return [family.__name__ for family in FAMILIES if key in (accepted_keys(family) or ([], []))[0]]


def _check_keys(node: Mapping[str, Any], model: str, path: str = "model") -> None:
    """Raise the InputError of the first key that ``node``'s ``_target_``, then each nested one, does not take."""
    from hydra.utils import get_object

    if "_target_" in node:
        try:
            target = get_object(str(node["_target_"]))
        except Exception as err:  # noqa: BLE001 - Hydra raises ImportError or its own errors, the cause inside
            raise InputError(f"{path}._target_={node['_target_']} cannot be imported: {err}") from err
        found = accepted_keys(target) if isinstance(target, type) else None
        if found is not None:
            keys, required = found
            unknown = [k for k in node if k not in keys and k not in HYDRA_KEYS]
            if unknown and path == "model" and issubclass(target, GeolocModel):
                owners = _families_taking(unknown[0])
                if owners:
                    who = f"{', '.join(owners[:-1])} and {owners[-1]} take" if len(owners) > 1 else f"{owners[0]} takes"
                    where = f"{who} it"
                else:
                    where = f"its keys: {', '.join(keys)}"
                raise InputError(f"model={model} ({target.__name__}) takes no key model.{unknown[0]}; {where}")
            if unknown:
                raise InputError(f"model={model}: {path} ({target.__name__}) takes no key {unknown[0]}; "
                                 f"its keys: {', '.join(keys)}")
            missing = [] if node.get("_partial_") else [k for k in required if node.get(k) is None]
            if missing:
                hint = " (choose one: model/point_encoder=<name>)" if missing[0] == "point_encoder" else ""
                raise InputError(f"model={model} ({target.__name__}) needs {path}.{missing[0]}{hint}")
            wrong = _wrong_scalar(target, node)
            if wrong is not None:
                key, value, what = wrong
                shown = "null" if value is None else str(value).lower() if isinstance(value, bool) else repr(value)
                raise InputError(f"model={model}: {path}.{key}={shown} must be {what}")
    for key, value in node.items():
        if isinstance(value, Mapping):
            _check_keys(value, model, f"{path}.{key}")


def from_single_class_config(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """A model config of the single class (before the families) -> its family's config.

    ``fusion`` picks the family (concat / add become ``operator``); the keys the family does not take go:
    the single class refused them unless null, and ignored ``safa_heads`` under ``aggregation: flatten_fc``.
    """
    fusion = cfg.get("fusion")
    if fusion not in SINGLE_CLASS_FAMILIES:
        raise InputError(f"model.fusion must be null or one of {', '.join(map(str, list(SINGLE_CLASS_FAMILIES)[1:]))}, "
                         f"got {fusion!r}")
    family = SINGLE_CLASS_FAMILIES[fusion]
    keys = accepted_keys(family)[0]
    out = {k: v for k, v in cfg.items() if k in keys and not (v is None and k != "tile_extent_m")}
    if family is GlobalFusionModel:
        out["operator"] = fusion
    if family is TwoDModel and out.get("aggregation") == "flatten_fc":
        out.pop("safa_heads", None)
    return {"_target_": _target(family), **out}


def check_model_config(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The plain config of a model config (a DictConfig or mapping) once its classes take every key and scalar
    value of it (InputError otherwise), with nothing built: geoloc's config schema runs it at composition."""
    from omegaconf import DictConfig, OmegaConf

    plain = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
    if "_target_" not in plain:
        raise InputError("the model config has no _target_ (conf/model/<name>.yaml names its family class)")
    if plain["_target_"] == SINGLE_CLASS_TARGET:
        plain = from_single_class_config(plain)
    _check_keys(plain, str(plain.get("name", plain["_target_"])))
    return plain


def build_model(cfg: Mapping[str, Any]) -> nn.Module:
    """The model of a model config (a DictConfig or plain mapping with ``_target_``); see the module docstring."""
    from hydra.errors import InstantiationException
    from hydra.utils import instantiate

    plain = check_model_config(cfg)
    try:
        model = instantiate(plain)
    except InstantiationException as err:
        cause = err.__cause__
        while cause is not None and not isinstance(cause, InputError):
            cause = cause.__cause__
        if cause is not None:
            raise InputError(str(cause)) from err
        raise
    missing = [name for name in MODEL_API if not hasattr(model, name)]
    if missing or not isinstance(model, nn.Module):
        raise InputError(f"model._target_={plain['_target_']} does not build a model with the GeolocModel API "
                         f"(missing: {', '.join(missing) or 'torch.nn.Module'})")
    return model
