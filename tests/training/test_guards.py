"""A diverged loss stops training and keeps the last good checkpoint; a checkpoint of another model config is
refused naming the keys; wandb runs offline into the run folder."""

from __future__ import annotations

import math

import lightning as L
import pytest
import torch
from lightning.pytorch.callbacks import ModelCheckpoint

from geoloc.errors import InputError
from geoloc.training.callbacks import NonFiniteLossError, RngState
from geoloc.training.checkpoints import load_checkpoint
from geoloc.training.module import GeolocLightningModule
from tests.training.standins import TinyDataModule

# conf/callbacks/last_checkpoint.yaml
LAST_CHECKPOINT = {"filename": "latest", "monitor": None, "save_top_k": 1, "save_last": "link",
                   "enable_version_counter": False}
ADAMW = {"_target_": "torch.optim.AdamW", "_partial_": True, "lr": 1e-3, "weight_decay": 0.03}


def module_of(**model) -> GeolocLightningModule:
    torch.manual_seed(0)
    return GeolocLightningModule(model={"_target_": "tests.training.standins.TinyModel", **model}, optimizer=ADAMW,
                                 evaluation={"export_embeddings": False})


def trainer_for(tmp_path, epochs, callbacks=(), logger=False, **kwargs) -> L.Trainer:
    return L.Trainer(max_epochs=epochs, limit_val_batches=0, accelerator="cpu", devices=1, logger=logger,
                     callbacks=list(callbacks), enable_progress_bar=False, enable_model_summary=False,
                     default_root_dir=tmp_path, **kwargs)


def test_nan_loss_stops_training_and_keeps_the_last_good_checkpoint(tmp_path):
    # 4 batches per epoch: the 7th forward (epoch 1, batch 2) turns NaN
    module = module_of(nan_at_call=7)
    last = ModelCheckpoint(**LAST_CHECKPOINT, dirpath=tmp_path / "checkpoints")
    trainer = trainer_for(tmp_path, epochs=3, callbacks=[last, RngState()])
    with pytest.raises(NonFiniteLossError, match=r"training loss is nan at epoch 1, step 6 \(batch 2\)"):
        trainer.fit(module, datamodule=TinyDataModule())
    checkpoint = load_checkpoint(tmp_path / "checkpoints" / "last.ckpt")
    assert checkpoint["epoch"] == 0 and checkpoint["global_step"] == 4
    assert all(torch.isfinite(v).all() for v in checkpoint["state_dict"].values() if v.is_floating_point())
    # and no weight in memory was touched by the NaN step either
    assert all(torch.isfinite(p).all() for p in module.parameters())


def test_checkpoint_of_another_model_config_is_refused_with_the_keys(tmp_path):
    trainer = trainer_for(tmp_path, epochs=1, limit_train_batches=1, enable_checkpointing=False)
    trainer.fit(module_of(embedding_dim=8), datamodule=TinyDataModule())
    path = tmp_path / "small.ckpt"
    trainer.save_checkpoint(path)

    other = module_of(embedding_dim=16, uses_points=True)
    with pytest.raises(InputError) as err:
        trainer_for(tmp_path / "b", epochs=2, limit_train_batches=1, enable_checkpointing=False).fit(
            other, datamodule=TinyDataModule(), ckpt_path=path, weights_only=True)
    message = str(err.value)
    assert "another model config" in message
    assert "missing: model.point.bias, model.point.weight" in message
    assert "shape mismatch: model.pano.6.bias (checkpoint (8,), model (16,))" in message

    # the same config loads, through the safe reader, rebuilt from the checkpoint alone
    rebuilt = GeolocLightningModule.from_checkpoint(path)
    assert rebuilt.model.embedding_dim == 8


def test_wandb_runs_offline_into_the_run_folder(tmp_path, monkeypatch):
    from lightning.pytorch.loggers import WandbLogger

    monkeypatch.setenv("WANDB_SILENT", "true")
    monkeypatch.delenv("WANDB_MODE", raising=False)
    logger = WandbLogger(save_dir=str(tmp_path), offline=True, project="geoloc", name="test")
    trainer = trainer_for(tmp_path, epochs=1, limit_train_batches=2, logger=logger, enable_checkpointing=False,
                          log_every_n_steps=1)
    trainer.fit(module_of(), datamodule=TinyDataModule())
    import wandb

    wandb.finish()
    runs = list((tmp_path / "wandb").glob("offline-run-*"))
    assert len(runs) == 1
    assert list(runs[0].glob("run-*.wandb")), "the offline run holds no .wandb log to sync"
    assert math.isfinite(float(trainer.callback_metrics["train/loss"]))


def test_geoloc_train_reports_a_diverged_loss_in_one_line(cfg_factory, tiny_generated, tmp_path, capsys):
    from geoloc.apps.train import train
    from tests.training.runs import TINY_RUN

    # 8 batches per epoch: the 10th training pass (epoch 1) turns NaN; epoch 0's checkpoints stay
    cfg = cfg_factory("train", [*TINY_RUN, f"dataset_dir={tiny_generated}", "optimizer=adamw", "trainer.max_epochs=3",
                                "+model.nan_at_call=10", "logger=none"])
    with pytest.raises(SystemExit) as exit_:
        train(cfg)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "geoloc-train: error: training stopped: the training loss is nan at epoch 1" in err
    assert "Traceback" not in err
    last = load_checkpoint(tmp_path / "run" / "checkpoints" / "last.ckpt")
    assert last["epoch"] == 0 and not (tmp_path / "run" / "metrics.json").exists()
