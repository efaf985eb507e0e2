"""Retrieval speed: 1,000 queries in a 1,000,000 x 128 map, geoloc's exact ranks vs a plain FAISS flat search.

    .venv/bin/python benchmarks/retrieval_search.py [--maps 1000000] [--queries 1000] [--dim 128] [--k-percent 1]
        [--ivfpq-maps 200000]

Both sides build a ``faiss.IndexFlatL2`` over the same float32 maps and search the same queries
for k = ceil(N / 100) neighbours (the top-1 % list); geoloc's ``truth_ranks`` adds the float64
recheck of near-ties that makes its ranks exact. The ratio of the two times is the overhead (goal:
within 1.2x). Then IVF-PQ on ``--ivfpq-maps`` maps: recall@1 / @10 / @1 % against the exact ranks
for a few nprobe values, and the search time, to document its recall loss.
"""

from __future__ import annotations

import argparse
import platform
import time

import faiss
import numpy as np

from geoloc.evaluation.retrieval import top_percent_k, truth_ranks
from geoloc.evaluation.search import SearchConfig, build_index


def data(num_maps: int, num_queries: int, dim: int, noise: float, seed: int = 0):
    """Unit-norm maps, queries = a true map + noise (so recall is neither 0 nor 100 %)."""
    rng = np.random.default_rng(seed)
    maps = rng.standard_normal((num_maps, dim), dtype=np.float32)
    maps /= np.linalg.norm(maps, axis=1, keepdims=True)
    truth = rng.choice(num_maps, size=num_queries, replace=False)
    queries = maps[truth] + noise * rng.standard_normal((num_queries, dim), dtype=np.float32)
    return maps, queries, truth


def plain_faiss(maps: np.ndarray, queries: np.ndarray, k: int) -> tuple[float, float]:
    """(wall, CPU) seconds of building a flat index and searching it."""
    wall, cpu = time.perf_counter(), time.process_time()
    index = faiss.IndexFlatL2(maps.shape[1])
    index.add(maps)
    index.search(queries, k)
    return time.perf_counter() - wall, time.process_time() - cpu


def geoloc_ranks(maps, queries, truth, k: int, config: SearchConfig | None = None):
    """(ranks, wall, CPU seconds) of geoloc's exact ranks (index built inside)."""
    wall, cpu = time.perf_counter(), time.process_time()
    ranks = truth_ranks(maps, queries, k, truth=truth, config=config)
    return ranks, time.perf_counter() - wall, time.process_time() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", type=int, default=1_000_000)
    parser.add_argument("--queries", type=int, default=1000)
    parser.add_argument("--dim", type=int, default=128)
    parser.add_argument("--k-percent", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--ivfpq-maps", type=int, default=200_000)
    parser.add_argument("--noise", type=float, default=0.2, help="query noise per dimension (unit-norm maps)")
    args = parser.parse_args()
    print(
        f"machine: {platform.node()}, {platform.machine()}, faiss {faiss.__version__}, "
        f"{faiss.omp_get_max_threads()} threads"
    )
    maps, queries, truth = data(args.maps, args.queries, args.dim, args.noise)
    k = top_percent_k(args.maps, args.k_percent)
    plain, ours = [], []
    for _ in range(args.repeats):  # alternate, so that machine load hits both alike
        plain.append(plain_faiss(maps, queries, k))
        ranks, *seconds = geoloc_ranks(maps, queries, truth, k)
        ours.append(tuple(seconds))
    (pw, pc), (ow, oc) = min(plain), min(ours)
    print(
        f"flat: {args.queries} queries x {args.maps} maps x {args.dim}-D, k = {k} (best of {args.repeats}): "
        f"plain FAISS {pw:.2f} s wall / {pc:.2f} s CPU, geoloc truth_ranks {ow:.2f} s / {oc:.2f} s: "
        f"{ow / pw:.3f}x wall, {oc / pc:.3f}x CPU; recall@1 {ranks.recall(1):.1f} %, recall@1% {ranks.recall(k):.1f} %"
    )
    del maps
    maps, queries, truth = data(args.ivfpq_maps, args.queries, args.dim, args.noise, seed=1)
    k = top_percent_k(args.ivfpq_maps, args.k_percent)
    exact, seconds, _ = geoloc_ranks(maps, queries, truth, k)
    print(
        f"ivfpq reference, flat exact on {args.ivfpq_maps} maps: {seconds:.2f} s; recall@1 {exact.recall(1):.2f}, "
        f"@10 {exact.recall(10):.2f}, @1% {exact.recall(k):.2f}"
    )
    config = SearchConfig(kind="ivfpq", m=16, nbits=8)
    start = time.perf_counter()
    index = build_index(maps, config)
    print(f"ivfpq nlist {index.nlist}, m 16, nbits 8: built in {time.perf_counter() - start:.1f} s")
    for nprobe in (4, 16, 64, 256):
        index.nprobe = nprobe
        start = time.perf_counter()
        approx = truth_ranks(maps, queries, k, truth=truth, index=index)
        searched = time.perf_counter() - start
        print(
            f"ivfpq nprobe {nprobe}: search {searched:.2f} s; "
            f"recall@1 {approx.recall(1):.2f} ({approx.recall(1) - exact.recall(1):+.2f}), "
            f"@10 {approx.recall(10):.2f} ({approx.recall(10) - exact.recall(10):+.2f}), "
            f"@1% {approx.recall(k):.2f} ({approx.recall(k) - exact.recall(k):+.2f})"
        )


if __name__ == "__main__":
    main()
