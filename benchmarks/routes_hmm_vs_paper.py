"""Route accuracy by step, the HMM search against the paper's, on the authors' published Union Square files.

    .venv/bin/python benchmarks/routes_hmm_vs_paper.py [--published ../shared/reference/published-routes]
        [--out docs/figures/routes_hmm_vs_paper.png] [--temperature 0.11] [--sinkhorn 1] [--culling 50]
    .venv/bin/python benchmarks/routes_hmm_vs_paper.py --embeddings outputs/train/<run>/embeddings/*.npz \
        --out docs/figures/routes_hmm_vs_paper_ours.png       # any embedding files of geoloc's layout instead

One panel per file (2d, 2dsafapolar, dgcnn2to3, or the files given, three to a row): route top-1 accuracy (%)
at steps 1-40 over the file's routes, the paper's search (checked against the file's own ranking_culling<c>
where it has one) and the HMM filter (``evaluation.route.method=hmm`` at the configs' temperature), both with
the same culling; below each, the HMM's gain in points. Prints the accuracies at steps 1, 3, 5, 10, 20, 40 and
the mean over 3-10.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from geoloc.evaluation.embeddings import read_embeddings
from geoloc.evaluation.metric_curves import save_figure
from geoloc.evaluation.pca import reduce_embeddings
from geoloc.evaluation.route_method import HMMSettings, RouteMethod, localize_routes

REPO = Path(__file__).resolve().parents[1]
MODELS = {"2d": "2-D (ES)", "2dsafapolar": "2-D (SAFA-Pol)", "dgcnn2to3": "2.5D (DGCNN pixel-to-point)"}


def accuracies(path: Path, temperature: float, culling: float, sinkhorn: int,
               pca_dim: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(paper (T,), hmm (T,)) route accuracy in % on the file's routes; the paper's equals the published ranking.
    pca_dim: the embeddings reduced by PCA first, as geoloc-eval does for routes (``evaluation.route_dim``)."""
    f = read_embeddings(path)
    maps, queries = f.map_embeddings, f.query_embeddings
    if pca_dim is not None and pca_dim < maps.shape[1]:
        maps, queries, _ = reduce_embeddings(maps, queries, pca_dim)
    arrays = (maps, queries, f.neighbor_ptr, f.neighbor_idx, f.test_routes)
    paper = localize_routes(*arrays, culling=culling)
    published = f.rankings.get(f"culling{culling:g}")
    if published is not None and not np.array_equal(paper.success, published.astype(bool)):
        raise SystemExit(f"{path}: the paper's search differs from the published ranking_culling{culling:g}")
    method = RouteMethod(method="hmm", hmm=HMMSettings(temperature=temperature, culling=culling, sinkhorn=sinkhorn))
    hmm = localize_routes(*arrays, method=method)
    return paper.accuracy, hmm.accuracy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--published", type=Path, default=REPO.parent / "shared" / "reference" / "published-routes")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "figures" / "routes_hmm_vs_paper.png")
    parser.add_argument("--temperature", type=float, default=HMMSettings().temperature)
    parser.add_argument("--sinkhorn", type=int, default=HMMSettings().sinkhorn)
    parser.add_argument("--culling", type=float, default=50.0)
    parser.add_argument("--embeddings", type=Path, nargs="+", help="embedding files instead of the published ones")
    parser.add_argument("--pca-dim", type=int, default=16,
                        help="PCA size of the embeddings for the routes, as geoloc-eval's evaluation.route_dim "
                             "(the published files are PCA-16 already); 0: none")
    args = parser.parse_args()

    if args.embeddings:  # a file's label: its run folder and area
        files = {f"{path.parent.parent.name.split(',')[0]}/{path.stem}": path for path in args.embeddings}
        titles = dict.fromkeys(files, "")
    else:
        files = {name: args.published / f"unionsquare5k_{name}.npz" for name in MODELS}
        titles = MODELS
    cols = min(3, len(files))
    rows = -(-len(files) // cols)
    fig = Figure(figsize=(13, 5.2 * rows), layout="constrained")
    grid = fig.add_gridspec(2 * rows, cols, height_ratios=[3, 1] * rows)
    print("| file | method | step 1 | 3 | 5 | 10 | 20 | 40 | 3-10 |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for index, (name, path) in enumerate(files.items()):
        row, col = divmod(index, cols)
        paper, hmm = accuracies(path, args.temperature, args.culling, args.sinkhorn, args.pca_dim or None)
        steps = np.arange(1, len(paper) + 1)
        top = fig.add_subplot(grid[2 * row, col])
        top.plot(steps, paper, color="tab:gray", ls="--", lw=2, label=f"paper's search ({args.culling:g} % culling)")
        top.plot(steps, hmm, color="tab:red", lw=2, label=f"HMM filter (T {args.temperature:g}, Sinkhorn "
                                                           f"{args.sinkhorn}, {args.culling:g} % culling)")
        top.set_title(f"{name}: {titles[name]}" if titles[name] else name, fontsize=11)
        top.set_ylim(30 if not args.embeddings else 0, 101)
        top.set_xlim(0.4, len(steps) + 0.6)
        top.grid(alpha=0.3)
        top.tick_params(labelbottom=False)
        if col == 0:
            top.set_ylabel("route top-1 accuracy (%)")
        if index == 0:
            top.legend(loc="lower right", fontsize=9)
        gain = fig.add_subplot(grid[2 * row + 1, col], sharex=top)
        gain.bar(steps, hmm - paper, color=np.where(hmm >= paper, "tab:red", "tab:blue"), width=0.8)
        gain.axhline(0, color="black", lw=0.8)
        gain.axvspan(2.5, 10.5, color="tab:orange", alpha=0.12, lw=0)
        gain.set_ylim(min(-1.0, float((hmm - paper).min()) - 1), max(12.0, float((hmm - paper).max()) + 1))
        gain.set_xlabel("route length (steps)")
        gain.grid(alpha=0.3)
        if col == 0:
            gain.set_ylabel("HMM - paper\n(points)")
        mid = slice(2, 10)
        for method, acc in (("paper", paper), ("hmm", hmm)):
            cells = " | ".join(f"{acc[s - 1]:.1f}" for s in (1, 3, 5, 10, 20, 40))
            print(f"| {name} | {method} | {cells} | {acc[mid].mean():.1f} |")
    where = ("the authors' published Union Square embeddings (500 routes, 5,000 locations)" if not args.embeddings
             else "geoloc's embedding files")
    fig.suptitle(f"Route localisation on {where}: the HMM filter against the paper's search; shaded: steps 3-10",
                 fontsize=12)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    print(f"wrote {save_figure(fig, args.out, dpi=110)}")


if __name__ == "__main__":
    main()
