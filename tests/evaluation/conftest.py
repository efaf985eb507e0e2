"""Fixtures of the geoloc-eval / geoloc-localize tests: a tiny checkpoint trained once, a second small city."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.conftest import built_once, compose_config
from tests.evaluation.eval_runs import SECOND_CITY, TINY_MODEL


@pytest.fixture(scope="session")
def trained(prepared_dataset, tmp_path_factory) -> Path:
    """The run folder of geoloc-train (tiny model, 1 epoch of 2 batches) on ``prepared_dataset``.

    It holds ``checkpoints/best.ckpt`` and the training run's own test ``metrics.json``.
    """

    def train_tiny(where: Path) -> Path:
        import torch

        from geoloc.apps.train import train

        cfg = compose_config("train", [*TINY_MODEL, f"dataset_dir={prepared_dataset}", "trainer.max_epochs=1",
                                       "+trainer.limit_train_batches=2"], output_dir=where)
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            train(cfg)
        finally:
            torch.set_num_threads(threads)
        return where / "run"

    run = built_once(tmp_path_factory, "trained", train_tiny)
    assert (run / "checkpoints" / "best.ckpt").is_file()
    assert json.loads((run / "metrics.json").read_text())["areas"]
    return run


@pytest.fixture(scope="session")
def checkpoint(trained) -> Path:
    return trained / "checkpoints" / "best.ckpt"


@pytest.fixture(scope="session")
def second_city(tmp_path_factory) -> Path:
    """A complete dataset of another synthetic city (seed 11), written by the prepare pipeline."""
    def prepare_second(where: Path) -> Path:
        from geoloc.prepare.pipeline import prepare_dataset

        cfg = compose_config("prepare", [*SECOND_CITY, f"dataset_dir={where / 'second-city'}"], output_dir=where)
        return prepare_dataset(cfg).path.parent

    return built_once(tmp_path_factory, "second", prepare_second)
