"""``GeolocLightningModule``: one LightningModule for every model config.

Training (manual optimisation, so (A)SAM can take its two passes): each batch holds V = 2
augmented views per modality, ``(B, 2, ...)``; both views go through the model as one batch of
2B, and the three symmetric InfoNCE terms (``losses.py``) are weighted and summed. AdamW / Adam
take one step; (A)SAM perturbs the weights with the first gradient and steps with the gradient at
the perturbed weights, batch-norm statistics frozen in that second pass. The scheduler (cosine
annealing to 0) is stepped by hand once per epoch. A NaN or infinite loss stops training before
any weight is updated with it (``NonFiniteLossError``), so the last checkpoint stays good.

Validation (each epoch) embeds the validation area's queries and maps (one view, no augmentation)
and logs ``val/recall@1`` etc. on the full embeddings, as the paper selects its epoch. Test embeds
every test area (one dataloader each), writes its embedding file, and computes retrieval recall
(PCA-128) and route accuracy (PCA-16, 50 % culling) from it with
``geoloc.evaluation.area_metrics.area_metrics``, the function geoloc-eval uses; rank 0 writes
``metrics.json`` and ``metrics.md`` into ``results_dir``. Each area's embeddings are collected by an
``AreaRecall`` metric (``metrics.py``), which torchmetrics syncs across DDP ranks by row ``index``
(duplicates from sampler padding dropped), so the metrics equal a single process's.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from torch import Tensor

from geoloc.errors import InputError
from geoloc.files import atomic_write_text
from geoloc.models import build_model
from geoloc.training.callbacks import NonFiniteLossError
from geoloc.training.checkpoints import check_state_dict
from geoloc.training.finetune import FinetuneControls
from geoloc.training.losses import MultiViewInfoNCE, with_temperature_group
from geoloc.training.metrics import AreaRecall
from geoloc.training.optimizers import (
    build_optimizer,
    build_scheduler,
    frozen_batch_norm_statistics,
    is_sharpness_aware,
)
from geoloc.training.warmup import LinearWarmup, scaled_lr

log = logging.getLogger(__name__)

DEFAULT_EVALUATION = {
    "retrieval_dim": 128,  # PCA size of single-image retrieval (the paper's 128-D)
    "route_dim": 16,  # PCA size of route localisation (the paper's 16-D)
    "culling": 50.0,  # % of routes kept per step while more than `min_candidates` remain; null: none
    "min_candidates": 100,
    "route": {"method": "paper"},  # the route search (geoloc.evaluation.route_method): paper | hmm, with hmm: {...}
    "recall_ks": [1, 5, 10],
    "export_embeddings": True,  # write <results_dir>/embeddings/<area>.npz on test
}


class GeolocLightningModule(L.LightningModule):
    """Train, validate and test a ``GeolocModel`` built from a model config.

    model: the model config (``conf/model/*.yaml``, resolved to plain containers);
    optimizer, scheduler: ``_partial_`` configs (``conf/optimizer/*.yaml``; scheduler T_max null =
    trainer.max_epochs); loss: ``MultiViewInfoNCE`` arguments; evaluation: see DEFAULT_EVALUATION.
    Every argument is saved in the checkpoint, so ``from_checkpoint`` rebuilds the module alone.
    """

    def __init__(self, model: Mapping[str, Any], optimizer: Mapping[str, Any],
                 scheduler: Mapping[str, Any] | None = None, loss: Mapping[str, Any] | None = None,
                 evaluation: Mapping[str, Any] | None = None, finetune: Mapping[str, Any] | None = None) -> None:
        super().__init__()
        self.save_hyperparameters(logger=False)
        self.automatic_optimization = False
        self.model = build_model(model)
        # geoloc.training.finetune: frozen branches (and their batch norm) and per-branch learning rates
        self.finetune = FinetuneControls.from_config(finetune, self.model)
        self.finetune.apply(self.model)
        self.warmup = LinearWarmup.from_config(dict(scheduler or {}).get("warmup"))
        self.criterion = MultiViewInfoNCE(**{k: v for k, v in dict(loss or {}).items() if k != "_target_"})
        # checkpoints written before the culling floor had one name call it culling_min_routes
        old_name = {"culling_min_routes": "min_candidates"}
        evaluation = {old_name.get(k, k): v for k, v in dict(evaluation or {}).items()}
        unknown = set(evaluation or {}) - set(DEFAULT_EVALUATION)
        if unknown:
            raise InputError(f"evaluation: unknown key(s) {sorted(unknown)}; known: {', '.join(DEFAULT_EVALUATION)}")
        self.evaluation = {**DEFAULT_EVALUATION, **dict(evaluation or {})}
        from geoloc.evaluation.route_method import RouteMethod

        self.route_method = RouteMethod.from_config(self.evaluation["route"])  # a bad key fails now, not after fit
        # Set by callbacks.time_budget (schedule=step) before each step: the rate's multiplier along its cosine;
        # while set, the epoch scheduler stands still (the callback owns the schedule).
        self.lr_factor: float | None = None
        # Set by geoloc-train / geoloc-eval before testing (not hyper-parameters: they say where, not what).
        self.results_dir: Path | None = None
        self.run_info: dict[str, Any] = {"config_name": None, "ckpt_path": None}
        # One AreaRecall per dataloader of the running stage; not submodules, so checkpoints hold no metric state.
        self._recall: dict[int, AreaRecall] = {}
        self.test_metrics: dict[str, dict[str, Any]] = {}

    # -- embeddings ---------------------------------------------------------------------------------
    def _map_inputs(self, batch: Mapping[str, Tensor], view: slice | int) -> dict[str, Tensor | None]:
        """The map-branch inputs of the views ``view`` of ``batch``, views folded into the batch axis."""
        def pick(key: str) -> Tensor | None:
            if key not in batch or not getattr(self.model, "uses_points", False) and key != "tile":
                return None
            x = batch[key][:, view]
            return x.flatten(0, 1) if isinstance(view, slice) else x
        return {"tile": pick("tile"), "points": pick("points"), "labels": pick("labels"), "xyz": pick("xyz")}

    def embed_views(self, batch: Mapping[str, Tensor]) -> tuple[Tensor, Tensor]:
        """Embeddings of every view: panorama ``(B, V, D)`` and map ``(B, V, D)``."""
        b, v = batch["panorama"].shape[:2]
        q = self.model.embed_panorama(batch["panorama"].flatten(0, 1))
        r = self.model.embed_map(**self._map_inputs(batch, slice(None)))
        return q.view(b, v, -1), r.view(b, v, -1)

    def embed_first_view(self, batch: Mapping[str, Tensor]) -> tuple[Tensor, Tensor]:
        """Evaluation embeddings of the first view: panorama ``(B, D)`` and map ``(B, D)``."""
        q = self.model.embed_panorama(batch["panorama"][:, 0])
        r = self.model.embed_map(**self._map_inputs(batch, 0))
        return q, r

    # -- training -----------------------------------------------------------------------------------
    def _loss(self, batch: Mapping[str, Tensor]) -> dict[str, Tensor]:
        q, r = self.embed_views(batch)
        if q.shape[1] != 2:
            raise InputError(f"training needs 2 views per sample (data.views.train=2), got {q.shape[1]}")
        return self.criterion(q, r, batch.get("lat"), batch.get("lon"))

    def _check_finite(self, loss: Tensor, which: str, batch_idx: int) -> None:
        finite = bool(torch.isfinite(loss.detach()).all())
        if self.trainer.world_size > 1:
            # every rank stops together, or the others would wait for it forever
            finite = bool(self.trainer.strategy.reduce_boolean_decision(finite, all=True))
        if finite:
            return
        where = getattr(self.trainer.checkpoint_callback, "dirpath", None)
        raise NonFiniteLossError(
            f"training stopped: the {which} loss is {loss.detach().float().item()} at epoch {self.current_epoch}, "
            f"step {self.global_step} (batch {batch_idx}); no weight was updated with it"
            + (f" and the checkpoints in {where} are from before it" if where else "")
            + ". Try a lower optimizer.lr, or check the batch's data."
        )

    def _catch_up_scheduler(self) -> None:
        # the schedule is a function of the epoch: after a resume from any point it is where it belongs
        scheduler = self.lr_schedulers()
        if scheduler is not None and self.lr_factor is None:
            while scheduler.last_epoch < self.warmup.schedule_epoch(self.current_epoch):
                scheduler.step()

    def training_step(self, batch: Mapping[str, Tensor], batch_idx: int) -> Tensor:
        self._catch_up_scheduler()
        self.finetune.hold(self.model)
        optimizer = self.optimizers()
        terms = self._loss(batch)
        self._check_finite(terms["loss"], "training", batch_idx)
        optimizer.zero_grad()
        self.manual_backward(terms["loss"])
        factor = (self.warmup.factor(self.current_epoch, batch_idx, self.trainer.num_training_batches)
                  if self.warmup.enabled else 1.0)
        if self.lr_factor is not None:
            factor *= self.lr_factor
        with scaled_lr(optimizer.optimizer, factor):  # the warm-up's factor, for this step only
            if is_sharpness_aware(optimizer.optimizer):
                def perturbed_pass() -> Tensor:
                    # (A)SAM's second pass at the perturbed weights: its batch statistics belong to weights the
                    # model never takes, so batch-norm running statistics are frozen (momentum 0) here.
                    with frozen_batch_norm_statistics(self.model):
                        perturbed = self._loss(batch)["loss"]
                    self._check_finite(perturbed, "perturbed (second ASAM pass)", batch_idx)
                    self.manual_backward(perturbed)
                    return perturbed
                optimizer.step(closure=perturbed_pass)
            else:
                optimizer.step()
        b = batch["panorama"].shape[0]
        self.log("train/loss", terms["loss"].detach(), prog_bar=True, on_step=True, on_epoch=True, batch_size=b)
        for name in ("pano", "map", "cross"):
            self.log(f"train/loss_{name}", terms[name].detach(), on_step=False, on_epoch=True, batch_size=b)
        lr = optimizer.optimizer.param_groups[0]["lr"] * factor  # the rate this step took
        self.log("train/lr", lr, on_step=True, on_epoch=False, batch_size=b)
        return terms["loss"].detach()

    def on_train_epoch_end(self) -> None:
        if self.lr_factor is not None:
            return  # a per-step schedule (callbacks.time_budget) in charge
        scheduler = self.lr_schedulers()
        if scheduler is not None and scheduler.last_epoch < self.warmup.schedule_epoch(self.current_epoch + 1):
            scheduler.step()

    def configure_optimizers(self) -> dict[str, Any]:
        world = self.trainer.world_size if self._trainer is not None else 1
        params = self.finetune.param_groups(self.named_parameters()) if self.finetune.active else self.parameters()
        params = with_temperature_group(params, self.criterion)  # a learnable tau: its own lr, no weight decay
        optimizer = build_optimizer(self.hparams.optimizer, params, world_size=world)
        if is_sharpness_aware(optimizer) and self._trainer is not None:
            precision = str(self.trainer.precision)
            if precision.startswith("16"):
                raise InputError(
                    f"trainer.precision={precision} scales the loss with a GradScaler, which cannot run ASAM's second "
                    "pass (closure); use trainer.precision=bf16-mixed or 32, or optimizer=adamw"
                )
        max_epochs = self.trainer.max_epochs if self._trainer is not None else None
        scheduler = build_scheduler(self.hparams.scheduler, optimizer, max_epochs)
        if scheduler is None:
            return {"optimizer": optimizer}
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "epoch"}}

    # -- evaluation ---------------------------------------------------------------------------------
    def _area_recall(self, dataloader_idx: int, stage: str) -> AreaRecall:
        """The metric of one dataloader: full embeddings in validation, PCA ``retrieval_dim`` in test."""
        if dataloader_idx not in self._recall:
            pca_dim = self.evaluation["retrieval_dim"] if stage == "test" else None
            loaders = self._loaders(stage)
            area = self._area_of(loaders[dataloader_idx], dataloader_idx)[0] if dataloader_idx < len(loaders) else None
            self._recall[dataloader_idx] = AreaRecall(self.model.embedding_dim, self.evaluation["recall_ks"], pca_dim,
                                                      what=f"area {area}").to(self.device)
        return self._recall[dataloader_idx]

    def _collect(self, batch: Mapping[str, Tensor], dataloader_idx: int, stage: str) -> None:
        q, r = self.embed_first_view(batch)
        self._area_recall(dataloader_idx, stage).update(batch["index"], q, r)

    def validation_step(self, batch: Mapping[str, Tensor], batch_idx: int, dataloader_idx: int = 0) -> None:
        self._collect(batch, dataloader_idx, "val")

    def test_step(self, batch: Mapping[str, Tensor], batch_idx: int, dataloader_idx: int = 0) -> None:
        self._collect(batch, dataloader_idx, "test")

    def on_validation_epoch_start(self) -> None:
        self._recall = {}

    def on_test_epoch_start(self) -> None:
        self._recall = {}
        self.test_metrics = {}

    def _loaders(self, stage: str) -> list[Any]:
        loaders = self.trainer.val_dataloaders if stage == "val" else self.trainer.test_dataloaders
        if loaders is None:
            return []
        return list(loaders) if isinstance(loaders, (list, tuple)) else [loaders]

    @staticmethod
    def _area_of(loader: Any, idx: int) -> tuple[str, Any]:
        dataset = getattr(loader, "dataset", None)
        return str(getattr(dataset, "area", f"area{idx}")), dataset

    def on_validation_epoch_end(self) -> None:
        if self.trainer.sanity_checking:
            self._recall = {}
            return
        recalls: dict[str, list[float]] = {}
        loaders = self._loaders("val")
        for idx, loader in enumerate(loaders):
            area, _ = self._area_of(loader, idx)
            # every rank syncs every area, with batches or without; an area without rows logs nothing
            for name, value in self._area_recall(idx, "val").compute().items():
                recalls.setdefault(name, []).append(value)
                if len(loaders) > 1:
                    self.log(f"val/{area}/{name}", value)
        for name, values in recalls.items():
            # the mean over validation areas is what selects the best epoch (one area in the paper)
            self.log(f"val/{name}", float(np.mean(values)), prog_bar=name == "recall@1")
        self._recall = {}

    def _test_area_metrics(self, area: str, dataset: Any, metric: AreaRecall) -> dict[str, Any]:
        """metrics.json's entry of one test area from its metric's synced rows (K,), queries (K, D) and maps (K, D).

        With every location and the area's routes, the embedding file is built (and written to
        ``results_dir/embeddings/<area>.npz``) and measured by ``geoloc.evaluation.area_metrics`` as
        geoloc-eval measures it; otherwise (``limit_test_batches``, no routes file) the metric's recall only.
        """
        from geoloc.evaluation.area_metrics import area_metrics
        from geoloc.evaluation.embeddings import write_embeddings
        from geoloc.evaluation.export import area_embedding_file, dataset_routes

        settings = self.evaluation
        rows, q, r = metric.embeddings()
        if not len(rows):
            raise InputError(f"area {area}: no test location was evaluated (limit_test_batches=0?)")
        complete = dataset is not None and len(rows) == len(dataset) and np.array_equal(rows, np.arange(len(dataset)))
        routes = dataset_routes(dataset) if complete and hasattr(dataset, "layout") else None
        if routes is None:
            if not complete:
                log.warning("area %s: %d of %s locations evaluated (limit_test_batches?); no route localisation and "
                            "no embedding file", area, len(rows), len(dataset) if dataset is not None else "?")
            else:
                log.warning("area %s: no routes/%s.npz in the dataset; route accuracy not computed", area, area)
            return {**metric.compute(), "route_accuracy": [], "num_queries": int(len(rows))}
        provenance = {"checkpoint": self.run_info.get("ckpt_path"), "model": self.run_info.get("config_name"),
                      "dataset": dataset.layout.root}
        file = area_embedding_file(area, dataset, q, r, routes, provenance)
        if self.results_dir is not None and settings["export_embeddings"] and self.trainer.is_global_zero:
            path = write_embeddings(Path(self.results_dir) / "embeddings" / f"{area}.npz", file)
            log.info("area %s: embeddings written to %s", area, path)
        return area_metrics(file, retrieval_dim=settings["retrieval_dim"], route_dim=settings["route_dim"],
                            culling=settings["culling"], min_candidates=int(settings["min_candidates"]),
                            method=self.route_method,
                            ks=settings["recall_ks"])

    def on_test_epoch_end(self) -> None:
        areas: dict[str, dict[str, Any]] = {}
        for idx, loader in enumerate(self._loaders("test")):
            area, dataset = self._area_of(loader, idx)
            metrics = self._test_area_metrics(area, dataset, self._area_recall(idx, "test"))
            areas[area] = metrics
            for name, value in metrics.items():
                if name == "route_accuracy":
                    for step in (1, 5, 10, 20, 40):
                        if len(value) >= step:
                            self.log(f"test/{area}/route@{step}", float(value[step - 1]))
                elif name != "num_queries":
                    self.log(f"test/{area}/{name}", float(value))
        self.test_metrics = areas
        self._recall = {}
        if self.trainer.is_global_zero and self.results_dir is not None:
            write_metrics(Path(self.results_dir), areas, self.run_info.get("config_name"),
                          self.run_info.get("ckpt_path"), tags=self.run_info.get("tags"))

    # -- checkpoints ----------------------------------------------------------------------------------
    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        check_state_dict(self.state_dict(), checkpoint["state_dict"], "the checkpoint")

    @classmethod
    def from_checkpoint(cls, path: str | Path, map_location: str | torch.device = "cpu") -> GeolocLightningModule:
        """The module of a checkpoint, rebuilt from its saved config; read with ``weights_only=True``."""
        from geoloc.training.checkpoints import load_checkpoint, without_pretrained

        checkpoint = load_checkpoint(path, map_location)
        hparams = checkpoint.get("hyper_parameters")
        if not hparams or "model" not in hparams:
            raise InputError(f"{path}: the checkpoint holds no model config (not written by geoloc-train)")
        # the checkpoint holds every weight: its backbones' pretrained files are not needed to rebuild it
        module = cls(**{**hparams, "model": without_pretrained(hparams["model"])})
        check_state_dict(module.state_dict(), checkpoint["state_dict"], str(path))
        module.load_state_dict(checkpoint["state_dict"])
        return module


def write_metrics(run_dir: Path, areas: Mapping[str, Mapping[str, Any]], config_name: str | None,
                  ckpt_path: str | None, tags: list[str] | None = None) -> Path:
    """``metrics.json`` (recall in %, route accuracy per step in %, the run's ``tags``) and ``metrics.md``."""
    run_dir.mkdir(parents=True, exist_ok=True)
    payload = {"areas": {a: dict(m) for a, m in areas.items()}, "config_name": config_name, "ckpt_path": ckpt_path,
               "tags": list(tags or [])}
    path = run_dir / "metrics.json"
    atomic_write_text(path, json.dumps(payload, indent=2) + "\n")
    atomic_write_text(run_dir / "metrics.md", metrics_table(payload))
    return path


def metrics_table(payload: Mapping[str, Any]) -> str:
    """A Markdown table of a metrics.json payload: one row per area."""
    steps = (1, 5, 10, 20, 40)
    head = ["area", "queries", "R@1", "R@5", "R@10", "R@1%"] + [f"route@{s}" for s in steps]
    lines = [f"# {payload.get('config_name') or 'run'}", "", f"checkpoint: `{payload.get('ckpt_path')}`", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for area, m in payload["areas"].items():
        routes = m.get("route_accuracy") or []
        cells = [area, str(m.get("num_queries"))] + [f"{m[k]:.2f}" for k in ("recall@1", "recall@5", "recall@10",
                                                                              "recall@1%")]
        cells += [f"{routes[s - 1]:.1f}" if len(routes) >= s else "-" for s in steps]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n\nRecall and route accuracy in %.\n"
