"""Every training sweep file runs as a real multirun (tiny sizes) and writes one job per row.

Run as ``geoloc-train -m sweep=<name>`` at ``sweep_runs.TINY`` sizes on the prepared small city, through the
app's own Hydra entry in this process (``tests/in_process.py``: the nine multiruns share this interpreter's torch
and Lightning imports; test_launchers.py runs the command line as a subprocess): every job trains one batch and
tests on the full area(s), so each folder holds the metrics.json that geoloc-report reads. The rows' own settings
(sampling counts, widths) are checked by test_experiments.py; here the tiny overrides replace the point counts,
everything else is the row's.
"""

from __future__ import annotations

import json
import re

import pytest
from omegaconf import OmegaConf

from tests.in_process import run_app_here
from tests.suite.paper_rows import DELTAS, MODELS
from tests.suite.sweep_runs import EXPERIMENTS, ONE_AREA, QUICK_COMPLEXITY, TINY, run_report, sweep_rows

pytestmark = pytest.mark.slow

# (optimizer and semantic_label run through the joblib and submitit_local launchers: test_launchers.py)
TRAIN_SWEEPS = {
    "fusion": ONE_AREA, "sampling": ONE_AREA, "encoders": ONE_AREA,
    "complexity": [*ONE_AREA, *QUICK_COMPLEXITY], "points": [*ONE_AREA, *QUICK_COMPLEXITY],
    "aggregation_polar": ONE_AREA, "categories": ONE_AREA,
    "single_vs_multi": [],  # all three test areas: geoloc-report draws its figures from it below
}
# Keys the tiny overrides replace (so a job's config cannot show the row's value there).
REPLACED = {"data.sampling.num_points"}


def run_sweep(name: str, dataset, tmp_path, *extra: str):
    out = tmp_path / "outputs"
    run_app_here("train", "-m", f"sweep={name}", *TINY, *TRAIN_SWEEPS[name], *extra, f"dataset_dir={dataset}",
            f"paths.output_root={out}")
    return out / "train" / "multirun" / name


def check_jobs(folder, name: str, areas: set[str]) -> list:
    """One finished job per row, in order, each named after its row file and configured as that row."""
    rows = sweep_rows(name)
    jobs = sorted((p for p in folder.iterdir() if re.match(r"^\d+_", p.name)), key=lambda p: int(p.name.split("_")[0]))
    assert [p.name.split(",")[0] for p in jobs] == [f"{i}_{r.rsplit('/', 1)[1]}" for i, r in enumerate(rows)]
    for job, row in zip(jobs, rows, strict=True):
        assert f"experiment={row}" in OmegaConf.load(job / ".hydra" / "overrides.yaml")
        cfg = OmegaConf.load(job / ".hydra" / "config.yaml")
        expected = OmegaConf.load(EXPERIMENTS.parent / f"{row}.yaml").paper_row
        assert cfg.paper_row == expected and cfg.sweep_name == name
        key = row.removeprefix("paper/")
        if key in MODELS:
            assert cfg.model.name == MODELS[key][0], row
        for option, value in DELTAS.get(key, {}).items():
            if option not in REPLACED:
                assert OmegaConf.select(cfg, option) == value, (row, option)
        metrics = json.loads((job / "metrics.json").read_text())
        assert set(metrics["areas"]) == areas and metrics["config_name"] == row
        for m in metrics["areas"].values():
            assert 0 <= m["recall@1"] <= m["recall@5"] <= m["recall@10"] <= 100 and m["route_accuracy"]
    return jobs


@pytest.mark.parametrize("name", [n for n in TRAIN_SWEEPS if n != "single_vs_multi"])
def test_training_sweep_runs_every_row(name, prepared_dataset, tmp_path):
    jobs = check_jobs(run_sweep(name, prepared_dataset, tmp_path), name, {"test_grid"})
    if name in ("complexity", "points"):
        for job in jobs:
            measured = json.loads((job / "complexity.json").read_text())
            assert measured["device"] == "cpu" and measured["median_ms"] > 0 and measured["params"] > 0
            assert measured["area"] == "test_grid" and measured["batch_size"] == 1


def test_single_vs_multi_sweep_and_its_report(prepared_dataset, tmp_path):
    """The figure sweep on all three test areas, then geoloc-report on its folder: table, CSV and figures."""
    folder = run_sweep("single_vs_multi", prepared_dataset, tmp_path)
    jobs = check_jobs(folder, "single_vs_multi", {"test_grid", "test_irregular", "test_riverside"})
    run_report(folder, tmp_path)
    report = folder / "report"
    text = (report / "report.md").read_text()
    assert "| Variant | test_riverside (Hudson River) | paper | test_irregular (Wall Street) | paper | " \
           "test_grid (Union Square) | paper |" in text
    route_table = text.split("### Route top-1 accuracy at step 10")[1]
    for job, label, paper, route_paper in zip(jobs, ("ES", "Ours (PointNet*)", "Ours (DGCNN*)"),
                                              ("48.62†", "65.38", "67.70"), ("87.20‡", "-", "91.40‡"), strict=True):
        areas = json.loads((job / "metrics.json").read_text())["areas"]
        assert f"| {label} | {areas['test_riverside']['recall@1']:.2f} | {paper} |" in text
        at_10 = areas["test_riverside"]["route_accuracy"][9]
        assert f"| {label} | {at_10:.2f} | {route_paper} |" in route_table
    assert "3 jobs: 3 finished, 0 failed, 0 missing" in text
    for area in ("test_grid", "test_irregular", "test_riverside"):
        assert (report / f"top_percent_{area}.png").stat().st_size > 10_000
        assert (report / f"routes_{area}.png").stat().st_size > 10_000
    assert (report / "recall_at_1.csv").is_file() and (report / "route_at_10.csv").is_file()


def test_a_failing_row_is_recorded_the_others_run_and_the_report_lists_it(prepared_dataset, tmp_path):
    """A row that is bad input (model.upsample on model=add) fails alone; the sweep goes on; geoloc-report says why."""
    out = tmp_path / "outputs"
    with pytest.raises(AssertionError, match="failed"):  # Hydra ends a sweep with a failed job in error
        run_app_here("train", "-m", "sweep=fusion", "experiment=paper/fusion/add,paper/fusion/pixel_to_point_upsampled",
                "++model.upsample=true", *TINY, *ONE_AREA, f"dataset_dir={prepared_dataset}",
                f"paths.output_root={out}")
    folder = out / "train" / "multirun" / "fusion"
    [failed] = folder.glob("0_add,*")
    [finished] = folder.glob("1_pixel_to_point_upsampled,*")
    assert not (failed / "metrics.json").exists() and (finished / "metrics.json").is_file()
    run_report(folder, tmp_path)
    text = (folder / "report" / "report.md").read_text()
    assert "2 jobs: 1 finished, 1 failed, 0 missing" in text
    assert "- job 0, Add: **failed**: geoloc-train: error: model=add (GlobalFusionModel) takes no key " \
           "model.upsample; PointToPixelModel and PixelToPointModel take it" in text
    assert "| Add | failed | 76.54 |" in text  # the paper's value stays beside the failed row
