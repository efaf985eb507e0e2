"""Forward + backward time of geoloc's DGCNN point encoder (training mode) at the demo's and the paper's sizes.

    .venv/bin/python benchmarks/dgcnn_step.py [--threads 1] [--repeats 3]

Sizes: the demo's (batch 64 = 32 locations x 2 views, 128 points, k = 4, bf16 autocast), the paper's
(batch 8 of 1024 points, k = 20, float32) and one paper-size cloud. Random points; the DGCNN's own
``embedding_channels=1024``. To compare with an earlier commit, run this script from a ``git archive``
of that commit (``PYTHONPATH=<that tree>``).
"""

from __future__ import annotations

import argparse
import platform
import time
from datetime import date

import torch

from geoloc.models.point_encoders.dgcnn import DGCNN

SIZES = ((64, 128, 4, True), (8, 1024, 20, False), (1, 1024, 20, False))


def time_step(batch: int, points: int, k: int, bf16: bool, repeats: int) -> float:
    """Milliseconds of one forward + backward, the best of ``repeats`` after one warm-up."""
    torch.manual_seed(0)
    encoder = DGCNN(k=k, embedding_channels=1024).train()
    x = torch.randn(batch, points, 3)

    def step() -> None:
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            out = encoder(x)
        out.float().sum().backward()

    step()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        step()
        best = min(best, time.perf_counter() - t0)
    return best * 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"{date.today()}; {platform.node()} {platform.machine()}, torch {torch.__version__}, "
          f"{args.threads} thread(s)")
    for batch, points, k, bf16 in SIZES:
        ms = time_step(batch, points, k, bf16, args.repeats)
        kind = "bf16" if bf16 else "float32"
        print(f"batch {batch}, {points} points, k = {k}, {kind}: {ms:.0f} ms forward + backward")


if __name__ == "__main__":
    main()
