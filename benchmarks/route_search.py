"""Route search speed: the published 500 routes x 40 steps, and a synthetic 100,000-node street graph.

    .venv/bin/python benchmarks/route_search.py [--published ../shared/reference/published-routes] [--model dgcnn2to3]
        [--repeats 5] [--grid 82] [--block 8] [--skip-synthetic] [--no-culling] [--hmm]

Part 1 searches the authors' 500 Union Square routes (5,000 nodes) with 50 % culling and asserts
that every route and step equals their published ``ranking_culling50`` (and, with --no-culling,
times the unculled search against ``ranking_culling100``). Part 2 builds a one-way street grid
(``grid`` x ``grid`` intersections, ``block`` nodes per block edge: about 100,000 nodes), 16-D
map embeddings with noisy queries, 500 random walks of 40 steps, and times the 50 % search; a few
routes are checked against the literal published loop. With --hmm, part 1 is instead the HMM search
against the paper's on the three published files (the table of docs/performance.md). Prints wall-clock
and CPU seconds.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

from geoloc.evaluation.embeddings import read_embeddings
from geoloc.evaluation.route_localization import route_localization

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # the literal published loop is a test oracle: tests/evaluation/route_reference.py
from tests.evaluation.route_reference import reference_route_localization  # noqa: E402


def timed(fn, repeats: int):
    """(result, best wall seconds, CPU seconds of that run)."""
    best = (np.inf, np.inf)
    result = None
    for _ in range(repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        result = fn()
        best = min(best, (time.perf_counter() - wall, time.process_time() - cpu))
    return result, *best


def street_grid(grid: int, block: int) -> tuple[np.ndarray, np.ndarray]:
    """One-way street grid: streets alternate east/west, avenues north/south; ``block`` - 1 nodes between crossings.

    Returns CSR (neighbor_ptr, neighbor_idx). A crossing links on along both of its streets, a mid-block
    node only along its own: out-degree 2 at crossings and 1 elsewhere, like the published graph.
    """
    ids = {}

    def node(key):
        return ids.setdefault(key, len(ids))

    edges = []
    for row in range(grid):  # streets along x
        east = row % 2 == 0
        for col in range(grid - 1):
            chain = [("x", row, col)] + [("h", row, col, k) for k in range(1, block)] + [("x", row, col + 1)]
            if not east:
                chain = chain[::-1]
            edges += [(node(a), node(b)) for a, b in zip(chain, chain[1:], strict=False)]
    for col in range(grid):  # avenues along y
        north = col % 2 == 0
        for row in range(grid - 1):
            chain = [("x", row, col)] + [("v", row, col, k) for k in range(1, block)] + [("x", row + 1, col)]
            if not north:
                chain = chain[::-1]
            edges += [(node(a), node(b)) for a, b in zip(chain, chain[1:], strict=False)]
    edges = np.array(edges)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    src, dst = edges[order, 0], edges[order, 1]
    ptr = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=len(ids)))])
    return ptr, dst.astype(np.int32)


def random_walks(rng, ptr, idx, count: int, steps: int) -> np.ndarray:
    walks = []
    while len(walks) < count:
        walk = [int(rng.integers(len(ptr) - 1))]
        while len(walk) < steps:
            options = [n for n in idx[ptr[walk[-1]] : ptr[walk[-1] + 1]] if n not in walk]
            if not options:
                break
            walk.append(int(rng.choice(options)))
        if len(walk) == steps:
            walks.append(walk)
    return np.array(walks)


def published(folder: Path, model: str, repeats: int, no_culling: bool) -> None:
    f = read_embeddings(folder / f"unionsquare5k_{model}.npz")
    args = (f.map_embeddings, f.query_embeddings, f.neighbor_ptr, f.neighbor_idx, f.test_routes)
    runs = [(50, "culling50")] + ([(100, "culling100")] if no_culling else [])
    for culling, key in runs:
        result, wall, cpu = timed(lambda c=culling: route_localization(*args, culling=c), repeats)
        assert np.array_equal(result.success, f.rankings[key].astype(bool)), f"differs from ranking_{key}"
        print(
            f"published {model}: {f.num_routes} routes x {f.route_length} steps, {f.num_locations} nodes, "
            f"culling {culling} %: {wall:.3f} s wall (best of {repeats}), {cpu:.3f} s CPU; "
            f"identical to ranking_{key} at all {result.success.size} route steps; "
            f"accuracy step 1/5/10: {' / '.join(f'{a:.1f}' for a in result.accuracy[[0, 4, 9]])}"
        )


def published_hmm(folder: Path, repeats: int) -> None:
    """The HMM search (the config's temperature and Sinkhorn iterations, 50 % culling) against the paper's on each
    published file: accuracy at steps 1, 3, 5, 10, 20, 40, the mean over steps 3-10, and the best wall / CPU seconds
    of ``repeats`` interleaved rounds in this process (the HMM on its default threads, one per core up to 4, and on
    one)."""
    from geoloc.evaluation.route_hmm import hmm_route_localization
    from geoloc.evaluation.route_method import HMMSettings

    steps = [1, 3, 5, 10, 20, 40]
    temperature, sinkhorn = HMMSettings().temperature, HMMSettings().sinkhorn
    for model in ("2d", "2dsafapolar", "dgcnn2to3"):
        f = read_embeddings(folder / f"unionsquare5k_{model}.npz")
        args = (f.map_embeddings, f.query_embeddings, f.neighbor_ptr, f.neighbor_idx, f.test_routes)
        searches = {
            "paper": lambda a=args: route_localization(*a, culling=50),
            f"hmm ({_threads()} threads)": lambda a=args: hmm_route_localization(
                *a, temperature=temperature, culling=50, sinkhorn=sinkhorn),
            "hmm (1 thread)": lambda a=args: hmm_route_localization(
                *a, temperature=temperature, culling=50, sinkhorn=sinkhorn, threads=1),
        }
        # interleaved: each round runs every search once, so a drift of the machine's speed hits all of them
        results, best = {}, {name: (np.inf, np.inf) for name in searches}
        for _ in range(repeats):
            for name, search in searches.items():
                results[name], wall, cpu = timed(search, 1)
                best[name] = min(best[name], (wall, cpu))
        paper, hmm, one = results.values()
        assert np.array_equal(one.success, hmm.success), "the HMM's verdicts depend on its thread count"
        for name, r in results.items():
            wall, cpu = best[name]
            acc = r.accuracy
            print(f"| {model} | {name} | " + " | ".join(f"{acc[s - 1]:.1f}" for s in steps)
                  + f" | {acc[2:10].mean():.1f} | {wall:.2f} s / {cpu:.2f} s |")
        print(f"  {model}: steps 3-10 {np.mean(hmm.accuracy[2:10] - paper.accuracy[2:10]):+.2f} on average, "
              f"smallest difference at any step {np.min(hmm.accuracy - paper.accuracy):+.1f}")


def _threads() -> int:
    from geoloc.evaluation.route_hmm import _thread_count

    return _thread_count(None)


def synthetic(grid: int, block: int, repeats: int, seed: int = 0) -> None:
    start = time.perf_counter()
    ptr, idx = street_grid(grid, block)
    num = len(ptr) - 1
    rng = np.random.default_rng(seed)
    maps = rng.normal(size=(num, 16))
    queries = maps + 0.9 * rng.normal(size=maps.shape)
    routes = random_walks(rng, ptr, idx, 500, 40)
    print(f"synthetic street grid: {num} nodes, {len(idx)} links, built in {time.perf_counter() - start:.1f} s")
    result, wall, cpu = timed(
        lambda: route_localization(maps, queries, ptr, idx, routes, culling=50, progress=False), repeats
    )
    check = reference_route_localization(maps, queries, ptr, idx, routes[:2], culling=50)
    assert np.array_equal(check.success, result.success[:2]) and np.array_equal(check.best_node, result.best_node[:2])
    print(
        f"synthetic: 500 routes x 40 steps, {num} nodes, culling 50 %: {wall:.2f} s wall "
        f"(best of {repeats}), "
        f"{cpu:.2f} s CPU; first 2 routes identical to the literal published loop; "
        f"accuracy step 1/5/10/40: {' / '.join(f'{a:.1f}' for a in result.accuracy[[0, 4, 9, 39]])}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--published", type=Path, default=REPO.parent / "shared" / "reference" / "published-routes")
    parser.add_argument("--model", default="dgcnn2to3", choices=["2d", "2dsafapolar", "dgcnn2to3"])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--grid", type=int, default=82)
    parser.add_argument("--block", type=int, default=8)
    parser.add_argument("--skip-synthetic", action="store_true")
    parser.add_argument("--no-culling", action="store_true", help="also time the unculled published search")
    parser.add_argument("--hmm", action="store_true", help="the HMM search against the paper's on the three files")
    args = parser.parse_args()
    print(
        f"machine: {platform.node()}, {platform.processor() or platform.machine()}, python {platform.python_version()}"
    )
    if args.published.is_dir() and args.hmm:
        published_hmm(args.published, args.repeats)
    elif args.published.is_dir():
        published(args.published, args.model, args.repeats, args.no_culling)
    else:
        print(f"published routes not found at {args.published}: skipped")
    if not args.skip_synthetic:
        synthetic(args.grid, args.block, max(1, args.repeats // 5))


if __name__ == "__main__":
    main()
