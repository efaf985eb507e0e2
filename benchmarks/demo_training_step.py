"""Where a training step of the demo's models spends its time: each branch, the loss, backward, the optimiser.

    .venv/bin/python benchmarks/demo_training_step.py [--experiment demo/pixel_to_point] [--threads 1]
        [--precision bf16-mixed] [--steps 4] [--profile] [--data-dir DIR [--samples 48]] [overrides ...]

Builds the experiment's ``GeolocLightningModule`` (``conf/train.yaml`` with ``experiment=<name>`` and any
Hydra overrides after the options) and times its training computation on random in-memory batches of the
config's shapes (two views per sample, as in training): the panorama branch's forward, the map branch's
forward (tile, points and fusion), the three InfoNCE terms, one backward pass and one optimiser step, under
the precision's autocast. Wall and CPU time per step are printed (CPU time is the steadier figure on a
shared machine); ``--profile`` adds torch.profiler's table of the operators of one step.

``--data-dir`` adds the data side of the same step on a prepared dataset: the CPU time of one training sample
of the experiment's data config (``GeolocDataModule``'s training dataset, keyed by (epoch, index) as the
loader reads it, one torch thread, in this process) for the modalities alone and together, with the
augmentations off, and with one view instead of two; the difference of two rows is what that part costs,
and a batch's data CPU time is the per-sample time x the batch size. ``benchmarks/training_throughput.py``
times the whole Lightning loop with its workers.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from contextlib import nullcontext
from datetime import date

import torch
from omegaconf import OmegaConf

from geoloc.naming import CONF_DIR
from geoloc.training.module import GeolocLightningModule
from geoloc.training.optimizers import build_optimizer
from geoloc.training.precision import choose_precision


def compose(experiment: str, extra: list[str]):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return hydra_compose("train", overrides=[f"experiment={experiment}", f"paths.root_dir={os.getcwd()}", *extra])


def random_batch(cfg, uses_points: bool) -> dict[str, torch.Tensor]:
    """A training batch of the config's shapes: (B, 2, ...) per modality."""
    g = torch.Generator().manual_seed(0)
    b = int(cfg.data.batch_size)
    h, w = cfg.model.panorama_size
    s = int(cfg.model.tile_size)
    batch = {"panorama": torch.randn(b, 2, 3, h, w, generator=g), "tile": torch.randn(b, 2, 3, s, s, generator=g)}
    if uses_points:
        n = int(cfg.data.sampling.num_points)
        xyz = torch.rand(b, 2, n, 3, generator=g) * 150 - 75
        batch.update(xyz=xyz, points=xyz / 76, labels=torch.nn.functional.one_hot(
            torch.randint(0, 24, (b, 2, n), generator=g), 24).float())
    return batch


DATA_VARIANTS = (
    # name, extra overrides of the data config, modalities (None: the model's)
    ("the model's sample (2 views, the paper's augmentations)", [], None),
    ("panorama only", [], ["panorama"]),
    ("tile only", [], ["tile"]),
    ("points only", [], ["points"]),
    ("1 view instead of 2", ["data.views.train=1"], None),
    ("augmentations off", ["data/augmentation=none"], None),
)


def data_breakdown(experiment: str, overrides: list[str], data_dir: str, uses_points: bool, samples: int) -> None:
    """CPU ms per training sample of each DATA_VARIANTS row (module docstring)."""
    from geoloc.data.datamodule import GeolocDataModule

    torch.set_num_threads(1)  # as in a DataLoader worker
    print(f"data: {data_dir}, {samples} training samples per row, CPU ms per sample (wall in brackets)")
    for name, extra, modalities in DATA_VARIANTS:
        if modalities and "points" in modalities and not uses_points:
            continue
        cfg = compose(experiment, [*overrides, *extra])
        wanted = modalities or (["panorama", "tile", "points"] if uses_points else ["panorama", "tile"])
        data = {**OmegaConf.to_container(cfg.data, resolve=True), "root": data_dir, "modalities": wanted,
                "num_workers": 0}
        datamodule = GeolocDataModule(data)
        datamodule.setup("fit")
        dataset = datamodule.train_dataloader().dataset
        n = min(samples, len(dataset))
        _ = dataset[(0, 0)]  # caches (labels, grid) and the first decode out of the timing
        wall, cpu = time.perf_counter(), time.process_time()
        for i in range(n):
            _ = dataset[(0, i)]
        wall, cpu = (time.perf_counter() - wall) / n * 1000, (time.process_time() - cpu) / n * 1000
        print(f"  {name}: {cpu:.1f} ms ({wall:.1f} ms); x batch {int(cfg.data.batch_size)}: "
              f"{cpu * int(cfg.data.batch_size):.0f} ms CPU")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--experiment", default="demo/pixel_to_point")
    parser.add_argument("--threads", type=int, default=None, help="torch intra-op threads (default: torch's)")
    parser.add_argument("--precision", default=None, help="bf16-mixed or 32-true (default: the config's)")
    parser.add_argument("--steps", type=int, default=4, help="timed steps (after one untimed)")
    parser.add_argument("--profile", action="store_true", help="print torch.profiler's operator table of one step")
    parser.add_argument("--data-dir", default=None, help="also time the data side of a step on this prepared dataset")
    parser.add_argument("--samples", type=int, default=48, help="training samples per data row (with --data-dir)")
    args, overrides = parser.parse_known_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    cfg = compose(args.experiment, overrides)
    precision = choose_precision(args.precision or str(cfg.trainer.precision))
    plain = {k: OmegaConf.to_container(cfg[k], resolve=True) for k in ("model", "optimizer", "loss")}
    torch.manual_seed(0)
    module = GeolocLightningModule(model=plain["model"], optimizer=plain["optimizer"], loss=plain["loss"]).train()
    model = module.model
    optimizer = build_optimizer(plain["optimizer"], module.parameters())
    batch = random_batch(cfg, model.uses_points)
    b = int(cfg.data.batch_size)
    autocast = (lambda: torch.autocast("cpu", dtype=torch.bfloat16)) if precision.startswith("bf16") else nullcontext
    parts: dict[str, float] = {}
    cpu_parts: dict[str, float] = {}

    def lap(name: str, since: tuple[float, float]) -> tuple[float, float]:
        now = time.perf_counter(), time.process_time()
        parts[name] = parts.get(name, 0.0) + now[0] - since[0]
        cpu_parts[name] = cpu_parts.get(name, 0.0) + now[1] - since[1]
        return now

    def step() -> None:
        t = time.perf_counter(), time.process_time()
        with autocast():
            q = model.embed_panorama(batch["panorama"].flatten(0, 1))
            t = lap("panorama forward", t)
            r = model.embed_map(**module._map_inputs(batch, slice(None)))
            t = lap("map forward", t)
            loss = module.criterion(q.view(b, 2, -1), r.view(b, 2, -1))["loss"]
            t = lap("loss", t)
        optimizer.zero_grad()
        loss.backward()
        t = lap("backward", t)
        optimizer.step()
        lap("optimizer", t)

    step()  # oneDNN builds its kernels for these shapes on the first call
    parts.clear()
    cpu_parts.clear()
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in range(args.steps):
        step()
    wall, cpu = (time.perf_counter() - wall) / args.steps, (time.process_time() - cpu) / args.steps
    try:
        load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:
        load = "unknown"
    print(f"date: {date.today()}  machine: {platform.node()} ({os.cpu_count()} CPUs), torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads, load average {load}")
    print(f"config: experiment={args.experiment} {' '.join(overrides)} precision={precision}")
    print(f"model: {sum(p.numel() for p in model.parameters()):,} parameters {model.branch_parameters()}; "
          f"batch {b} x 2 views, panorama {list(cfg.model.panorama_size)}, tile {cfg.model.tile_size}"
          + (f", {cfg.data.sampling.num_points} points" if model.uses_points else ""))
    print("per step (wall): " + ", ".join(f"{name} {seconds / args.steps * 1000:.0f} ms" for name, seconds in
                                          parts.items()))
    print("per step (CPU): " + ", ".join(f"{name} {seconds / args.steps * 1000:.0f} ms" for name, seconds in
                                         cpu_parts.items()))
    print(f"step: {wall * 1000:.0f} ms wall, {cpu * 1000:.0f} ms CPU; {b / wall:.1f} samples/s")
    if args.data_dir:
        data_breakdown(args.experiment, overrides, args.data_dir, model.uses_points, args.samples)
    if args.profile:
        from torch.profiler import ProfilerActivity, profile

        with profile(activities=[ProfilerActivity.CPU]) as prof:
            step()
        print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=20))


if __name__ == "__main__":
    main()
