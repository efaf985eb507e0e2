"""Read a sweep's output folder: every job's overrides, config, metrics.json and complexity, and which jobs failed.

A multirun folder (``outputs/<task>/multirun/<sweep>/``) holds Hydra's ``multirun.yaml`` (the composed
config of the sweep, with ``hydra.sweeper.params`` and the command's overrides) and one folder per job,
``<num>_<row file>[,<overrides>]/`` with ``.hydra/{config,hydra,overrides}.yaml`` and, once the job
finished, ``metrics.json``. The jobs a sweep should have are expanded from ``multirun.yaml`` the way
Hydra's basic sweeper does (the sweep file's params first, then the command's, in a cartesian product),
so a job that never started is listed as missing and one without ``metrics.json`` as failed; none is
dropped silently. A job that never started has no saved config: its row name comes from its experiment
composed through Hydra (``compose``), as the job would have composed it.
"""

from __future__ import annotations

import functools
import itertools
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from geoloc.errors import InputError
from geoloc.naming import CONF_DIR

# The keys that say where things are, not what was run (conf/hydra/default.yaml's exclude_keys).
LOCATION_KEYS = ("experiment", "sweep", "dataset_dir", "ckpt_path", "embeddings", "paths.output_root",
                 "paths.data_root", "hydra.run.dir", "hydra.sweep.dir", "hydra/launcher")
_JOB_FOLDER = re.compile(r"^(\d+)_")


@dataclass
class Job:
    """One job of a sweep: its number, folder, overrides, config and results (None when it has none)."""

    num: int
    folder: Path | None
    overrides: list[str]
    config: DictConfig | None = None
    metrics: dict[str, Any] | None = None
    complexity: dict[str, Any] | None = None
    error: str | None = None
    swept: list[str] = field(default_factory=list)  # the sweep's varied keys: an ad-hoc sweep's row names
    config_name: str = "train"  # the app's root config (hydra.job.config_name), to compose a job that never ran
    runs: list[Job] = field(default_factory=list)  # a row merged over seeds (geoloc/report/seeds.py): its seeds' jobs

    @property
    def status(self) -> str:
        """``ok`` (metrics.json written), ``failed`` (started, no metrics.json) or ``missing`` (never started)."""
        if self.folder is None:
            return "missing"
        return "ok" if self.metrics is not None else "failed"

    def override(self, key: str) -> str | None:
        """The value this job's overrides give ``key`` (``experiment``, ``scale``, ...), if any."""
        for item in self.overrides:
            name, _, value = item.lstrip("+~").partition("=")
            if name == key:
                return value
        return None

    @property
    def experiment(self) -> str | None:
        return self.override("experiment")

    def select(self, key: str, default: Any = None) -> Any:
        """A key of the job's saved config (interpolations resolved where they can be), else ``default``."""
        if self.config is None:
            return default
        try:
            value = OmegaConf.select(self.config, key, default=default, throw_on_resolution_failure=True)
        except Exception:  # an interpolation that needs the running app (paths, hydra:): read it unresolved
            value = OmegaConf.select(self.config, key, default=default, throw_on_resolution_failure=False)
        return OmegaConf.to_container(value, resolve=False) if OmegaConf.is_config(value) else value

    @property
    def row(self) -> str:
        """The paper's name for this job's row (``paper_row`` of its experiment file), else the experiment."""
        label = self.select("paper_row")
        experiment = self.experiment
        if label is None and experiment:  # a job that never ran: its experiment file still names the row
            label = _experiment_key(experiment, "paper_row", self.config_name)
        if label is not None:
            return str(label)
        if experiment:
            return experiment.rsplit("/", 1)[-1]
        varied = [o for o in self.overrides if o.lstrip("+~").partition("=")[0] in self.swept]
        return ",".join(varied) or f"job {self.num}"  # an ad-hoc multirun (-m model=es,safa): model=es

    @property
    def column(self) -> str | None:
        value = self.select("paper_column")
        if value is None and self.config is None and self.experiment:
            value = _experiment_key(self.experiment, "paper_column", self.config_name)
        return None if value is None else str(value)

    def area(self, name: str) -> dict[str, Any] | None:
        return None if self.metrics is None else (self.metrics.get("areas") or {}).get(name)

    @property
    def areas(self) -> list[str]:
        return list((self.metrics or {}).get("areas") or {})

    def setting(self, swept: Sequence[str]) -> str:
        """The job's overrides other than the swept and location keys: what tells two runs of one sweep apart."""
        keep = [o for o in self.overrides if o.lstrip("+~").partition("=")[0] not in (*swept, *LOCATION_KEYS)]
        return ",".join(sorted(keep))


@dataclass
class Sweep:
    """A sweep's output folder: its name, the report spec of its sweep file, and its jobs in job order."""

    folder: Path
    name: str
    spec: dict[str, Any]
    jobs: list[Job]
    swept: list[str] = field(default_factory=list)

    def settings(self) -> dict[str, list[Job]]:
        """Jobs grouped by their setting (``scale=cpu``, ...), one group per run of the sweep, in first-seen order."""
        groups: dict[str, list[Job]] = {}
        for job in self.jobs:
            groups.setdefault(job.setting(self.swept), []).append(job)
        return groups

    @property
    def problems(self) -> list[Job]:
        return [job for job in self.jobs if job.status != "ok"]


@functools.lru_cache(maxsize=64)
def _composed(experiment: str, config_name: str, extra: tuple[str, ...] = ()) -> DictConfig | None:
    """``config_name`` composed with ``experiment=<experiment>`` (and ``extra`` overrides) by Hydra (None when there
    is no such experiment)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import MissingConfigException

    overrides = [f"experiment={experiment}", *extra]
    try:
        if GlobalHydra.instance().is_initialized():  # inside an app (geoloc-report): its search path
            return compose(config_name, overrides=overrides)
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            return compose(config_name, overrides=overrides)
    except MissingConfigException:
        return None


def composed_experiment(experiment: str, config_name: str = "train", *overrides: str) -> DictConfig | None:
    """The config a run of ``experiment`` composes with the app's defaults (scale=paper for geoloc-train)."""
    return _composed(experiment, config_name, tuple(overrides))


def _experiment_key(experiment: str, key: str, config_name: str = "train") -> Any:
    """A key of the config a job of ``experiment`` composes (None when the experiment or the key is absent)."""
    composed = _composed(experiment, config_name)
    return None if composed is None else OmegaConf.select(composed, key, throw_on_resolution_failure=False)


def _load_yaml(path: Path) -> Any:
    try:
        return OmegaConf.load(path)
    except Exception as e:  # a half-written or hand-edited file: say which
        raise InputError(f"{path}: not readable as YAML ({e})") from None


def _load_json(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise InputError(f"{path}: not readable as JSON ({e})") from None


def _parsed(params: Mapping[str, Any], overrides: Sequence[str]) -> list[Any]:
    from hydra.core.override_parser.overrides_parser import OverridesParser

    items = [f"{key}={value}" for key, value in params.items()] + [str(o) for o in overrides]
    return OverridesParser.create().parse_overrides(items)


def expand_jobs(params: Mapping[str, Any], overrides: Sequence[str]) -> list[list[str]]:
    """The overrides of every job of a multirun, in Hydra's basic sweeper's order.

    params: the sweep file's ``hydra.sweeper.params`` (key -> ``a,b,c``); overrides: the command's.
    """
    choices: dict[str, list[str]] = {}  # a key given twice (the command re-sweeping a param) keeps the last
    for override in _parsed(params, overrides):
        key = override.get_key_element()
        if override.is_sweep_override():
            choices[key] = [f"{key}={value}" for value in override.sweep_string_iterator()]
        else:
            choices[key] = [f"{key}={override.get_value_element_as_str()}"]
    return [list(combination) for combination in itertools.product(*choices.values())]


def swept_keys(params: Mapping[str, Any], overrides: Sequence[str]) -> list[str]:
    """The keys a multirun varies: the sweep file's params and the command's sweep overrides (``seed=0,1``)."""
    keys = [o.get_key_element().lstrip("+~") for o in _parsed(params, overrides) if o.is_sweep_override()]
    return list(dict.fromkeys([*params, *keys]))


def _last_error(folder: Path) -> str | None:
    """The last error line of a failed job's log, to say why it has no metrics.json."""
    lines: list[str] = []
    for log in sorted(folder.glob("*.log")):
        lines += [line for line in log.read_text(errors="replace").splitlines() if "error" in line.lower()]
    # the message without the logger's "[time][name][LEVEL] - " prefix
    return re.sub(r"^(\[[^\]]*\])+\s*-\s*", "", lines[-1].strip())[-300:] if lines else None


def _read_job(folder: Path) -> Job:
    hydra_dir = folder / ".hydra"
    overrides = [str(o) for o in _load_yaml(hydra_dir / "overrides.yaml")] if (hydra_dir / "overrides.yaml").is_file() \
        else []
    config = _load_yaml(hydra_dir / "config.yaml") if (hydra_dir / "config.yaml").is_file() else None
    metrics = _load_json(folder / "metrics.json")
    complexity = (metrics or {}).get("complexity") or _load_json(folder / "complexity.json")
    job = Job(int(_JOB_FOLDER.match(folder.name).group(1)), folder, overrides, config, metrics, complexity)
    if metrics is None:
        job.error = _last_error(folder) or "no metrics.json (the job failed or is still running)"
    return job


def collect_sweep(folder: str | Path) -> Sweep:
    """Every job of the multirun folder ``folder``: finished, failed, and expected but never started."""
    folder = Path(folder).expanduser()
    if not folder.is_dir():
        raise InputError(f"{folder}: no such sweep folder (a geoloc-train -m / geoloc-eval -m output folder)")
    # job folders only (<num>_...): the report's own folder inside the sweep has a .hydra/ too
    found = [_read_job(p) for p in sorted(folder.iterdir()) if _JOB_FOLDER.match(p.name) and (p / ".hydra").is_dir()]
    multirun = folder / "multirun.yaml"
    if not found and not multirun.is_file():
        raise InputError(f"{folder}: neither multirun.yaml nor job folders with .hydra/ (not a multirun folder)")
    root = _load_yaml(multirun) if multirun.is_file() else (found[0].config or OmegaConf.create())
    params_node = OmegaConf.select(root, "hydra.sweeper.params") if multirun.is_file() else None
    params = dict(OmegaConf.to_container(params_node, resolve=False)) if OmegaConf.is_config(params_node) else {}
    spec_node = OmegaConf.select(root, "report") if OmegaConf.is_config(root) else None
    if spec_node is None and found and found[0].config is not None:
        spec_node = OmegaConf.select(found[0].config, "report")
    spec = dict(OmegaConf.to_container(spec_node, resolve=False)) if spec_node is not None else {}
    name = str(OmegaConf.select(root, "sweep_name", default=None) or folder.name)

    jobs = sorted(found, key=lambda j: (j.num, str(j.folder)))
    swept: list[str] = list(params)
    if multirun.is_file():
        command = [str(o) for o in (OmegaConf.select(root, "hydra.overrides.task") or [])]
        swept = swept_keys(params, command)
        present = {(job.num, job.setting(swept)) for job in jobs}
        for num, overrides in enumerate(expand_jobs(params, command)):
            expected = Job(num, None, overrides, error="never started (no job folder)")
            if (num, expected.setting(swept)) not in present:
                jobs.append(expected)
        jobs.sort(key=lambda j: (j.num, str(j.folder)))
    config_name = str(OmegaConf.select(root, "hydra.job.config_name", default=None) or "train")
    for job in jobs:
        job.swept = swept
        job.config_name = config_name
    return Sweep(folder, name, spec, jobs, swept=swept)
