"""One sweep folder -> ``report.md`` with the paper's table(s), CSV files and PNG figures, in a report folder.

A sweep run twice with different settings (``scale=cpu``, then ``scale=paper``) into the same folder
gets a section and a subfolder per setting, so numbers of different settings never share a table.
Jobs that failed or never started are listed with their folder and last error line. A row run with several
seeds (``seed=0,1,2``) is one row of mean +- spread (geoloc/report/seeds.py).
"""

from __future__ import annotations

import os
from pathlib import Path

from geoloc.files import atomic_write_text
from geoloc.naming import path_safe
from geoloc.report.collect import Job, Sweep
from geoloc.report.paper_numbers import DERIVATIONS, PAPER
from geoloc.report.seeds import merge_seeds
from geoloc.report.sweep_figures import sweep_figures
from geoloc.report.tables import Table, sweep_tables


def _problems(jobs: list[Job]) -> list[str]:
    bad = [j for j in jobs if j.status != "ok"]
    if not bad:
        return []
    lines = ["#### Failed or missing jobs", ""]
    for job in bad:
        where = f" (`{job.folder}`)" if job.folder else f" (overrides: `{' '.join(job.overrides)}`)"
        lines.append(f"- job {job.num}, {job.row}: **{job.status}**: {job.error}{where}")
    return [*lines, ""]


def _section(sweep: Sweep, jobs: list[Job], folder: Path, prefix: str) -> tuple[list[str], list[Table], list[Path]]:
    key = sweep.spec.get("paper") or sweep.name
    rows = merge_seeds(jobs)  # a row run with several seeds: one row, mean +- spread
    tables = sweep_tables(key, rows, sweep.spec)
    figures = sweep_figures(key, rows, sweep.spec, folder)
    lines: list[str] = []
    for table in tables:
        csv_path = table.write_csv(folder)
        lines += [table.markdown(), f"CSV: [{csv_path.name}]({prefix}{csv_path.name})", ""]
    lines += [f"![{p.stem}]({prefix}{p.name})" for p in figures]
    lines += [""] + _problems(jobs)
    return lines, tables, figures


def write_report(sweep: Sweep, folder: str | os.PathLike) -> Path:
    """Write ``report.md``, the tables as CSV and the figures as PNG into ``folder``; returns report.md's path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    counts = {s: sum(j.status == s for j in sweep.jobs) for s in ("ok", "failed", "missing")}
    title = sweep.spec.get("title") or sweep.name
    lines = [f"# {sweep.name}: {title}", "",
             f"Sweep folder: `{sweep.folder}`; {len(sweep.jobs)} jobs: {counts['ok']} finished, "
             f"{counts['failed']} failed, {counts['missing']} missing.", ""]
    settings = sweep.settings()
    key = sweep.spec.get("paper") or sweep.name
    rows = {j.row for j in sweep.jobs}
    # the derivation of every paper value of this sweep's rows that the text implies (marked †)
    derived = [row for row in DERIVATIONS if row in rows and any(
        v.source == "text" for metric in PAPER.get(key, {}).values() for v in metric.get(row, {}).values())]
    for setting, jobs in settings.items():
        if len(settings) > 1:
            sub = folder / path_safe(setting or "base")
            sub.mkdir(exist_ok=True)
            lines += [f"## {setting or 'no overrides'}", ""]
            section, _, _ = _section(sweep, jobs, sub, f"{sub.name}/")
        else:
            if setting:
                lines += [f"Setting: `{setting}`", ""]
            section, _, _ = _section(sweep, jobs, folder, "")
        lines += section
    if derived:
        lines += ["Derived paper values (†):", ""] + [f"- {row}: {DERIVATIONS[row]}." for row in derived] + [""]
    path = folder / "report.md"
    atomic_write_text(path, "\n".join(lines).rstrip() + "\n")
    return path
