"""Everything measured on one area's embedding file: retrieval summary and curves, route accuracy.

Shared by ``geoloc-routes`` (any file) and the per-area part of ``geoloc-eval``: optional PCA
fitted on the map embeddings, exact retrieval ranks through FAISS, route localisation on the
file's (or given) test routes, and agreement with a published ranking stored in the file.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from geoloc.evaluation.embeddings import EmbeddingFile
from geoloc.evaluation.pca import reduce_embeddings
from geoloc.evaluation.retrieval import TruthRanks, retrieval_summary, top_percent_k, truth_ranks
from geoloc.evaluation.route_localization import (
    RouteLocalization,
    check_culling,
    check_graph,
    check_routes,
    route_localization,
)
from geoloc.evaluation.search import SearchConfig


@dataclass(frozen=True)
class AreaEvaluation:
    """Results for one file. ``retrieval``: the summary dict; ``routes``: per route and step."""

    file: EmbeddingFile
    ranks: TruthRanks
    retrieval: dict
    routes: RouteLocalization
    pca_dim: int | None
    seconds: dict[str, float]

    def published_ranking(self) -> str | None:
        """The file's ranking key matching this search's culling (``culling50``, ``culling100``), if any."""
        c = self.routes.culling
        name = "culling100" if c is None or c >= 100 else f"culling{c:g}"
        same_routes = self.routes.success.shape == self.file.test_routes.shape
        return name if same_routes and name in self.file.rankings and self.pca_dim is None else None

    def metrics(self) -> dict:
        """The metrics.json entry: recall in %, route accuracy per step in %, counts and settings."""
        out = {
            "area": self.file.area,
            **{k: round(v, 6) if isinstance(v, float) else v for k, v in self.retrieval.items()},
            "route_accuracy": [round(float(a), 6) for a in self.routes.accuracy],
            "num_routes": int(self.routes.success.shape[0]),
            "route_length": int(self.routes.success.shape[1]),
            "culling": self.routes.culling,
            "min_candidates": self.routes.min_candidates,
            "overlap": self.routes.overlap,
            "embedding_dim": self.file.dim,
            "pca_dim": self.pca_dim,
            "seconds": {k: round(v, 3) for k, v in self.seconds.items()},
        }
        name = self.published_ranking()
        if name is not None:
            published = self.file.rankings[name].astype(bool)
            out["published_agreement"] = {
                "ranking": f"ranking_{name}",
                "equal_steps": int((published == self.routes.success).sum()),
                "steps": int(published.size),
            }
        return out


def evaluate_area(
    file: EmbeddingFile,
    *,
    culling: float | None = 50.0,
    min_candidates: int = 100,
    overlap: int = 5,
    pca_dim: int | None = None,
    routes: np.ndarray | None = None,
    ks: Sequence[int] = (1, 5, 10),
    percent: float = 1.0,
    curve_max_percent: float = 1.0,
    search: SearchConfig | None = None,
    progress: bool = False,
) -> AreaEvaluation:
    """Retrieval and route localisation on ``file`` (see the module docstring).

    routes: (R, T) test routes to search instead of the file's; curve_max_percent: the top-k %
    curve is available up to this percentage of the area (the search goes that deep).
    """
    check_culling(culling, min_candidates, overlap)
    seconds = {}
    if pca_dim is not None:
        maps, queries, _ = reduce_embeddings(file.map_embeddings, file.query_embeddings, pca_dim)
        file = file.with_embeddings(maps, queries)
    start = time.perf_counter()
    k_max = max(max(ks), top_percent_k(file.num_locations, max(percent, curve_max_percent)))
    ranks = truth_ranks(file.map_embeddings, file.query_embeddings, k_max, config=search, progress=progress)
    summary = retrieval_summary(file.map_embeddings, file.query_embeddings, ks, percent, ranks=ranks)
    seconds["retrieval"] = time.perf_counter() - start
    if routes is None:
        routes = file.test_routes
    else:
        graph = check_graph(file.neighbor_ptr, file.neighbor_idx, file.num_locations, source=file.source)
        routes = check_routes(routes, graph, source="routes")
    start = time.perf_counter()
    result = route_localization(
        file.map_embeddings,
        file.query_embeddings,
        file.neighbor_ptr,
        file.neighbor_idx,
        routes,
        culling=culling,
        min_candidates=min_candidates,
        overlap=overlap,
        progress=progress,
    )
    seconds["routes"] = time.perf_counter() - start
    return AreaEvaluation(file, ranks, summary, result, pca_dim, seconds)


def metrics_markdown(metrics: dict, title: str = "Evaluation") -> str:
    """A Markdown report of one area's metrics: retrieval table, route accuracy at key steps and per step."""
    recall_keys = [k for k in metrics if k.startswith("recall@")]
    lines = [f"# {title}", ""]
    if metrics.get("area"):
        lines += [f"Area: {metrics['area']}", ""]
    lines += ["| " + " | ".join([*recall_keys, "queries"]) + " |", "|" + "---|" * (len(recall_keys) + 1)]
    lines += ["| " + " | ".join([*(f"{metrics[k]:.2f}" for k in recall_keys), str(metrics["num_queries"])]) + " |", ""]
    accuracy = metrics["route_accuracy"]
    culling = metrics["culling"]
    label = "none" if culling is None else f"{culling:g} %"
    shown = [s for s in (1, 5, 10, 20, len(accuracy)) if s <= len(accuracy)]
    shown = list(dict.fromkeys(shown))
    lines += [f"Route top-1 accuracy (%), {metrics['num_routes']} routes, culling {label}:", ""]
    lines += ["| step | " + " | ".join(map(str, shown)) + " |", "|---|" + "---|" * len(shown)]
    lines += ["| accuracy | " + " | ".join(f"{accuracy[s - 1]:.1f}" for s in shown) + " |", ""]
    if "published_agreement" in metrics:
        a = metrics["published_agreement"]
        lines += [f"Agreement with the file's `{a['ranking']}`: {a['equal_steps']} / {a['steps']} route steps.", ""]
    lines += ["| step | accuracy (%) |", "|---|---|"]
    lines += [f"| {s} | {a:.1f} |" for s, a in enumerate(accuracy, start=1)]
    return "\n".join(lines) + "\n"
