"""benchmarks/run_sweeps.sh: which sweeps it runs with which command, and that a finished sweep is skipped (dry run)."""

from __future__ import annotations

import os
import subprocess
import sys

from tests.suite.sweep_runs import REPO
from tests.suite.test_report_results import _fusion


def test_the_runner_skips_a_finished_sweep_and_resumes_the_others(tmp_path):
    out = tmp_path / "outputs"
    _fusion(out)  # all six jobs of fusion at scale=laptop wrote metrics.json
    env = {**os.environ, "PYTHON": sys.executable, "PYTHONPATH": str(REPO)}
    done = subprocess.run(["bash", "benchmarks/run_sweeps.sh", "--dry-run", "--out", str(out), "--only",
                           "fusion culling heights"], cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = [line.split("] ", 1)[1] for line in done.stdout.splitlines()]
    checkpoint = f"{out}/train/multirun/fusion/5_pixel_to_point_upsampled,scale=laptop,seed=0/checkpoints/best.ckpt"
    python = env["PYTHON"]
    assert lines == [
        f"fusion: complete ({out}/train/multirun/fusion)",
        f"{python} -m geoloc.apps.eval -m sweep=culling ckpt_path='{checkpoint}' paths.output_root={out}",
        f"{python} -m geoloc.apps.train -m sweep=heights scale=laptop ckpt_path=last hydra/launcher=joblib "
        f"hydra.launcher.n_jobs=2 paths.output_root={out}",
        "done: docs/results.md"]
    # at another scale the same folder is not finished: fusion runs again, with its three seeds
    done = subprocess.run(["bash", "benchmarks/run_sweeps.sh", "--dry-run", "--out", str(out), "--only", "fusion",
                           "--scale", "cpu"], cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    assert "-m sweep=fusion scale=cpu seed=0,1,2 ckpt_path=last" in done.stdout
