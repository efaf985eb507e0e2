"""The ground floor of names: where the configs live and how output folders are named.

``CONF_DIR`` is the one place that says where ``conf/`` is. The folder names come from small pure
functions (``path_safe``, ``run_name``, ``sweep_name``, ``job_name``, ``dataset_name``, ``file_stem``,
``path_key``, ``report_dir``); importing this module registers them, and ``--help``'s group listing
(``geoloc.help_listing``), as the OmegaConf resolvers that ``conf/`` uses, so every path that composes a
config (apps, report, tests, benchmarks: all import ``CONF_DIR`` from here) resolves it the same way. The one
resolver that reads a dataset, the dataset part of geoloc-train's run folder, is the apps layer's
(``geoloc.apps.runtime``), so this floor imports nothing of geoloc's above it.
"""

from __future__ import annotations

import hashlib
import os
import re
from collections.abc import Callable
from pathlib import Path

from omegaconf import OmegaConf

from geoloc.help_listing import app_groups

# The configs, found through the package: geoloc/_conf is a link to the checkout's conf/ (so a checkout runs
# its own conf/) and a real folder in an installed wheel (pyproject.toml ships conf/ there as package data).
CONF_DIR = (Path(__file__).resolve().parent / "_conf").resolve()
MAX_NAME = 120


def path_safe(text: str | None) -> str:
    """A folder name from an override string: '/' becomes '.', odd characters '_', long names hashed."""
    if not text:
        return "base"
    name = re.sub(r"[^A-Za-z0-9=,._+-]", "_", str(text).replace("/", "."))
    if len(name) > MAX_NAME:
        digest = hashlib.sha1(name.encode()).hexdigest()[:10]
        name = f"{name[: MAX_NAME - 11]}-{digest}"
    return name


def run_name(experiment: str | None, override_dirname: str | None) -> str:
    """``<experiment>/<overrides>``: 'default' without an experiment, 'base' without overrides."""
    return f"{path_safe(experiment) if experiment else 'default'}/{path_safe(override_dirname)}"


def sweep_name(sweep: str | None, experiment: str | None) -> str:
    """A multirun folder is named after its sweep, else its experiment, else 'adhoc'."""
    if sweep:
        return path_safe(sweep)
    return path_safe(experiment) if experiment else "adhoc"


def job_name(num: int | str, experiment: str | None, override_dirname: str | None) -> str:
    """A sweep job folder: ``<num>_<experiment file>[,<overrides>]``, e.g. ``5_pixel_to_point_upsampled,scale=cpu``."""
    parts = [file_stem(experiment)] if experiment else []
    if override_dirname:
        parts.append(path_safe(override_dirname))
    return f"{num}_{','.join(parts) or 'base'}"


def dataset_name(city: str | None, osm_path: str | None, seed: int) -> str:
    """Default dataset folder name: ``<city>-seed<seed>``, the city from the OSM file name when unset."""
    if not city:
        stem = Path(str(osm_path)).name.split(".")[0] if osm_path else "world"
        city = re.sub(r"[^a-z0-9_]", "_", stem.lower())
    return f"{path_safe(city)}-seed{seed}"


def file_stem(path: str | None) -> str:
    """The name of a file without its suffixes, for folder names: ``a/us_2d.npz`` -> ``us_2d``."""
    return path_safe(Path(str(path)).name.split(".")[0]) if path else "none"


def path_key(path: str | None) -> str:
    """A folder name for a checkpoint or dataset path: readable label + hash of the resolved path.

    ``.../model=es/checkpoints/best.ckpt`` -> ``model=es.best-<8 hex>``; ``.../small-city`` -> ``small-city-<8 hex>``.
    """
    if path is None or str(path) in ("", "None", "null"):
        return "none"
    p = Path(str(path)).expanduser()
    stem = p.name.split(".")[0] or "root"
    label = f"{p.parent.parent.name}.{stem}" if p.parent.name == "checkpoints" and p.parent.parent.name else stem
    return f"{path_safe(label)}-{hashlib.sha1(str(p.resolve()).encode()).hexdigest()[:8]}"


def report_dir(sweep_dir: str | None, chosen: str | None, output_root: str) -> str:
    """The report folder: ``report_dir`` when given, else ``<sweep_dir>/report``."""
    if chosen:
        return str(chosen)
    return str(Path(str(sweep_dir)) / "report") if sweep_dir else str(Path(output_root) / "report" / "no_sweep_dir")


def launch_dir() -> str:
    """Where the command was started: Hydra's ``runtime.cwd`` in a job, the working folder before any job.

    A multirun resolves its sweep folder before any job has a HydraConfig, where ``${hydra:runtime.cwd}``
    cannot resolve; Hydra records ``runtime.cwd`` as this same working folder.
    """
    from hydra.core.hydra_config import HydraConfig

    return str(HydraConfig.get().runtime.cwd) if HydraConfig.initialized() else os.getcwd()


def _register(name: str, fn: Callable) -> None:
    if not OmegaConf.has_resolver(name):
        OmegaConf.register_new_resolver(name, fn)


_register("geoloc_path_safe", path_safe)
_register("geoloc_run_name", run_name)
_register("geoloc_sweep_name", sweep_name)
_register("geoloc_job_name", job_name)
_register("geoloc_launch_dir", launch_dir)
_register("geoloc_dataset_name", dataset_name)
_register("geoloc_file_stem", file_stem)
_register("geoloc_path_key", path_key)
_register("geoloc_report_dir", report_dir)
_register("geoloc_help_groups", app_groups)
