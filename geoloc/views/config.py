"""The ``views`` config group as typed values, checked once with errors that name the key.

``conf/views/default.yaml`` documents every key; ``ViewsConfig.from_cfg`` accepts that node (an
OmegaConf DictConfig or a plain mapping) and fills what it leaves out with the same defaults.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from omegaconf import DictConfig, OmegaConf

from geoloc.errors import InputError


@dataclass(frozen=True)
class GapConfig:
    """The map/world gap (see ``geoloc.views.distractors``); all zero = the noise-free render."""

    heading_noise_deg: float = 3.0
    position_noise_m: float = 1.0
    lane_offset_m: float = 1.5
    parked_cars: float = 0.4
    pedestrians: float = 0.08
    street_trees: float = 0.5
    scaffolding: float = 0.04


@dataclass(frozen=True)
class AppearanceConfig:
    """How things look: materials, light, weather, camera artefacts."""

    sidewalk_width_m: float = 3.5
    crosswalk_rate: float = 0.7
    park_tree_spacing_m: float = 11.0
    forest_tree_spacing_m: float = 5.5
    treeline_height_m: float = 14.0
    hours: tuple[float, float] = (7.5, 18.0)
    days: tuple[float, float] = (80.0, 280.0)
    weather: Mapping[str, float] = field(default_factory=lambda: {"clear": 0.5, "hazy": 0.3, "overcast": 0.2})
    exposure_stops: float = 0.25
    blur_deg: tuple[float, float] = (0.1, 0.3)
    sensor_noise: float = 0.012


@dataclass(frozen=True)
class ViewsConfig:
    """Panorama size and camera, ranges, and the two sub-groups."""

    width: int = 448
    height: int = 224
    jpeg_quality: int = 90
    seed: int = 0
    camera_height_m: float = 2.5
    view_range_m: float = 200.0
    object_range_m: float = 100.0
    ground_range_m: float = 150.0
    ground_cell_m: float = 0.25
    ground_chunk_cells: int = 512
    gap: GapConfig = field(default_factory=GapConfig)
    appearance: AppearanceConfig = field(default_factory=AppearanceConfig)

    @staticmethod
    def from_cfg(cfg: DictConfig | Mapping[str, Any] | ViewsConfig | None, prefix: str = "views") -> ViewsConfig:
        if isinstance(cfg, ViewsConfig):
            return cfg
        if cfg is None:
            return ViewsConfig()
        data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
        gap = _build(GapConfig, data.pop("gap", None) or {}, f"{prefix}.gap")
        appearance = _build(AppearanceConfig, data.pop("appearance", None) or {}, f"{prefix}.appearance")
        out = _build(ViewsConfig, data, prefix, gap=gap, appearance=appearance)
        out.check(prefix)
        return out

    def check(self, prefix: str = "views") -> None:
        """Raise InputError naming the first key whose value cannot work."""
        if self.height < 8 or self.width != 2 * self.height:
            raise InputError(
                f"{prefix}.width/{prefix}.height: an equirectangular panorama is twice as wide as high, "
                f"got {self.width} x {self.height}"
            )
        if not 1 <= self.jpeg_quality <= 100:
            raise InputError(f"{prefix}.jpeg_quality must lie in 1..100, got {self.jpeg_quality}")
        for key in ("camera_height_m", "view_range_m", "object_range_m", "ground_range_m", "ground_cell_m"):
            if getattr(self, key) <= 0:
                raise InputError(f"{prefix}.{key} must be positive, got {getattr(self, key)}")
        if self.ground_chunk_cells < 8 or self.ground_chunk_cells & (self.ground_chunk_cells - 1):
            raise InputError(f"{prefix}.ground_chunk_cells must be a power of two >= 8, got {self.ground_chunk_cells}")
        for f in fields(GapConfig):
            value = getattr(self.gap, f.name)
            if value < 0 or (f.name not in ("heading_noise_deg", "position_noise_m", "lane_offset_m") and value > 1):
                raise InputError(f"{prefix}.gap.{f.name} out of range: {value}")
        a = self.appearance
        for key in ("hours", "days", "blur_deg"):
            lo, hi = getattr(a, key)
            if lo > hi or lo < 0:
                raise InputError(f"{prefix}.appearance.{key} must be an increasing pair >= 0, got {[lo, hi]}")
        unknown = set(a.weather) - {"clear", "hazy", "overcast"}
        if unknown or sum(a.weather.values()) <= 0 or min(a.weather.values()) < 0:
            raise InputError(
                f"{prefix}.appearance.weather: weights of clear/hazy/overcast, not all zero, got {dict(a.weather)}"
            )
        if not 0 <= a.crosswalk_rate <= 1:
            raise InputError(f"{prefix}.appearance.crosswalk_rate must lie in [0, 1], got {a.crosswalk_rate}")
        for key in ("park_tree_spacing_m", "forest_tree_spacing_m"):
            if getattr(a, key) <= 0:
                raise InputError(f"{prefix}.appearance.{key} must be positive, got {getattr(a, key)}")


def _build(cls: type, data: Mapping[str, Any], prefix: str, **extra: Any) -> Any:
    names = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise InputError(f"{prefix}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}")
    values = dict(extra)
    for key, value in data.items():
        default = getattr(cls(), key) if key not in extra else None
        try:
            if isinstance(default, tuple):
                value = tuple(float(v) for v in value)
                if len(value) != 2:
                    raise ValueError
            elif isinstance(default, bool):
                value = bool(value)
            elif isinstance(default, int):
                value = int(value)
            elif isinstance(default, float):
                value = float(value)
            elif isinstance(default, Mapping):
                value = {str(k): float(v) for k, v in dict(value).items()}
        except (TypeError, ValueError):
            raise InputError(f"{prefix}.{key}: cannot use {value!r} (expected like {default!r})") from None
        values[key] = value
    return cls(**values)
