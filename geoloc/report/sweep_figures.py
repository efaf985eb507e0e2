"""A sweep's figures as PNG: bars for the tables, the paper's curves for the figure sweeps.

Kinds (a sweep file's ``report.figures``):
- ``bars``: grouped bars, one group per area, one bar per variant, the paper's value as a black diamond
  on its bar (complexity tables: top-1, time and memory panels);
- ``grid_lines``: recall against the number of points, one line per sampling strategy, the paper's dashed;
- ``top_percent``: per area, top-k % recall curves of every variant (the paper's Fig. single_localization,
  agg_opt), top-1 in the legend with the paper's value beside ours;
- ``routes``: per area, route top-1 accuracy by step (Fig. localization (b), (c)), step 10 in the legend;
- ``culling``: per area, route accuracy with culling (solid) and without (dashed), one colour per model and
  route search (the paper's, the HMM's).
Curves come from each job's metrics.json (geoloc-eval writes top-k % curves there) or, for a training
job, from its exported ``embeddings/<area>.npz`` through ``geoloc.evaluation`` (PCA to the job's
retrieval size fitted on the area's maps, exact ranks). The curve plots themselves are
``geoloc.evaluation.metric_curves``'; only the bar and grid plots are drawn here, on
``matplotlib.figure.Figure`` objects (no pyplot, no global backend).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from geoloc.evaluation.metric_curves import culling_figure, route_accuracy_figure, save_figure, top_percent_figure
from geoloc.report.collect import Job
from geoloc.report.paper_numbers import AREA_CODE, paper_value
from geoloc.report.seeds import seed_spread
from geoloc.report.tables import (
    COMPLEXITY_COLUMNS,
    area_heading,
    complexity_value,
    metric_name,
    metric_value,
    ordered_areas,
)

log = logging.getLogger(__name__)
# The top-k % curves go to 5 % of the area (geoloc-eval's default), sampled at 50 percentages.
CURVE_MAX_PERCENT = 5.0
CURVE_POINTS = 50


def _bars(ax: Any, groups: Sequence[str], labels: Sequence[str], ours: np.ndarray, paper: np.ndarray,
          ylabel: str, errors: np.ndarray | None = None) -> None:
    """Grouped bars: ours (G, V) by group and variant (``errors`` (G, V): the seeds' spread, NaN: none); paper
    (G, V) as diamonds, NaN where absent."""
    width = 0.8 / max(1, len(labels))
    x = np.arange(len(groups))
    for v, label in enumerate(labels):
        pos = x - 0.4 + width * (v + 0.5)
        spread = None if errors is None or np.all(np.isnan(errors[:, v])) else np.nan_to_num(errors[:, v])
        ax.bar(pos, np.nan_to_num(ours[:, v]), width, label=label, yerr=spread, capsize=2 if spread is not None else 0)
        ax.scatter(pos, paper[:, v], marker="D", color="black", s=14, zorder=3)
    ax.set_xticks(x, groups)
    ax.set_ylabel(ylabel)
    ax.grid(axis="y", alpha=0.3)


def bars_figure(sweep_key: str | None, jobs: Sequence[Job], metric: str, path: str | os.PathLike,
                title: str | None = None) -> Path:
    """One group of bars per area, one bar per variant; the paper's values as black diamonds."""
    areas = ordered_areas([j for j in jobs if j.status == "ok"])
    labels = [j.row for j in jobs]
    ours = np.array([[metric_value(j, a, metric) if j.status == "ok" else None for j in jobs] for a in areas],
                    dtype=float)
    paper = np.array([[_paper(sweep_key, metric, j.row, AREA_CODE.get(a, "")) for j in jobs] for a in areas])
    errors = np.array([[_spread(j, a, metric) for j in jobs] for a in areas], dtype=float)
    fig = Figure(figsize=(max(6.5, 1.2 * len(areas) * max(1, len(jobs)) / 2), 4))
    ax = fig.subplots()
    _bars(ax, [area_heading(a).replace(" (", "\n(") for a in areas], labels, ours, paper, metric_name(metric),
          errors)
    has_paper = bool(np.isfinite(paper.astype(float)).any())  # the heights sweep has no paper numbers
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0),
              title="black diamond: paper" if has_paper else "no paper numbers")
    if title:
        ax.set_title(title)
    return save_figure(fig, path)


def complexity_figure(sweep_key: str | None, jobs: Sequence[Job], metric: str, area: str, path: str | os.PathLike,
                      title: str | None = None) -> Path:
    """Panels of bars per variant: top-1 at ``area``, then time, memory and size; the paper's as diamonds."""
    labels = [j.row for j in jobs]
    panels = [(metric_name(metric), metric, lambda j: metric_value(j, area, metric), AREA_CODE.get(area, ""))]
    panels += [(heading, key, lambda j, keys=keys: complexity_value(j, keys), "-")
               for heading, key, keys in COMPLEXITY_COLUMNS]
    fig = Figure(figsize=(3.2 * len(panels), 3.6))
    axes = fig.subplots(1, len(panels))
    for ax, (heading, key, get, column) in zip(axes, panels, strict=True):
        ours = np.array([[get(j) if j.status == "ok" else None for j in jobs]], dtype=float)
        paper = np.array([[_paper(sweep_key, key, j.row, column) for j in jobs]])
        _bars(ax, [""], labels, ours, paper, heading)
        ax.set_xticks([])
    axes[-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), title="black diamond: paper")
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)


def grid_figure(sweep_key: str | None, jobs: Sequence[Job], metric: str, area: str, path: str | os.PathLike,
                title: str | None = None) -> Path:
    """Metric against ``paper_column`` (the number of points) per ``paper_row``; the paper's dashed, same colour."""
    fig = Figure(figsize=(5, 4))
    ax = fig.subplots()
    palette = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, name in enumerate(dict.fromkeys(j.row for j in jobs)):
        row_jobs = [j for j in jobs if j.row == name]
        xs = [float(j.column) for j in row_jobs]
        ours = [metric_value(j, area, metric) if j.status == "ok" else None for j in row_jobs]
        paper = [_paper(sweep_key, metric, name, j.column or "") for j in row_jobs]
        color = palette[i % len(palette)]
        ax.plot(xs, np.array(ours, dtype=float), marker="o", color=color, label=name)
        if not np.all(np.isnan(paper)):
            ax.plot(xs, paper, marker="D", linestyle="--", color=color, label=f"{name} (paper)")
    ax.set_xscale("log", base=2)
    ax.set_xlabel("Number of points")
    ax.set_ylabel(f"{metric_name(metric)}, {area_heading(area)}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    if title:
        ax.set_title(title)
    return save_figure(fig, path)


def _spread(job: Job, area: str, metric: str) -> float:
    """The spread over a seed-merged row's seeds (NaN for one run)."""
    value = seed_spread(job, lambda run: metric_value(run, area, metric)) if job.runs else None
    return np.nan if value is None else value


def _paper(sweep_key: str | None, metric: str, row: str, column: str) -> float:
    value = paper_value(sweep_key, metric, row, column)
    return np.nan if value is None else value.value


def _capped_pca(maps: np.ndarray, queries: np.ndarray, dim: int | None) -> tuple[np.ndarray, np.ndarray]:
    """PCA to ``dim`` fitted on the maps; K maps give at most K - 1 components (as the training evaluation caps)."""
    from geoloc.evaluation.pca import reduce_embeddings

    if dim is None:
        return maps, queries
    usable = max(1, min(int(dim), maps.shape[0] - 1, maps.shape[1]))
    if usable == maps.shape[1]:
        return maps, queries
    reduced_maps, reduced_queries, _ = reduce_embeddings(maps, queries, usable)
    return reduced_maps, reduced_queries


def top_percent_curve(job: Job, area: str) -> tuple[list[float], list[float]] | None:
    """(percents, recall in %) of the job's headline retrieval at ``area``: from metrics.json, else its embeddings."""
    entry = job.area(area) or {}
    for variant in (entry.get("retrieval") or {}).values():  # geoloc-eval's metrics: the headline's curve
        headline = isinstance(variant, dict) and variant.get("dim") == entry.get("retrieval_dim")
        if headline and variant.get("top_percent"):
            curve = variant["top_percent"]
            return list(map(float, curve["percent"])), list(map(float, curve["recall"]))
    if job.folder is None or not (job.folder / "embeddings" / f"{area}.npz").is_file():
        return None
    from geoloc.evaluation.embeddings import read_embeddings
    from geoloc.evaluation.retrieval import top_percent_k, truth_ranks

    file = read_embeddings(job.folder / "embeddings" / f"{area}.npz")
    dim = job.select("evaluation.retrieval_dim", 128)
    maps, queries = _capped_pca(file.map_embeddings.astype(np.float64), file.query_embeddings.astype(np.float64),
                                None if dim is None else int(dim))
    n = len(maps)
    wanted = np.linspace(0.0, CURVE_MAX_PERCENT, CURVE_POINTS + 1)[1:]
    ks = sorted({top_percent_k(n, float(p)) for p in wanted})
    ranks = truth_ranks(maps, queries, max(ks))
    return [100.0 * k / n for k in ks], [float(v) for v in ranks.recall_curve(ks)]


def _with_paper(label: str, value: float | None) -> str:
    return label if value is None or np.isnan(value) else f"{label} [paper {value:.2f}]"


def top_percent_figures(sweep_key: str | None, jobs: Sequence[Job], folder: str | os.PathLike,
                        title: str | None = None) -> list[Path]:
    """One PNG per area: every variant's top-k % curve; top-1 (ours, and the paper's) in the legend."""
    out = []
    for area in ordered_areas([j for j in jobs if j.status == "ok"]):
        curves, top1 = {}, {}
        for job in jobs:
            curve = top_percent_curve(job, area) if job.status == "ok" else None
            if curve is None:
                continue
            label = _with_paper(job.row, _paper(sweep_key, "recall@1", job.row, AREA_CODE.get(area, "")))
            curves[label] = curve
            top1[label] = metric_value(job, area, "recall@1")
        if curves:
            heading = f"{title}: {area_heading(area)}" if title else area_heading(area)
            out.append(top_percent_figure(curves, Path(folder) / f"top_percent_{area}.png",
                                          top1={k: v for k, v in top1.items() if v is not None}, title=heading))
    return out


def route_figures(sweep_key: str | None, jobs: Sequence[Job], folder: str | os.PathLike, step: int = 10,
                  areas: Sequence[str] | None = None, title: str | None = None) -> list[Path]:
    """One PNG per area: route top-1 accuracy by step of every variant; step ``step`` in the legend."""
    out = []
    for area in areas or ordered_areas([j for j in jobs if j.status == "ok"]):
        curves = {}
        for job in jobs:
            accuracy = (job.area(area) or {}).get("route_accuracy") if job.status == "ok" else None
            if accuracy:
                paper = _paper(sweep_key, f"route@{step}", job.row, AREA_CODE.get(area, ""))
                curves[_with_paper(job.row, paper)] = accuracy
        if curves:
            heading = f"{title}: {area_heading(area)}" if title else area_heading(area)
            out.append(route_accuracy_figure(curves, Path(folder) / f"routes_{area}.png", legend_step=step,
                                             title=heading))
    return out


def culled(job: Job) -> bool:
    """Whether the job's headline route search culled (50 %), not 100 % / null (no culling)."""
    entry = next((job.area(a) for a in job.areas), None) or {}
    value = entry.get("culling", job.select("evaluation.culling"))
    if isinstance(value, list | tuple):
        value = value[0] if value else None
    return value is not None and float(value) < 100


def model_label(job: Job) -> str:
    """The evaluated model: its checkpoint's run folder (``.../<run>/checkpoints/best.ckpt``), else the config name."""
    ckpt = (job.metrics or {}).get("ckpt_path") or job.select("ckpt_path")
    if ckpt:
        path = Path(str(ckpt))
        return path.parent.parent.name if path.parent.name == "checkpoints" else path.stem
    return str((job.metrics or {}).get("config_name") or "model")


ROUTE_METHODS = {"paper": "paper's search", "hmm": "HMM"}


def route_method(job: Job) -> str:
    """The job's headline route search as the legend names it: ``paper's search`` or ``HMM`` (issue 19)."""
    entry = next((job.area(a) for a in job.areas), None) or {}
    method = str(entry.get("route_method") or job.select("evaluation.route.method", "paper"))
    return ROUTE_METHODS.get(method, method)


def culling_figures(jobs: Sequence[Job], folder: str | os.PathLike, step: int = 10,
                    title: str | None = None) -> list[Path]:
    """One PNG per area: route accuracy with culling (solid) and without (dashed), one colour per model and search.

    A colour is a (model, route search) pair, so the paper's search and the HMM on one checkpoint are told apart.
    """
    out = []
    for area in ordered_areas([j for j in jobs if j.status == "ok"]):
        with_culling, without = {}, {}
        for job in jobs:
            accuracy = (job.area(area) or {}).get("route_accuracy") if job.status == "ok" else None
            if not accuracy:
                continue
            (with_culling if culled(job) else without)[f"{model_label(job)}, {route_method(job)}"] = accuracy
        if with_culling or without:
            heading = f"{title}: {area_heading(area)}" if title else area_heading(area)
            out.append(culling_figure(with_culling, without, Path(folder) / f"culling_{area}.png",
                                      legend_step=step, title=heading))
    return out


def sweep_figures(sweep_key: str | None, jobs: Sequence[Job], spec: dict[str, Any],
                  folder: str | os.PathLike) -> list[Path]:
    """The figures a sweep's ``report`` spec asks for (``report.figures``), written into ``folder``."""
    folder = Path(folder)
    metric = str(spec.get("metric", "recall@1"))
    title = spec.get("title")
    step = int(spec.get("route_step") or 10)
    out: list[Path] = []
    for kind in spec.get("figures") or ["bars"]:
        if kind == "bars" and spec.get("table") == "complexity":
            out.append(complexity_figure(sweep_key, jobs, metric, str(spec.get("area", "test_grid")),
                                         folder / "complexity.png", title))
        elif kind == "bars":
            out.append(bars_figure(sweep_key, jobs, metric, folder / "bars.png", title))
        elif kind == "grid_lines":
            out.append(grid_figure(sweep_key, jobs, metric, str(spec.get("area", "test_grid")), folder / "grid.png",
                                   title))
        elif kind == "top_percent":
            out += top_percent_figures(sweep_key, jobs, folder, title)
        elif kind == "routes":
            out += route_figures(sweep_key, jobs, folder, step, spec.get("route_areas"), title)
        elif kind == "culling":
            out += culling_figures(jobs, folder, step, title)
        else:
            log.warning("report.figures: unknown kind %r (bars, grid_lines, top_percent, routes, culling)", kind)
    return out
