"""Validation and test metrics under two-process DDP (gloo, ddp_spawn, CPU) equal a single process's exactly."""

from __future__ import annotations

import lightning as L
import pytest

from geoloc.apps.train import train
from geoloc.training.checkpoints import load_checkpoint
from geoloc.training.module import GeolocLightningModule
from tests.conftest import compose_config
from tests.training.runs import TINY_RUN, areas, run_train


@pytest.mark.slow
def test_ddp_metrics_equal_single_process(tiny_generated, tmp_path, cfg_factory):
    ddp = tmp_path / "ddp"
    # 39 locations per test area over 2 ranks: DistributedSampler pads one duplicate, which must be dropped
    # training also takes the options beyond the paper: negatives gathered from both ranks, 10 m neighbours masked
    done = run_train(ddp, tiny_generated, "trainer=ddp_cpu", "trainer.max_epochs=1", "+trainer.limit_train_batches=2",
                     "optimizer=asam", "loss.gather_distributed=true", "loss.neighbour_radius_m=10")
    assert "MEMBER: 2/2" in done.stderr  # really two processes
    best = ddp / "checkpoints" / "best.ckpt"
    # the same checkpoint tested by one process: geoloc-train's task in this one (its command line is DDP's above)
    single = compose_config("train", [*TINY_RUN, f"dataset_dir={tiny_generated}", "train=false", f"ckpt_path={best}"],
                            output_dir=tmp_path / "single")
    train(single)
    assert areas(tmp_path / "single" / "run") == areas(ddp)
    assert all(m["num_queries"] == 39 and len(m["route_accuracy"]) == 10 for m in areas(ddp).values())

    # validation: the DDP run's val/recall@1 (kept by the best checkpoint) against one process on the same weights
    checkpoint = load_checkpoint(best)
    ddp_score = next(float(s["best_model_score"]) for k, s in checkpoint["callbacks"].items()
                     if "val/recall@1" in k and s.get("best_model_score") is not None)
    cfg = cfg_factory("train", [*TINY_RUN, f"dataset_dir={tiny_generated}"])
    from geoloc.apps.train import _model_modalities
    from geoloc.data.datamodule import GeolocDataModule

    module = GeolocLightningModule.from_checkpoint(best)
    _model_modalities(cfg, uses_points=False)
    datamodule = GeolocDataModule(cfg.data)
    trainer = L.Trainer(accelerator="cpu", devices=1, logger=False, enable_progress_bar=False,
                        enable_model_summary=False, default_root_dir=tmp_path)
    trainer.validate(module, datamodule=datamodule)
    assert float(trainer.callback_metrics["val/recall@1"]) == ddp_score
    for name in ("recall@5", "recall@10", "recall@1%"):
        assert f"val/{name}" in trainer.callback_metrics
