"""The learning-rate schedule fitted to a time limit (``trainer.max_time``), per step or per epoch.

Lightning's ``trainer.max_time`` stops a fit when time runs out, wherever the schedule is: on a slow CPU the
demo's 7-epoch cosine was cut after 3 epochs with the learning rate still at 60 % of its peak. With this
callback (``callbacks.time_budget``, on in the demo's experiments) the schedule ends at zero inside the limit
on any machine; without ``max_time``, or when everything asked fits, nothing changes.

``schedule: step`` (the default): before each step the run estimates, from the step time and the
epoch-boundary time (validation, checkpoint, loader restart) measured so far, how many steps fit into the time
left; the rate follows one cosine over that many steps (the module's ``lr_factor``; its epoch scheduler stands
still), and when they are done it stops, validates and checkpoints, mid-epoch if need be (never before
``trainer.min_epochs``). This is the budget-aware decay of Li et al., "Budgeted training" (ICLR 2020): anneal to
zero by the deadline, whatever the epoch count. What it measured goes to ``<run>/time_budget.json``.

``schedule: epoch``: the run measures its first epoch (training and validation); if the epochs asked do not
fit into the time left it trains ``1 + floor(left / first epoch)`` epochs on a cosine of that length
(``T_max = warm-up.cosine_epochs(epochs)``), decided once at the end of epoch 0 before the scheduler's first
step, written to ``<run>/time_budget.json`` and kept in the checkpoints (a resumed run trains the same epochs).
An epoch that would not fit is not started, which wastes up to an epoch of a short limit (4-5 of the demo's 15
minutes on a CPU without bf16). Not in Lightning (its ``Timer`` only stops); written here.
"""

from __future__ import annotations

import json
import logging
import math
import statistics
import time
from pathlib import Path
from typing import Any

import lightning as L
from lightning.pytorch.callbacks import Timer

from geoloc.errors import InputError
from geoloc.files import atomic_write_text

log = logging.getLogger(__name__)


SCHEDULES = ("epoch", "step")


def steps_that_fit(left_s: float, step_s: float, boundary_s: float, batch_idx: int, batches_per_epoch: int) -> int:
    """The most steps that fit into ``left_s`` seconds at ``step_s`` a step, when every epoch end crossed costs
    ``boundary_s`` (validation etc.) and the stop itself one more (its validation), unless it falls on an epoch
    end. ``batch_idx``: the next step's index in its epoch.

    The cost of s steps never decreases with s, so a bisection finds the largest s that fits."""
    if step_s <= 0:
        return 0
    per_epoch = max(1, int(batches_per_epoch))

    def cost(steps: int) -> float:
        ends = (batch_idx + steps) // per_epoch
        last = steps > 0 and (batch_idx + steps) % per_epoch != 0
        return steps * step_s + (ends + last) * boundary_s

    lo, hi = 0, max(0, math.floor(left_s / step_s))
    while lo < hi:
        mid = (lo + hi + 1) // 2
        lo, hi = (mid, hi) if cost(mid) <= left_s else (lo, mid - 1)
    return lo


def cosine_factor(progress: float) -> float:
    """The rate's multiplier at ``progress`` in [0, 1] of a cosine from 1 down to 0."""
    p = min(1.0, max(0.0, float(progress)))
    return 0.5 * (1.0 + math.cos(math.pi * p))


def fitted_epochs(asked: int, first_epoch_s: float, left_s: float, margin: float = 1.0) -> int:
    """Epochs in all when the first took ``first_epoch_s`` and ``left_s`` remain: ``1 + floor(margin * left /
    first)``, at least 1 and at most ``asked``."""
    if first_epoch_s <= 0:
        return asked
    more = math.floor(max(0.0, left_s) * margin / first_epoch_s)
    return max(1, min(int(asked), 1 + more))


class TimeBudgetSchedule(L.Callback):
    """Fits the schedule to ``trainer.max_time``: the epoch count after epoch 0 (``schedule: epoch``) or the
    step count before every step (``schedule: step``); module docstring.

    margin (0, 1]: scales the time left before dividing (1: what fits at the pace measured).
    reserve (0, 1): the share of the limit kept for the final validation until an epoch boundary was measured
    (step mode). ``clock``: seconds (tests pass a fake one).
    """

    def __init__(self, margin: float = 1.0, schedule: str = "step", reserve: float = 0.05,
                 clock=time.perf_counter) -> None:
        if not 0.0 < float(margin) <= 1.0:
            raise InputError(f"callbacks.time_budget.margin={margin}: must be in (0, 1]")
        if schedule not in SCHEDULES:
            raise InputError(f"callbacks.time_budget.schedule={schedule!r}: must be one of {', '.join(SCHEDULES)}")
        if not 0.0 <= float(reserve) < 1.0:
            raise InputError(f"callbacks.time_budget.reserve={reserve}: must be in [0, 1)")
        self.margin, self.schedule, self.reserve = float(margin), schedule, float(reserve)
        self.clock = clock
        self.decision: dict[str, Any] | None = None
        self._start: float | None = None
        # step mode: what was measured (kept in checkpoints, so a resumed run plans with it)
        self.steps_done = 0
        self.step_times: list[float] = []   # seconds between consecutive step ends inside an epoch (last 50)
        self.boundary_s: float | None = None  # from the last step end of an epoch to the first of the next
        self.planned = 0                    # total steps of the cosine (the latest plan)
        self.progress = 0.0                 # along the cosine, in [0, 1]
        self._last_end: float | None = None
        self._epoch_end: float | None = None

    @staticmethod
    def _timer(trainer: L.Trainer) -> Timer | None:
        return next((c for c in trainer.callbacks if isinstance(c, Timer)), None)

    def _budget(self, trainer: L.Trainer) -> tuple[float, float] | None:
        """(limit, time left) in seconds of fitting, or None without ``max_time``."""
        timer = self._timer(trainer)
        if timer is None or getattr(timer, "_duration", None) is None:
            return None
        return float(timer._duration), float(timer.time_remaining("train") or 0.0)

    def on_fit_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if self.schedule == "step":
            if self._budget(trainer) is not None:
                pl_module.lr_factor = 1.0  # the module stops stepping its epoch scheduler (it follows lr_factor)
            return
        if self.decision is not None:  # resumed: the epochs decided before the interruption
            trainer.fit_loop.max_epochs = int(self.decision["epochs"])

    # -- schedule: epoch ------------------------------------------------------------------------------
    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if self.schedule == "epoch" and trainer.current_epoch == 0 and self.decision is None:
            self._start = self.clock()
        self._last_end = None  # the first step of an epoch carries the boundary, not a step time

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if self.schedule == "step":
            self._epoch_end = self._last_end
            return
        # Callbacks run before the module's on_train_epoch_end, which steps the scheduler for epoch 1.
        timer = self._timer(trainer)
        if trainer.current_epoch != 0 or self.decision is not None or self._start is None or timer is None:
            return
        first = self.clock() - self._start
        left = float(timer.time_remaining("train") or 0.0)
        asked = int(trainer.max_epochs)
        epochs = fitted_epochs(asked, first, left, self.margin)
        self.decision = {"asked_epochs": asked, "epochs": epochs, "first_epoch_s": round(first, 1),
                         "time_left_s": round(left, 1), "margin": self.margin}
        if epochs < asked:
            trainer.fit_loop.max_epochs = epochs
            self._refit_schedule(pl_module, epochs)
            log.info("time budget: epoch 0 took %.0f s and %.0f s are left, so %d epochs of the %d asked fit; "
                     "the cosine schedule is fitted to %d epochs", first, left, epochs, asked, epochs)
        self._write(trainer)

    @staticmethod
    def _refit_schedule(pl_module: L.LightningModule, epochs: int) -> None:
        scheduler = pl_module.lr_schedulers()
        if scheduler is None or not hasattr(scheduler, "T_max"):
            return
        warmup = getattr(pl_module, "warmup", None)
        # an epoch warm-up longer than the epochs that fit leaves the cosine one (never stepped) epoch
        scheduler.T_max = max(1, epochs - warmup.epochs) if warmup is not None else epochs
        # last_epoch is 0 here, so this is the schedule a run built with this T_max follows

    # -- schedule: step -------------------------------------------------------------------------------
    def _step_s(self) -> float | None:
        return statistics.median(self.step_times) if self.step_times else None

    def _plan(self, trainer: L.Trainer, batch_idx: int) -> int:
        """Total steps of the cosine: those done plus those that fit into the time left, at most all asked."""
        limit, left = self._budget(trainer)
        per_epoch = int(trainer.num_training_batches)
        asked = int(trainer.max_epochs) * per_epoch if trainer.max_epochs and trainer.max_epochs > 0 else None
        step_s = self._step_s()
        if step_s is None:  # nothing measured yet: a cosine over every step asked (nearly flat at its start)
            return asked if asked is not None else self.steps_done + 1
        boundary = self.boundary_s if self.boundary_s is not None else self.reserve * limit
        fit = self.steps_done + steps_that_fit(left * self.margin, step_s, boundary, batch_idx, per_epoch)
        # trainer.min_epochs (1 in conf/trainer/default.yaml) outranks the limit: Lightning does not stop before
        at_least = int(trainer.fit_loop.min_epochs or 0) * per_epoch
        return max(self.steps_done + 1, at_least, min(fit, asked) if asked is not None else fit)

    def on_train_batch_start(self, trainer: L.Trainer, pl_module: L.LightningModule, batch: Any,
                             batch_idx: int) -> None:
        if self.schedule != "step" or self._budget(trainer) is None:
            return
        self.planned = self._plan(trainer, batch_idx)
        # a plan that grows (steps got faster) must not raise the rate again: the progress only moves forward
        self.progress = max(self.progress, self.steps_done / max(1, self.planned))
        factor = cosine_factor(self.progress)
        if trainer.world_size > 1:  # every rank takes rank 0's rate
            factor = float(trainer.strategy.broadcast(factor, src=0))
        pl_module.lr_factor = factor

    def on_train_batch_end(self, trainer: L.Trainer, pl_module: L.LightningModule, outputs: Any, batch: Any,
                           batch_idx: int) -> None:
        if self.schedule != "step" or self._budget(trainer) is None:
            return
        now = self.clock()
        if self._last_end is not None:
            self.step_times = (self.step_times + [now - self._last_end])[-50:]
        elif self._epoch_end is not None and self._step_s() is not None:
            self.boundary_s = max(0.0, now - self._epoch_end - self._step_s())
            self._epoch_end = None
        self._last_end = now
        self.steps_done += 1
        stop = self.steps_done >= self.planned and self._step_s() is not None
        if trainer.world_size > 1:
            stop = bool(trainer.strategy.broadcast(stop, src=0))
        if stop and not trainer.should_stop:
            trainer.should_stop = True  # Lightning validates and checkpoints before it stops (mid-epoch too)
            log.info("time budget: %d steps done, the cosine is at its end; stopping to validate",
                     self.steps_done)

    def on_train_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if self.schedule != "step" or self._budget(trainer) is None:
            return
        per_epoch = int(trainer.num_training_batches)
        step_s = self._step_s()
        self.decision = {
            "schedule": "step", "asked_epochs": int(trainer.max_epochs),
            "asked_steps": int(trainer.max_epochs) * per_epoch,
            "steps": self.steps_done, "epochs": round(self.steps_done / max(1, per_epoch), 2),
            "step_s": None if step_s is None else round(step_s, 3),
            "boundary_s": None if self.boundary_s is None else round(self.boundary_s, 1),
            "limit_s": round(self._budget(trainer)[0], 1), "margin": self.margin}
        self._write(trainer)

    def _write(self, trainer: L.Trainer) -> None:
        root = getattr(trainer, "default_root_dir", None)
        if trainer.is_global_zero and root:
            atomic_write_text(Path(root) / "time_budget.json", json.dumps(self.decision, indent=2) + "\n")

    def state_dict(self) -> dict[str, Any]:
        return {"decision": self.decision, "steps_done": self.steps_done, "step_times": list(self.step_times),
                "boundary_s": self.boundary_s, "planned": self.planned, "progress": self.progress}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.decision = state_dict.get("decision")
        self.steps_done = int(state_dict.get("steps_done", 0))
        self.step_times = list(state_dict.get("step_times", []))
        self.boundary_s = state_dict.get("boundary_s")
        self.planned = int(state_dict.get("planned", 0))
        self.progress = float(state_dict.get("progress", 0.0))
