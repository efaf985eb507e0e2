"""A run killed mid-epoch and resumed with ckpt_path=last ends with the metrics of an uninterrupted run."""

from __future__ import annotations

import signal

import pytest

from geoloc.apps.train import train
from geoloc.training.checkpoints import load_checkpoint
from tests.conftest import compose_config
from tests.training.runs import TINY_RUN, areas, run_train

# 4 training batches per epoch, 3 epochs, ASAM (two passes), dropout and batch norm in the model,
# last.ckpt every 3 optimiser steps: the kill at step 7 comes after the checkpoint of step 6,
# in the middle of epoch 1 (its third batch).
RUN = ["trainer.max_epochs=3", "+trainer.limit_train_batches=4", "optimizer=asam", "seed=3",
       "callbacks.last_checkpoint.every_n_train_steps=3"]


def in_process(run_dir, dataset, *overrides: str):
    """geoloc-train's task in this process on the run folder ``run_dir`` (its parent's ``run``): for the refusal,
    which needs no interpreter of its own (the trainings compared stay command lines)."""
    assert run_dir.name == "run"
    return train(compose_config("train", [*TINY_RUN, f"dataset_dir={dataset}", *overrides], output_dir=run_dir.parent))


@pytest.mark.slow
def test_killed_run_resumes_to_the_same_metrics(tiny_generated, tmp_path, capsys):
    whole = tmp_path / "whole"
    run_train(whole, tiny_generated, *RUN)

    killed = tmp_path / "killed" / "run"
    done = run_train(killed, tiny_generated, *RUN, "+callbacks.kill._target_=tests.training.standins.KillAtStep",
                     "+callbacks.kill.step=7", check=False)
    assert done.returncode == -signal.SIGKILL, done.stderr[-2000:]
    assert not (killed / "metrics.json").exists()
    checkpoint = load_checkpoint(killed / "checkpoints" / "last.ckpt")
    assert (checkpoint["epoch"], checkpoint["global_step"]) == (1, 6)  # mid-epoch: 2 of epoch 1's 4 batches done

    # the same command again, without the kill and with ckpt_path=last
    capsys.readouterr()
    with pytest.raises(SystemExit) as refused:
        in_process(killed, tiny_generated, *RUN)
    assert refused.value.code == 2 and "ckpt_path=last" in capsys.readouterr().err  # a fresh run would overwrite it
    run_train(killed, tiny_generated, *RUN, "ckpt_path=last")
    assert areas(killed) == areas(whole)
    last = load_checkpoint(killed / "checkpoints" / "last.ckpt")
    reference = load_checkpoint(whole / "checkpoints" / "last.ckpt")
    assert last["global_step"] == reference["global_step"] == 12
    for key, value in reference["state_dict"].items():
        assert (last["state_dict"][key] == value).all(), key
