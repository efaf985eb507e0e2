"""geoloc-summary: parameters per branch (panorama, tile, point encoder, fusion) and model size.

    geoloc-summary model=pixel_to_point model/point_encoder=dgcnn model.semantic_labels=true format=json
"""

from __future__ import annotations

import json

import torch
from omegaconf import DictConfig, OmegaConf, open_dict
from rich.console import Console
from rich.table import Table

import geoloc.apps.runtime  # noqa: F401  (registers the resolvers; must come first)
from geoloc.apps.runtime import app_main, task_wrapper
from geoloc.errors import InputError
from geoloc.models import build_model
from geoloc.models.parameters import BRANCHES, summarize

FORMATS = ("table", "json")


def model_summary(cfg: DictConfig) -> dict[str, int | float]:
    """Build ``cfg.model`` on ``cfg.device`` (default meta: no weights) and count it."""
    model_cfg = cfg.model
    device = OmegaConf.select(cfg, "device", default="meta") or "meta"
    if device == "meta":  # weights are not needed to count them: skip loading any
        model_cfg = OmegaConf.create(OmegaConf.to_container(model_cfg, resolve=True))
        with open_dict(model_cfg):
            for branch in ("panorama_backbone", "tile_backbone"):
                if branch in model_cfg:
                    model_cfg[branch].pretrained = None
    with torch.device(device):
        model = build_model(model_cfg)
    return summarize(model)


def render_table(cfg: DictConfig, summary: dict[str, int | float]) -> Table:
    choices = f"model={cfg.model.get('name', '?')}"
    encoder = OmegaConf.select(cfg, "model.point_encoder._target_", default=None)
    if encoder:
        choices += f"  model/point_encoder={encoder.rsplit('.', 2)[-2]}"
    table = Table(title=f"geoloc-summary  {choices}")
    table.add_column("branch")
    table.add_column("parameters", justify="right")
    for branch in BRANCHES:
        table.add_row(branch, f"{summary[branch]:,}")
    table.add_row("total", f"{summary['total']:,}", style="bold")
    table.add_row("size (MiB)", f"{summary['size_mb']:.2f}")
    return table


@task_wrapper("geoloc-summary")
def summary_task(cfg: DictConfig) -> dict[str, int | float]:
    fmt = str(cfg.get("format", "table"))
    if fmt not in FORMATS:
        raise InputError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    result = model_summary(cfg)
    if fmt == "json":
        print(json.dumps(result))
    else:
        Console().print(render_table(cfg, result))
    return result


@app_main("summary", "geoloc-summary")
def main(cfg: DictConfig) -> None:
    summary_task(cfg)


if __name__ == "__main__":
    main()
