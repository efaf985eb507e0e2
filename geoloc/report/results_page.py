"""Every sweep folder under a root -> one results page (``docs/results.md``): ours beside the paper's, a verdict per
direction, the sweeps' wall times and small PNG figures (``docs/results/<sweep>/``), a summary at the top.

    geoloc-report --all outputs --out docs/results      # finds outputs/{train,eval}/multirun/<sweep>/multirun.yaml

The sweeps are the sweep files' (``sweeps/*.yaml``), in the README's order; a sweep with no folder under the
root is listed as "not run yet" with its commands, never with numbers. Of a folder run at several settings
(``scale=laptop`` then ``scale=paper``) the setting with the most finished jobs is shown; of several folders
of one sweep (an evaluation sweep on two checkpoints) the newest. The wall time is the runner's record
(``wall_time.json``, written by benchmarks/run_sweeps.sh) or, without one, the span of the jobs' files.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from geoloc.errors import InputError
from geoloc.files import atomic_write_text
from geoloc.naming import CONF_DIR
from geoloc.report.collect import Job, Sweep, collect_sweep, composed_experiment
from geoloc.report.directions import LEGEND, Direction, direction_cells, sweep_directions
from geoloc.report.paper_numbers import DERIVATIONS, PAPER
from geoloc.report.seeds import merge_seeds
from geoloc.report.sweep_figures import sweep_figures
from geoloc.report.tables import Table, metric_slug, seeded, sweep_tables

# The README's sweep table order: the paper's tables, then its figures, the evaluation-only sweeps, beyond it.
SWEEP_ORDER = ("fusion", "sampling", "encoders", "semantic_label", "complexity", "points", "single_vs_multi",
               "aggregation_polar", "optimizer", "categories", "embedding_dim", "culling", "heights")
WALL_TIME_FILE = "wall_time.json"
FIGURE_WIDTH = 800  # pixels: the page's PNGs are committed, so they stay small
# What a scale sets, as (label, config key) pairs of the "what the scale leaves out" table.
SCALE_KEYS = (
    ("panorama encoder", "model.panorama_backbone.arch"), ("panorama encoder stages", "model.panorama_backbone.stages"),
    ("panorama encoder initialisation", "model.panorama_backbone.pretrained"),
    ("tile encoder", "model.tile_backbone.arch"), ("tile encoder initialisation", "model.tile_backbone.pretrained"),
    ("image feature width", "model.width"), ("embedding size", "model.embedding_dim"),
    ("panorama (height, width)", "model.panorama_size"), ("tile size", "model.tile_size"),
    ("points per crop", "data.sampling.num_points"), ("DGCNN neighbours k", "model.point_encoder.k"),
    ("batch (per process)", "data.batch_size"), ("epochs", "trainer.max_epochs"), ("precision", "trainer.precision"),
    ("optimiser", "optimizer._target_"), ("learning rate", "optimizer.lr"),
    ("points of the sampling and points rows (the paper's 256 / 512 / 1024 / 2048)", "point_counts"),
)
REFERENCE_EXPERIMENT = "paper/fusion/pixel_to_point_upsampled"  # the paper's model: the scale table's row


@dataclass
class SweepResult:
    """One sweep's page section: its folder (None: not run yet), seed-merged rows, directions, wall time."""

    name: str
    spec: dict[str, Any]
    header: list[str]
    sweep: Sweep | None = None
    setting: str = ""
    jobs: list[Job] | None = None
    rows: list[Job] | None = None
    directions: list[Direction] | None = None
    wall_s: float | None = None
    wall_source: str = ""
    others: list[str] | None = None
    error: str | None = None  # the folder could not be read (one line saying why)

    @property
    def finished(self) -> int:
        return sum(j.status == "ok" for j in self.jobs or [])


def sweep_file(name: str) -> tuple[dict[str, Any], list[str]]:
    """The ``report`` spec and the header comment (without the package line) of ``sweeps/<name>.yaml``."""
    path = CONF_DIR / "sweep" / f"{name}.yaml"
    text = path.read_text()
    header = [line[2:] if line.startswith("# ") else line[1:] for line in text.splitlines()
              if line.startswith("#") and "@package" not in line]
    header = header[:next((i for i, line in enumerate(header) if line.startswith("Jobs side by side")), len(header))]
    spec = OmegaConf.to_container(OmegaConf.load(path).get("report") or OmegaConf.create()) or {}
    return dict(spec), [line.rstrip() for line in header]


def find_sweep_folders(root: str | os.PathLike) -> dict[str, list[Path]]:
    """Sweep name -> its multirun folders under ``root`` (a folder with ``multirun.yaml``), newest first."""
    found: dict[str, list[Path]] = {}
    for path in sorted(Path(root).expanduser().rglob("multirun.yaml")):
        folder = path.parent
        if any(part == "report" for part in folder.relative_to(root).parts):
            continue
        name = OmegaConf.select(OmegaConf.load(path), "sweep_name", default=None) or folder.name
        found.setdefault(str(name), []).append(folder)
    for folders in found.values():
        folders.sort(key=lambda f: (f / "multirun.yaml").stat().st_mtime, reverse=True)
    return found


def wall_time(folder: Path, jobs: Sequence[Job]) -> tuple[float | None, str]:
    """(seconds, how known): the runner's ``wall_time.json`` (its runs summed), else the span of the jobs' files."""
    record = folder / WALL_TIME_FILE
    if record.is_file():
        runs = json.loads(record.read_text()).get("runs") or []
        seconds = [float(r["seconds"]) for r in runs if r.get("seconds") is not None]
        if seconds:
            return sum(seconds), f"{len(seconds)} run(s) of benchmarks/run_sweeps.sh"
    starts = [(j.folder / ".hydra" / "config.yaml").stat().st_mtime for j in jobs
              if j.folder is not None and (j.folder / ".hydra" / "config.yaml").is_file()]
    ends = [(j.folder / "metrics.json").stat().st_mtime for j in jobs if j.status == "ok"]
    if starts and ends:
        return max(ends) - min(starts), "span of the jobs' files"
    return None, ""


def hours(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    return f"{seconds / 3600:.1f} h" if seconds >= 3600 else f"{seconds / 60:.0f} min"


def read_sweep(name: str, folders: Sequence[Path]) -> SweepResult:
    spec, header = sweep_file(name)
    result = SweepResult(name, spec, header)
    if not folders:
        return result
    sweep = collect_sweep(folders[0])
    spec = {**sweep.spec, **spec}  # the layout is the sweep file's today (the folder's: where the file has none)
    settings = sweep.settings()
    setting, jobs = max(settings.items(), key=lambda kv: sum(j.status == "ok" for j in kv[1]))
    result.spec, result.sweep, result.setting, result.jobs = spec, sweep, setting, jobs
    result.rows = merge_seeds(jobs)
    key = spec.get("paper") or name
    result.directions = sweep_directions(key, result.rows, spec)
    if spec.get("route_step") and spec.get("table", "areas") == "areas":
        result.directions += sweep_directions(key, result.rows, spec, f"route@{int(spec['route_step'])}")
    result.wall_s, result.wall_source = wall_time(sweep.folder, sweep.jobs)
    result.others = [f"`{f}`" for f in folders[1:]] + [f"setting `{s or 'none'}` ({len(j)} jobs)"
                                                        for s, j in settings.items() if s != setting]
    return result


def _counts(directions: Sequence[Direction] | None) -> str:
    if not directions:
        return "-"
    return f"{sum(d.verdict == 'yes' for d in directions)} / {len(directions)}"


def _with_directions(table: Table, result: SweepResult) -> Table:
    """The table with a last column: each row's verdicts against the reference row (tables with paper values)."""
    spec = result.spec
    metric = str(spec.get("metric", "recall@1"))
    metrics = {metric_slug(metric): metric, f"{metric_slug(metric)}_complexity": metric,
               f"{metric_slug(metric)}_{spec.get('area', 'test_grid')}": metric}
    if spec.get("route_step"):
        metrics[metric_slug(f"route@{int(spec['route_step'])}")] = f"route@{int(spec['route_step'])}"
    if table.slug not in metrics:
        return table
    chosen = [d for d in result.directions or [] if d.metric == metrics[table.slug]]
    if not chosen:
        return table
    references = list(dict.fromkeys(d.reference for d in chosen))
    header = [*table.header, f"paper's direction vs {references[0]}" if len(references) == 1 else "paper's direction"]
    body = [[*row, direction_cells(chosen, row[0])] for row in table.rows]
    return Table(table.slug, table.title, header, body, table.csv_header, table.csv_rows, table.notes)


def _small_png(path: Path) -> None:
    """Shrink a figure to FIGURE_WIDTH pixels wide and 256 colours (the page's PNGs are committed)."""
    from PIL import Image

    with Image.open(path) as image:
        image.load()
        if image.width > FIGURE_WIDTH:
            image = image.resize((FIGURE_WIDTH, round(image.height * FIGURE_WIDTH / image.width)), Image.LANCZOS)
        image.convert("RGB").quantize(256).save(path, optimize=True)


def _section(result: SweepResult, out_dir: Path) -> list[str]:
    title = result.spec.get("title") or result.name
    lines = [f'<a id="{result.name}"></a>', "", f"## {result.name}: {title}", ""]
    about = result.header[:next((i for i, line in enumerate(result.header) if not line.strip()), len(result.header))]
    lines += [" ".join(line.strip() for line in about), ""] if about else []
    if result.error:
        return [*lines, f"**Not readable**: {result.error}", ""]
    if result.sweep is None:
        lines += ["**Not run yet.** Commands (the sweep file's):", "", "```", *_commands(result.header), "```", ""]
        return lines
    jobs = result.jobs or []
    counts = {s: sum(j.status == s for j in jobs) for s in ("ok", "failed", "missing")}
    rows = result.rows or []
    lines += [f"Folder `{result.sweep.folder}`, setting `{result.setting or 'none'}`; {len(jobs)} jobs: "
              f"{counts['ok']} finished, {counts['failed']} failed, {counts['missing']} missing; "
              f"seeds per row: {seeded(rows)}; wall time on this machine: {hours(result.wall_s)}"
              + (f" ({result.wall_source})." if result.wall_source else "."), ""]
    if result.others:
        lines += ["Also found, not shown: " + "; ".join(result.others) + ".", ""]
    key = result.spec.get("paper") or result.name
    for table in sweep_tables(key, rows, result.spec):
        lines += [_with_directions(table, result).markdown()]
    if result.directions:
        lines += [f"Directions of the paper reproduced: **{_counts(result.directions)}** ({LEGEND}; with one seed "
                  "the sign alone decides).", ""]
    elif PAPER.get(key):
        lines += ["No direction of the paper could be compared yet (rows missing on one side).", ""]
    derived = [row for row in DERIVATIONS if row in {j.row for j in rows}]
    if derived and PAPER.get(key):
        lines += ["Derived paper values (†): " + "; ".join(f"{r}: {DERIVATIONS[r]}" for r in derived) + ".", ""]
    folder = out_dir / result.name
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob("*.png"):
        old.unlink()
    for path in sweep_figures(key, rows, result.spec, folder):
        _small_png(path)
        lines += [f"![{result.name} {path.stem}]({out_dir.name}/{result.name}/{path.name})", ""]
    bad = [j for j in jobs if j.status != "ok"]
    if bad:
        lines += ["Failed or missing jobs:", ""]
        lines += [f"- job {j.num}, {j.row}: **{j.status}**: {j.error}" for j in bad] + [""]
    return lines


def _commands(header: Sequence[str]) -> list[str]:
    """The header's command lines (``geoloc-...``, with their ``\\`` continuations), without the comments under them."""
    out, going_on = [], False
    for line in header:
        text = line.strip()
        if going_on or text.startswith("geoloc-"):
            out.append(text)
        going_on = (going_on or text.startswith("geoloc-")) and text.endswith("\\")
    return out


def _value(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, list | tuple):
        return " x ".join(str(v) for v in value)
    if isinstance(value, dict):  # point_counts: the counts in the paper's order
        return " / ".join(str(v) for v in value.values())
    if isinstance(value, str) and "/" in value:  # a weights file: its name (the folder is the machine's)
        return Path(value).name
    return str(value)


def scale_table(results: Sequence[SweepResult], planned: str = "laptop") -> list[str]:
    """What our runs' scale leaves out against the paper's: the sizes of one finished row beside scale=paper's (before
    any row finished: the paper's model composed at ``scale=<planned>``, the runner's default)."""
    training = [r for r in results if r.rows and r.name not in ("embedding_dim", "culling")]
    done = [j for r in training for j in r.rows or [] if j.status == "ok" and j.config is not None]
    ours = next((j for j in done if j.experiment == REFERENCE_EXPERIMENT), done[0]) if done else None
    experiment = (ours.experiment if ours is not None else REFERENCE_EXPERIMENT) or REFERENCE_EXPERIMENT
    scale = ours.override("scale") or "paper" if ours is not None else planned
    paper = composed_experiment(experiment)
    mine_cfg = None if ours is not None else composed_experiment(experiment, "train", f"scale={scale}")

    def mine(key: str) -> Any:
        if ours is not None:
            return ours.select(key)
        value = OmegaConf.select(mine_cfg, key, throw_on_resolution_failure=False) if mine_cfg is not None else None
        return OmegaConf.to_container(value) if OmegaConf.is_config(value) else value

    lines = [f"The sizes of `{experiment}` as our sweeps ran it (`scale={scale}`) beside the paper's (`scale=paper`, "
             "FACTS.md \"Training\"); every row of a sweep shares them." if ours is not None else
             f"No training sweep has finished yet: the sizes `scale={scale}` gives `{experiment}` (what "
             "benchmarks/run_sweeps.sh runs) beside the paper's (`scale=paper`, FACTS.md \"Training\").", "",
             f"| setting | paper | ours (scale={scale}) |", "|---|---|---|"]
    for label, key in SCALE_KEYS:
        theirs = None if paper is None else OmegaConf.select(paper, key, throw_on_resolution_failure=False)
        theirs = OmegaConf.to_container(theirs) if OmegaConf.is_config(theirs) else theirs
        value = mine(key)
        if theirs is None and value is None:
            continue
        if key.endswith("_target_"):  # a class: its name
            theirs, value = (str(v).rsplit(".", 1)[-1] if v is not None else None for v in (theirs, value))
        lines.append(f"| {label} | {_value(theirs)} | {_value(value) if value is not None else 'none'} |")
    queries = sorted({int(a["num_queries"]) for a in ((ours.metrics if ours else None) or {}).get("areas", {}).values()
                      if a.get("num_queries")})
    lines += [f"| test locations per area | 5,000 | {', '.join(map(str, queries)) or '-'} |",
              "| training data | 98,767 StreetLearn locations (Manhattan, Pittsburgh), real OSM | "
              "the default synthetic city (realistic map-to-world gap) |",
              "| hardware | 4 GPUs (DDP), RTX 3090 for the complexity tables | one CPU core per job |", ""]
    return lines


def write_results(root: str | os.PathLike, out_dir: str | os.PathLike) -> Path:
    """Write ``<out_dir>.md`` (e.g. docs/results.md) and its figures into ``out_dir``; returns the page's path."""
    root, out_dir = Path(root).expanduser(), Path(out_dir)
    found = find_sweep_folders(root) if root.is_dir() else {}
    results = []
    for name in SWEEP_ORDER:
        try:
            results.append(read_sweep(name, found.get(name, [])))
        except InputError as e:  # one bad folder (a half-written file) does not hide the other sweeps
            spec, header = sweep_file(name)
            results.append(SweepResult(name, spec, header, error=str(e)))
    out_dir.mkdir(parents=True, exist_ok=True)
    sections = [line for result in results for line in _section(result, out_dir)]
    lines = ["# Results: the paper's ablations regenerated by the suite's sweeps on this machine", "",
             f"Written by `geoloc-report --all {root} --out {out_dir}` from the sweep folders under `{root}`: "
             "ours beside the paper's numbers in its layouts, each of the paper's directions (a row against the "
             "sweep's reference row, per area) marked reproduced or not. Sweeps not run yet are listed as such; "
             "no number here is typed in by hand.", "", "## Summary", "",
             "| sweep | jobs finished | seeds | directions reproduced | wall time |", "|---|---:|---:|---:|---:|"]
    for r in results:
        link = f"[{r.name}](#{r.name})"
        if r.error:
            lines.append(f"| {link} | not readable | - | - | - |")
            continue
        if r.sweep is None:
            lines.append(f"| {link} | not run yet | - | - | - |")
            continue
        beyond = "" if PAPER.get(r.spec.get("paper") or r.name) else " (no paper numbers)"
        lines.append(f"| {link} | {r.finished} / {len(r.jobs or [])} | {seeded(r.rows or [])} | "
                     f"{_counts(r.directions)}{beyond} | {hours(r.wall_s)} |")
    compared = [d for r in results for d in r.directions or []]
    lines += ["", f"All sweeps: **{_counts(compared)}** directions reproduced ({LEGEND}).", "",
              "## What the scale leaves out", "", *scale_table(results), *sections]
    page = out_dir.parent / f"{out_dir.name}.md"
    atomic_write_text(page, re.sub(r"\n{3,}", "\n\n", "\n".join(lines)).rstrip() + "\n")
    return page
