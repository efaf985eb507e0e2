"""``geoloc-demo`` (``make demo``): the paper's central claim on a laptop, start to finish.

    python -m geoloc.apps.demo [overwrite=true] ["train_overrides=['trainer.max_epochs=2']"]

Stages, each a subprocess of this interpreter (so that each starts with clean memory), each announced
with its wall time and the time since the start:
1. ``prepare``: the default synthetic city (``geoloc-prepare``, conf/prepare.yaml); a finished dataset
   with the same config is reused. Skipped when ``dataset_dir`` names a folder.
2. ``train <model>`` for each of ``models`` (the 2-D baseline SAFA-Pol, the 2.5D pixel-to-point model):
   one Hydra multirun of ``geoloc-train`` over their experiment files with hydra-joblib-launcher, side
   by side on a core each (``geoloc.apps.demo_trainings``), into ``outputs/demo/<experiment file stem>``;
   each test step writes metrics.json and the embedding files of the three test areas. A finished run
   of the same settings is reused, an interrupted one resumed from its last checkpoint
   (``overwrite=true`` starts both over); each training stops fitting after ``training_time_limit``.
   The launcher alone does not keep a job's output apart (``console.log``), key a finished run for reuse,
   report progress, or start the DataLoader's workers in its loky processes (measured: ``AttributeError:
   'Process' object has no attribute 'env'`` with joblib 1.6.0, torch 2.14.1, ``data.num_workers=1``):
   ``demo_trainings`` adds these around it, a Hydra callback in each job among them.
3. ``report``: ``outputs/demo/report.md``, ``summary.json`` and ``figures/`` (geoloc.report.demo_report).
"""

from __future__ import annotations

import json
import logging
import math
import os
import platform
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from geoloc.apps.demo_trainings import (
    TrainingJob,
    child_env,
    clock,
    compose_config,
    epochs_done,
    quoted,
    read_json,
    run_folder,
    run_trainings,
)
from geoloc.apps.runtime import app_main, task_wrapper
from geoloc.errors import InputError
from geoloc.files import atomic_write_text
from geoloc.naming import dataset_name, path_safe
from geoloc.training.precision import choose_precision

log = logging.getLogger("geoloc.demo")


def choose_parallel(setting: Any, jobs: int) -> bool:
    """``auto``: train the models side by side, each on its share of the cores, on a CPU with at least one core
    per model (one process per core never waits on another's threads, which a shared machine punishes); one
    after the other on a GPU."""
    import torch

    if setting in (None, "", "auto"):
        return not torch.cuda.is_available() and (os.cpu_count() or 1) >= jobs > 1
    return bool(setting)


class Progress:
    """One line per stage on stdout: ``[demo 3m10s] train safa_pol: done in 6m02s``."""

    def __init__(self) -> None:
        self.start = time.perf_counter()
        self.stages: list[dict[str, Any]] = []

    def say(self, message: str) -> None:
        print(f"[demo {clock(time.perf_counter() - self.start)}] {message}", flush=True)

    def run(self, name: str, note: str, work) -> Any:
        self.say(f"{name}: {note} ...")
        t0 = time.perf_counter()
        result = work()
        seconds = time.perf_counter() - t0
        extra = result if isinstance(result, str) else None
        self.stages.append({"name": name, "note": extra or note, "seconds": round(seconds, 1)})
        self.say(f"{name}: done in {clock(seconds)}" + (f" ({extra})" if extra else ""))
        return result


def run_app(module: str, args: Sequence[str], what: str, cwd: Path) -> None:
    """``python -m <module> <args>``; a failure is an InputError naming the stage and its log folder."""
    cmd = [sys.executable, "-m", module, *args]
    log.info("running: %s", " ".join(cmd))
    done = subprocess.run(cmd, cwd=cwd, env=child_env())
    if done.returncode != 0:
        raise InputError(f"{what} failed (exit status {done.returncode}); see its output above")


def default_dataset_dir(cfg: DictConfig) -> Path:
    """Where geoloc-prepare puts the default synthetic city (``<data_root>/synthetic-seed<seed>``), a folder of
    its own when ``prepare_overrides`` change it (as geoloc-train names it)."""
    root = Path(str(cfg.paths.data_root)) / dataset_name("synthetic", None, int(cfg.seed))
    knobs = [str(o) for o in cfg.get("prepare_overrides") or []]
    return root.with_name(f"{root.name}-{path_safe(','.join(knobs))}") if knobs else root


def prepare_stage(cfg: DictConfig, out_dir: Path, cwd: Path) -> Path:
    """Prepare (or reuse) the default synthetic city; returns its dataset folder."""
    dataset = default_dataset_dir(cfg)
    args = [f"dataset_dir={quoted(dataset)}", f"world.seed={int(cfg.seed)}",
            f"hydra.run.dir={quoted(out_dir / 'prepare')}", *[str(o) for o in cfg.get("prepare_overrides") or []]]
    run_app("geoloc.apps.prepare", args, "geoloc-prepare (the synthetic city)", cwd)
    return dataset


def check_dataset(path: Path) -> Path:
    """A dataset folder given by the user must exist and be complete."""
    from geoloc.data.manifest import read_manifest

    if not path.is_dir():
        raise InputError(f"dataset_dir={path}: folder not found")
    read_manifest(path)  # an unreadable or unfinished manifest is an error naming it
    return path


def common_overrides(dataset: Path, precision: str, seed: int, overrides: Sequence[str],
                     time_limit: str | None = None) -> list[str]:
    """The geoloc-train overrides every demo model gets (the same for all, so the comparison stays fair)."""
    limit = [f"++trainer.max_time={quoted(time_limit)}"] if time_limit else []
    return [f"dataset_dir={quoted(dataset)}", f"seed={seed}", f"trainer.precision={precision}",
            "extras.print_config=false", *limit, *overrides]


def _dataset_digest(dataset: Path) -> str | None:
    """The config digest the dataset's manifest holds (None for a dataset without one)."""
    from geoloc.data.manifest import read_manifest

    manifest = read_manifest(dataset)
    return None if manifest is None else manifest.stored_digest


def load_average() -> str:
    try:
        return ", ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:
        return "unknown"


def training_size(experiment: str, overrides: Sequence[str]) -> tuple[Any, Any]:
    """(trainer.max_epochs, data.batch_size) of an experiment with the demo's overrides; ("?", "?") if unknown."""
    try:
        return _compose_training_size(experiment, overrides)
    except Exception:  # only the progress lines and the report's settings use them
        return "?", "?"


def _compose_training_size(experiment: str, overrides: Sequence[str]) -> tuple[Any, Any]:
    composed = compose_config("train", [f"experiment={experiment}", *overrides])
    return OmegaConf.select(composed, "trainer.max_epochs"), OmegaConf.select(composed, "data.batch_size")


def settings_lines(cfg: DictConfig, precision: str, dataset: Path, load_before: str, load_after: str,
                   parallel: bool = False, runs: Mapping[str, Path] | None = None) -> dict[str, str]:
    """What the report says about the run (``runs``: each model's run folder, for its epochs)."""
    import torch

    overrides = [str(o) for o in cfg.get("train_overrides") or []]
    first = next(iter(cfg.models.values()))
    epochs, batch = training_size(str(first), overrides)
    return {
        "machine": f"{platform.node()}, {os.cpu_count()} CPUs ({platform.processor() or platform.machine()}), "
                   f"torch {torch.__version__}" + (f", GPU {torch.cuda.get_device_name(0)}"
                                                   if torch.cuda.is_available() else ""),
        "load average (1, 5, 15 min) at the start / the end": f"{load_before} / {load_after}",
        "dataset": f"`{dataset}`",
        "experiments": ", ".join(f"`{name}`: `experiment={exp}`" for name, exp in cfg.models.items()),
        "training": f"{epochs} epoch(s), batch {batch}, AdamW (the paper trains with ASAM, two passes a step), "
                    f"precision {precision}" + (f", overrides {' '.join(overrides)}" if overrides else ""),
        "schedule": ("the models trained side by side as one Hydra multirun (hydra-joblib-launcher), each job on "
                     f"{max(1, (os.cpu_count() or 1) // max(1, len(cfg.models)))} core(s)" if parallel
                     else "the models trained one after the other (one Hydra multirun, one job at a time)")
                    + (f"; each training limited to {cfg.training_time_limit} (DD:HH:MM:SS) of fitting"
                       if cfg.get("training_time_limit") else ""),
        **{f"{name}: validation top-1 per epoch": epoch_line(path, epochs) for name, path in (runs or {}).items()},
    }


def epoch_line(run_dir: Path, epochs: Any) -> str:
    """``1.2, 3.4, 7.0 % (3 of 6 epochs: stopped by the time limit)`` from a run's CSV log."""
    done = epochs_done(run_dir)
    text = ", ".join(f"{v:.1f}" for v in done) + " %" if done else "none logged"
    fitted = read_json(run_dir / "time_budget.json")  # callbacks.time_budget's decision, when it cut the epochs
    if fitted and fitted.get("schedule") == "step" and int(fitted["steps"]) < int(fitted["asked_steps"]):
        per_epoch = int(fitted["asked_steps"]) // max(1, int(fitted["asked_epochs"]))
        text += (f" ({fitted['steps']} of {fitted['asked_steps']} steps, {fitted['epochs']:g} of "
                 f"{fitted['asked_epochs']} epochs: one cosine over the steps that fit the time limit, measured as it "
                 f"trained: {fitted['step_s']:g} s a step, {fitted['boundary_s'] or 0:g} s an epoch's validation)")
        epochs = math.ceil(int(fitted["steps"]) / max(1, per_epoch))  # a validation per epoch begun
    elif fitted and int(fitted.get("epochs", 0)) < int(fitted.get("asked_epochs", 0)):
        text += (f" ({fitted['epochs']} of {fitted['asked_epochs']} epochs: epoch 0 took "
                 f"{fitted['first_epoch_s']:.0f} s and {fitted['time_left_s']:.0f} s were left, so the epochs and the "
                 "cosine schedule were fitted to the time limit)")
        epochs = int(fitted["epochs"])
    if isinstance(epochs, int) and len(done) < epochs:
        text += f" ({len(done)} of {epochs} epochs: **training stopped early**, by the time limit or an interruption)"
    return text


def _exit_on_sigterm() -> None:
    """SIGTERM (``kill``, a batch system's time limit) unwinds like Ctrl-C, so the trainings started by the demo
    are stopped with it instead of running on as orphans."""

    def stop(signum, frame):  # noqa: ARG001 - the signal handler's signature
        raise SystemExit(128 + signum)

    import threading

    if threading.current_thread() is threading.main_thread():  # signal handlers live in the main thread only
        signal.signal(signal.SIGTERM, stop)


def demo(cfg: DictConfig) -> dict[str, Any]:
    """Run the stages (module docstring); returns the report's comparison."""
    _exit_on_sigterm()
    from geoloc.report.demo_report import Goal, verdict, write_demo_report

    out_dir = Path(str(cfg.paths.output_dir))
    cwd = Path(str(cfg.paths.root_dir))
    progress = Progress()
    load_before = load_average()
    precision = choose_precision(cfg.get("precision"))
    models: Mapping[str, str] = {str(k): str(v) for k, v in cfg.models.items()}
    if not models:
        raise InputError("models is empty: name the demo's models (e.g. models.safa_pol=demo/safa_pol)")
    progress.say(f"output folder {out_dir}; {len(models)} models ({', '.join(models)}), precision {precision}, "
                 f"load average {load_before}")

    if cfg.get("dataset_dir"):
        dataset = check_dataset(Path(str(cfg.dataset_dir)).expanduser().resolve())
        progress.say(f"prepare: using the dataset folder {dataset}")
    else:
        dataset = progress.run("prepare", "the default synthetic city (geoloc-prepare)",
                               lambda: prepare_stage(cfg, out_dir, cwd))
        progress.stages[-1]["note"] = f"the synthetic city `{dataset.name}` (geoloc-prepare)"

    overrides = [str(o) for o in cfg.get("train_overrides") or []]
    runs = {name: run_folder(out_dir, experiment) for name, experiment in models.items()}
    if len(set(runs.values())) < len(runs):
        raise InputError(f"models: two experiment files share a file name ({', '.join(models.values())}), so their "
                         "runs would share a folder; give each model an experiment file of its own name")
    limit = cfg.get("training_time_limit")
    common = common_overrides(dataset, precision, int(cfg.seed), overrides, str(limit) if limit else None)
    digest = _dataset_digest(dataset)
    jobs = [TrainingJob(name, [f"experiment={experiment}", *common], digest, runs[name], bool(cfg.overwrite))
            for name, experiment in models.items()]
    parallel = choose_parallel(cfg.get("parallel"), len(jobs))
    epochs, _ = training_size(next(iter(models.values())), overrides)
    progress.stages.extend(run_trainings(jobs, common, out_dir, parallel, cwd, progress.say,
                                         epochs if isinstance(epochs, int) else None))

    goal = Goal(**{k: int(v) if k == "route_step" else float(v) for k, v in (cfg.get("goal") or {}).items()})
    progress.say("report: report.md, summary.json, figures ...")
    settings = settings_lines(cfg, precision, dataset, load_before, load_average(), parallel, runs)
    result = write_demo_report(out_dir, runs, stages=progress.stages, elapsed=time.perf_counter() - progress.start,
                               settings=settings, goal=goal)
    progress.say(f"report: done in {clock(result['stages'][-1]['seconds'])}")
    record = {"stages": result["stages"], "seconds": result["seconds"], "settings": settings, "goal": result["goal"],
              "top1_gain": result["top1_gain"], "beat": result["beat"],
              "route_accuracy_at_goal_step": result["route_accuracy_at_goal_step"], "mean": result["mean"],
              "runs": {name: str(path) for name, path in runs.items()}}
    atomic_write_text(out_dir / "demo.json", json.dumps(record, indent=2) + "\n")
    progress.say(f"finished in {clock(time.perf_counter() - progress.start)}: {out_dir / 'report.md'}")
    print(verdict(result).replace("**", ""), flush=True)
    return result


@task_wrapper("geoloc-demo")
def run_demo(cfg: DictConfig) -> float:
    result = demo(cfg)
    return float(result["top1_gain"])


@app_main("demo", "geoloc-demo")
def main(cfg: DictConfig) -> float:
    return run_demo(cfg)


if __name__ == "__main__":
    main()
