"""callbacks.time_budget: the epochs and the cosine schedule fitted to trainer.max_time after epoch 0."""

from __future__ import annotations

import json

import lightning as L
import pytest
import torch
from lightning.pytorch.callbacks import Timer

from geoloc.errors import InputError
from geoloc.training.time_budget import TimeBudgetSchedule, fitted_epochs
from tests.training.standins import TinyDataModule
from tests.training.test_finetune import module


class FakeClock:
    """Each call returns the next reading: epoch 0 starts at 0 s and ends at ``epoch_s``."""

    def __init__(self, epoch_s: float) -> None:
        self.readings = iter([0.0, epoch_s])

    def __call__(self) -> float:
        return next(self.readings)


class LearningRates(L.Callback):
    def __init__(self) -> None:
        self.rates: list[float] = []

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        self.rates.append(pl_module.optimizers().optimizer.param_groups[0]["lr"])


def fit(tmp_path, asked: int, epoch_s: float, left_s: float) -> tuple[L.Trainer, list[float]]:
    timer = Timer(duration={"hours": 1})
    timer.time_remaining = lambda stage=None: left_s  # the time left when epoch 0 ends
    rates = LearningRates()
    trainer = L.Trainer(max_epochs=asked, limit_train_batches=2, limit_val_batches=1, num_sanity_val_steps=0,
                        accelerator="cpu", devices=1, logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False, default_root_dir=tmp_path,
                        callbacks=[TimeBudgetSchedule(clock=FakeClock(epoch_s)), timer, rates])
    trainer.fit(module(), datamodule=TinyDataModule(seed=0))
    return trainer, rates.rates


@pytest.mark.parametrize(("asked", "first", "left", "margin", "expected"), [
    (10, 10.0, 30.0, 1.0, 4), (10, 10.0, 39.9, 1.0, 4), (10, 10.0, 40.0, 1.0, 5), (3, 10.0, 100.0, 1.0, 3),
    (10, 10.0, 5.0, 1.0, 1), (10, 10.0, 40.0, 0.5, 3), (10, 10.0, -3.0, 1.0, 1)])
def test_fitted_epochs(asked, first, left, margin, expected):
    assert fitted_epochs(asked, first, left, margin) == expected


def test_a_run_that_does_not_fit_trains_fewer_epochs_on_a_complete_cosine(tmp_path):
    trainer, rates = fit(tmp_path, asked=10, epoch_s=10.0, left_s=30.0)
    assert trainer.current_epoch == 4 and trainer.max_epochs == 4
    # the schedule of a run started with 4 epochs: lr / 2 (1 + cos(pi e / 4)), e = 0..3
    probe = torch.optim.SGD([torch.zeros(1, requires_grad=True)], lr=1e-2)
    cosine = torch.optim.lr_scheduler.CosineAnnealingLR(probe, T_max=4)
    expected = []
    for _ in range(4):
        expected.append(probe.param_groups[0]["lr"])
        probe.step()
        cosine.step()
    assert rates == pytest.approx(expected)
    decision = json.loads((tmp_path / "time_budget.json").read_text())
    assert decision == {"asked_epochs": 10, "epochs": 4, "first_epoch_s": 10.0, "time_left_s": 30.0, "margin": 1.0}


def test_a_run_that_fits_is_unchanged(tmp_path):
    trainer, rates = fit(tmp_path, asked=3, epoch_s=1.0, left_s=100.0)
    assert trainer.current_epoch == 3
    assert rates[1] == pytest.approx(1e-2 / 2 * (1 + 0.5))  # T_max stays 3: cos(pi / 3) = 0.5
    assert json.loads((tmp_path / "time_budget.json").read_text())["epochs"] == 3


def test_the_decision_survives_a_resume():
    callback = TimeBudgetSchedule()
    callback.decision = {"asked_epochs": 10, "epochs": 4}
    restored = TimeBudgetSchedule()
    restored.load_state_dict(callback.state_dict())

    class Loop:
        max_epochs = 10

    class Trainer:
        fit_loop = Loop()

    restored.on_fit_start(Trainer(), None)
    assert Trainer.fit_loop.max_epochs == 4


def test_margin_outside_0_1_is_an_error():
    with pytest.raises(InputError, match="margin=1.5"):
        TimeBudgetSchedule(margin=1.5)
