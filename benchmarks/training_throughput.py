"""Benchmark of the training loop: training samples per second of ``GeolocLightningModule``.

    .venv/bin/python benchmarks/training_throughput.py [--scale cpu] [--model pixel_to_point]
        [--optimizer asam] [--steps 10] [--warmup 2] [--dataset-dir DIR] [overrides ...]

The config is ``conf/train.yaml`` composed with ``scale=<scale> model=<model> optimizer=<optimizer>``
(plus any Hydra overrides given after the options). One sample is one location with its two
augmented views of every modality the model uses, so an ASAM step costs four model passes per
sample (two views x two passes). Without ``--dataset-dir`` the batches are random tensors of the
config's shapes kept in memory, which times the model and the optimiser alone; with it the real
``GeolocDataModule`` feeds the loop (data loading included, ``data.num_workers`` workers). On a
GPU, ``--scale paper`` times the paper's sizes (batch 32, 448 x 224, 1024 points).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from datetime import date

import lightning as L
import torch
from lightning.pytorch.callbacks import Callback
from omegaconf import OmegaConf
from torch.utils.data import DataLoader, Dataset

from geoloc.naming import CONF_DIR
from geoloc.training.module import GeolocLightningModule
from geoloc.training.precision import choose_precision


class RandomBatches(Dataset):
    """``length`` random samples with the shapes of a training sample (V = 2 views)."""

    def __init__(self, cfg, uses_points: bool, length: int) -> None:
        h, w = cfg.model.panorama_size
        s = cfg.model.tile_size
        n = cfg.data.sampling.num_points
        g = torch.Generator().manual_seed(0)
        self.length = length
        self.sample = {"panorama": torch.randn(2, 3, h, w, generator=g), "tile": torch.randn(2, 3, s, s, generator=g)}
        if uses_points:
            xyz = torch.rand(2, n, 3, generator=g) * 150 - 75
            self.sample.update(points=xyz / 76, xyz=xyz, labels=torch.nn.functional.one_hot(
                torch.randint(0, 24, (2, n), generator=g), 24).float())

    def __len__(self) -> int:
        return self.length

    def __getitem__(self, i: int) -> dict:
        return {**self.sample, "index": i, "lat": 40.75 + i * 1e-4, "lon": -73.99}


class StepTimer(Callback):
    """Wall time of every training batch after ``warmup`` batches (data waiting included)."""

    def __init__(self, warmup: int) -> None:
        self.warmup, self.times, self._t0 = warmup, [], None

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        if batch_idx == self.warmup:
            if torch.cuda.is_available():
                torch.cuda.synchronize()
            self._t0 = time.perf_counter()

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        if self._t0 is not None:
            if torch.cuda.is_available():
                torch.cuda.synchronize()
            self.times.append(time.perf_counter())


def compose(scale: str, model: str, optimizer: str, extra: list[str]):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = hydra_compose("train", overrides=[f"scale={scale}", f"model={model}", f"optimizer={optimizer}", *extra],
                            return_hydra_config=False)
    return cfg


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scale", default="cpu")
    parser.add_argument("--model", default="pixel_to_point")
    parser.add_argument("--optimizer", default="asam")
    parser.add_argument("--steps", type=int, default=10, help="timed training steps")
    parser.add_argument("--warmup", type=int, default=2, help="untimed steps first")
    parser.add_argument("--dataset-dir", default=None, help="time with the real data module on this dataset")
    parser.add_argument("--precision", default=None, help="e.g. bf16-mixed on a GPU")
    parser.add_argument("--threads", type=int, default=None, help="torch intra-op threads (default: torch's)")
    args, overrides = parser.parse_known_args()
    if args.threads:
        torch.set_num_threads(args.threads)

    # no Hydra run here: paths from the working directory, no run folder
    extra = [f"paths.root_dir={os.getcwd()}", *overrides]
    cfg = compose(args.scale, args.model, args.optimizer, extra)
    torch.manual_seed(0)
    module = GeolocLightningModule(model=OmegaConf.to_container(cfg.model, resolve=True),
                                   optimizer=OmegaConf.to_container(cfg.optimizer, resolve=True),
                                   scheduler=OmegaConf.to_container(cfg.scheduler, resolve=True),
                                   loss=OmegaConf.to_container(cfg.loss, resolve=True))
    batch = int(cfg.data.batch_size)
    total = args.warmup + args.steps
    if args.dataset_dir:
        from geoloc.data.datamodule import GeolocDataModule

        data_cfg = OmegaConf.to_container(cfg.data, resolve=True)
        data_cfg["root"] = args.dataset_dir
        if not module.model.uses_points:
            data_cfg["modalities"] = ["panorama", "tile"]
        datamodule = GeolocDataModule(data_cfg)
        loaders = {"datamodule": datamodule}
        source = f"GeolocDataModule on {args.dataset_dir} ({cfg.data.num_workers} workers)"
    else:
        data = RandomBatches(cfg, module.model.uses_points, total * batch)
        loaders = {"train_dataloaders": DataLoader(data, batch_size=batch, drop_last=True)}
        source = "random in-memory batches (model and optimiser only)"
    timer = StepTimer(args.warmup)
    trainer = L.Trainer(max_epochs=1, limit_train_batches=total, limit_val_batches=0, logger=False,
                        enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False,
                        accelerator=cfg.trainer.accelerator if args.scale == "cpu" else "auto", devices=1,
                        precision=choose_precision(args.precision or cfg.trainer.precision), callbacks=[timer])
    trainer.fit(module, **loaders)
    seconds = timer.times[-1] - timer._t0
    steps = len(timer.times)
    device = torch.cuda.get_device_name(0) if torch.cuda.is_available() else platform.processor() or "cpu"
    params = sum(p.numel() for p in module.model.parameters())
    print(f"date: {date.today()}  machine: {platform.node()} ({os.cpu_count()} CPUs, {device}), "
          f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    print(f"config: scale={args.scale} model={args.model} optimizer={args.optimizer} {' '.join(overrides)}")
    print(f"model: {params:,} parameters; batch {batch} x 2 views; panorama {list(cfg.model.panorama_size)}, "
          f"tile {cfg.model.tile_size}, points {cfg.data.sampling.num_points if module.model.uses_points else '-'}")
    print(f"data: {source}")
    print(f"{steps} steps in {seconds:.2f} s: {seconds / steps:.3f} s/step, {steps * batch / seconds:.2f} samples/s")


if __name__ == "__main__":
    main()
