"""A tiny generated dataset (the prepare pipeline on a small synthetic city), once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import compose_config
from tests.training.runs import TINY_WORLD


@pytest.fixture(scope="session")
def tiny_generated(tmp_path_factory) -> Path:
    """The dataset folder of a tiny synthetic city (see ``runs.TINY_WORLD``) written by the prepare pipeline."""
    from geoloc.prepare.pipeline import prepare_dataset

    where = tmp_path_factory.mktemp("generated")
    cfg = compose_config("prepare", [*TINY_WORLD, f"dataset_dir={where / 'tiny'}"], output_dir=where)
    return prepare_dataset(cfg).path.parent
