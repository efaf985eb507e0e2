"""callbacks.time_budget: the epochs and the cosine schedule fitted to trainer.max_time after epoch 0."""

from __future__ import annotations

import json

import lightning as L
import pytest
import torch
from lightning.pytorch.callbacks import Timer

from geoloc.errors import InputError
from geoloc.training.time_budget import TimeBudgetSchedule, cosine_factor, fitted_epochs, steps_that_fit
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
                        callbacks=[TimeBudgetSchedule(schedule="epoch", clock=FakeClock(epoch_s)), timer, rates])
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
    callback = TimeBudgetSchedule(schedule="epoch")
    callback.decision = {"asked_epochs": 10, "epochs": 4}
    restored = TimeBudgetSchedule(schedule="epoch")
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


# -- schedule: step ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("left", "step", "boundary", "batch_idx", "per_epoch", "expected"), [
    (100.0, 10.0, 0.0, 0, 4, 10),    # no boundaries: left / step
    (100.0, 10.0, 15.0, 0, 4, 7),    # 7 steps + one epoch end + the final validation = 100 s; 8 would be 110 s
    (100.0, 10.0, 15.0, 3, 4, 5),    # ends at an epoch end: its validation is the final one (50 + 2 x 15 s)
    (5.0, 10.0, 0.0, 0, 4, 0),
    (100.0, 10.0, 200.0, 0, 4, 0),   # not even the final validation fits
])
def test_steps_that_fit(left, step, boundary, batch_idx, per_epoch, expected):
    assert steps_that_fit(left, step, boundary, batch_idx, per_epoch) == expected


def test_cosine_factor():
    assert [cosine_factor(p) for p in (-1.0, 0.0, 0.5, 1.0, 2.0)] == pytest.approx([1.0, 1.0, 0.5, 0.0, 0.0])


class SteadyClock:
    """Every reading is ``step_s`` later than the one before: each training step takes ``step_s``."""

    def __init__(self, step_s: float) -> None:
        self.now, self.step_s = 0.0, step_s

    def __call__(self) -> float:
        self.now += self.step_s
        return self.now


class Factors(L.Callback):
    """The module's per-step rate factor and the optimiser's rate as each step starts; validations run."""

    def __init__(self) -> None:
        self.factors: list[float | None] = []
        self.rates: list[float] = []
        self.validations = 0

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        self.factors.append(pl_module.lr_factor)
        self.rates.append(pl_module.optimizers().optimizer.param_groups[0]["lr"])

    def on_validation_end(self, trainer, pl_module) -> None:
        if not trainer.sanity_checking:
            self.validations += 1


def fit_steps(tmp_path, limit_s: float | None, step_s: float, asked: int = 10, batches: int = 4,
              min_epochs: int | None = None):
    clock = SteadyClock(step_s)
    callbacks = [TimeBudgetSchedule(schedule="step", clock=clock)]
    if limit_s is not None:
        timer = Timer(duration={"seconds": limit_s})
        timer.time_remaining = lambda stage=None: limit_s - clock.now  # the fake clock's time left
        callbacks.append(timer)
    factors = Factors()
    trainer = L.Trainer(max_epochs=asked, min_epochs=min_epochs, limit_train_batches=batches, limit_val_batches=1,
                        num_sanity_val_steps=0, accelerator="cpu", devices=1, logger=False,
                        enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False,
                        default_root_dir=tmp_path, callbacks=[*callbacks, factors])
    trainer.fit(module(), datamodule=TinyDataModule(seed=0))
    return trainer, factors, callbacks[0]


def test_a_step_schedule_anneals_to_zero_by_the_limit_and_stops_mid_epoch(tmp_path):
    # 10 s a step, a 95 s limit, epochs of 4 steps (boundaries cost nothing on this clock, 5 % kept until measured)
    trainer, seen, budget = fit_steps(tmp_path, limit_s=95.0, step_s=10.0)
    steps = len(seen.factors)
    assert budget.steps_done == steps == 9  # 9 x 10 s fit into 95 s; mid-epoch (the third epoch's first step)
    assert seen.validations == 3  # two epoch ends and the stop itself (mid-epoch: 9 = 2 x 4 + 1)
    # a cosine over all 40 steps asked until a step time is measured (after step 2); then 8 steps, as 5 % of the
    # limit is kept for each validation until a boundary is measured (0 s here), then 9; never rising
    assert seen.factors[:3] == pytest.approx([1.0, cosine_factor(1 / 40), cosine_factor(2 / 8)])
    assert seen.factors == sorted(seen.factors, reverse=True)
    assert seen.factors[-1] == pytest.approx(cosine_factor(8 / 9))
    assert set(seen.rates) == {1e-2}  # the epoch scheduler stood still: the factor is the schedule
    decision = json.loads((tmp_path / "time_budget.json").read_text())
    assert decision["schedule"] == "step" and decision["steps"] == 9 and decision["asked_steps"] == 40
    assert decision["step_s"] == 10.0 and decision["boundary_s"] == 0.0


def test_a_step_schedule_that_fits_keeps_every_step_asked(tmp_path):
    trainer, seen, budget = fit_steps(tmp_path, limit_s=1000.0, step_s=1.0, asked=3)
    assert budget.steps_done == 12 and trainer.current_epoch == 3
    assert seen.factors[-1] == pytest.approx(cosine_factor(11 / 12))  # one cosine over the 12 steps asked


def test_a_step_schedule_spans_at_least_trainer_min_epochs(tmp_path):
    # 3 steps fit into 35 s, but min_epochs=1 makes Lightning train the whole first epoch of 4: the cosine spans it
    trainer, seen, budget = fit_steps(tmp_path, limit_s=35.0, step_s=10.0, min_epochs=1)
    assert budget.steps_done == 4 and seen.validations == 1
    assert seen.factors[-1] == pytest.approx(cosine_factor(3 / 4))
    _, _, unbound = fit_steps(tmp_path / "free", limit_s=35.0, step_s=10.0)  # without it: 3 steps, mid-epoch
    assert unbound.steps_done == 3


def test_a_step_schedule_without_a_limit_leaves_the_epoch_schedule_alone(tmp_path):
    trainer, seen, _ = fit_steps(tmp_path, limit_s=None, step_s=1.0, asked=3)
    assert set(seen.factors) == {None}
    assert seen.rates[4] == pytest.approx(1e-2 / 2 * (1 + 0.5))  # epoch 1 of the cosine over 3 epochs


def test_the_measurements_survive_a_resume():
    budget = TimeBudgetSchedule(schedule="step")
    budget.steps_done, budget.step_times, budget.boundary_s, budget.planned, budget.progress = 7, [2.0], 3.0, 20, 0.35
    restored = TimeBudgetSchedule(schedule="step")
    restored.load_state_dict(budget.state_dict())
    assert (restored.steps_done, restored.step_times, restored.boundary_s, restored.planned, restored.progress) == (
        7, [2.0], 3.0, 20, 0.35)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"schedule": "steps"}, "schedule='steps'"), ({"reserve": 1.0}, "reserve=1.0")])
def test_bad_step_settings_are_one_clear_error(kwargs, message):
    with pytest.raises(InputError, match=message):
        TimeBudgetSchedule(**kwargs)
