"""Schemas of geoloc-train's own sections: trainer (the keys geoloc sets), optimizer, scheduler, loss, finetune.

A section with a ``_target_`` (trainer, optimizer, scheduler) is ``OPEN_TO_TARGET``: a key the schema does not
name is accepted when the target's signature takes it (any Lightning ``Trainer`` argument, ``betas`` of
Adam), so the schema types what geoloc's configs set without listing what the libraries accept.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from geoloc.config_schema.fields import node, one_of, ranged

PRECISIONS = ("64-true", "64", "32-true", "32", "16-mixed", "bf16-mixed", "16-true", "bf16-true", "16", "bf16",
              "transformer-engine", "transformer-engine-float16")
BRANCHES = ("panorama", "tile", "point", "fusion")


@dataclass
class TrainerSchema:
    """``conf/trainer/*.yaml`` and ``debug/*``: the Lightning Trainer arguments geoloc's configs set."""

    OPEN_TO_TARGET: ClassVar[bool] = True
    _target_: str = "lightning.pytorch.trainer.Trainer"
    default_root_dir: str | None = None
    min_epochs: int | None = ranged(1, ge=0, null=True)
    max_epochs: int | None = ranged(60, ge=-1, null=True, note="-1: no limit")
    max_steps: int = ranged(-1, ge=-1, note="-1: no limit")
    max_time: Any = None
    accelerator: Any = "auto"
    devices: Any = "auto"
    strategy: Any = "auto"
    num_nodes: int = ranged(1, ge=1)
    precision: Any = one_of("32-true", "auto", *PRECISIONS, 64, 32, 16)  # auto: geoloc/training/precision.py
    check_val_every_n_epoch: int | None = ranged(1, ge=1, null=True)
    val_check_interval: Any = ranged(None, gt=0, null=True)
    log_every_n_steps: int | None = ranged(10, ge=1, null=True)
    num_sanity_val_steps: int | None = ranged(0, ge=-1, null=True)
    deterministic: Any = one_of(False, True, False, "warn", null=True)
    benchmark: bool | None = None
    use_distributed_sampler: bool = True
    sync_batchnorm: bool = False
    accumulate_grad_batches: int = ranged(1, ge=1)
    gradient_clip_val: float | None = ranged(None, ge=0, null=True)
    limit_train_batches: Any = ranged(None, ge=0, null=True)
    limit_val_batches: Any = ranged(None, ge=0, null=True)
    limit_test_batches: Any = ranged(None, ge=0, null=True)
    overfit_batches: Any = ranged(0.0, ge=0)
    fast_dev_run: Any = ranged(False, ge=0)
    detect_anomaly: bool = False
    profiler: Any = None
    plugins: Any = None
    enable_progress_bar: bool | None = None
    enable_checkpointing: bool | None = None
    enable_model_summary: bool | None = None


@dataclass
class OptimizerSchema:
    """``conf/optimizer/*.yaml``: a partial optimiser (torch's or geoloc's ASAM) and the world-size rule."""

    OPEN_TO_TARGET: ClassVar[bool] = True
    _target_: str = "geoloc.training.optimizers.asam"
    _partial_: bool = True
    lr: float = ranged(1e-4, gt=0)
    weight_decay: float = ranged(0.03, ge=0)
    scale_lr_by_world_size: bool = False
    rho: float | None = ranged(None, gt=0, null=True)
    adaptive: bool | None = None
    base: str | None = one_of(None, "adamw", "adam", null=True)


@dataclass
class WarmupSchema:
    epochs: int = ranged(0, ge=0)
    steps: int = ranged(0, ge=0)
    start_factor: float = ranged(0.0, ge=0, le=1)


@dataclass
class SchedulerSchema:
    """``scheduler`` of conf/train.yaml: a partial torch scheduler (cosine by default) and its warm-up."""

    OPEN_TO_TARGET: ClassVar[bool] = True
    _target_: str = "torch.optim.lr_scheduler.CosineAnnealingLR"
    _partial_: bool = True
    T_max: int | None = ranged(None, ge=1, null=True)
    eta_min: float = ranged(0.0, ge=0)
    warmup: WarmupSchema = node(WarmupSchema)


@dataclass
class LossSchema:
    """``loss`` of conf/train.yaml: the three symmetric InfoNCE terms and the options beyond the paper."""

    temperature: float = ranged(0.07, gt=0)
    weight_pano: float = ranged(1.0, ge=0)
    weight_map: float = ranged(1.0, ge=0)
    weight_cross: float = ranged(1.0, ge=0)
    gather_distributed: bool = False
    neighbour_radius_m: float = ranged(0.0, ge=0)
    label_smoothing: float = ranged(0.0, ge=0, lt=1)
    learnable_temperature: bool = False
    temperature_min: float = ranged(0.01, gt=0)
    temperature_max: float = ranged(1.0, gt=0)
    temperature_lr: float | None = ranged(None, gt=0, null=True)


@dataclass
class LrScaleSchema:
    panorama: float = ranged(1.0, ge=0)
    tile: float = ranged(1.0, ge=0)
    point: float = ranged(1.0, ge=0)
    fusion: float = ranged(1.0, ge=0)


@dataclass
class FinetuneSchema:
    """``finetune`` of conf/train.yaml: frozen branches and per-branch multiples of the learning rate."""

    freeze: list[str] = one_of([], *BRANCHES, each=True)
    lr_scale: LrScaleSchema = node(LrScaleSchema)


@dataclass
class PathsSchema:
    """``conf/paths/default.yaml``."""

    root_dir: str = "."
    output_root: str = "outputs"
    output_dir: str | None = None
    data_root: str = "outputs/datasets"
    pretrained_dir: str = "pretrained"


@dataclass
class ExtrasSchema:
    """``conf/extras/default.yaml``."""

    print_config: bool = True
    ignore_warnings: bool = False


__all__ = ["TrainerSchema", "OptimizerSchema", "SchedulerSchema", "LossSchema", "FinetuneSchema", "PathsSchema",
           "ExtrasSchema"]
