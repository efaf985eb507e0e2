"""A sweep row run with several seeds as one row: the mean over its seeds, their spread, paired differences.

``geoloc-train -m sweep=fusion seed=0,1,2`` gives each row three jobs that differ only in ``seed``; the
tables show one row per variant with the mean +- the sample standard deviation (ddof 1) over the seeds
that finished. Two rows are compared seed by seed where they share seeds (the same seed draws the same
initialisation and batches for both), so the spread of a difference is that of the paired differences.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from geoloc.report.collect import LOCATION_KEYS, Job

# Overrides that do not make another row: the seed, and where things are (ckpt_path=last on a resumed run, ...)
_NOT_A_ROW = {"seed", *(k for k in LOCATION_KEYS if k != "experiment")}


def _row_key(job: Job) -> tuple[str, ...]:
    return tuple(o for o in job.overrides if o.lstrip("+~").partition("=")[0] not in _NOT_A_ROW)


def _mean(values: list[Any]) -> Any:
    """The mean of the seeds' values of one key: numbers, lists of numbers of one length; else the first's."""
    first = values[0]
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return float(np.mean(values))
    if all(isinstance(v, list) for v in values) and len({len(v) for v in values}) == 1 and all(
            isinstance(x, int | float) and not isinstance(x, bool) for v in values for x in v):
        return [float(x) for x in np.mean(np.asarray(values, dtype=float), axis=0)]
    return first


def _mean_metrics(runs: Sequence[Job]) -> dict[str, Any]:
    areas: dict[str, Any] = {}
    shared = [a for a in runs[0].areas if all(run.area(a) is not None for run in runs)]
    for area in shared:
        entries = [run.area(area) for run in runs]
        areas[area] = {key: _mean([e[key] for e in entries]) if all(key in e for e in entries) else entries[0][key]
                       for key in entries[0]}
    return {**(runs[0].metrics or {}), "areas": areas, "seeds": len(runs)}


def seed_of(job: Job) -> str | None:
    value = job.override("seed")
    return value if value is not None else (None if job.select("seed") is None else str(job.select("seed")))


def merge_seeds(jobs: Sequence[Job]) -> list[Job]:
    """One job per row: a row's jobs that differ only in ``seed`` merged (mean metrics, ``runs`` = its jobs)."""
    groups: dict[tuple[str, ...], list[Job]] = {}
    for job in jobs:
        groups.setdefault(_row_key(job), []).append(job)
    merged = []
    for key, group in groups.items():
        if len(group) == 1:
            merged.append(group[0])
            continue
        done = [j for j in group if j.status == "ok"]
        base = done[0] if done else group[0]
        complexity = None
        if done and all(j.complexity for j in done):
            complexity = {k: _mean([j.complexity[k] for j in done]) for k in done[0].complexity
                          if all(k in j.complexity for j in done)}
        job = Job(group[0].num, base.folder, list(key), base.config, _mean_metrics(done) if done else None,
                  complexity, None if done else base.error, swept=base.swept, config_name=base.config_name,
                  runs=list(group))
        merged.append(job)
    return merged


def finished_runs(job: Job) -> list[Job]:
    """The finished seeds of a row (the job itself when it is one run)."""
    return [r for r in (job.runs or [job]) if r.status == "ok"]


def spread(values: Sequence[float]) -> float | None:
    """The sample standard deviation (ddof 1), None with fewer than two values."""
    return float(np.std(values, ddof=1)) if len(values) >= 2 else None


def seed_spread(job: Job, value_of) -> float | None:
    """The spread over a row's finished seeds of ``value_of(run)`` (None with fewer than two seeds)."""
    values = [v for v in (value_of(r) for r in finished_runs(job)) if v is not None]
    return spread(values)


def paired_difference(a: Job, b: Job, value_of) -> tuple[float, float | None, int] | None:
    """``value_of(a) - value_of(b)``: (mean, spread, seeds). Paired seed by seed where the rows share two or more
    seeds (spread of the differences); else the difference of the means with their spreads combined."""
    runs_a = {seed_of(r): value_of(r) for r in finished_runs(a)}
    runs_b = {seed_of(r): value_of(r) for r in finished_runs(b)}
    runs_a = {k: v for k, v in runs_a.items() if v is not None}
    runs_b = {k: v for k, v in runs_b.items() if v is not None}
    if not runs_a or not runs_b:
        return None
    common = [s for s in runs_a if s in runs_b]
    if len(common) >= 2:
        diffs = [runs_a[s] - runs_b[s] for s in common]
        return float(np.mean(diffs)), spread(diffs), len(common)
    mean = float(np.mean(list(runs_a.values())) - np.mean(list(runs_b.values())))
    sa, sb = spread(list(runs_a.values())), spread(list(runs_b.values()))
    noise = None if sa is None or sb is None else math.sqrt(sa * sa + sb * sb)
    return mean, noise, min(len(runs_a), len(runs_b))
