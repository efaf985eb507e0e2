"""What every geoloc Hydra app shares: the entry point, the task wrapper and the instantiation of callback / logger
groups.

``app_main`` is each app's ``hydra.main``: a mistake in the command or the config (an override Hydra cannot
apply, a group option that does not exist, a value the app's schema refuses: ``geoloc.config_schema``, checked
by its Hydra callback before the run folder is made) is one line ``<app>: error: ...`` and exit status 2, with
Hydra's traceback only under ``HYDRA_FULL_ERROR=1``. Names of folders, the config location and the config-time
resolvers live on the ground floor (``geoloc.naming``); the one resolver that reads a dataset (the dataset part
of geoloc-train's run folder) is registered here, above the data layer.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import re
import sys
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from geoloc.errors import InputError
from geoloc.naming import CONF_DIR, dataset_name, path_safe

log = logging.getLogger("geoloc")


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
                if _in_multirun():  # a job's swept values were not there when the sweep was checked
                    from hydra.core.hydra_config import HydraConfig

                    from geoloc.config_schema import check_app_config

                    check_app_config(cfg, str(HydraConfig.get().job.config_name))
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


# -- the entry point -----------------------------------------------------------------------------------
# HYDRA_FULL_ERROR=1 makes Hydra re-raise instead of printing its own report; set here (and marked as ours, so a
# child process of the run, which inherits it, still prints one line), unless the user set it.
_OURS = "GEOLOC_HYDRA_FULL_ERROR_SET"


def user_wants_traceback() -> bool:
    """Whether the user asked for tracebacks (``HYDRA_FULL_ERROR=1`` of their own, not the one set here)."""
    return os.environ.get("HYDRA_FULL_ERROR") == "1" and os.environ.get(_OURS) != "1"


def _is_config_error(error: BaseException) -> bool:
    from hydra.errors import CompactHydraException
    from omegaconf.errors import OmegaConfBaseException

    return isinstance(error, InputError | CompactHydraException | OmegaConfBaseException)


_NOISE = ("full_key:", "object_type=", "reference_type=", "Set the environment variable HYDRA_FULL_ERROR")


def one_line(error: BaseException) -> str:
    """A config error as one line: Hydra's and OmegaConf's several-line messages joined, their class names and
    pointers to tracebacks left out; a missing group option lists the options."""
    text = str(error)
    options = re.search(r"Available options in '([^']+)':\s*(.*)", text, re.S)
    found = re.search(r"Could not find '([^']+)'", text)
    if found and options:
        listed = options.group(2).split("Config search path")[0]  # Hydra appends where it searched
        choices = ", ".join(o.strip() for o in listed.split() if o.strip())
        group, _, name = found.group(1).rpartition("/")
        return f"{group}={name}: no such option; {options.group(1)}: {choices}"
    override = re.search(r"Could not override '([^']+)'", text)
    if override:
        return f"{override.group(1)}: no such key in the config (a new key is added with +{override.group(1)}=...)"
    lines = [line.strip() for line in text.splitlines() if line.strip() and not line.strip().startswith(_NOISE)]
    cause = error.__cause__
    if cause is not None and _is_config_error(cause):
        lines += [line.strip() for line in str(cause).splitlines()[:1] if line.strip()]
    return "; ".join(dict.fromkeys(lines)) or type(error).__name__


@contextlib.contextmanager
def one_line_errors(app: str) -> Iterator[None]:
    """Around Hydra's main: a config error is ``<app>: error: <one line>`` and exit 2 (see the module docstring)."""
    if user_wants_traceback():
        yield
        return
    os.environ["HYDRA_FULL_ERROR"] = "1"
    os.environ[_OURS] = "1"
    try:
        yield
    except Exception as error:
        if not _is_config_error(error):
            raise
        print(f"{app}: error: {one_line(error)}", file=sys.stderr)
        sys.exit(2)


def app_main(config_name: str, app: str) -> Callable[[Callable[[DictConfig], Any]], Callable[..., Any]]:
    """``hydra.main`` of ``conf/<config_name>.yaml`` whose config errors are one line (``one_line_errors``)."""
    import hydra

    import geoloc.config_schema  # noqa: F401 - the schemas in the ConfigStore (conf/hydra/default.yaml's callback)

    def decorate(task: Callable[[DictConfig], Any]) -> Callable[..., Any]:
        hydra_main = hydra.main(config_path=str(CONF_DIR), config_name=config_name, version_base="1.3")(task)

        @functools.wraps(task)
        def main(cfg_passthrough: DictConfig | None = None) -> Any:
            if cfg_passthrough is not None:
                return hydra_main(cfg_passthrough)
            with one_line_errors(app):
                return hydra_main()

        return main

    return decorate


# -- the dataset part of geoloc-train's run folder (a resolver that reads the dataset) ----------------
def train_dataset_folder(dataset_dir: str | None, data_root: str | None, prepare_overrides=None) -> str:
    """The dataset part of a geoloc-train run folder: ``<dataset name>-<digest>`` of ``dataset_dir`` (else
    ``data.root``) from its manifest (``geoloc.data.manifest.dataset_identity``); the default synthetic city,
    prepared on the fly and so without a digest yet, by the folder name geoloc-train gives it
    (``synthetic-seed0[-<prepare_overrides>]``); a folder that is not there by its name (the app then refuses it).
    """
    given = dataset_dir or data_root
    if given:
        from geoloc.data.formats import DatasetFormatError
        from geoloc.data.manifest import dataset_identity

        try:
            name, short = dataset_identity(given)
        except (DatasetFormatError, OSError):
            return path_safe(Path(str(given)).expanduser().name)
        return f"{path_safe(name)}-{short[:8]}"
    world = OmegaConf.load(CONF_DIR / "world" / "synthetic.yaml")
    folder = dataset_name(str(world.city), None, int(world.seed))
    knobs = [str(o) for o in (prepare_overrides or [])]
    return f"{folder}-{path_safe(','.join(knobs))}" if knobs else folder


if not OmegaConf.has_resolver("geoloc_train_dataset"):
    OmegaConf.register_new_resolver("geoloc_train_dataset", train_dataset_folder)
