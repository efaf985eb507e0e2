"""hparams_search=safa_pol_optuna runs as users run it: an Optuna study of tiny SAFA-Pol trainings that resumes.

Two trials at ``sweep_runs.TINY`` sizes (one training batch, one validation batch so that val/recall@1, the
optimised metric, is measured; no test stage), then the same command with n_trials=3, which must run only the
third trial on the stored study; geoloc-report lists the three. The first search runs through geoloc-train's Hydra
entry in this process (``tests/in_process.py``: one interpreter's torch and Lightning imports fewer); the resumed
one is the command line in a fresh process, which has nothing but the stored study to go on from.
"""

from __future__ import annotations

import csv

import optuna
import pytest
from omegaconf import OmegaConf

from tests.conftest import compose_config
from tests.in_process import run_app_here
from tests.suite.sweep_runs import TINY, run_app

# TINY with one validation batch and the CSV logger (the trials' values are checked against what the jobs logged)
SEARCH_TINY = [o for o in TINY if o not in ("+trainer.limit_val_batches=0", "logger=none")] + [
    "+trainer.limit_val_batches=1", "logger=csv", "test=false"]
BOUNDS = {"optimizer.lr": (1e-5, 1e-3), "optimizer.weight_decay": (1e-3, 0.3), "loss.temperature": (0.02, 0.3)}


def logged_val_recall(job) -> float:
    """The last val/recall@1 the job's CSV logger wrote."""
    [path] = job.rglob("metrics.csv")
    with open(path) as f:
        values = [row["val/recall@1"] for row in csv.DictReader(f) if row.get("val/recall@1")]
    return float(values[-1])


def search(dataset, out, n_trials: int, *, in_process: bool = False):
    run = run_app_here if in_process else run_app
    run("train", "hparams_search=safa_pol_optuna", f"hydra.sweeper.n_trials={n_trials}", *SEARCH_TINY,
        f"dataset_dir={dataset}", f"paths.output_root={out}")
    folder = out / "train" / "multirun" / "safa_pol_optuna"
    study = optuna.load_study(study_name="safa_pol_optuna", storage=f"sqlite:///{folder / 'optuna.db'}")
    return folder, study.get_trials()


def test_the_search_config_is_an_optuna_multirun_with_its_study_in_the_sweep_folder(cfg_factory, tmp_path):
    cfg = cfg_factory("train", ["hparams_search=safa_pol_optuna"])
    sweeper = cfg.hydra.sweeper
    assert sweeper._target_.endswith("optuna_sweeper.OptunaSweeper") and cfg.hydra.mode.name == "MULTIRUN"
    folder = tmp_path / "outputs" / "train" / "multirun" / "safa_pol_optuna"
    assert cfg.hydra.sweep.dir == str(folder) and sweeper.storage == f"sqlite:///{folder}/optuna.db"
    assert sweeper.study_name == "safa_pol_optuna" and sweeper.direction == "maximize"
    assert cfg.model.name == "safa_pol"
    # the search space as the sweeper reads it: a log-uniform range per parameter
    from hydra_plugins.hydra_optuna_sweeper._impl import create_params_from_overrides

    space, fixed = create_params_from_overrides([f"{k}={v}" for k, v in sweeper.params.items()])
    assert not fixed and set(space) == set(BOUNDS)
    for key, (low, high) in BOUNDS.items():
        assert isinstance(space[key], optuna.distributions.LogUniformDistribution), key
        assert (space[key].low, space[key].high) == (low, high)
    assert cfg.hydra.callbacks.resumable_study._target_ == "geoloc.apps.hparams_search.ResumableStudy"


def test_an_unknown_search_is_refused_at_composition(cfg_factory):
    from hydra.errors import MissingConfigException

    with pytest.raises(MissingConfigException, match="safa_pol_optuna"):  # the choices are named
        cfg_factory("train", ["hparams_search=optuna"])


@pytest.mark.slow
def test_optuna_search_trains_its_trials_resumes_from_its_study_and_is_reported(prepared_dataset, tmp_path):
    from geoloc.report.trials import read_search

    out = tmp_path / "outputs"
    folder, trials = search(prepared_dataset, out, n_trials=2, in_process=True)
    assert [t.state for t in trials] == [optuna.trial.TrialState.COMPLETE] * 2
    found = read_search(folder)
    for trial, row in zip(trials, found.trials, strict=True):
        assert set(trial.params) == set(BOUNDS)
        assert all(low <= trial.params[k] <= high for k, (low, high) in BOUNDS.items()), trial.params
        job = folder / row.folder
        cfg = OmegaConf.load(job / ".hydra" / "config.yaml")
        # the job trained what the study recorded, and the study holds what the job measured
        assert cfg.model.name == "safa_pol" and cfg.optimized_metric == "val/recall@1"
        assert (cfg.optimizer.lr, cfg.optimizer.weight_decay, cfg.loss.temperature) == (
            trial.params["optimizer.lr"], trial.params["optimizer.weight_decay"], trial.params["loss.temperature"])
        assert trial.value == pytest.approx(logged_val_recall(job), abs=1e-6)
    assert trials[0].params != trials[1].params

    # the same command with n_trials=3: the stored study goes on with one new trial, the two first unchanged
    _, resumed = search(prepared_dataset, out, n_trials=3)
    assert [t.state for t in resumed] == [optuna.trial.TrialState.COMPLETE] * 3
    assert [(t.params, t.value) for t in resumed[:2]] == [(t.params, t.value) for t in trials]
    assert resumed[2].params not in (trials[0].params, trials[1].params)
    jobs = [p for p in folder.iterdir() if (p / ".hydra").is_dir()]
    assert len(jobs) == 3

    # geoloc-report on the folder, in process (the command line's bare-folder form: test_report.py)
    from geoloc.apps.report import report

    assert report(compose_config("report", [f"sweep_dir={folder}", "print=false"], output_dir=tmp_path)) == (
        folder / "report" / "trials.md")
    text = (folder / "report" / "trials.md").read_text()
    assert "3 trials, maximize `val/recall@1`." in text
    rows = [line for line in text.splitlines() if line.startswith("| ") and "| complete |" in line]
    assert len(rows) == 3 and all("`" in row for row in rows)  # every trial with its job folder
