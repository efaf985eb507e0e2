"""``geoloc-export``: a checkpoint's panorama encoder and map encoder as two files a service can run without geoloc.

    geoloc-export ckpt_path=<file.ckpt> format=torchscript|onnx [dataset_dir=<folder>]

Writes into the run folder ``panorama_encoder.<pt|onnx>`` (panorama (B, 3, Hp, Wp) -> (B, D)),
``map_encoder.<pt|onnx>`` (tile (B, 3, S, S) [, points (B, N, 3), labels (B, N, 24), xyz (B, N, 3)] -> (B, D))
and ``encoders.json`` (input names and sizes, the image normalisation, the embedding size, the model and
the checkpoint's SHA-256). Both outputs are the model's L2-normalised embeddings, so a query is localised
by the largest dot product with the map embeddings.

The exporters are PyTorch's: ``torchscript`` traces the encoders (``torch.jit.trace``) and freezes them
(``torch.jit.freeze``: eval-mode weights folded in, unused branches dropped); ``onnx`` uses
``torch.onnx.export``'s TorchScript-based exporter with a dynamic batch axis (and a dynamic point count),
because the torch.export-based one specialises the point branch's batch size. The encoders are traced on
the first ``samples`` evaluation samples of the dataset (the checkpoint's own when ``dataset_dir`` is not
given and it still exists; inputs of the right shapes otherwise), then every exported file is run on them
(and on one sample, another batch size) and must give the model's embeddings within ``tolerance``.
"""

from __future__ import annotations

import json
import logging
import platform
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, open_dict
from torch import nn

import geoloc
from geoloc.apps import eval as eval_app
from geoloc.apps.runtime import app_main, task_wrapper
from geoloc.errors import InputError
from geoloc.files import atomic_write_text
from geoloc.world.categories import NUM_ONEHOT
from geoloc.world.frames import PUBLISHED_TILE

log = logging.getLogger("geoloc.export")

FORMATS = {"torchscript": ".pt", "onnx": ".onnx"}
MAP_INPUTS = ("tile", "points", "labels", "xyz")
POINT_INPUTS = ("points", "labels", "xyz")
DEFAULT_NUM_POINTS = 1024
MANIFEST = "encoders.json"


class PanoramaEncoder(nn.Module):
    """panorama (B, 3, Hp, Wp), ImageNet-normalised -> (B, D), L2-normalised: ``model.embed_panorama``."""

    def __init__(self, model: nn.Module) -> None:
        super().__init__()
        self.model = model

    def forward(self, panorama: torch.Tensor) -> torch.Tensor:
        return self.model.embed_panorama(panorama)


class MapEncoder(nn.Module):
    """tile (B, 3, S, S) [, points (B, N, 3), labels (B, N, 24), xyz (B, N, 3)] -> (B, D): ``model.embed_map``."""

    def __init__(self, model: nn.Module) -> None:
        super().__init__()
        self.model = model

    def forward(self, tile: torch.Tensor, points: torch.Tensor | None = None, labels: torch.Tensor | None = None,
                xyz: torch.Tensor | None = None) -> torch.Tensor:
        return self.model.embed_map(tile, points, labels, xyz)


def map_input_names(model: nn.Module) -> tuple[str, ...]:
    return MAP_INPUTS if getattr(model, "uses_points", False) else ("tile",)


# -- example inputs -----------------------------------------------------------------------------------
def _dataset_root(cfg: DictConfig, loaded: Any) -> Path | None:
    if cfg.get("dataset_dir"):
        return Path(str(cfg.dataset_dir)).expanduser()
    saved = loaded.data_hparams.get("root")
    return Path(str(saved)) if saved and Path(str(saved)).is_dir() else None


def dataset_inputs(cfg: DictConfig, loaded: Any, samples: int) -> tuple[dict[str, torch.Tensor], str]:
    """The first ``samples`` evaluation samples of the dataset's first test area (or the checkpoint's shapes)."""
    root = _dataset_root(cfg, loaded)
    if root is None:
        return random_inputs(loaded, samples), "random inputs of the checkpoint's sizes (no dataset_dir)"
    with open_dict(cfg):
        cfg.dataset_dir = str(root)
    eval_app.apply_checkpoint_data(cfg, loaded)
    datamodule = eval_app.build_datamodule(cfg, model_extent=getattr(loaded.module.model, "tile_extent_m", None))
    area = datamodule.test_areas[0]
    inputs = eval_app.example_inputs(datamodule.dataset(area, False), samples)
    return inputs, f"the first {len(inputs['panorama'])} samples of area {area} of {datamodule.root}"


def random_inputs(loaded: Any, samples: int, seed: int = 0) -> dict[str, torch.Tensor]:
    """Inputs of the model's sizes: normal images, points uniform in [-1, 1], one-hot labels, xyz in metres."""
    model = loaded.module.model
    g = torch.Generator().manual_seed(seed)
    (h, w), s = model.panorama_size, model.tile_size
    inputs = {"panorama": torch.randn(samples, 3, h, w, generator=g),
              "tile": torch.randn(samples, 3, s, s, generator=g)}
    if getattr(model, "uses_points", False):
        n = int((loaded.data_hparams.get("sampling") or {}).get("num_points") or DEFAULT_NUM_POINTS)
        points = torch.rand(samples, n, 3, generator=g) * 2 - 1
        classes = torch.randint(0, NUM_ONEHOT, (samples, n), generator=g)
        extent = getattr(model, "tile_extent_m", None) or PUBLISHED_TILE.extent_m
        inputs.update(points=points, labels=nn.functional.one_hot(classes, NUM_ONEHOT).float(),
                      xyz=points * (float(extent) / 2))
    return inputs


# -- exporters ----------------------------------------------------------------------------------------
def export_torchscript(encoder: nn.Module, args: tuple[torch.Tensor, ...], names: tuple[str, ...], path: Path,
                       opset: int) -> None:
    with warnings.catch_warnings(), torch.no_grad():
        # torch.jit is deprecated in favour of torch.export, whose map encoder cannot keep a dynamic batch here
        warnings.filterwarnings("ignore", category=FutureWarning, module="torch.jit")
        warnings.filterwarnings("ignore", category=torch.jit.TracerWarning)  # the input-size checks become constants
        frozen = torch.jit.freeze(torch.jit.trace(encoder.eval(), args))
        torch.jit.save(frozen, str(path))


def export_onnx(encoder: nn.Module, args: tuple[torch.Tensor, ...], names: tuple[str, ...], path: Path,
                opset: int) -> None:
    axes = {name: ({0: "batch", 1: "points"} if name in POINT_INPUTS else {0: "batch"}) for name in names}
    with warnings.catch_warnings(), torch.no_grad():
        warnings.filterwarnings("ignore", category=DeprecationWarning, module="torch.onnx")
        warnings.filterwarnings("ignore", category=torch.jit.TracerWarning)
        torch.onnx.export(encoder.eval(), args, str(path), dynamo=False, input_names=list(names),
                          output_names=["embedding"], dynamic_axes={**axes, "embedding": {0: "batch"}},
                          opset_version=int(opset))


EXPORTERS: dict[str, Callable[..., None]] = {"torchscript": export_torchscript, "onnx": export_onnx}


def run_exported(fmt: str, path: Path, inputs: Mapping[str, torch.Tensor]) -> tuple[torch.Tensor, list[str]]:
    """The exported file's output on ``inputs`` (by name) and the input names the file takes."""
    if fmt == "torchscript":
        module = torch.jit.load(str(path))
        with torch.no_grad():
            return module(*inputs.values()), list(inputs)
    import onnxruntime

    session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    names = [i.name for i in session.get_inputs()]  # an input the graph does not use is left out of the file
    out = session.run(None, {name: inputs[name].numpy() for name in names})[0]
    return torch.from_numpy(out), names


def input_spec(name: str, tensor: torch.Tensor) -> dict[str, Any]:
    dims: list[Any] = ["batch", *tensor.shape[1:]]
    if name in POINT_INPUTS:
        dims[1] = "points"
    return {"name": name, "shape": dims, "dtype": str(tensor.dtype).removeprefix("torch.")}


def export_encoders(loaded: Any, inputs: Mapping[str, torch.Tensor], out_dir: Path, fmt: str, opset: int = 17,
                    tolerance: float = 1e-4, inputs_source: str = "") -> dict[str, Any]:
    """Write both encoders and ``encoders.json`` into ``out_dir``; returns the manifest."""
    from geoloc.data.augmentation import IMAGENET_MEAN, IMAGENET_STD

    if fmt not in FORMATS:
        raise InputError(f"format={fmt!r}: give one of {', '.join(FORMATS)}")
    if fmt == "onnx":
        try:
            import onnxruntime  # noqa: F401
        except ImportError:
            raise InputError("format=onnx checks the exported files with ONNX Runtime: pip install "
                             "'geoloc[export]'") from None
    model = loaded.module.model.eval()
    out_dir.mkdir(parents=True, exist_ok=True)
    encoders = {"panorama": (PanoramaEncoder(model), ("panorama",)), "map": (MapEncoder(model), map_input_names(model))}
    files, specs, differences = {}, {}, {}
    for branch, (encoder, names) in encoders.items():
        batch = {name: inputs[name] for name in names}
        path = out_dir / f"{branch}_encoder{FORMATS[fmt]}"
        log.info("exporting the %s encoder to %s", branch, path)
        EXPORTERS[fmt](encoder, tuple(batch.values()), names, path, opset)
        with torch.no_grad():
            expected = encoder(*batch.values())
        worst = 0.0
        for trial in (batch, {k: v[:1] for k, v in batch.items()}):  # the traced batch size and another
            got, taken = run_exported(fmt, path, trial)
            worst = max(worst, float((got - expected[: len(got)]).abs().max()))
        if worst > tolerance:
            raise InputError(f"{path}: the exported {branch} encoder differs from the model by {worst:.2e} "
                             f"(tolerance={tolerance:g}); it is not written for use")
        files[branch] = path.name
        specs[branch] = [input_spec(name, batch[name]) for name in taken]
        differences[branch] = worst
    manifest = {
        "format": fmt, "files": files, "inputs": specs,
        "output": {"name": "embedding", "shape": ["batch", model.embedding_dim], "l2_normalised": True},
        "embedding_dim": int(model.embedding_dim),
        "panorama_size": list(model.panorama_size), "tile_size": int(model.tile_size),
        "normalisation": {"images": "RGB scaled to [0, 1], then (x - mean) / std per channel",
                          "mean": list(IMAGENET_MEAN), "std": list(IMAGENET_STD)},
        "model": loaded.model_name, "checkpoint": str(loaded.path), "checkpoint_sha256": loaded.sha256,
        "verification": {"inputs": inputs_source, "max_abs_difference": differences, "tolerance": tolerance},
        "versions": {"geoloc": geoloc.__version__, "torch": torch.__version__, "python": platform.python_version()},
    }
    if fmt == "onnx":
        manifest["opset"] = int(opset)
    if getattr(model, "uses_points", False):
        manifest["points"] = {
            "num_points": int(inputs["points"].shape[1]),
            "points": "the point-cloud crop around the location, heading-up, sampled, centred and scaled into [-1, 1]",
            "labels": f"{NUM_ONEHOT}-D one-hot semantic category of each point (geoloc.world.categories)",
            "xyz": "the same points in metres, heading frame (x right, y up, z behind), relative to the location",
            "tile_extent_m": getattr(model, "tile_extent_m", None),
        }
    atomic_write_text(out_dir / MANIFEST, json.dumps(manifest, indent=2) + "\n")
    return manifest


@task_wrapper("geoloc-export")
def export(cfg: DictConfig) -> dict[str, Any]:
    """Export ``cfg.ckpt_path``'s encoders as ``cfg.format`` into the run folder; returns encoders.json's content."""
    fmt = str(cfg.get("format"))
    if fmt not in FORMATS:
        raise InputError(f"format={fmt!r}: give one of {', '.join(FORMATS)}")
    samples = int(cfg.get("samples") or 4)
    if samples < 2:
        raise InputError(f"samples={samples}: at least 2 (the encoders are checked on two batch sizes)")
    loaded = eval_app.load_model(cfg.get("ckpt_path"))
    inputs, source = dataset_inputs(cfg, loaded, samples)
    out_dir = Path(str(cfg.paths.output_dir))
    manifest = export_encoders(loaded, inputs, out_dir, fmt, opset=int(cfg.get("opset") or 17),
                               tolerance=float(cfg.get("tolerance")), inputs_source=source)
    log.info("encoders of %s written to %s (%s; largest difference from the model %.1e)", loaded.path, out_dir,
             ", ".join(manifest["files"].values()), max(manifest["verification"]["max_abs_difference"].values()))
    return manifest


@app_main("export", "geoloc-export")
def main(cfg: DictConfig) -> None:
    export(cfg)


if __name__ == "__main__":
    main()
