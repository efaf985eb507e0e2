"""Schema of the ``data`` group (``conf/data/*.yaml`` with its sampling, augmentation and categories).

The keys are those of ``geoloc.data.config.DataConfig``, which checks what the values mean when the data
module is built (a test keeps the two key sets equal); this schema types them and bounds the numbers at
composition, before a dataset is prepared.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from geoloc.config_schema.fields import listed, node, one_of, ranged

MODALITIES = ("panorama", "tile", "points")


@dataclass
class SamplingSchema:
    """``conf/data/sampling/*.yaml``: how a crop's points are drawn."""

    method: str = one_of("farthest", "farthest", "random")
    num_points: int = ranged(1024, ge=1)
    quick: bool = True


@dataclass
class PanoramaAugmentationSchema:
    yaw_shift_deg: float = ranged(0.0, ge=0, le=180)
    color_jitter: dict[str, float] | None = None
    erasing: dict[str, Any] | None = None
    noise_std: float = ranged(0.0, ge=0)


@dataclass
class TileAugmentationSchema:
    erasing: dict[str, Any] | None = None
    noise_std: float = ranged(0.0, ge=0)


@dataclass
class PointsAugmentationSchema:
    shuffle: bool = False
    jitter_sigma_m: float = ranged(0.0, ge=0)
    jitter_clip_m: float | None = ranged(None, gt=0, null=True)
    remove_fraction: list[float] | None = ranged(None, ge=0, lt=1, each=True, null=True)
    shared_sample: bool = False


@dataclass
class AugmentationSchema:
    """``conf/data/augmentation/*.yaml``: training augmentation of each modality."""

    panorama: PanoramaAugmentationSchema = node(PanoramaAugmentationSchema)
    tile: TileAugmentationSchema = node(TileAugmentationSchema)
    points: PointsAugmentationSchema = node(PointsAugmentationSchema)


@dataclass
class CategoriesSchema:
    """``conf/data/categories/*.yaml``: the semantic categories kept in the crops (ids or names; null: all)."""

    keep: list[Any] | None = None


@dataclass
class ViewsPerSampleSchema:
    train: int = ranged(2, ge=1)
    eval: int = ranged(1, ge=1)


@dataclass
class DataSchema:
    """``conf/data/generated.yaml`` / ``published.yaml``."""

    root: str | None = None
    train_areas: Any = None
    val_areas: Any = None
    test_areas: Any = None
    modalities: list[str] = one_of(list(MODALITIES), *MODALITIES, each=True)
    views: ViewsPerSampleSchema = node(ViewsPerSampleSchema)
    batch_size: int = ranged(32, ge=1)
    eval_batch_size: int | None = ranged(None, ge=1, null=True)
    num_workers: int = ranged(8, ge=0)
    pin_memory: bool | None = None
    persistent_workers: bool = True
    drop_last: bool = True
    panorama_size: list[int] = listed(224, 448, ge=1)
    tile_size: int = ranged(224, ge=1)
    tile_extent_m: float | None = ranged(None, gt=0, null=True)
    sampling: SamplingSchema = node(SamplingSchema)
    augmentation: AugmentationSchema = node(AugmentationSchema)
    categories: CategoriesSchema = node(CategoriesSchema)
    crop_files: str = one_of("auto", "auto", "never", "require")
    cell_m: float = ranged(16.0, gt=0)
    cache_dir: str | None = None
    release: str = "2019"
    verify_nodes: bool = True
    seed: int = 0
    point_heights: Any = one_of(True, True, "flat")
