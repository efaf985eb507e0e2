"""Whether our sweep reproduces the paper's directions: each row against the sweep's reference row, per column.

A direction is the sign of a difference the paper prints: row minus the reference row at one area (or one
point count of the sampling grid). The reference is ``report.reference``: a row for every row, or a mapping
row -> its reference (the optimizer sweep: each model with Adam against itself with ASAM); by default the
row with the paper's best mean value.
Ours is reproduced when it has the same sign and, where the rows have seeds, exceeds one standard
deviation of the seed noise (``geoloc.report.seeds.paired_difference``); with one seed the sign alone
decides. Verdicts: ``yes``, ``no`` (the opposite sign beyond the noise), ``noise`` (within one std), and
rows without a result on either side are not compared.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from geoloc.report.collect import Job
from geoloc.report.paper_numbers import AREA_CODE, paper_value
from geoloc.report.seeds import paired_difference
from geoloc.report.tables import metric_value, ordered_areas

SYMBOLS = {"yes": "✓", "no": "✗", "noise": "≈"}
LEGEND = "✓ the paper's direction reproduced, ✗ the opposite, ≈ within one std of the seed noise"


@dataclass(frozen=True)
class Direction:
    """One of the paper's differences (row - reference at ``column``) and ours, with its verdict."""

    metric: str
    row: str
    reference: str
    column: str          # an area code (HR, WS, US) or a point count of the grid
    paper: float
    ours: float
    noise: float | None  # one std of the difference over seeds (None: one seed)
    seeds: int

    @property
    def verdict(self) -> str:
        same = (self.ours > 0) == (self.paper > 0) and self.ours != 0
        if self.noise is not None and abs(self.ours) <= self.noise:
            return "noise"
        return "yes" if same else "no"

    @property
    def symbol(self) -> str:
        return SYMBOLS[self.verdict]


def _columns(spec: dict[str, Any], jobs: Sequence[Job]) -> list[tuple[str, str]]:
    """(paper column, our area) pairs the sweep's layout compares."""
    layout = spec.get("table", "areas")
    if layout in ("grid", "complexity"):
        area = str(spec.get("area", "test_grid"))
        if layout == "complexity":
            return [(AREA_CODE.get(area, "-"), area)]
        return [(c, area) for c in dict.fromkeys(j.column for j in jobs if j.column)]
    return [(AREA_CODE[a], a) for a in ordered_areas([j for j in jobs if j.status == "ok"]) if a in AREA_CODE]


def reference_row(sweep_key: str | None, metric: str, rows: Sequence[str], columns: Sequence[str],
                  chosen: str | None = None) -> str | None:
    """``chosen`` when given, else the row whose paper values (over ``columns``) have the best mean."""
    if chosen:
        return chosen
    best, best_mean = None, None
    for row in rows:
        values = [v.value for c in columns if (v := paper_value(sweep_key, metric, row, c)) is not None]
        if values and (best_mean is None or sum(values) / len(values) > best_mean):
            best, best_mean = row, sum(values) / len(values)
    return best


def sweep_directions(sweep_key: str | None, jobs: Sequence[Job], spec: dict[str, Any],
                     metric: str | None = None) -> list[Direction]:
    """Every direction of the paper this sweep's (seed-merged) jobs can be compared on, for ``metric``."""
    metric = metric or str(spec.get("metric", "recall@1"))
    grid = spec.get("table") == "grid"
    columns = _columns(spec, jobs)
    rows = list(dict.fromkeys(j.row for j in jobs))
    chosen = spec.get("reference")
    if isinstance(chosen, dict):
        pairs = [(str(row), str(ref)) for row, ref in chosen.items() if row in rows and ref in rows]
    else:
        reference = reference_row(sweep_key, metric, rows, [c for c, _ in columns], chosen)
        pairs = [] if reference is None else [(row, reference) for row in rows if row != reference]
    out = []
    for code, area in columns:
        def cell(row: str, code: str = code) -> Job | None:
            return next((j for j in jobs if j.row == row and (not grid or j.column == code)), None)

        for row, reference in pairs:
            ref_job, ref_paper = cell(reference), paper_value(sweep_key, metric, reference, code)
            job, paper = cell(row), paper_value(sweep_key, metric, row, code)
            if ref_job is None or ref_paper is None or ref_job.status != "ok":
                continue
            if job is None or paper is None or job.status != "ok" or paper.value == ref_paper.value:
                continue
            diff = paired_difference(job, ref_job, lambda run, area=area: metric_value(run, area, metric))
            if diff is None:
                continue
            out.append(Direction(metric, row, reference, code, paper.value - ref_paper.value, diff[0], diff[1],
                                 diff[2]))
    return out


def direction_cells(directions: Sequence[Direction], row: str) -> str:
    """A table cell: the symbols of one row's directions in column order, ``reference`` for a reference row; with
    several references the row's own is named."""
    mine = [d for d in directions if d.row == row]
    if not mine:
        return "reference" if any(d.reference == row for d in directions) else "-"
    several = len({d.reference for d in directions}) > 1
    return ("vs " + mine[0].reference + ": " if several else "") + " ".join(f"{d.column} {d.symbol}" for d in mine)
