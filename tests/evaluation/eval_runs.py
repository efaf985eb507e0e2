"""Settings shared by the geoloc-eval / geoloc-localize tests: the tiny model, quick evaluation, a second city."""

from __future__ import annotations

import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
TEST_CONF = REPO / "tests" / "training" / "conf"

# The stand-in model of tests/training/conf/model/tiny.yaml at 32 x 64 panoramas, 32 tiles, 64-D embeddings.
TINY_MODEL = [f"hydra.searchpath=[file://{TEST_CONF}]", "model=tiny", "scale=cpu", "model.panorama_size=[32,64]",
              "model.tile_size=32", "model.embedding_dim=64", "data.num_workers=0", "data.batch_size=8",
              "data.eval_batch_size=16", "callbacks.model_summary=null", "callbacks.progress_bar=null",
              "+trainer.enable_progress_bar=false", "extras.print_config=false", "logger=none"]
# Fast evaluation settings shared by the tests (figures and complexity switched on where tested).
QUICK_EVAL = ["data.num_workers=0", "extras.print_config=false", "progress=false", "logger=none"]
QUICK_LOCALIZE = ["data.num_workers=0", "progress=false"]

# A second city the checkpoint never saw: another seed, fewer and smaller views, short routes.
SECOND_CITY = ["world.extent_m=500", "world.seed=11", "views.width=128", "views.height=64", "workers=1",
               "world.test_locations=30", "world.val_locations=10", "world.train_locations=20",
               "world.routes_per_area=30", "world.route_length=8", "contact_sheet.enabled=false"]


def eval_env() -> dict[str, str]:
    """Environment of a geoloc-eval subprocess: the stand-in model importable, one thread."""
    return {**os.environ, "PYTHONPATH": os.fspath(REPO), "OMP_NUM_THREADS": "1"}
