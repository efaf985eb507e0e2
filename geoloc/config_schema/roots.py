"""The root schema of each app (``conf/<app>.yaml`` with its groups), the ones ConfigStore holds as ``schema/<app>``.

Free-form parts stay open (``Any``): callbacks and loggers (each entry a ``_target_`` with its own arguments),
the sweep's ``report`` spec (geoloc.report reads it), and the sections whose stage owns a checked config of its
own, which the validation layer calls instead of repeating it here (``DELEGATES``: the model's classes in
``geoloc.models.build``, the world in ``geoloc.world.config``, the views in ``geoloc.views.config``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

from geoloc.config_schema.data import DataSchema
from geoloc.config_schema.evaluation import (
    EvalEvaluationSchema,
    HmmSchema,
    LocalizeEvaluationSchema,
    RetrievalSummarySchema,
    SearchSchema,
    TrainEvaluationSchema,
    culling,
)
from geoloc.config_schema.fields import listed, node, one_of, ranged
from geoloc.config_schema.training import (
    PRECISIONS,
    ExtrasSchema,
    FinetuneSchema,
    LossSchema,
    OptimizerSchema,
    PathsSchema,
    SchedulerSchema,
    TrainerSchema,
)

MODEL = {"model": "geoloc.config_schema.delegates:check_model"}
# checkpoint_data: the data keys taken from the checkpoint instead of data.* (any key of the data group)
CHECKPOINT_DATA = tuple(f.name for f in dataclasses.fields(DataSchema))


def required(note: str) -> Any:
    """A key that must be set (null is refused at composition, naming ``note``)."""
    return ranged(None, note=note)


@dataclass
class RouteFigureSchema:
    """The step-by-step figure of both route searches along one route (geoloc-eval, geoloc-routes)."""

    figure: bool = False
    figure_route: int = ranged(0, ge=0)
    figure_steps: int | None = ranged(None, ge=1, null=True)


@dataclass
class Labels:
    """What experiment and sweep files may add at the root: their row's labels, the sweep's name and report."""

    paper_row: str | None = None
    paper_column: str | None = None
    sweep_name: str | None = None
    report: Any = None


@dataclass
class TrainSchema(Labels):
    """``conf/train.yaml``."""

    DELEGATES: ClassVar[dict[str, str]] = MODEL
    task_name: str = "train"
    dataset_dir: str | None = None
    prepare_overrides: list[str] = listed()
    seed: int = 0
    ckpt_path: str | None = None
    overwrite: bool = False
    train: bool = True
    test: bool = True
    optimized_metric: str | None = None
    config_name: str | None = None
    tags: list[str] = listed()
    init_from: str | None = None
    init_strict: bool = False
    # the paper's 256-2048 point rows at the scale's sizes (conf/scale/<scale>.yaml; read by those experiment files)
    point_counts: dict[str, int] | None = None
    loss: LossSchema = node(LossSchema)
    scheduler: SchedulerSchema = node(SchedulerSchema)
    finetune: FinetuneSchema = node(FinetuneSchema)
    evaluation: TrainEvaluationSchema = node(TrainEvaluationSchema)
    data: DataSchema = node(DataSchema)
    model: Any = None
    callbacks: Any = None
    logger: Any = None
    trainer: TrainerSchema = node(TrainerSchema)
    optimizer: OptimizerSchema = node(OptimizerSchema)
    paths: PathsSchema = node(PathsSchema)
    extras: ExtrasSchema = node(ExtrasSchema)


@dataclass
class ComplexitySchema:
    batch_size: int = ranged(1, ge=1)
    warmup: int = ranged(5, ge=0)
    repeats: int = ranged(20, ge=1)


@dataclass
class EvalFiguresSchema:
    enabled: bool = True
    examples: int = ranged(4, ge=0)
    top_k: int = ranged(5, ge=1)


@dataclass
class EvalSchema(RouteFigureSchema, Labels):
    """``conf/eval.yaml``."""

    task_name: str = "eval"
    ckpt_path: str | None = required("a checkpoint written by geoloc-train: ckpt_path=<file.ckpt>")
    dataset_dir: str | None = None
    overwrite: bool = False
    evaluate: bool = True
    complexity: bool = False
    complexity_options: ComplexitySchema = node(ComplexitySchema)
    device: str = "auto"
    config_name: str | None = None
    optimized_metric: str | None = None
    progress: bool = True
    checkpoint_data: list[str] = one_of([], *CHECKPOINT_DATA, each=True)
    evaluation: EvalEvaluationSchema = node(EvalEvaluationSchema)
    figures: EvalFiguresSchema = node(EvalFiguresSchema)
    data: DataSchema = node(DataSchema)
    logger: Any = None
    paths: PathsSchema = node(PathsSchema)
    extras: ExtrasSchema = node(ExtrasSchema)


@dataclass
class PrepareMapsSchema:
    density: float = ranged(0.1, gt=0)
    tile_size_px: int = ranged(256, ge=8)
    tile_extent_m: float = ranged(152.0, gt=0)


@dataclass
class CropIndexSchema:
    enabled: bool = False
    half_size_m: float = ranged(114.0, gt=0)


@dataclass
class ContactSheetSchema:
    enabled: bool = True
    locations_per_area: int = ranged(4, ge=1)


@dataclass
class PrepareSchema(Labels):
    """``conf/prepare.yaml``."""

    DELEGATES: ClassVar[dict[str, str]] = {"world": "geoloc.config_schema.delegates:check_world",
                                           "views": "geoloc.config_schema.delegates:check_views"}
    task_name: str = "prepare"
    dataset_dir: str | None = None
    seed: int = 0
    overwrite: bool = False
    workers: int | None = ranged(None, ge=1, null=True)
    maps: PrepareMapsSchema = node(PrepareMapsSchema)
    crop_index: CropIndexSchema = node(CropIndexSchema)
    contact_sheet: ContactSheetSchema = node(ContactSheetSchema)
    world: Any = None
    views: Any = None
    paths: PathsSchema = node(PathsSchema)


@dataclass
class RoutesSchema(RouteFigureSchema, Labels):
    """``conf/routes.yaml``."""

    task_name: str = "routes"
    embeddings: str | None = required("an embedding file: embeddings=<file.npz>")
    culling: Any = culling(50)
    min_candidates: int = ranged(100, ge=1)
    overlap: int = ranged(5, ge=1)
    method: str = one_of("paper", "paper", "hmm")
    hmm: HmmSchema = node(HmmSchema)
    calibrate: bool = False
    pca_dim: int | None = ranged(None, ge=1, null=True)
    routes: str | None = None
    retrieval: RetrievalSummarySchema = node(RetrievalSummarySchema)
    search: SearchSchema = node(SearchSchema)
    figures: Any = True
    progress: bool = True
    paths: PathsSchema = node(PathsSchema)


@dataclass
class LocalizeSchema(Labels):
    """``conf/localize.yaml``."""

    task_name: str = "localize"
    ckpt_path: str | None = required("a checkpoint written by geoloc-train: ckpt_path=<file.ckpt>")
    dataset_dir: str | None = None
    queries: Any = None
    area: str | None = None
    top_k: int = ranged(5, ge=1)
    sequence: bool = False
    route_dim: int | None = ranged(16, ge=1, null=True)
    culling: Any = culling(50)
    min_candidates: int = ranged(100, ge=1)
    overlap: int = ranged(5, ge=1)
    hmm_temperature: float = ranged(0.11, gt=0)
    hmm_culling: float | None = ranged(50.0, gt=0, le=100, null=True)
    hmm_sinkhorn: int = ranged(1, ge=0)
    overwrite: bool = False
    device: str = "auto"
    progress: bool = True
    figures: Any = True
    checkpoint_data: list[str] = one_of([], *CHECKPOINT_DATA, each=True)
    evaluation: LocalizeEvaluationSchema = node(LocalizeEvaluationSchema)
    data: DataSchema = node(DataSchema)
    paths: PathsSchema = node(PathsSchema)
    extras: ExtrasSchema = node(ExtrasSchema)


@dataclass
class SummarySchema:
    """``conf/summary.yaml``."""

    DELEGATES: ClassVar[dict[str, str]] = MODEL
    task_name: str = "summary"
    format: str = one_of("table", "table", "json")
    device: str = "meta"
    model: Any = None
    paths: PathsSchema = node(PathsSchema)


@dataclass
class ExportSchema:
    """``conf/export.yaml``."""

    task_name: str = "export"
    ckpt_path: str | None = required("a checkpoint written by geoloc-train: ckpt_path=<file.ckpt>")
    format: str = one_of("torchscript", "torchscript", "onnx")
    dataset_dir: str | None = None
    samples: int = ranged(4, ge=1)
    tolerance: float = ranged(1e-4, gt=0)
    opset: int = ranged(17, ge=7)
    checkpoint_data: list[str] = one_of([], *CHECKPOINT_DATA, each=True)
    data: DataSchema = node(DataSchema)
    paths: PathsSchema = node(PathsSchema)
    extras: ExtrasSchema = node(ExtrasSchema)


@dataclass
class DemoGoalSchema:
    top1_margin: float = 5.0
    route_step: int = ranged(10, ge=1)
    route_accuracy: float = ranged(90.0, ge=0, le=100)


@dataclass
class DemoSchema:
    """``conf/demo.yaml``."""

    task_name: str = "demo"
    seed: int = 0
    dataset_dir: str | None = None
    prepare_overrides: list[str] = listed()
    models: dict[str, str] = node(dict)
    train_overrides: list[str] = listed()
    training_time_limit: str | None = None
    precision: Any = one_of("auto", "auto", *PRECISIONS, 64, 32, 16)
    parallel: Any = one_of("auto", "auto", True, False)
    overwrite: bool = False
    goal: DemoGoalSchema = node(DemoGoalSchema)
    paths: PathsSchema = node(PathsSchema)


@dataclass
class ReportSchema:
    """``conf/report.yaml``."""

    task_name: str = "report"
    sweep_dir: str | None = None
    report_dir: str | None = None
    print: bool = True
    all_dir: str | None = None
    results_dir: str | None = None
    paths: PathsSchema = node(PathsSchema)


ROOTS: dict[str, type] = {"train": TrainSchema, "eval": EvalSchema, "prepare": PrepareSchema, "routes": RoutesSchema,
                          "localize": LocalizeSchema, "summary": SummarySchema, "export": ExportSchema,
                          "demo": DemoSchema, "report": ReportSchema}
