"""Callbacks that make a resumed run continue exactly, and the error a diverged run stops with.

``RngState`` stores the torch (CPU and CUDA), numpy and Python generator states of every rank in
the checkpoint, as plain tensors and ints (so the file loads with ``weights_only=True``), and puts
them back when training resumes. Data randomness does not depend on them (see ``samplers.py``);
what does is the model's own (dropout), which is why they are restored at ``on_train_start``,
after the sanity check and the loaders have drawn whatever they draw.
"""

from __future__ import annotations

import logging
import random
from typing import Any

import lightning as L
import numpy as np
import torch

log = logging.getLogger(__name__)


class NonFiniteLossError(RuntimeError):
    """The training loss became NaN or infinite; raised before any weight is updated with it."""


def rng_state() -> dict[str, Any]:
    """This process's generator states as tensors and ints."""
    kind, keys, pos, has_gauss, cached = np.random.get_state()  # noqa: NPY002 - the legacy global generator is what we save
    version, internal, gauss_next = random.getstate()
    state = {
        "torch": torch.get_rng_state(),
        "numpy_keys": torch.from_numpy(np.asarray(keys, dtype=np.int64)),
        "numpy_pos": int(pos),
        "numpy_has_gauss": int(has_gauss),
        "numpy_cached_gaussian": float(cached),
        "python_version": int(version),
        "python_internal": torch.tensor(internal, dtype=torch.int64),
        "python_gauss_next": gauss_next,
    }
    if kind != "MT19937":
        raise RuntimeError(f"numpy's global generator is {kind}, expected MT19937")
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    """Inverse of ``rng_state``."""
    torch.set_rng_state(state["torch"])
    numpy_state = ("MT19937", state["numpy_keys"].numpy().astype(np.uint32), state["numpy_pos"],
                   state["numpy_has_gauss"], state["numpy_cached_gaussian"])
    np.random.set_state(numpy_state)  # noqa: NPY002
    random.setstate((state["python_version"], tuple(state["python_internal"].tolist()), state["python_gauss_next"]))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


class RngState(L.Callback):
    """Save every rank's generator states in the checkpoint; restore them when training resumes."""

    def __init__(self) -> None:
        self._pending: list[dict[str, Any]] | None = None

    @property
    def state_key(self) -> str:
        return "RngState"

    def on_save_checkpoint(self, trainer: L.Trainer, pl_module: L.LightningModule, checkpoint: dict) -> None:
        # every rank dumps the checkpoint (only rank 0 writes it), so the states can be gathered here
        mine = rng_state()
        world = trainer.world_size
        if world > 1 and torch.distributed.is_available() and torch.distributed.is_initialized():
            states: list[Any] = [None] * world
            torch.distributed.all_gather_object(states, mine)
        else:
            states = [mine]
        checkpoint["rng_states"] = states

    def on_load_checkpoint(self, trainer: L.Trainer, pl_module: L.LightningModule, checkpoint: dict) -> None:
        self._pending = checkpoint.get("rng_states")
        if self._pending is None:
            log.warning("the checkpoint holds no generator states (written without RngState); dropout and other "
                        "model randomness will not continue exactly")

    def on_train_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if not self._pending:
            return
        states, self._pending = self._pending, None
        rank = trainer.global_rank
        if len(states) != trainer.world_size:
            log.warning("the checkpoint holds generator states of %d ranks, this run has %d; rank %d takes state %d",
                        len(states), trainer.world_size, rank, rank % len(states))
        set_rng_state(states[rank % len(states)])
