"""A tiny generated dataset (the prepare pipeline on a small synthetic city), once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import built_once, compose_config
from tests.training.runs import TINY_WORLD


def _prepare_tiny(where: Path) -> Path:
    from geoloc.prepare.pipeline import prepare_dataset

    cfg = compose_config("prepare", [*TINY_WORLD, f"dataset_dir={where / 'tiny'}"], output_dir=where)
    return prepare_dataset(cfg).path.parent


@pytest.fixture(scope="session")
def tiny_generated(tmp_path_factory) -> Path:
    """The dataset folder of a tiny synthetic city (see ``runs.TINY_WORLD``) written by the prepare pipeline."""
    return built_once(tmp_path_factory, "generated", _prepare_tiny)
