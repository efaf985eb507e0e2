"""Running geoloc-prepare from tests, and the small synthetic city several tests share."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# A small synthetic city, quick to prepare: the dataset that the prepare, data and training tests share. Its three
# test areas and validation keep every location (46, 96, 48; 42); the training area is cut to the 96 locations
# nearest its centre (of 376: no test trains more than a few batches) and each contact sheet to one location, which
# halved the rendering stages (tiles, panoramas, contact sheets: 156 s -> 80 s on the loaded 2-core VM).
SMALL_CITY = [
    "world.extent_m=600",
    "world.seed=3",
    "world.train_locations=96",
    "views.width=256",
    "views.height=128",
    "contact_sheet.locations_per_area=1",
    "workers=2",
]


def run_prepare(dataset_dir: Path, overrides: Sequence[str] = (), check: bool = True,
                **kwargs) -> subprocess.CompletedProcess:
    """Run ``geoloc-prepare`` as users do (a subprocess of this interpreter), writing ``dataset_dir``."""
    cmd = [sys.executable, "-m", "geoloc.apps.prepare", f"dataset_dir={dataset_dir}",
           f"hydra.run.dir={dataset_dir.parent / (dataset_dir.name + '-run')}", *overrides]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    result = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=REPO, **kwargs)
    if check and result.returncode != 0:
        raise AssertionError(f"geoloc-prepare failed ({result.returncode}):\n{result.stderr[-3000:]}")
    return result


