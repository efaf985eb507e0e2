"""`make demo`'s orchestration end to end on a tiny city: prepare, both trainings (one multirun), the report; reuse
and resume on a rerun; the trainings' multirun driven by stand-ins."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from geoloc.apps.demo import choose_precision, default_dataset_dir
from geoloc.report.demo_report import MODEL_LABELS, comparison, side_by_side_table, verdict
from tests.in_process import run_app_here

REPO = Path(__file__).resolve().parents[2]

# Three test areas of 30 locations with 12 routes of 12 steps, small panoramas, no contact sheets.
TINY_CITY = ["world.extent_m=600", "world.test_locations=30", "world.val_locations=20", "world.train_locations=40",
             "world.routes_per_area=12", "world.route_length=12", "views.width=128", "views.height=64",
             "contact_sheet.enabled=false", "workers=1"]
# The demo experiments, cut to a few batches of narrow models on small inputs (8-channel maps, 64-D embeddings,
# 32 x 64 panoramas, 32 tiles): the orchestration is under test, not the learning. One loader worker, as at
# scale=demo: the multirun's workers must be able to start it.
TINY_TRAINING = ["trainer.max_epochs=1", "+trainer.limit_train_batches=2", "+trainer.limit_val_batches=1",
                 "model.width=8", "model.embedding_dim=64", "model.panorama_size=[32,64]", "model.tile_size=32",
                 "data.batch_size=4", "data.eval_batch_size=30", "data.num_workers=1", "data.sampling.num_points=32",
                 "callbacks.progress_bar=null", "callbacks.model_summary=null", "+trainer.enable_progress_bar=false"]


def _listed(key: str, overrides: list[str]) -> str:
    """A list of overrides as one Hydra override: ``key=['a=1','b=2']`` (quoted, since they hold '=')."""
    return f"{key}=[" + ",".join(f"'{o}'" for o in overrides) + "]"


def _demo(tmp_path: Path, *extra: str, in_process: bool = False) -> subprocess.CompletedProcess:
    """geoloc-demo at the tiny sizes, as a command line, or with ``in_process`` through its Hydra entry in this
    process (tests/in_process.py: its stages are subprocesses all the same; one interpreter's imports fewer)."""
    args = [f"paths.output_root={tmp_path / 'outputs'}", f"paths.data_root={tmp_path / 'datasets'}",
            _listed("prepare_overrides", TINY_CITY), _listed("train_overrides", TINY_TRAINING), "precision=32-true",
            *extra]
    if in_process:
        return run_app_here("demo", *args, check=False)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
    return subprocess.run([sys.executable, "-m", "geoloc.apps.demo", *args], cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=600)


@pytest.mark.slow
def test_demo_end_to_end_then_reused(tmp_path):
    """Through geoloc-demo's Hydra entry in this process; the failed-training test below runs its command line."""
    done = _demo(tmp_path, in_process=True)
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
    # the two trainings were one multirun, each job's output in its own console.log
    assert "experiment=demo/safa_pol,demo/pixel_to_point" in (out / "multirun.yaml").read_text()
    for name in summary:
        assert f"metrics: {out / name / 'metrics.json'}" in (out / name / "console.log").read_text()

    # a rerun with the same settings reuses the city and the finished training, resumes the one interrupted after
    # its last checkpoint (a multirun of one job: nothing left to fit, it tests again), and writes the same summary
    record = out / "safa_pol" / "demo_stage.json"
    record.write_text(json.dumps({**json.loads(record.read_text()), "finished": False}))
    again = _demo(tmp_path, in_process=True)
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    assert "train pixel_to_point: reused the finished run of the same settings" in again.stdout
    assert "train safa_pol: resuming" in again.stdout and "train safa_pol: done in" in again.stdout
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
    # both jobs fail at once; the first to record its end is reported
    assert re.search(r"geoloc-demo: error: geoloc-train \((safa_pol|pixel_to_point)\) failed: ", done.stderr)
    assert "Traceback" not in done.stderr.split("geoloc-demo: error:")[-1]


def test_precision_choice():
    assert choose_precision("32-true") == "32-true"
    assert choose_precision("auto") in ("bf16-mixed", "32-true")


# Stands in for the trainings' multirun: ends the jobs in the order given (the last one first), each as the demo's
# job callback records it, after one CSV row of validation; a job named in FAIL fails instead, and the script then
# waits in a grandchild (a launcher's worker) until it is stopped.
FAKE_MULTIRUN = """
import json, os, subprocess, sys, time
fail = os.environ.get("FAIL")
for run in sys.argv[1:]:
    name = os.path.basename(run)
    os.makedirs(os.path.join(run, "csv"), exist_ok=True)
    with open(os.path.join(run, "csv", "metrics.csv"), "w") as f:
        f.write("epoch,val/recall@1\\n0,12.5\\n")
    record = json.load(open(os.path.join(run, "demo_stage.json")))
    if name == fail:
        open(os.path.join(run, "console.log"), "w").write("the job's own output\\n")
        record.update(error="no manifest.json", seconds=0.5)
    else:
        open(os.path.join(run, "metrics.json"), "w").write("{}")
        record.update(finished=True, seconds=1.5)
    json.dump(record, open(os.path.join(run, "demo_stage.json"), "w"))
    if name == fail:
        worker = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
        open(os.path.join(run, "worker.pid"), "w").write(str(worker.pid))
        time.sleep(600)
    time.sleep(0.3)
"""


def _jobs(tmp_path: Path) -> list:
    from geoloc.apps.demo_trainings import TrainingJob

    jobs = [TrainingJob(name, [f"experiment=demo/{name}", "dataset_dir='/data/x'"], None, tmp_path / name, False)
            for name in ("safa_pol", "pixel_to_point")]
    for job in jobs:
        job.prepare()
    return jobs


def test_stages_follow_the_models_order_whichever_training_ends_first(tmp_path):
    from geoloc.apps.demo_trainings import _run_multirun

    jobs = _jobs(tmp_path)
    lines, stages = [], {}
    cmd = [sys.executable, "-c", FAKE_MULTIRUN, str(jobs[1].run_dir), str(jobs[0].run_dir)]
    _run_multirun(jobs, cmd, tmp_path, None, lines.append, 1, poll_s=0.05, parallel=True, stages=stages)
    assert list(stages) == ["pixel_to_point", "safa_pol"]  # the order they ended in; the report reorders
    assert stages["safa_pol"] == {"name": "train safa_pol", "seconds": 1.5,
                                  "note": "trained and tested (in parallel with pixel_to_point)"}
    assert "train safa_pol: epoch 1/1, validation top-1 12.5 %" in lines
    assert [line for line in lines if "done in" in line] == [
        "train pixel_to_point: done in 1.5s (trained, tested on the test areas)",
        "train safa_pol: done in 1.5s (trained, tested on the test areas)"]
    assert all(job.ended()["finished"] for job in jobs)


def test_a_failed_job_stops_the_multirun_and_its_workers(tmp_path):
    from geoloc.apps.demo_trainings import _run_multirun
    from geoloc.errors import InputError

    jobs = _jobs(tmp_path)
    cmd = [sys.executable, "-c", FAKE_MULTIRUN, str(jobs[0].run_dir), str(jobs[1].run_dir)]
    env = os.environ.get("FAIL")
    os.environ["FAIL"] = "safa_pol"
    try:
        with pytest.raises(InputError, match=r"geoloc-train \(safa_pol\) failed: no manifest.json; its output: "):
            _run_multirun(jobs, cmd, tmp_path, None, lambda line: None, None, poll_s=0.05, parallel=True, stages={})
    finally:
        os.environ.pop("FAIL") if env is None else os.environ.update(FAIL=env)
    worker = int((jobs[0].run_dir / "worker.pid").read_text())
    with pytest.raises(ProcessLookupError):
        os.kill(worker, 0)  # the launcher's worker went with the multirun
    assert not (jobs[1].run_dir / "metrics.json").exists()  # the other job never got to finish


# A job's process as Hydra's run_job drives the demo's callback around the task (which prints, and writes metrics.json).
JOB_PROCESS = """
import os, sys
from pathlib import Path
from hydra.core.utils import JobReturn, JobStatus
from omegaconf import OmegaConf
from geoloc.apps.demo_trainings import DemoJobCallback
run, status = Path(sys.argv[1]), sys.argv[2]
config = OmegaConf.create({"hydra": {"runtime": {"output_dir": str(run)}}})
callback = DemoJobCallback()
callback.on_job_start(config, task_function=None)
print("printed by the job", flush=True)
os.write(2, b"written to stderr by a library\\n")
if status == "completed":
    (run / "metrics.json").write_text("{}")
    callback.on_job_end(config, JobReturn(status=JobStatus.COMPLETED, _return_value=0.5))
else:
    callback.on_job_end(config, JobReturn(status=JobStatus.FAILED, _return_value=ValueError("bad batch\\nmore")))
print("printed after the job", flush=True)
"""


def test_the_job_callback_keeps_the_output_and_records_the_end(tmp_path):
    from geoloc.apps.demo_trainings import TrainingJob

    job = TrainingJob("safa_pol", ["experiment=demo/safa_pol", "dataset_dir='/data/x'"], None, tmp_path, False)
    for status in ("completed", "failed"):
        job.prepare()
        done = subprocess.run([sys.executable, "-c", JOB_PROCESS, str(tmp_path), status], cwd=REPO,
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        assert done.stdout == "printed after the job\n" and done.stderr == ""
        assert job.console.read_text() == "printed by the job\nwritten to stderr by a library\n"
        end = job.ended()
        assert end["key"] == job.key and end["seconds"] >= 0
        if status == "completed":
            assert end["finished"] is True and "error" not in end
        else:
            assert end["error"] == "bad batch" and not end["finished"]


def test_a_changed_training_config_is_not_reused():
    from geoloc.apps.demo_trainings import training_config_digest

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
