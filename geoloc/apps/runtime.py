"""What every geoloc Hydra app shares: config location, output-folder naming, the task wrapper.

Importing this module registers the OmegaConf resolvers that ``conf/hydra/default.yaml`` uses to
name output folders from the experiment and the overrides.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import re
import sys
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from geoloc.errors import InputError

# conf/ sits beside the package in the repository (geoloc is installed editable).
CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
MAX_NAME = 120

log = logging.getLogger("geoloc")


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


def task_wrapper(app: str) -> Callable[[Callable[[DictConfig], Any]], Callable[[DictConfig], Any]]:
    """Run an app's task so that failures are reported well and loggers are closed.

    Bad input (``InputError``) is the user's to fix: it is printed as ``<app>: error: <message>``
    without a traceback and the process exits with status 2 -- except in a multirun job, where it is
    logged into the job's log and re-raised, so that Hydra records that job as failed and runs the
    others (an exit would end the whole sweep). Any other failure is a bug: it is logged with its
    traceback and re-raised, so in a multirun Hydra records the failed job and the others go on.
    The output folder is always printed so the user can find what the job wrote.
    """

    def decorate(task: Callable[[DictConfig], Any]) -> Callable[[DictConfig], Any]:
        @functools.wraps(task)
        def wrapped(cfg: DictConfig) -> Any:
            try:
                return task(cfg)
            except InputError as e:
                print(f"{app}: error: {e}", file=sys.stderr)
                if _in_multirun():
                    log.error("%s: error: %s", app, e)
                    raise
                sys.exit(2)
            except Exception:
                log.error("%s failed:\n%s", app, traceback.format_exc())
                raise
            finally:
                output_dir = OmegaConf.select(cfg, "paths.output_dir", default=None)
                if output_dir:
                    log.info("output folder: %s", output_dir)
                _close_wandb()

        return wrapped

    return decorate


def _in_multirun() -> bool:
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def instantiate_group(group: DictConfig | None, what: str) -> list[Any]:
    """Every ``_target_`` entry of a callbacks / logger group; an entry without one is an error."""
    objects: list[Any] = []
    if not group:
        return objects
    for key, conf in group.items():
        if conf is None:
            continue
        if not isinstance(conf, DictConfig) or "_target_" not in conf:
            raise InputError(f"{what}.{key} has no _target_ (set it to null to drop the entry)")
        objects.append(instantiate(conf))
    return objects


def _close_wandb() -> None:
    wandb = sys.modules.get("wandb")
    if wandb is not None and getattr(wandb, "run", None) is not None:
        wandb.finish()
