"""``geoloc-eval``: a checkpoint on a dataset's test areas -> retrieval, routes, complexity, figures.

    geoloc-eval ckpt_path=<file.ckpt> dataset_dir=<folder> [data.test_areas=[a,b]]
                [evaluation.pca_dims=[16,32,64,128]] [evaluation.culling=[50,100]]
                [evaluation.search.kind=ivfpq] [complexity=true] [overwrite=true]
    geoloc-eval -m ckpt_path=<file.ckpt> dataset_dir=<folder> evaluation.retrieval_dim=16,32,64,128,null

1. The module is rebuilt from the checkpoint alone (``GeolocLightningModule.from_checkpoint``,
   ``weights_only=True``); the data module is built for the dataset with the checkpoint's data
   settings (``checkpoint_data``: sizes, modalities, point sampling, categories, seed), so any
   dataset in the published layout works, also one of a city the model never saw.
2. Each test area's query and map embeddings are exported once into the cache
   (``geoloc.evaluation.export``: an embedding file per area with its street graph and routes,
   keyed by the checkpoint's digest and the data settings; reused on rerun, refused when the key
   differs unless ``overwrite=true``).
3. Every number comes from those files (``geoloc.evaluation.eval_report``): retrieval at the full
   size and each PCA size, top-k % curves, route localisation at 16-D with and without culling.
4. The run folder gets ``metrics.json`` (``areas.<area>``: recall@1/5/10/1 % in %, route_accuracy
   per step in %, num_queries, and every variant), ``metrics.md``, and ``figures/*.png``, which
   also go to the configured logger (TensorBoard images, wandb images; CSV gets the scalars).
``complexity=true`` adds params, size, median ms per query and peak memory.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf, open_dict

from geoloc.apps.runtime import app_main, instantiate_group, task_wrapper
from geoloc.errors import InputError
from geoloc.files import plain
from geoloc.naming import CONF_DIR, path_key, path_safe  # noqa: F401 - path_key: eval folders' names

log = logging.getLogger("geoloc.eval")


def select_device(name: str | None) -> Any:
    """``auto`` -> cuda when available, else cpu; otherwise the named torch device."""
    import torch

    if name in (None, "auto"):
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(str(name))
    except RuntimeError as e:
        raise InputError(f"device={name}: not a torch device ({e})") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise InputError(f"device={name}: no CUDA device is available (device=auto uses the CPU)")
    return device


# -- checkpoint ---------------------------------------------------------------------------------------
@dataclass
class LoadedCheckpoint:
    """A checkpoint's module (on the CPU, eval mode), its digest and saved settings."""

    path: Path
    module: Any
    sha256: str
    data_hparams: dict[str, Any]
    model_hparams: dict[str, Any]

    @property
    def model_name(self) -> str:
        return str(self.model_hparams.get("name") or "model")


def load_model(ckpt_path: str | None) -> LoadedCheckpoint:
    """The module of ``ckpt_path`` (InputError for a missing, damaged or foreign checkpoint)."""
    from hydra.errors import InstantiationException

    from geoloc.files import file_sha256
    from geoloc.training.checkpoints import load_checkpoint
    from geoloc.training.module import GeolocLightningModule

    if not ckpt_path:
        raise InputError("ckpt_path=<file.ckpt> is required (a checkpoint written by geoloc-train)")
    path = Path(str(ckpt_path)).expanduser()
    if path.is_dir():
        raise InputError(f"ckpt_path={path}: a folder; give the checkpoint file (e.g. {path}/checkpoints/best.ckpt)")
    checkpoint = load_checkpoint(path)
    try:
        module = GeolocLightningModule.from_checkpoint(path)
    except InstantiationException as e:
        raise InputError(f"{path}: cannot build the checkpoint's model ({str(e).splitlines()[0]})") from None
    module.eval()
    hparams = checkpoint.get("hyper_parameters") or {}
    return LoadedCheckpoint(path=path.resolve(), module=module, sha256=file_sha256(path),
                            data_hparams=dict(checkpoint.get("datamodule_hyper_parameters") or {}),
                            model_hparams=dict(hparams.get("model") or {}))


# -- data ---------------------------------------------------------------------------------------------
def apply_checkpoint_data(cfg: DictConfig, loaded: LoadedCheckpoint) -> None:
    """Set ``cfg.data``'s ``checkpoint_data`` keys from the checkpoint, and its root when none is given."""
    from geoloc.data.config import DataConfig

    keys = list(cfg.get("checkpoint_data") or [])
    accepted = {f.name for f in dataclasses.fields(DataConfig)} - {"root"}
    unknown = [k for k in keys if k not in accepted]
    if unknown:
        raise InputError(f"checkpoint_data: '{unknown[0]}' is not a data setting "
                         f"(known: {', '.join(sorted(accepted))})")
    saved, model = loaded.data_hparams, loaded.model_hparams
    with open_dict(cfg):
        for key in keys:
            if saved.get(key) is not None:
                cfg.data[key] = saved[key]
            elif key in ("panorama_size", "tile_size") and model.get(key) is not None:
                cfg.data[key] = model[key]  # a checkpoint trained without a data module still knows its sizes
        if not getattr(loaded.module.model, "uses_points", True):
            cfg.data.modalities = [m for m in cfg.data.modalities if m != "points"]  # a 2-D model reads no crops
        if cfg.get("dataset_dir"):
            cfg.data.root = str(cfg.dataset_dir)
        if not cfg.data.get("root"):
            if not saved.get("root"):
                raise InputError("dataset_dir=<folder> is required (the checkpoint does not name its dataset)")
            log.info("no dataset_dir given: evaluating on the checkpoint's training dataset %s", saved["root"])
            cfg.data.root = str(saved["root"])
    root = Path(str(cfg.data.root)).expanduser()
    if not root.is_dir():
        key = "dataset_dir" if cfg.get("dataset_dir") else "data.root"
        raise InputError(f"{key}={root}: dataset folder not found (geoloc-prepare writes one)")


def build_datamodule(cfg: DictConfig, areas: Sequence[str] | None = None, model_extent: float | None = None) -> Any:
    """The data module of ``cfg.data`` (after ``apply_checkpoint_data``); ``areas`` replaces its test areas.

    Every test area must exist in the dataset (InputError naming the unknown one and the known ones);
    ``model_extent``, the ground extent a point-projecting model was trained with, must be the tiles' own.
    """
    if areas is not None:
        with open_dict(cfg):
            cfg.data.test_areas = list(areas)
    from geoloc.data.datamodule import GeolocDataModule

    datamodule = GeolocDataModule(cfg.data)
    if model_extent is not None and float(model_extent) != datamodule.tile_extent_m:
        raise InputError(f"the checkpoint's model projects points onto tiles of {float(model_extent):g} m, but the "
                         f"tiles of {datamodule.root} cover {datamodule.tile_extent_m:g} m (data.tile_extent_m, else "
                         "manifest.json maps.tile_extent_m): prepare the dataset with "
                         f"maps.tile_extent_m={float(model_extent):g}")
    known = datamodule.layout.area_names()
    if not datamodule.test_areas:
        raise InputError(f"{datamodule.root}: no test areas in manifest.json; name them: data.test_areas=[...] "
                         f"(areas: {', '.join(known) or 'none'})")
    for area in datamodule.test_areas:
        if area not in known:
            raise InputError(f"unknown area '{area}' in {datamodule.root} (areas: {', '.join(known) or 'none'})")
    return datamodule


def evaluation_cache(cfg: DictConfig) -> Any:
    from geoloc.evaluation.export import EmbeddingCache

    folder = OmegaConf.select(cfg, "evaluation.cache_dir")
    if not folder:
        raise InputError("evaluation.cache_dir is not set (the folder of the exported embedding files)")
    return EmbeddingCache(Path(str(folder)).expanduser())


def route_draw(cfg: DictConfig) -> Any:
    from geoloc.evaluation.export import RouteDraw

    routes = plain(OmegaConf.select(cfg, "evaluation.routes")) or {}
    if not routes.get("draw", True):
        return None
    unknown = set(routes) - {"draw", "count", "length", "seed"}
    if unknown:
        raise InputError(f"evaluation.routes: unknown key '{sorted(unknown)[0]}' (known: draw, count, length, seed)")
    return RouteDraw(count=int(routes.get("count", 500)), length=int(routes.get("length", 40)),
                     seed=int(routes.get("seed", 0)))


def config_name(cfg: DictConfig, loaded: LoadedCheckpoint) -> str:
    return str(cfg.get("config_name") or f"model={loaded.model_name}")


def export_areas(cfg: DictConfig, loaded: LoadedCheckpoint, datamodule: Any, device: Any) -> dict[str, Any]:
    """Each test area's embedding file in the cache (exported where missing); see ``geoloc.evaluation.export``."""
    from geoloc.evaluation.export import export_embeddings

    return export_embeddings(loaded.module, datamodule, datamodule.test_areas, evaluation_cache(cfg),
                             checkpoint=loaded.path, checkpoint_sha256=loaded.sha256,
                             model_name=config_name(cfg, loaded), draw=route_draw(cfg),
                             overwrite=bool(cfg.get("overwrite")), device=device, progress=bool(cfg.get("progress")))


# -- complexity ---------------------------------------------------------------------------------------
def example_inputs(dataset: Any, batch_size: int = 1) -> dict[str, Any]:
    """The first ``batch_size`` evaluation samples of ``dataset`` as model inputs (B, ...) without the view axis."""
    from torch.utils.data import default_collate

    n = max(1, min(int(batch_size), len(dataset)))
    batch = default_collate([dataset[i] for i in range(n)])
    return {k: batch[k][:, 0] for k in ("panorama", "tile", "points", "labels", "xyz") if k in batch}


def measure(cfg: DictConfig, loaded: LoadedCheckpoint, dataset: Any, device: Any) -> dict[str, Any]:
    """The complexity entry of metrics.json (``geoloc.evaluation.complexity.measure_complexity``)."""
    from geoloc.evaluation.complexity import measure_complexity

    options = plain(cfg.get("complexity_options")) or {}
    unknown = set(options) - {"batch_size", "warmup", "repeats"}
    if unknown:
        raise InputError(f"complexity_options: unknown key '{sorted(unknown)[0]}' (known: batch_size, warmup, repeats)")
    inputs = example_inputs(dataset, int(options.get("batch_size", 1)))
    result = measure_complexity(loaded.module.model, inputs, device, warmup=int(options.get("warmup", 5)),
                                repeats=int(options.get("repeats", 20)))
    result["area"] = dataset.area
    result["num_points"] = int(inputs["points"].shape[1]) if "points" in inputs else None
    log.info("complexity: %s params, %.2f MB, %.3f ms per query, peak memory %.1f MB (%s, batch %d)",
             f"{result['params']:,}", result["size_mb"], result["median_ms"], result["peak_memory_mb"],
             result["device"], result["batch_size"])
    return result


# -- loggers --------------------------------------------------------------------------------------------
def scalars(payload: Mapping[str, Any]) -> dict[str, float]:
    """The headline numbers of a metrics.json payload as ``eval/<area>/<name>`` scalars for a logger."""
    out: dict[str, float] = {}
    for area, m in payload.get("areas", {}).items():
        for k, v in m.items():
            if k.startswith("recall@"):
                out[f"eval/{area}/{k}"] = float(v)
        acc = m.get("route_accuracy") or []
        for step in (1, 5, 10, 20, 40):
            if len(acc) >= step:
                out[f"eval/{area}/route@{step}"] = float(acc[step - 1])
    for k, v in (payload.get("complexity") or {}).items():
        if isinstance(v, int | float) and not isinstance(v, bool):
            out[f"eval/complexity/{k}"] = float(v)
    return out


def send_to_loggers(loggers: Sequence[Any], payload: Mapping[str, Any], figures: Mapping[str, Path]) -> None:
    """Scalars to every logger; figures as images to TensorBoard (``add_image``) and wandb (``log_image``)."""
    from lightning.pytorch.loggers import TensorBoardLogger, WandbLogger
    from PIL import Image

    values = scalars(payload)
    for logger in loggers:
        if values:
            logger.log_metrics(values, step=0)
        for name, path in figures.items():
            if isinstance(logger, TensorBoardLogger):
                with Image.open(path) as image:
                    pixels = np.asarray(image.convert("RGB"))
                logger.experiment.add_image(f"eval/{name}", pixels, global_step=0, dataformats="HWC")
            elif isinstance(logger, WandbLogger):
                logger.log_image(key=f"eval/{name}", images=[str(path)], step=0)
        logger.save()
        logger.finalize("success")


# -- the task -------------------------------------------------------------------------------------------
def optimized_value(payload: Mapping[str, Any], name: str | None) -> float | None:
    """The mean over areas of ``name`` (a headline key, or ``route@<step>``); None when absent."""
    if not name:
        return None
    values = []
    for m in payload.get("areas", {}).values():
        if name.startswith("route@"):
            acc, step = m.get("route_accuracy") or [], int(name.split("@")[1])
            values += [acc[step - 1]] if len(acc) >= step else []
        elif isinstance(m.get(name), int | float):
            values.append(float(m[name]))
    if not values:
        log.warning("optimized_metric=%s is not among the metrics; nothing returned", name)
        return None
    return float(np.mean(values))


def route_figures(cfg: DictConfig, reports: Sequence[Any], settings: Any, run_dir: Path) -> dict[str, str]:
    """Both route searches along route ``figure_route`` of each area, drawn step by step; {area: GIF path}."""
    from geoloc.evaluation.area_metrics import reduced
    from geoloc.evaluation.route_figure import route_search_figure

    out = {}
    for report in reports:
        file, _ = reduced(report.file, settings.route_dim, report.pca)
        where = run_dir / "figures" / "route_search" / path_safe(report.area)
        drawn = route_search_figure(file, where, route_index=cfg.get("figure_route", 0),
                                    steps=cfg.get("figure_steps"), culling=settings.culling[0],
                                    method=settings.route, min_candidates=settings.min_candidates,
                                    overlap=settings.overlap)
        out[report.area] = str((where / drawn["gif"]).relative_to(run_dir))
    return out


def run(cfg: DictConfig) -> dict[str, Any]:
    """Evaluate as ``cfg`` says; returns the metrics.json payload (also written to the run folder)."""
    from geoloc.data.layout import DatasetLayout
    from geoloc.evaluation.eval_report import EvaluationSettings, evaluation_markdown, report_area, report_figures
    from geoloc.evaluation.export import export_settings
    from geoloc.files import atomic_write_text

    run_dir = Path(str(cfg.paths.output_dir))
    settings = EvaluationSettings.from_config(plain(cfg.evaluation))
    loaded = load_model(cfg.get("ckpt_path"))
    apply_checkpoint_data(cfg, loaded)
    if cfg.extras.get("print_config"):
        log.info("config:\n%s", OmegaConf.to_yaml(cfg, resolve=True))
    datamodule = build_datamodule(cfg, model_extent=getattr(loaded.module.model, "tile_extent_m", None))
    device = select_device(cfg.get("device"))
    loggers = instantiate_group(cfg.get("logger"), "logger")

    payload: dict[str, Any] = {"areas": {}, "config_name": config_name(cfg, loaded), "ckpt_path": str(loaded.path),
                               "task": "eval", "dataset_dir": str(datamodule.root),
                               "checkpoint_sha256": loaded.sha256, "data": export_settings(datamodule),
                               "evaluation": {**plain(cfg.evaluation), "search": dataclasses.asdict(settings.search)}}
    figures: dict[str, Path] = {}
    if cfg.get("evaluate", True):
        exports = export_areas(cfg, loaded, datamodule, device)
        reports = []
        for area, export in exports.items():
            report = report_area(export.read(), settings, path=export.path, progress=bool(cfg.get("progress")))
            reports.append(report)
            m = report.metrics()
            payload["areas"][area] = {**m, "exported": export.exported}
            acc = m["route_accuracy"]
            step = min(10, len(acc))
            log.info("%s: recall@1 %.2f, @5 %.2f, @10 %.2f, @%g%% %.2f (%d-D); route top-1 at step %s: %s", area,
                     m["recall@1"], m["recall@5"], m["recall@10"], settings.percent, m[f"recall@{settings.percent:g}%"],
                     m["retrieval_dim"], step or "-", f"{acc[step - 1]:.1f} %" if acc else "not searched")
        if cfg.figures.get("enabled", True):
            figures = report_figures(reports, run_dir / "figures", layout=DatasetLayout(datamodule.root),
                                     examples=int(cfg.figures.get("examples", 4)),
                                     top_k=int(cfg.figures.get("top_k", 5)))
            payload["figures"] = {name: str(path.relative_to(run_dir)) for name, path in figures.items()}
        if cfg.get("figure"):
            payload["route_figures"] = route_figures(cfg, reports, settings, run_dir)
    if cfg.get("complexity"):
        payload["complexity"] = measure(cfg, loaded, datamodule.dataset(datamodule.test_areas[0], False), device)
    atomic_write_text(run_dir / "metrics.json", json.dumps(payload, indent=2) + "\n")
    atomic_write_text(run_dir / "metrics.md", evaluation_markdown(payload))
    send_to_loggers(loggers, payload, figures)
    log.info("metrics: %s", run_dir / "metrics.json")
    return payload


@task_wrapper("geoloc-eval")
def evaluate(cfg: DictConfig) -> float | None:
    """Run the evaluation; returns the mean over areas of ``optimized_metric`` (for sweepers)."""
    return optimized_value(run(cfg), cfg.get("optimized_metric"))


@app_main("eval", "geoloc-eval")
def main(cfg: DictConfig) -> float | None:
    return evaluate(cfg)


if __name__ == "__main__":
    main()
