"""Running a sweep file as users do (one ``python -m geoloc.apps.<app> -m sweep=<name>`` subprocess) at tiny sizes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
EXPERIMENTS = REPO / "conf" / "experiment" / "paper"
SWEEPS = REPO / "sweeps"

# scale=cpu shrunk to what still runs every model: 32 x 64 panoramas, 64 tiles (a 2 x 2 tile map, so SAFA
# and point-to-pixel have more than one cell), 32 points, 32-D embeddings, one training batch of 2, no
# validation, no checkpoints; the widths stay scale=cpu's, so that model=add's vectors still match.
TINY = ["scale=cpu", "model.embedding_dim=32", "model.panorama_size=[32,64]", "model.tile_size=64",
        "data.sampling.num_points=32", "data.batch_size=2", "data.eval_batch_size=64", "data.num_workers=0",
        "trainer.max_epochs=1", "+trainer.limit_train_batches=1", "+trainer.limit_val_batches=0", "callbacks=none",
        "+trainer.enable_checkpointing=false", "logger=none", "extras.print_config=false",
        "+trainer.enable_progress_bar=false", "+trainer.enable_model_summary=false"]
# One test area (46 locations) for most sweeps; a sweep that feeds the report test keeps all three.
ONE_AREA = ["data.test_areas=[test_grid]"]
# The complexity callback of the complexity sweeps, with fewer timed forwards.
QUICK_COMPLEXITY = ["callbacks.complexity.warmup=1", "callbacks.complexity.repeats=2"]


def run_app(app: str, *overrides: str, timeout: int = 600) -> subprocess.CompletedProcess:
    """``python -m geoloc.apps.<app> <overrides>`` from the repository root; fails the test with its stderr tail."""
    env = {**os.environ, "PYTHONPATH": os.fspath(REPO), "OMP_NUM_THREADS": "1", "WANDB_MODE": "offline"}
    done = subprocess.run([sys.executable, "-m", f"geoloc.apps.{app}", *overrides], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=timeout)
    if done.returncode != 0:
        raise AssertionError(f"geoloc-{app} {' '.join(overrides)} failed ({done.returncode}):\n{done.stderr[-4000:]}")
    return done


def run_report(sweep_dir: Path, tmp_path: Path) -> Path:
    """geoloc-report on a sweep folder, in this process (``geoloc-report <folder> print=false``: its report.md).

    In process: a report subprocess starts an interpreter and imports Hydra, the schemas and matplotlib again
    (2.4 s CPU of imports on the loaded development VM) for a few files' work; the command line's own form (the
    bare folder, exit status, one-line errors) is tested in test_report.py.
    """
    from geoloc.apps.report import report
    from tests.conftest import compose_config

    return report(compose_config("report", [f"sweep_dir={sweep_dir}", "print=false"], output_dir=tmp_path))


def sweep_rows(name: str) -> list[str]:
    """The experiment files a sweep file runs, in its order (read from the file itself)."""
    from omegaconf import OmegaConf

    params = OmegaConf.load(SWEEPS / f"{name}.yaml").hydra.sweeper.params
    return [item.strip() for item in str(params.experiment).split(",")]
