"""Sweeps through Hydra's launchers: joblib (jobs side by side), submitit_local (a real submitit job), SLURM mapping.

Under SLURM each sweep job is one Lightning DDP run: hydra/launcher=slurm starts one task per GPU
(tasks_per_node = gpus_per_node) on each of its nodes and trainer=slurm reads devices and num_nodes from
SLURM's variables. The mapping is checked here up to the sbatch file submitit would submit. The sweeps start
through geoloc-train's Hydra entry in this process (``tests/in_process.py``), so that only the launchers' own
processes pay torch's and Lightning's imports; test_ddp.py and test_resume.py run geoloc-train's command line.
"""

from __future__ import annotations

import json
import os

import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from tests.in_process import run_app_here
from tests.suite.sweep_runs import ONE_AREA, TINY, sweep_rows


def _finished_jobs(folder) -> list[str]:
    return sorted(p.name.split(",")[0] for p in folder.iterdir() if (p / "metrics.json").is_file())


@pytest.mark.slow
def test_joblib_runs_a_sweeps_jobs_side_by_side(prepared_dataset, tmp_path):
    out = tmp_path / "outputs"
    try:
        run_app_here("train", "-m", "sweep=optimizer", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", *TINY,
                     *ONE_AREA, f"dataset_dir={prepared_dataset}", f"paths.output_root={out}")
    finally:  # joblib keeps its loky workers for a next call, which does not come in this process
        from joblib.externals.loky import reusable_executor

        if reusable_executor._executor is not None:
            reusable_executor._executor.shutdown(wait=True)
    folder = out / "train" / "multirun" / "optimizer"
    assert _finished_jobs(folder) == [f"{i}_{r.rsplit('/', 1)[1]}" for i, r in enumerate(sweep_rows("optimizer"))]
    adam = OmegaConf.load(next(folder.glob("0_safa_adam*")) / ".hydra" / "config.yaml")
    assert adam.optimizer._target_ == "torch.optim.Adam" and adam.model.name == "safa"


@pytest.mark.slow
def test_submitit_local_runs_each_job_as_a_submitit_job(prepared_dataset, tmp_path):
    out = tmp_path / "outputs"
    run_app_here("train", "-m", "sweep=semantic_label", "hydra/launcher=submitit_local",
                 "hydra.launcher.timeout_min=10", "hydra.launcher.cpus_per_task=1", *TINY, *ONE_AREA,
                 f"dataset_dir={prepared_dataset}", f"paths.output_root={out}")
    folder = out / "train" / "multirun" / "semantic_label"
    assert _finished_jobs(folder) == ["0_without", "1_with"]
    with_labels = OmegaConf.load(next(folder.glob("1_with*")) / ".hydra" / "config.yaml")
    assert with_labels.model.semantic_labels is True
    # submitit's own records of the two jobs: their pickled results and logs
    records = list((folder / ".submitit").rglob("*_result.pkl"))
    assert len(records) == 2 and list((folder / ".submitit").rglob("*_log.out"))
    assert all(json.loads((p / "metrics.json").read_text())["areas"]["test_grid"]["num_queries"] == 46
               for p in folder.glob("[01]_*"))


def test_slurm_launcher_makes_each_job_a_ddp_run_over_its_gpus_and_nodes(cfg_factory, tmp_path, monkeypatch):
    cfg = cfg_factory("train", ["sweep=fusion", "scale=paper", "hydra/launcher=slurm", "trainer=slurm",
                                "hydra.launcher.partition=gpu", "hydra.launcher.gpus_per_node=8",
                                "hydra.launcher.nodes=2", "hydra.launcher.timeout_min=600"])
    launcher = instantiate(cfg.hydra.launcher)
    params = launcher.params
    assert params["tasks_per_node"] == params["gpus_per_node"] == 8 and params["nodes"] == 2
    assert params["partition"] == "gpu" and params["timeout_min"] == 600

    # what submitit would hand to sbatch, through the same parameter mapping as the launcher's launch()
    import submitit

    stub = tmp_path / "bin" / "srun"  # submitit looks for srun on PATH before it builds an sbatch file; never run
    stub.parent.mkdir()
    stub.write_text("#!/bin/sh\nexit 1\n")
    stub.chmod(0o755)
    monkeypatch.setenv("PATH", f"{stub.parent}:{os.environ['PATH']}")
    executor = submitit.AutoExecutor(folder=tmp_path / "submitit", cluster="slurm")
    base = {"timeout_min", "cpus_per_task", "gpus_per_node", "tasks_per_node", "mem_gb", "nodes", "name",
            "stderr_to_stdout"}
    executor.update_parameters(**{k if k in base else f"slurm_{k}": v for k, v in params.items()
                                  if k not in ("submitit_folder", "max_num_timeout")})
    sbatch = executor._executor._make_submission_file_text("python -m geoloc.apps.train", "uid")
    for line in ("#SBATCH --ntasks-per-node=8", "#SBATCH --gpus-per-node=8", "#SBATCH --nodes=2",
                 "#SBATCH --partition=gpu", "#SBATCH --time=600"):
        assert line in sbatch

    # inside the job, SLURM's variables give Lightning one process per GPU on every node
    monkeypatch.setenv("SLURM_NTASKS_PER_NODE", "8")
    monkeypatch.setenv("SLURM_JOB_NUM_NODES", "2")
    trainer = OmegaConf.to_container(cfg.trainer, resolve=True)
    assert (trainer["devices"], trainer["num_nodes"], trainer["strategy"], trainer["accelerator"]) == (8, 2, "ddp",
                                                                                                      "gpu")
    monkeypatch.delenv("SLURM_NTASKS_PER_NODE")
    monkeypatch.delenv("SLURM_JOB_NUM_NODES")
    assert OmegaConf.to_container(cfg.trainer, resolve=True)["devices"] == 1
