"""geoloc-report on hand-written sweep folders: the table values exactly, the paper's beside them, problems listed."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from PIL import Image

from geoloc.apps.report import as_override
from geoloc.report.collect import collect_sweep, expand_jobs
from geoloc.report.sweep_report import write_report
from tests.suite.sweep_runs import REPO

FUSION_SPEC = {"title": "Fusion strategy", "paper": "fusion", "table": "areas", "metric": "recall@1",
               "figures": ["bars"]}


def _areas(hr: float, ws: float, us: float, routes: list[float]) -> dict:
    return {area: {"recall@1": value, "recall@5": min(100.0, 2 * value), "recall@10": 100.0, "recall@1%": value,
                   "route_accuracy": routes, "num_queries": 8}
            for area, value in (("test_grid", us), ("test_irregular", ws), ("test_riverside", hr))}


def _job(sweep: Path, folder: str, overrides: list[str], config: dict, metrics: dict | None = None,
         complexity: dict | None = None, log: str | None = None) -> None:
    job = sweep / folder
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
    (job / ".hydra" / "config.yaml").write_text(yaml.safe_dump(config))
    if metrics is not None:
        (job / "metrics.json").write_text(json.dumps(metrics))
    if complexity is not None:
        (job / "complexity.json").write_text(json.dumps(complexity))
    if log is not None:
        (job / "train.log").write_text(log)


def _multirun(sweep: Path, name: str, spec: dict, rows: list[str], command: list[str]) -> None:
    sweep.mkdir(parents=True, exist_ok=True)
    config = {"sweep_name": name, "report": spec,
              "hydra": {"sweeper": {"params": {"experiment": ",".join(rows)}}, "overrides": {"task": command}}}
    (sweep / "multirun.yaml").write_text(yaml.safe_dump(config))


@pytest.fixture
def fusion_sweep(tmp_path) -> Path:
    """Three rows: one finished, one failed (a log, no metrics.json), one never started (no folder)."""
    sweep = tmp_path / "multirun" / "fusion"
    rows = ["paper/fusion/concat", "paper/fusion/add", "paper/fusion/pixel_to_point_upsampled"]
    _multirun(sweep, "fusion", FUSION_SPEC, rows, ["sweep=fusion", "scale=cpu"])
    _job(sweep, "0_concat,scale=cpu", [f"experiment={rows[0]}", "sweep=fusion", "scale=cpu"],
         {"paper_row": "Concatenate", "report": FUSION_SPEC},
         {"areas": _areas(50.0, 25.0, 12.5, [10.0, 20.0, 30.0]), "config_name": rows[0], "ckpt_path": None})
    _job(sweep, "1_add,scale=cpu", [f"experiment={rows[1]}", "sweep=fusion", "scale=cpu"],
         {"paper_row": "Add", "report": FUSION_SPEC},
         log="[2026][geoloc.train][ERROR] - geoloc-train failed:\nRuntimeError: out of memory\n")
    return sweep


def test_expand_jobs_follows_hydra_basic_sweeper_order():
    jobs = expand_jobs({"experiment": "a, b"}, ["sweep=s", "seed=0,1", "trainer.max_epochs=true"])
    assert jobs == [["experiment=a", "sweep=s", "seed=0", "trainer.max_epochs=True"],
                    ["experiment=a", "sweep=s", "seed=1", "trainer.max_epochs=True"],
                    ["experiment=b", "sweep=s", "seed=0", "trainer.max_epochs=True"],
                    ["experiment=b", "sweep=s", "seed=1", "trainer.max_epochs=True"]]
    # the command re-sweeping a param of the sweep file replaces it (runs a subset of rows)
    assert expand_jobs({"experiment": "a,b,c"}, ["experiment=c"]) == [["experiment=c"]]


def test_an_ad_hoc_multirun_names_its_rows_by_the_swept_overrides(tmp_path):
    sweep = tmp_path / "adhoc"
    sweep.mkdir()
    command = ["model=es,safa", "scale=cpu"]
    (sweep / "multirun.yaml").write_text(yaml.safe_dump({"hydra": {"sweeper": {"params": {}},
                                                                   "overrides": {"task": command}}}))
    _job(sweep, "0_model=es,scale=cpu", ["model=es", "scale=cpu"], {}, {"areas": _areas(1.0, 2.0, 3.0, [])})
    collected = collect_sweep(sweep)
    assert [(j.row, j.status) for j in collected.jobs] == [("model=es", "ok"), ("model=safa", "missing")]
    text = write_report(collected, tmp_path / "r").read_text()
    assert "| model=es | 1.00 | 2.00 | 3.00 |" in text and "| model=safa | missing | missing | missing |" in text


def test_fusion_table_values_paper_beside_and_problems_listed(fusion_sweep, tmp_path):
    sweep = collect_sweep(fusion_sweep)
    assert [(j.num, j.row, j.status) for j in sweep.jobs] == [
        (0, "Concatenate", "ok"), (1, "Add", "failed"), (2, "Pixel-to-Point*", "missing")]
    assert "out of memory" in sweep.jobs[1].error
    path = write_report(sweep, tmp_path / "report")
    text = path.read_text()
    assert "| Variant | test_riverside (Hudson River) | paper | test_irregular (Wall Street) | paper | " \
           "test_grid (Union Square) | paper |" in text
    assert "| Concatenate | 50.00 | 63.38 | 25.00 | 56.98 | 12.50 | 74.10 |" in text
    assert "| Add | failed | 64.08 | failed | 56.26 | failed | 76.54 |" in text
    assert "| Pixel-to-Point* | missing | 67.70 | missing | 60.66 | missing | 82.96 |" in text
    assert "job 1, Add: **failed**" in text and "job 2, Pixel-to-Point*: **missing**" in text
    with open(tmp_path / "report" / "recall_at_1.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["variant", "status", "test_riverside", "test_riverside_paper", "test_irregular",
                       "test_irregular_paper", "test_grid", "test_grid_paper", "paper_sources"]
    assert rows[1] == ["Concatenate", "ok", "50.0", "63.38", "25.0", "56.98", "12.5", "74.1", "table"]
    assert rows[2][:3] == ["Add", "failed", ""] and rows[3][:3] == ["Pixel-to-Point*", "missing", ""]
    with Image.open(tmp_path / "report" / "bars.png") as image:
        assert image.format == "PNG" and image.width > 300


def test_grid_and_complexity_layouts(tmp_path):
    spec = {"title": "Sampling", "paper": "sampling", "table": "grid", "metric": "recall@1", "area": "test_grid",
            "figures": ["grid_lines"]}
    sweep = tmp_path / "sampling"
    rows = ["paper/sampling/fps_256", "paper/sampling/rps_256"]
    _multirun(sweep, "sampling", spec, rows, ["sweep=sampling"])
    for num, (row, label, value) in enumerate(((rows[0], "Farthest Point Sampling", 40.0),
                                               (rows[1], "Random Point Sampling", 20.0))):
        _job(sweep, f"{num}_{row.rsplit('/', 1)[1]}", [f"experiment={row}", "sweep=sampling"],
             {"paper_row": label, "paper_column": "256", "report": spec},
             {"areas": _areas(1.0, 2.0, value, [])})
    text = write_report(collect_sweep(sweep), tmp_path / "r1").read_text()
    assert "| Variant | 256 | 256 (paper) |" in text
    assert "| Farthest Point Sampling | 40.00 | 73.58 |" in text and "| Random Point Sampling | 20.00 | 49.72 |" in text
    assert (tmp_path / "r1" / "grid.png").is_file()

    spec = {"title": "Complexity", "paper": "complexity", "table": "complexity", "metric": "recall@1",
            "area": "test_grid", "figures": ["bars"]}
    sweep = tmp_path / "complexity"
    _multirun(sweep, "complexity", spec, ["paper/complexity/pixel_to_point"], ["sweep=complexity"])
    _job(sweep, "0_pixel_to_point", ["experiment=paper/complexity/pixel_to_point", "sweep=complexity"],
         {"paper_row": "Ours-2to3", "report": spec}, {"areas": _areas(1.0, 2.0, 30.0, [])},
         complexity={"median_ms": 12.345, "peak_memory_per_query_mb": 80.5, "cuda_size_mb": 54.25, "device": "cpu"})
    text = write_report(collect_sweep(sweep), tmp_path / "r2").read_text()
    assert "| Ours-2to3 | 30.00 | 82.96 | 12.35 | 5.62 | 80.50 | 88.81 | 54.25 | 164.93 |" in text
    assert "measured on cpu" in text and (tmp_path / "r2" / "complexity.png").is_file()


def test_derived_paper_values_are_marked_and_explained(tmp_path):
    spec = {"title": "Agg", "paper": "aggregation_polar", "table": "areas", "metric": "recall@1", "figures": []}
    sweep = tmp_path / "aggregation_polar"
    _multirun(sweep, "aggregation_polar", spec, ["paper/aggregation_polar/es"], ["sweep=aggregation_polar"])
    _job(sweep, "0_es", ["experiment=paper/aggregation_polar/es", "sweep=aggregation_polar"],
         {"paper_row": "ES", "report": spec}, {"areas": _areas(1.0, 2.0, 3.0, [])})
    text = write_report(collect_sweep(sweep), tmp_path / "r").read_text()
    # 48.62 and 42.42 from the gains the text states, 56.06 as printed in Table model_efficiency
    assert "| ES | 1.00 | 48.62† | 2.00 | 42.42† | 3.00 | 56.06 |" in text
    assert "† derived from a gain stated in the paper's text" in text and "- ES: Pixel-to-Point*" in text


def test_cli_takes_a_bare_folder_and_reports_bad_input_in_one_line(fusion_sweep, tmp_path):
    assert as_override(str(fusion_sweep)) == f"sweep_dir='{fusion_sweep}'"
    assert as_override("report_dir=/x") == "report_dir=/x" and as_override("--cfg") == "--cfg"
    done = subprocess.run([sys.executable, "-m", "geoloc.apps.report", str(fusion_sweep), "print=false"], cwd=REPO,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert (fusion_sweep / "report" / "report.md").is_file() and (fusion_sweep / "report" / "bars.png").is_file()
    assert "job 1 (Add): failed" in done.stdout + done.stderr
    missing = tmp_path / "nowhere"
    done = subprocess.run([sys.executable, "-m", "geoloc.apps.report", f"sweep_dir={missing}",
                           f"report_dir={tmp_path / 'r'}"], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1] == f"geoloc-report: error: {missing}: no such sweep folder " \
                                                   "(a geoloc-train -m / geoloc-eval -m output folder)"
