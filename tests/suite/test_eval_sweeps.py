"""The evaluation-only sweeps (embedding_dim, culling) as real geoloc-eval multiruns on one tiny checkpoint.

Each multirun runs through geoloc-eval's Hydra entry in this process (``tests/in_process.py``: the basic launcher
runs its jobs one after the other, as in a subprocess, without a fresh interpreter's torch and Lightning imports);
test_eval_app.py runs a geoloc-eval multirun as a subprocess.
"""

from __future__ import annotations

import json

import pytest
from omegaconf import OmegaConf

from tests.in_process import run_app_here
from tests.suite.sweep_runs import ONE_AREA, TINY, run_report, sweep_rows

pytestmark = pytest.mark.slow

EVAL_TINY = ["data.num_workers=0", "progress=false", "figures.enabled=false", *ONE_AREA]


@pytest.fixture(scope="module")
def checkpoint(prepared_dataset, tmp_path_factory):
    """One tiny pixel-to-point* run with its best checkpoint (validation on one batch picks it), trained by
    geoloc-train's task in this process."""
    import torch

    from geoloc.apps.train import train
    from tests.conftest import compose_config

    where = tmp_path_factory.mktemp("trained")
    keep = [o for o in TINY if not o.startswith(("callbacks=", "+trainer.enable_checkpointing", "+trainer.limit_val"))]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as the tests' one_torch_thread (a module fixture is set up before it)
    try:
        train(compose_config("train", [*keep, "callbacks.model_summary=null", "callbacks.progress_bar=null",
                                       "+trainer.limit_val_batches=1", *ONE_AREA, f"dataset_dir={prepared_dataset}"],
                             output_dir=where))
    finally:
        torch.set_num_threads(threads)
    return where / "run" / "checkpoints" / "best.ckpt"


def run_eval_sweep(name: str, checkpoint, dataset, out):
    run_app_here("eval", "-m", f"sweep={name}", f"ckpt_path={checkpoint}", f"dataset_dir={dataset}", *EVAL_TINY,
            f"paths.output_root={out}")
    [folder] = list((out / "eval" / "multirun").glob(f"*/{name}"))
    assert folder.parent.name.startswith("run.best-")  # named after the checkpoint's run folder
    jobs = sorted((p for p in folder.iterdir() if p.name[0].isdigit()), key=lambda p: int(p.name.split("_")[0]))
    rows = sweep_rows(name)
    assert [p.name.split(",")[0] for p in jobs] == [f"{i}_{r.rsplit('/', 1)[1]}" for i, r in enumerate(rows)]
    return folder, [json.loads((p / "metrics.json").read_text())["areas"]["test_grid"] for p in jobs]


def test_embedding_dim_sweep_evaluates_one_checkpoint_at_each_size(checkpoint, prepared_dataset, tmp_path):
    folder, areas = run_eval_sweep("embedding_dim", checkpoint, prepared_dataset, tmp_path / "outputs")
    # the tiny model's embeddings are 32-D: PCA to 64 or 128 cannot exceed them; "4096" is the full size
    assert [a["retrieval_dim"] for a in areas] == [16, 32, 32, 32, 32]
    assert all(a["embedding_dim"] == 32 and a["num_queries"] == 46 for a in areas)
    # every size's recall is the one geoloc-eval computed for that PCA in the first job's full listing
    listing = areas[0]["retrieval"]
    assert areas[0]["recall@1"] == listing["pca16"]["recall@1"] and areas[4]["recall@1"] == listing["full"]["recall@1"]
    run_report(folder, tmp_path)
    text = (folder / "report" / "report.md").read_text()
    paper_us = ("63.68", "77.30", "81.84", "82.96", "83.10")  # Table dimension, Union Square
    for label, area, paper in zip(("16", "32", "64", "128", "4096"), areas, paper_us, strict=True):
        assert f"| {label} | {area['recall@1']:.2f} | {paper} |" in text
    assert (folder / "report" / "bars.png").is_file()


def test_culling_sweep_searches_routes_with_and_without_culling(checkpoint, prepared_dataset, tmp_path):
    folder, areas = run_eval_sweep("culling", checkpoint, prepared_dataset, tmp_path / "outputs")
    assert [a["culling"] for a in areas] == [50.0, None, 50.0, None]
    assert [a["route_method"] for a in areas] == ["paper", "paper", "hmm", "hmm"]
    assert all(len(a["route_accuracy"]) == a["route_length"] for a in areas)
    run_report(folder, tmp_path)
    report = folder / "report"
    assert (report / "culling_test_grid.png").stat().st_size > 10_000
    text = (report / "report.md").read_text()
    assert f"| 50 % culling | {areas[0]['route_accuracy'][9]:.2f} |" in text
    assert f"| no culling | {areas[1]['route_accuracy'][9]:.2f} |" in text
    assert f"| HMM, 50 % culling | {areas[2]['route_accuracy'][9]:.2f} |" in text
    assert OmegaConf.load(folder / "multirun.yaml").sweep_name == "culling"
