"""A sweep's results in the paper's table layouts (Markdown and CSV), the paper's numbers beside ours.

Layouts (a sweep file's ``report.table``):
- ``areas``: rows = variants (the experiment files' ``paper_row``), columns = test areas in the paper's
  order (Hudson River, Wall Street, Union Square = our test_riverside, test_irregular, test_grid), each
  followed by the paper's value where it has one; ``report.extra_columns: [params]`` adds the point
  branch's parameter count (the encoder table);
- ``grid``: rows = ``paper_row``, columns = ``paper_column`` (the sampling table: strategy x number of
  points), one table per area, the paper's values beside ours at its area;
- ``complexity``: rows = variants, columns = top-1 at the paper's area, time per query, peak memory and
  model size (``complexity.json`` or metrics.json's ``complexity``), the paper's beside each.
A job that failed or never ran keeps its row, with its status in the cells. A row merged over seeds shows
mean +- spread. ``report.gains: [[better, worse], ...]`` adds a table of differences between rows (the
heights sweep: real - flat, flat - 2-D, and the share of the whole gain the first carries); ``report.note``
is printed under the first table.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from geoloc.files import atomic_write_text
from geoloc.report.collect import Job
from geoloc.report.paper_numbers import (
    AREA_CODE,
    AREA_ORDER,
    MARKS,
    PAPER_AREAS,
    SOURCES,
    has_paper_values,
    paper_value,
)
from geoloc.report.seeds import finished_runs, paired_difference, seed_spread

DEFAULT_AREAS = ("test_riverside", "test_irregular", "test_grid")
METRIC_NAMES = {"recall@1": "Top-1 recall (%)", "recall@5": "Top-5 recall (%)", "recall@10": "Top-10 recall (%)",
                "recall@1%": "Top-1 % recall (%)"}
# The complexity columns: (heading, metric key of paper_numbers, keys of a complexity result, in preference order)
COMPLEXITY_COLUMNS = (
    ("Time (ms)", "time_ms", ("median_ms",)),
    ("Memory (MB)", "memory_mb", ("peak_memory_per_query_mb", "peak_memory_mb")),
    ("Size (MB)", "size_mb", ("cuda_size_mb", "size_mb")),
)


def metric_name(metric: str) -> str:
    if metric.startswith("route@"):
        return f"route top-1 accuracy at step {metric.split('@', 1)[1]} (%)"
    return METRIC_NAMES.get(metric, metric)


def metric_value(job: Job, area: str, metric: str) -> float | None:
    """``recall@k`` of an area, or ``route@t`` = its route accuracy at step t (1-based); None when absent."""
    entry = job.area(area)
    if entry is None:
        return None
    if metric.startswith("route@"):
        step = int(metric.split("@", 1)[1])
        accuracy = entry.get("route_accuracy") or []
        return float(accuracy[step - 1]) if len(accuracy) >= step else None
    value = entry.get(metric)
    return None if value is None else float(value)


def area_heading(area: str) -> str:
    code = AREA_CODE.get(area)
    return f"{area} ({PAPER_AREAS[code]})" if code else area


def ordered_areas(jobs: Sequence[Job]) -> list[str]:
    """Every area of the jobs' results, the paper's order first (Hudson River, Wall Street, Union Square)."""
    seen = list(dict.fromkeys(a for job in jobs for a in job.areas))
    if not seen:
        return list(DEFAULT_AREAS)
    return [a for a in AREA_ORDER if a in seen] + sorted(a for a in seen if a not in AREA_ORDER)


@dataclass
class Table:
    """A table twice: Markdown cells (formatted, paper values marked) and CSV values (plain numbers)."""

    slug: str
    title: str
    header: list[str]
    rows: list[list[str]]
    csv_header: list[str]
    csv_rows: list[list[Any]]
    notes: list[str] = field(default_factory=list)

    def markdown(self) -> str:
        lines = [f"### {self.title}", "", "| " + " | ".join(self.header) + " |",
                 "|" + "|".join("---" if i == 0 else "---:" for i in range(len(self.header))) + "|"]
        lines += ["| " + " | ".join(row) + " |" for row in self.rows]
        for note in self.notes:
            lines += ["", note]
        return "\n".join(lines) + "\n"

    def csv(self) -> str:
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self.csv_header)
        writer.writerows(self.csv_rows)
        return buffer.getvalue()

    def write_csv(self, folder: str | os.PathLike) -> Path:
        path = Path(folder) / f"{self.slug}.csv"
        atomic_write_text(path, self.csv())
        return path


def _ours(value: float | None, job: Job, digits: int = 2, std: float | None = None) -> str:
    if job.status != "ok":
        return job.status
    if value is None:
        return "-"
    return f"{value:.{digits}f}" if std is None else f"{value:.{digits}f} ± {std:.{digits}f}"


def seeded(jobs: Sequence[Job]) -> int:
    """The most finished seeds of any row (1 when no row was run with several seeds)."""
    return max([len(finished_runs(j)) for j in jobs if j.runs] or [1])


def _seed_note(jobs: Sequence[Job]) -> str:
    n = seeded(jobs)
    return f"Ours: mean ± standard deviation over up to {n} seeds (ddof 1)." if n > 1 else ""


def _std(job: Job, area: str, metric: str) -> float | None:
    return seed_spread(job, lambda run: metric_value(run, area, metric)) if job.runs else None


def _paper_cell(sweep_key: str | None, metric: str, row: str, column: str) -> tuple[str, Any, str]:
    """(Markdown cell, CSV value, source) of the paper's value, or ("-", "", "") without one."""
    value = paper_value(sweep_key, metric, row, column)
    if value is None:
        return "-", "", ""
    return value.formatted(), value.value, value.source


def _source_notes(sources: set[str]) -> list[str]:
    notes = [f"Paper values: {SOURCES['table']}" + ("." if sources <= {"table"} else ";")] if sources else []
    for source in ("text", "stored"):
        if source in sources:
            notes.append(f"{MARKS[source]} {SOURCES[source]}.")
    return notes


def _area_note(areas: Sequence[str]) -> str:
    mapped = [f"{a} = {PAPER_AREAS[AREA_CODE[a]]}" for a in areas if a in AREA_CODE]
    return f"Areas: {', '.join(mapped)} (the paper's test areas, in its column order)." if mapped else ""


@cache
def _point_parameters(model_yaml: str) -> int:
    import torch

    from geoloc.models import build_model
    from geoloc.models.parameters import summarize

    model_cfg = OmegaConf.create(model_yaml)
    for branch in ("panorama_backbone", "tile_backbone"):  # counting needs no weights
        if branch in model_cfg:
            model_cfg[branch].pretrained = None
    with torch.device("meta"):
        return int(summarize(build_model(model_cfg))["point"])


def point_parameters(job: Job) -> int | None:
    """Parameters of the job's point branch (encoder and per-point head), counted on the meta device."""
    if job.config is None or "model" not in job.config:
        return None
    try:
        model = OmegaConf.to_container(job.config.model, resolve=True)
    except Exception:  # a model config that needs the running app to resolve: no count
        return None
    return _point_parameters(OmegaConf.to_yaml(model))


def areas_table(sweep_key: str | None, jobs: Sequence[Job], metric: str, title: str,
                extra_columns: Sequence[str] = (), slug: str | None = None) -> Table:
    """Rows = variants, columns = areas (ours, then the paper's where it has values)."""
    areas = ordered_areas([j for j in jobs if j.status == "ok"])
    with_paper = has_paper_values(sweep_key, metric)
    params = "params" in extra_columns
    with_std = seeded(jobs) > 1
    header, csv_header = ["Variant"], ["variant", "status"]
    if params:
        header += ["Params", "Params (paper)"]
        csv_header += ["params", "params_paper"]
    for area in areas:
        header.append(area_heading(area))
        csv_header += [area, f"{area}_std"] if with_std else [area]
        if with_paper and area in AREA_CODE:
            header.append("paper")
            csv_header.append(f"{area}_paper")
    csv_header.append("paper_sources")
    rows, csv_rows, sources = [], [], set()
    for job in jobs:
        row, csv_row, row_sources = [job.row], [job.row, job.status], set()
        if params:
            count = point_parameters(job) if job.config is not None else None
            cell, value, source = _paper_cell(sweep_key, "params", job.row, "-")
            row += [f"{count:,}" if count is not None else "-", cell]
            csv_row += ["" if count is None else count, value]
            row_sources |= {source} - {""}
        for area in areas:
            value, std = metric_value(job, area, metric), _std(job, area, metric)
            row.append(_ours(value, job, std=std))
            csv_row.append("" if value is None else round(value, 6))
            if with_std:
                csv_row.append("" if std is None else round(std, 6))
            if with_paper and area in AREA_CODE:
                cell, paper, source = _paper_cell(sweep_key, metric, job.row, AREA_CODE[area])
                row.append(cell)
                csv_row.append(paper)
                row_sources |= {source} - {""}
        csv_row.append(";".join(sorted(row_sources)))
        sources |= row_sources
        rows.append(row)
        csv_rows.append(csv_row)
    notes = [f"{metric_name(metric)}. " + _area_note(areas), _seed_note(jobs), *_source_notes(sources)]
    return Table(slug or metric_slug(metric), title, header, rows, csv_header, csv_rows, [n for n in notes if n])


def grid_table(sweep_key: str | None, jobs: Sequence[Job], metric: str, area: str, paper_area: str | None,
               title: str) -> Table:
    """Rows = ``paper_row``, columns = ``paper_column`` at one area; the paper's beside ours at ``paper_area``."""
    rows_order = list(dict.fromkeys(j.row for j in jobs))
    columns = list(dict.fromkeys(j.column or "-" for j in jobs))
    by_cell: dict[tuple[str, str], Job] = {(j.row, j.column or "-"): j for j in jobs}
    with_paper = area == paper_area and has_paper_values(sweep_key, metric)
    header, csv_header = ["Variant"], ["variant"]
    for column in columns:
        header.append(column)
        csv_header.append(column)
        if with_paper:
            header.append(f"{column} (paper)")
            csv_header.append(f"{column}_paper")
    rows, csv_rows, sources = [], [], set()
    for name in rows_order:
        row, csv_row = [name], [name]
        for column in columns:
            job = by_cell.get((name, column))
            value = metric_value(job, area, metric) if job is not None else None
            row.append(_ours(value, job, std=_std(job, area, metric)) if job is not None else "-")
            csv_row.append("" if value is None else round(value, 6))
            if with_paper:
                cell, paper, source = _paper_cell(sweep_key, metric, name, column)
                row.append(cell)
                csv_row.append(paper)
                sources |= {source} - {""}
        rows.append(row)
        csv_rows.append(csv_row)
    notes = [f"{metric_name(metric)} at {area_heading(area)}; columns: {', '.join(columns)}.", _seed_note(jobs),
             *_source_notes(sources)]
    notes = [n for n in notes if n]
    return Table(f"{metric_slug(metric)}_{area}", f"{title}: {area_heading(area)}", header, rows, csv_header, csv_rows,
                 notes)


def complexity_value(job: Job, keys: Sequence[str]) -> float | None:
    for key in keys:
        if job.complexity and job.complexity.get(key) is not None:
            return float(job.complexity[key])
    return None


def complexity_table(sweep_key: str | None, jobs: Sequence[Job], metric: str, area: str, title: str) -> Table:
    """Rows = variants; top-1 at ``area``, time per query, peak memory, size; the paper's beside each."""
    code = AREA_CODE.get(area, "-")
    header = ["Variant", f"{metric_name(metric)} {area_heading(area)}", "paper"]
    csv_header = ["variant", "status", metric, f"{metric}_paper"]
    columns = [c for c in COMPLEXITY_COLUMNS if any(complexity_value(j, c[2]) is not None for j in jobs)
               or has_paper_values(sweep_key, c[1])]
    for heading, key, _ in columns:
        header += [heading, "paper"]
        csv_header += [key, f"{key}_paper"]
    rows, csv_rows, devices, sources = [], [], set(), set()
    for job in jobs:
        value = metric_value(job, area, metric)
        cell, paper, source = _paper_cell(sweep_key, metric, job.row, code)
        row = [job.row, _ours(value, job, std=_std(job, area, metric)), cell]
        csv_row = [job.row, job.status, "" if value is None else value, paper]
        sources |= {source} - {""}
        for _, key, keys in columns:
            ours = complexity_value(job, keys)
            cell, paper, source = _paper_cell(sweep_key, key, job.row, "-")
            row += ["-" if ours is None else f"{ours:.2f}", cell]
            csv_row += ["" if ours is None else round(ours, 4), paper]
            sources |= {source} - {""}
        if job.complexity and job.complexity.get("device"):
            devices.add(str(job.complexity["device"]))
        rows.append(row)
        csv_rows.append(csv_row)
    measured = f"measured on {', '.join(sorted(devices))}" if devices else "no complexity measured"
    notes = [f"Time: median ms per query; memory: peak MiB of a forward (per query); size: MiB of the model's "
             f"tensors on the device (the paper's measure); batch 1, {measured}. The paper: an RTX 3090.",
             _seed_note(jobs), *_source_notes(sources)]
    notes = [n for n in notes if n]
    return Table(f"{metric_slug(metric)}_complexity", title, header, rows, csv_header, csv_rows, notes)


def metric_slug(metric: str) -> str:
    return metric.replace("@", "_at_").replace("%", "pct")


def sweep_tables(sweep_key: str | None, jobs: Sequence[Job], spec: dict[str, Any]) -> list[Table]:
    """The tables a sweep's ``report`` spec asks for, in the order they appear in the report."""
    layout = spec.get("table", "areas")
    metric = str(spec.get("metric", "recall@1"))
    title = str(spec.get("title") or sweep_key or "sweep")
    if layout == "grid":
        paper_area = str(spec.get("area", "test_grid"))
        areas = ordered_areas([j for j in jobs if j.status == "ok"])
        areas = [paper_area] + [a for a in areas if a != paper_area] if paper_area in areas or not areas else areas
        return [grid_table(sweep_key, jobs, metric, area, paper_area, title) for area in areas]
    if layout == "complexity":
        return [complexity_table(sweep_key, jobs, metric, str(spec.get("area", "test_grid")), title)]
    builders: list[Callable[[], Table]] = [
        lambda: areas_table(sweep_key, jobs, metric, title, extra_columns=spec.get("extra_columns") or ())]
    step = spec.get("route_step")
    if step and metric != f"route@{step}":
        route_metric = f"route@{int(step)}"
        builders.append(lambda: areas_table(sweep_key, jobs, route_metric, f"Route top-1 accuracy at step {step} (%)"))
    if spec.get("gains"):
        builders.append(lambda: gains_table(jobs, [tuple(pair) for pair in spec["gains"]], metric))
    tables = [build() for build in builders]
    if spec.get("note"):
        tables[0].notes.insert(0, str(spec["note"]))
    return tables


def gains_table(jobs: Sequence[Job], pairs: Sequence[tuple[str, str]], metric: str) -> Table:
    """Rows = differences ``better - worse`` between rows (``paper_row`` names), in points, per area and their mean;
    with three pairs or more a last row gives the first gain as a share (%) of the last (what part of it it carries).

    Each difference is paired seed by seed where the rows share seeds (``geoloc.report.seeds``), +- its spread.
    """
    by_row = {j.row: j for j in jobs}
    areas = ordered_areas([j for j in jobs if j.status == "ok"])
    header = ["Gain (points)", *(area_heading(a) for a in areas), "mean over areas"]
    csv_header = ["gain", *areas, *(f"{a}_std" for a in areas), "mean"]
    rows, csv_rows, gains = [], [], []
    for better, worse in pairs:
        a, b = by_row.get(better), by_row.get(worse)
        cells, values, stds = [], [], []
        for area in areas:
            diff = None
            if a is not None and b is not None and a.status == "ok" and b.status == "ok":
                diff = paired_difference(a, b, lambda run, area=area: metric_value(run, area, metric))
            values.append(None if diff is None else diff[0])
            stds.append(None if diff is None else diff[1])
            cells.append("-" if diff is None else (f"{diff[0]:+.2f}" if diff[1] is None
                                                   else f"{diff[0]:+.2f} ± {diff[1]:.2f}"))
        known = [v for v in values if v is not None]
        mean = sum(known) / len(known) if known and len(known) == len(values) else None
        gains.append((values, mean))
        rows.append([f"{better} − {worse}", *cells, "-" if mean is None else f"{mean:+.2f}"])
        csv_rows.append([f"{better} - {worse}", *("" if v is None else round(v, 6) for v in values),
                         *("" if s is None else round(s, 6) for s in stds), "" if mean is None else round(mean, 6)])
    if len(pairs) >= 3:
        (first, first_mean), (last, last_mean) = gains[0], gains[-1]
        shares = [None if f is None or w is None or w == 0 else 100.0 * f / w for f, w in zip(first, last, strict=True)]
        total = None if first_mean is None or not last_mean else 100.0 * first_mean / last_mean
        label = f"share of ({pairs[-1][0]} − {pairs[-1][1]}) carried by ({pairs[0][0]} − {pairs[0][1]}), %"
        rows.append([label, *("-" if s is None else f"{s:.0f}" for s in shares),
                     "-" if total is None else f"{total:.0f}"])
        csv_rows.append(["share_pct", *("" if s is None else round(s, 3) for s in shares), *([""] * len(areas)),
                         "" if total is None else round(total, 3)])
    notes = [f"Differences of {metric_name(metric)}, in points; ± the spread over seeds (paired) where there are "
             "seeds. A share is undefined where the whole gain is zero."]
    return Table(f"gains_{metric_slug(metric)}", "Gains between rows", header, rows, csv_header, csv_rows, notes)
