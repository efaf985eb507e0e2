"""`make demo`'s orchestration end to end on a tiny city: prepare, both trainings, the report; reuse on a rerun."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from geoloc.apps.demo import choose_precision, default_dataset_dir
from geoloc.report.demo_report import MODEL_LABELS, comparison, side_by_side_table, verdict

REPO = Path(__file__).resolve().parents[2]

# Three test areas of 30 locations with 12 routes of 12 steps, small panoramas, no contact sheets.
TINY_CITY = ["world.extent_m=600", "world.test_locations=30", "world.val_locations=20", "world.train_locations=40",
             "world.routes_per_area=12", "world.route_length=12", "views.width=128", "views.height=64",
             "contact_sheet.enabled=false", "workers=1"]
# The demo experiments, cut to a few batches: the orchestration is under test, not the learning.
TINY_TRAINING = ["trainer.max_epochs=1", "+trainer.limit_train_batches=2", "+trainer.limit_val_batches=1",
                 "data.batch_size=4", "data.eval_batch_size=30", "data.num_workers=0", "data.sampling.num_points=32",
                 "callbacks.progress_bar=null", "callbacks.model_summary=null", "+trainer.enable_progress_bar=false"]


def _listed(key: str, overrides: list[str]) -> str:
    """A list of overrides as one Hydra override: ``key=['a=1','b=2']`` (quoted, since they hold '=')."""
    return f"{key}=[" + ",".join(f"'{o}'" for o in overrides) + "]"


def _demo(tmp_path: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "geoloc.apps.demo", f"paths.output_root={tmp_path / 'outputs'}",
           f"paths.data_root={tmp_path / 'datasets'}", _listed("prepare_overrides", TINY_CITY),
           _listed("train_overrides", TINY_TRAINING), "precision=32-true", *extra]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
    return subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_demo_end_to_end_then_reused(tmp_path):
    done = _demo(tmp_path)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    out = tmp_path / "outputs" / "demo"
    for stage in ("prepare: done in", "train safa_pol: done in", "train pixel_to_point: done in", "report: done in"):
        assert stage in done.stdout, done.stdout

    # summary.json: each model's metrics.json content under its model name
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary) == ["safa_pol", "pixel_to_point"]
    for name in summary:
        assert summary[name] == json.loads((out / name / "metrics.json").read_text())
        assert set(summary[name]["areas"]) == {"test_grid", "test_irregular", "test_riverside"}
        for metrics in summary[name]["areas"].values():
            assert metrics["num_queries"] == 30 and len(metrics["route_accuracy"]) == 12

    # report.md: the side-by-side table with the values of summary.json, the verdict, the figures
    report = (out / "report.md").read_text()
    result = comparison(summary)
    assert side_by_side_table(result) in report and verdict(result) in report
    grid = summary["pixel_to_point"]["areas"]["test_grid"]
    row = next(line for line in report.splitlines()
               if line.startswith(f"| test_grid | {MODEL_LABELS['pixel_to_point']} |"))
    cells = row.split(" | ")
    assert cells[2] == f"{grid['recall@1']:.1f}" and cells[7] == f"{grid['route_accuracy'][9]:.1f}"
    for area in ("test_grid", "test_irregular", "test_riverside"):
        for kind in ("top_percent", "recall_at_k", "routes"):
            figure = out / "figures" / f"{kind}_{area}.png"
            assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
            assert f"(figures/{kind}_{area}.png)" in report
    stages = json.loads((out / "demo.json").read_text())["stages"]
    assert [s["name"] for s in stages] == ["prepare", "train safa_pol", "train pixel_to_point", "report"]
    assert (tmp_path / "datasets" / default_dataset_dir_name()).is_dir()

    # a rerun with the same settings reuses both trainings and the city, and writes the same summary
    again = _demo(tmp_path)
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    assert again.stdout.count("reused the finished run of the same settings") == 2
    assert json.loads((out / "summary.json").read_text()) == summary


def default_dataset_dir_name() -> str:
    """The folder name the demo gives the tiny city: the default name with the prepare overrides appended."""
    from omegaconf import OmegaConf

    cfg = OmegaConf.create({"paths": {"data_root": "/x"}, "seed": 0, "prepare_overrides": TINY_CITY})
    return default_dataset_dir(cfg).name


def test_a_failed_training_is_reported_in_one_line(tmp_path):
    dataset = tmp_path / "empty"
    dataset.mkdir()
    done = _demo(tmp_path, f"dataset_dir={dataset}")
    assert done.returncode == 2
    assert "geoloc-demo: error: geoloc-train (safa_pol) failed" in done.stderr
    assert "Traceback" not in done.stderr.split("geoloc-demo: error:")[-1]


def test_precision_choice():
    assert choose_precision("32-true") == "32-true"
    assert choose_precision("auto") in ("bf16-mixed", "32-true")


class _StubJob:
    """A stand-in TrainingJob whose process ends after ``polls`` polls."""

    def __init__(self, name: str, polls: int, run_dir: Path) -> None:
        self.name, self.polls, self.run_dir = name, polls, run_dir
        self.mode, self.note, self.reported, self.seconds = "fresh", "trained and tested", 0, None
        self.console = run_dir / "console.log"

    def start(self, cwd, threads) -> None:
        self.threads = threads

    def poll(self):
        self.polls -= 1
        return 0 if self.polls <= 0 else None

    def finish(self) -> None:
        self.seconds = 1.0

    def stop(self) -> None:
        pass


def test_stages_follow_the_models_order_whichever_training_ends_first(tmp_path):
    from geoloc.apps.demo import Progress, run_trainings

    slow, fast = _StubJob("safa_pol", 3, tmp_path), _StubJob("pixel_to_point", 1, tmp_path)
    progress = Progress()
    run_trainings([slow, fast], parallel=True, cwd=tmp_path, progress=progress, poll_s=0.0)
    assert [s["name"] for s in progress.stages] == ["train safa_pol", "train pixel_to_point"]
    assert "in parallel with safa_pol" in progress.stages[1]["note"]
    assert slow.threads == fast.threads == max(1, (os.cpu_count() or 1) // 2)


def test_a_changed_training_config_is_not_reused():
    from geoloc.apps.demo import training_config_digest

    base = ["experiment=demo/safa_pol", "dataset_dir='/data/x'"]
    digest = training_config_digest(base)
    assert digest is not None and digest == training_config_digest([*base, "hydra.run.dir='/elsewhere'"])
    assert training_config_digest([*base, "trainer.max_epochs=3"]) != digest  # what an edited scale file does
    assert training_config_digest(["experiment=demo/pixel_to_point", "dataset_dir='/data/x'"]) != digest
    assert training_config_digest(["experiment=no/such/file"]) is None


def test_sigterm_unwinds_so_the_trainings_are_stopped():
    import signal

    from geoloc.apps.demo import _exit_on_sigterm

    before = signal.getsignal(signal.SIGTERM)
    try:
        _exit_on_sigterm()
        with pytest.raises(SystemExit) as stopped:
            os.kill(os.getpid(), signal.SIGTERM)
        assert stopped.value.code == 128 + signal.SIGTERM
    finally:
        signal.signal(signal.SIGTERM, before)


@pytest.mark.parametrize("top1,route,words", [
    (30.0, 95.0, "Goal met: the top-1 margin of at least 5 points is met (+20.0); the 2.5D model's route top-1 "
                 "accuracy at step 10 is 95.0 % (goal >= 90 %, met)."),
    (30.0, 76.4, "Goal partly met: the top-1 margin of at least 5 points is met (+20.0); the 2.5D model's route "
                 "top-1 accuracy at step 10 is 76.4 %, 13.6 points short of the goal of 90 %."),
    (12.0, 50.0, "Goal not met: the top-1 margin of 5 points is missed by 3.0 points (+2.0); the 2.5D model's "
                 "route top-1 accuracy at step 10 is 50.0 %, 40.0 points short of the goal of 90 %."),
])
def test_verdict_says_what_was_met(top1, route, words):
    def metrics(recall, at10):
        return {"recall@1": recall, "recall@5": recall, "recall@10": recall, "recall@1%": recall,
                "route_accuracy": [at10] * 40, "num_queries": 500}

    summary = {"safa_pol": {"areas": {"a": metrics(10.0, 40.0)}},
               "pixel_to_point": {"areas": {"a": metrics(top1, route)}}}
    text = verdict(comparison(summary))
    assert text.startswith("**Yes: 2.5D beat 2-D.**") and text.endswith(words)
