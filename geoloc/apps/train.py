"""``geoloc-train``: fit, validate every epoch, test the best checkpoint, write metrics.json.

    geoloc-train dataset_dir=<folder> model=pixel_to_point [scale=cpu] [trainer.max_epochs=<n>] [seed=<n>]
    geoloc-train ... ckpt_path=last          # resume the run folder's last checkpoint exactly
    geoloc-train ... init_from=<ckpt>        # weights only (geoloc.training.init_from), e.g. to fine-tune
    geoloc-train -m sweep=<name>             # a multirun; each job returns its optimized_metric

Without ``dataset_dir`` the default synthetic city is prepared first (``conf/prepare.yaml``, with
``prepare_overrides``) and trained on. The run folder holds ``checkpoints/best.ckpt`` (best
validation top-1) and ``checkpoints/last.ckpt``, the loggers' files, ``embeddings/<area>.npz``,
``metrics.json`` and ``metrics.md``.
"""

from __future__ import annotations

import logging
import shutil
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import hydra
from omegaconf import DictConfig, OmegaConf, open_dict

from geoloc.apps.runtime import app_main, instantiate_group, task_wrapper
from geoloc.errors import InputError
from geoloc.files import plain
from geoloc.naming import CONF_DIR, path_safe
from geoloc.training.precision import choose_precision

log = logging.getLogger("geoloc.train")

# Lightning warns that manual optimisation saves the weights after the step; that is what resuming needs.
_EXPECTED_WARNINGS = (
    "Using ModelCheckpoint with manual optimization and every_n_train_steps",
    "The '(train|val|test)_dataloader' does not have many workers",
)


# What a run writes into its folder besides Hydra's own files (removed by overwrite=true).
RUN_OUTPUTS = ("checkpoints", "csv", "tensorboard", "wandb", "embeddings", "metrics.json", "metrics.md",
               "init_from.md", "init_from.json", "config_tree.log")


def config_name(cfg: DictConfig) -> str:
    """The run's name in metrics.json: ``config_name``, else the experiment, else ``model=<choice>``."""
    if cfg.get("config_name"):
        return str(cfg.config_name)
    choices: Mapping[str, Any] = {}
    try:
        from hydra.core.hydra_config import HydraConfig

        choices = HydraConfig.get().runtime.choices
    except ValueError:
        pass
    if choices.get("experiment"):
        return str(choices["experiment"])
    model = choices.get("model") or OmegaConf.select(cfg, "model.name") or "model"
    return f"model={model}"


def _data_choice() -> str | None:
    """The chosen ``data`` config (generated, published) of the running app, when Hydra knows it."""
    from hydra.core.hydra_config import HydraConfig

    return HydraConfig.get().runtime.choices.get("data") if HydraConfig.initialized() else None


def ensure_dataset(cfg: DictConfig) -> Path:
    """The dataset folder to train on: ``dataset_dir``, or the default synthetic city (prepared if needed)."""
    given = cfg.get("dataset_dir") or OmegaConf.select(cfg, "data.root", default=None)
    if not given and _data_choice() == "published":
        raise InputError("data=published needs the release's datasets folder: data.root=<folder>")
    if given:
        key = "dataset_dir" if cfg.get("dataset_dir") else "data.root"
        root = Path(str(given)).expanduser()
        if not root.is_dir():
            raise InputError(f"{key}={root}: folder not found (geoloc-prepare writes one)")
        return root.resolve()
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from geoloc.prepare.pipeline import prepare_dataset

    # the same data root as this run's paths, then the user's knobs for the city
    overrides = [f"paths.data_root={cfg.paths.data_root}", *[str(o) for o in (cfg.get("prepare_overrides") or [])]]

    def compose_prepare(extra: list[str]) -> DictConfig:
        if GlobalHydra.instance().is_initialized():
            return compose("prepare", overrides=extra)
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            return compose("prepare", overrides=extra)

    prepare_cfg = compose_prepare(overrides)
    knobs = overrides[1:]
    if knobs and not any(o.startswith("dataset_dir=") for o in knobs):
        # the default folder is named after the city and seed only: other knobs get their own folder
        folder = f"{prepare_cfg.dataset_dir}-{path_safe(','.join(knobs))}"
        prepare_cfg = compose_prepare([*overrides, f"dataset_dir='{folder}'"])
    log.info("no dataset_dir given: preparing the default synthetic city in %s", prepare_cfg.dataset_dir)
    return prepare_dataset(prepare_cfg).path.parent.resolve()


def _guard_run_folder(cfg: DictConfig, run_dir: Path, ckpt: Path | None) -> None:
    """A fresh run must not overwrite another run's checkpoints unless asked to."""
    folder = run_dir / "checkpoints"
    if ckpt is not None or not cfg.get("train", True) or not folder.is_dir() or not any(folder.glob("*.ckpt")):
        return
    if cfg.get("overwrite"):
        from geoloc.training.distributed import is_launch_rank_zero, wait_until

        if not is_launch_rank_zero():
            # every task of a multi-task job runs this at once: rank 0 alone removes, the others wait for it
            wait_until(lambda: not any(folder.glob("*.ckpt")), f"rank 0 to remove {folder} (overwrite=true)")
            return
        log.info("overwrite=true: removing the earlier run's checkpoints, logs and results in %s", run_dir)
        for name in RUN_OUTPUTS:
            path = run_dir / name
            if path.is_dir():
                shutil.rmtree(path)
            elif path.exists():
                path.unlink()
        return
    raise InputError(
        f"{run_dir} already holds checkpoints of a run; resume it with ckpt_path=last, start it over with "
        "overwrite=true, or choose another run folder (hydra.run.dir=...)"
    )


def _model_modalities(cfg: DictConfig, uses_points: bool) -> None:
    modalities = list(cfg.data.get("modalities") or ["panorama", "tile", "points"])
    if not uses_points and "points" in modalities:
        modalities.remove("points")  # a 2-D model: the point crops are neither read nor sampled
    with open_dict(cfg):
        cfg.data.modalities = modalities


def _tie_tile_extent(cfg: DictConfig) -> None:
    """The point-to-pixel and pixel-to-point projections must cover the ground the dataset's tiles and crops
    cover: ``model.tile_extent_m`` null takes the dataset's extent, a different value is refused."""
    from geoloc.data.manifest import dataset_tile_frame

    if "tile_extent_m" not in cfg.model:  # only the point-level families (point_to_pixel, pixel_to_point) project
        return
    data = dataset_tile_frame(str(cfg.data.root), cfg.data.get("tile_extent_m")).extent_m
    model = cfg.model.get("tile_extent_m")
    if model is None:
        with open_dict(cfg):
            cfg.model.tile_extent_m = data
    elif float(model) != data:
        raise InputError(f"model.tile_extent_m={float(model):g} but the tiles of {cfg.data.root} cover {data:g} m "
                         "(data.tile_extent_m, else manifest.json maps.tile_extent_m); set model.tile_extent_m=null "
                         "to follow the data")


def _best_checkpoint(trainer: Any) -> tuple[str | None, float | None]:
    from lightning.pytorch.callbacks import ModelCheckpoint

    for callback in trainer.callbacks:
        if isinstance(callback, ModelCheckpoint) and callback.monitor is not None and callback.best_model_path:
            score = callback.best_model_score
            return callback.best_model_path, None if score is None else float(score)
    return None, None


def run(cfg: DictConfig) -> tuple[dict[str, Any], Any]:
    """Fit and test as ``cfg`` says; returns (metric values, the trainer)."""
    from geoloc.data.datamodule import GeolocDataModule
    from geoloc.data.seeding import seed_everything
    from geoloc.training.checkpoints import resolve_ckpt_path
    from geoloc.training.module import GeolocLightningModule

    if cfg.extras.get("ignore_warnings"):
        warnings.filterwarnings("ignore")
    for message in _EXPECTED_WARNINGS:
        warnings.filterwarnings("ignore", message=message)

    run_dir = Path(str(cfg.paths.output_dir))
    ckpt = resolve_ckpt_path(cfg.get("ckpt_path"), run_dir)
    from geoloc.training.distributed import requeued_checkpoint, slurm_restarts

    if cfg.get("ckpt_path") in (None, "") and slurm_restarts() > 0:
        # a job SLURM requeued (timeout resubmission) runs the same command again: it resumes, never starts over
        ckpt = requeued_checkpoint(run_dir, resolve_ckpt_path("last", run_dir))
        log.info("SLURM restart %d of this job: resuming %s", slurm_restarts(), ckpt or "nothing (no checkpoint yet)")
    if str(cfg.get("ckpt_path")) == "last" and ckpt is None:
        log.info("ckpt_path=last: %s holds no checkpoint yet, starting from scratch", run_dir / "checkpoints")
    _guard_run_folder(cfg, run_dir, ckpt)

    dataset_dir = ensure_dataset(cfg)
    with open_dict(cfg):
        cfg.data.root = str(dataset_dir)
    _tie_tile_extent(cfg)
    from geoloc.apps.config_tree import write_config_tree
    from geoloc.training.run_identity import RunRecord, check_resume, refusal, run_record

    record = run_record(cfg, dataset_dir)
    if ckpt is not None and (str(cfg.get("ckpt_path")) == "last" or cfg.get("ckpt_path") in (None, "")):
        diffs = check_resume(ckpt, record, run_dir)  # the folder's own last checkpoint: it must be this run's
        if diffs and not cfg.get("overwrite"):
            raise refusal(run_dir, diffs)
        if diffs:
            log.info("overwrite=true: %s is a run of another dataset or config (%s); starting over", run_dir,
                     "; ".join(diffs))
            ckpt = None
            _guard_run_folder(cfg, run_dir, ckpt)
    write_config_tree(cfg, run_dir)
    if cfg.extras.get("print_config"):
        from lightning.pytorch.utilities import rank_zero_info

        rank_zero_info(OmegaConf.to_yaml(cfg, resolve=True))

    seed_everything(int(cfg.seed))
    module = GeolocLightningModule(model=plain(cfg.model), optimizer=plain(cfg.optimizer),
                                   scheduler=plain(cfg.get("scheduler")), loss=plain(cfg.get("loss")),
                                   evaluation=plain(cfg.get("evaluation")), finetune=plain(cfg.get("finetune")))
    if cfg.get("init_from") and ckpt is None:  # weights only; a resumed run has its own in the checkpoint
        from geoloc.training.init_from import apply_init_from

        apply_init_from(cfg, module, run_dir)
    elif cfg.get("init_from"):
        log.info("resuming %s: init_from=%s is not applied (the checkpoint holds the weights)", ckpt, cfg.init_from)
    _model_modalities(cfg, bool(getattr(module.model, "uses_points", True)))
    datamodule = GeolocDataModule(cfg.data)
    callbacks = [*instantiate_group(cfg.get("callbacks"), "callbacks"), RunRecord(record)]
    loggers = instantiate_group(cfg.get("logger"), "logger")
    precision = choose_precision(cfg.trainer.get("precision"))  # auto: bf16 only where it runs fast
    if str(cfg.trainer.get("precision")) == "auto":
        log.info("trainer.precision=auto: %s on this machine", precision)
    trainer = hydra.utils.instantiate(cfg.trainer, callbacks=callbacks, logger=loggers or False, precision=precision)
    for logger in trainer.loggers:
        logger.log_hyperparams({**{k: plain(cfg.get(k)) for k in
                                   ("model", "data", "optimizer", "scheduler", "loss", "trainer", "seed")},
                                "tags": [str(t) for t in cfg.get("tags") or []], "dataset": record["dataset"],
                                "config_digest": record["config_digest"]})

    module.results_dir = run_dir
    module.run_info = {"config_name": config_name(cfg), "ckpt_path": None,
                       "tags": [str(t) for t in cfg.get("tags") or []]}
    if cfg.get("train", True):
        trainer.fit(module, datamodule=datamodule, ckpt_path=str(ckpt) if ckpt else None, weights_only=True)
    values: dict[str, Any] = {k: float(v) for k, v in trainer.callback_metrics.items() if v.numel() == 1}
    best_path, best_score = _best_checkpoint(trainer)
    monitor = next((c.monitor for c in trainer.callbacks if getattr(c, "monitor", None)), None)
    if best_score is not None and monitor:
        values[monitor] = best_score
    if cfg.get("test", True):
        test_ckpt = best_path or (str(ckpt) if ckpt and not cfg.get("train", True) else None)
        if test_ckpt is None:
            log.info("no best checkpoint (checkpointing off or no validation): testing the final weights")
        module.run_info["ckpt_path"] = test_ckpt
        trainer.test(module, datamodule=datamodule, ckpt_path=test_ckpt, weights_only=True)
        values.update({k: float(v) for k, v in trainer.callback_metrics.items()
                       if k.startswith("test/") and v.numel() == 1})
        log.info("metrics: %s", run_dir / "metrics.json")
    return values, trainer


@task_wrapper("geoloc-train")
def train(cfg: DictConfig) -> float | None:
    from geoloc.training.callbacks import NonFiniteLossError

    try:
        values, _ = run(cfg)
    except NonFiniteLossError as e:
        raise InputError(str(e)) from e
    name = cfg.get("optimized_metric")
    if not name:
        return None
    if name not in values:
        log.warning("optimized_metric=%s was not logged (logged: %s)", name, ", ".join(sorted(values)) or "none")
        return None
    return values[name]


@app_main("train", "geoloc-train")
def main(cfg: DictConfig) -> float | None:
    return train(cfg)


if __name__ == "__main__":
    main()
