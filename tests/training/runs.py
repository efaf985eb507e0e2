"""Shared settings of the training tests that run geoloc-train: the tiny world, the tiny model, the command."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
TEST_CONF = Path(__file__).resolve().parent / "conf"

# Three test areas of 39 locations (odd: two DDP ranks get a padded sampler), validation 30, training 64,
# 20 routes of 10 steps per test area.
TINY_WORLD = ["world.extent_m=600", "world.test_locations=39", "world.val_locations=30", "world.train_locations=64",
              "world.routes_per_area=20", "world.route_length=10", "contact_sheet.enabled=false"]

# The stand-in model of conf/model/tiny.yaml (tests/training/standins.py) and small inputs.
TINY_RUN = [f"hydra.searchpath=[file://{TEST_CONF}]", "model=tiny", "scale=cpu", "data.num_workers=0",
            "data.batch_size=8", "data.eval_batch_size=16", "data.sampling.num_points=64",
            "callbacks.model_summary=null", "callbacks.progress_bar=null", "+trainer.enable_progress_bar=false",
            "extras.print_config=false"]


def train_command(run_dir: Path, dataset: Path, *overrides: str) -> list[str]:
    """``python -m geoloc.apps.train`` with the tiny stand-in model on ``dataset``, writing to ``run_dir``."""
    return [os.fspath(REPO / ".venv" / "bin" / "python"), "-m", "geoloc.apps.train", *TINY_RUN,
            f"dataset_dir={dataset}", f"hydra.run.dir={run_dir}", *overrides]


def run_train(run_dir: Path, dataset: Path, *overrides: str, check: bool = True) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.fspath(REPO), "OMP_NUM_THREADS": "1"}
    done = subprocess.run(train_command(run_dir, dataset, *overrides), cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=600)
    if check and done.returncode != 0:
        raise AssertionError(f"geoloc-train failed ({done.returncode}):\n{done.stderr[-4000:]}")
    return done


def areas(run_dir: Path) -> dict:
    return json.loads((run_dir / "metrics.json").read_text())["areas"]
