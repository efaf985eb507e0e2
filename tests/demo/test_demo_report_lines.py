"""The demo report's line of validation top-1 per epoch, with and without the time budget's decision."""

from __future__ import annotations

import json

from geoloc.apps.demo import epoch_line


def _run(tmp_path, tops: list[float], decision: dict | None = None):
    log = tmp_path / "csv"
    log.mkdir(parents=True)
    rows = ["epoch,step,val/recall@1"] + [f"{e},{e * 10},{t}" for e, t in enumerate(tops)]
    (log / "metrics.csv").write_text("\n".join(rows) + "\n")
    if decision:
        (tmp_path / "time_budget.json").write_text(json.dumps(decision))
    return tmp_path


def test_a_fitted_schedule_is_said_and_is_not_called_an_early_stop(tmp_path):
    run = _run(tmp_path, [1.0, 2.5], {"asked_epochs": 7, "epochs": 2, "first_epoch_s": 559.0, "time_left_s": 341.0})
    line = epoch_line(run, 7)
    assert line.startswith("1.0, 2.5 %") and "2 of 7 epochs: epoch 0 took 559 s and 341 s were left" in line
    assert "stopped early" not in line


def test_fewer_epochs_than_fitted_is_an_early_stop(tmp_path):
    run = _run(tmp_path, [1.0], {"asked_epochs": 7, "epochs": 2, "first_epoch_s": 300.0, "time_left_s": 400.0})
    assert "stopped early" in epoch_line(run, 7)


def test_a_step_schedule_is_said_with_its_steps_and_pace(tmp_path):
    decision = {"schedule": "step", "asked_epochs": 7, "asked_steps": 721, "steps": 160, "epochs": 1.55,
                "step_s": 5.1, "boundary_s": 31.0, "limit_s": 900.0, "margin": 1.0}
    line = epoch_line(_run(tmp_path, [1.0, 2.5], decision), 7)  # epoch 0's end and the stop in epoch 1
    assert "160 of 721 steps, 1.55 of 7 epochs" in line and "5.1 s a step, 31 s an epoch's validation" in line
    assert "stopped early" not in line
    assert "stopped early" in epoch_line(_run(tmp_path / "cut", [1.0], decision), 7)  # the final one is missing
