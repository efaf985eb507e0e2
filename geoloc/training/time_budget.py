"""The epoch count and cosine schedule fitted to a time limit, from the first epoch's measured time.

Lightning's ``trainer.max_time`` stops a fit when time runs out, wherever the schedule is: on a slow CPU the
demo's 7-epoch cosine was cut after 3 epochs with the learning rate still at 60 % of its peak. With this
callback (``callbacks.time_budget``, on in the demo's experiments) the run measures how long its first
epoch took (training and validation), and if the epochs asked for do not fit into the time left, it trains
``1 + floor(left / first epoch)`` epochs instead and gives the cosine schedule that length
(``T_max = warm-up.cosine_epochs(epochs)``), so the schedule ends at zero inside the limit on any machine.
The decision is taken once, at the end of epoch 0 before the scheduler's first step (so the schedule is
exactly the one a run started with that many epochs would have), written to ``<run>/time_budget.json``
and kept in the checkpoints, so a resumed run trains the same number of epochs. Without ``max_time``, or
when everything fits, nothing changes. Not in Lightning (its ``Timer`` only stops); written here.
"""

from __future__ import annotations

import json
import logging
import math
import time
from pathlib import Path
from typing import Any

import lightning as L
from lightning.pytorch.callbacks import Timer

from geoloc.errors import InputError
from geoloc.files import atomic_write_text

log = logging.getLogger(__name__)


def fitted_epochs(asked: int, first_epoch_s: float, left_s: float, margin: float = 1.0) -> int:
    """Epochs in all when the first took ``first_epoch_s`` and ``left_s`` remain: ``1 + floor(margin * left /
    first)``, at least 1 and at most ``asked``."""
    if first_epoch_s <= 0:
        return asked
    more = math.floor(max(0.0, left_s) * margin / first_epoch_s)
    return max(1, min(int(asked), 1 + more))


class TimeBudgetSchedule(L.Callback):
    """Fits ``max_epochs`` and the cosine ``T_max`` to ``trainer.max_time`` after epoch 0 (module docstring).

    ``margin`` (0, 1] scales the time left before dividing (1: the epochs that fit at the first epoch's pace).
    """

    def __init__(self, margin: float = 1.0, clock=time.perf_counter) -> None:
        if not 0.0 < float(margin) <= 1.0:
            raise InputError(f"callbacks.time_budget.margin={margin}: must be in (0, 1]")
        self.margin = float(margin)
        self.clock = clock
        self.decision: dict[str, Any] | None = None
        self._start: float | None = None

    @staticmethod
    def _timer(trainer: L.Trainer) -> Timer | None:
        return next((c for c in trainer.callbacks if isinstance(c, Timer)), None)

    def on_fit_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if self.decision is not None:  # resumed: the epochs decided before the interruption
            trainer.fit_loop.max_epochs = int(self.decision["epochs"])

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if trainer.current_epoch == 0 and self.decision is None:
            self._start = self.clock()

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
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

    def _write(self, trainer: L.Trainer) -> None:
        root = getattr(trainer, "default_root_dir", None)
        if trainer.is_global_zero and root:
            atomic_write_text(Path(root) / "time_budget.json", json.dumps(self.decision, indent=2) + "\n")

    def state_dict(self) -> dict[str, Any]:
        return {"decision": self.decision}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.decision = state_dict.get("decision")
