"""From the embeddings an evaluation epoch gathered to the numbers of metrics.json, via ``geoloc.evaluation``.

Validation: recall@k on the full embeddings (the paper selects its epoch so). Test, per area: the
embedding file (``geoloc.evaluation.embeddings``, full-size embeddings, the area's graph and routes
from ``<dataset>/routes/<area>.npz``), recall@1/5/10/1 % on embeddings reduced by PCA fitted on the
area's maps (128-D by default) and route accuracy per step on a 16-D PCA with 50 % culling, as the
paper evaluates. Only the bookkeeping is here; search, PCA and route localisation are the library's.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from geoloc.evaluation.embeddings import EmbeddingFile, write_embeddings
from geoloc.evaluation.pca import reduce_embeddings
from geoloc.evaluation.retrieval import retrieval_summary
from geoloc.evaluation.route_localization import route_localization

log = logging.getLogger(__name__)


def _reduced(maps: np.ndarray, queries: np.ndarray, dim: int | None, what: str) -> tuple[np.ndarray, np.ndarray]:
    """PCA to ``dim`` fitted on ``maps`` (capped at what the maps can give); None keeps the full size."""
    if dim is None:
        return maps, queries
    # K centred maps span at most K - 1 directions: a further component would be an arbitrary null direction
    usable = max(1, min(int(dim), maps.shape[0] - 1, maps.shape[1]))
    if usable < int(dim):
        log.warning("%s: %d maps of %d dimensions give at most %d principal components; PCA to %d instead of %d",
                    what, maps.shape[0], maps.shape[1], usable, usable, dim)
    if usable == maps.shape[1]:
        return maps, queries  # a rotation only: L2 distances do not change
    reduced_maps, reduced_queries, _ = reduce_embeddings(maps, queries, usable)
    return reduced_maps, reduced_queries


def retrieval_metrics(queries: np.ndarray, maps: np.ndarray, ks: Sequence[int] = (1, 5, 10),
                      pca_dim: int | None = None, what: str = "retrieval") -> dict[str, float]:
    """``{"recall@1", .., "recall@1%"}`` in % for queries (K, D) against maps (K, D), query i <-> map i."""
    maps64, queries64 = _reduced(np.asarray(maps, np.float64), np.asarray(queries, np.float64), pca_dim, what)
    summary = retrieval_summary(maps64, queries64, ks=tuple(int(k) for k in ks), percent=1.0)
    return {k: round(float(v), 6) for k, v in summary.items() if k.startswith("recall@")}


def _area_routes(dataset: Any, area: str) -> dict[str, np.ndarray] | None:
    layout = getattr(dataset, "layout", None)
    if layout is None:
        return None
    path = layout.routes(area)
    if not path.is_file():
        return None
    with np.load(path, allow_pickle=False) as data:
        return {key: np.asarray(data[key]) for key in ("test_routes", "neighbor_ptr", "neighbor_idx")}


def embedding_file(area: str, dataset: Any, queries: np.ndarray, maps: np.ndarray,
                   routes: Mapping[str, np.ndarray], provenance: Mapping[str, Any] | None = None) -> EmbeddingFile:
    """The area's embedding file: every location in csv row order, with its graph, routes and yaw."""
    split = dataset.split
    return EmbeddingFile(
        map_embeddings=np.asarray(maps, np.float32),
        query_embeddings=np.asarray(queries, np.float32),
        neighbor_ptr=routes["neighbor_ptr"],
        neighbor_idx=routes["neighbor_idx"],
        test_routes=routes["test_routes"],
        yaw=np.asarray(split.heading, np.float64),
        pano_id=np.asarray(split.pano_id).astype(str),
        lat=np.asarray(split.lat, np.float64),
        lon=np.asarray(split.lon, np.float64),
        area=area,
        provenance={k: str(v) for k, v in (provenance or {}).items() if v is not None},
        source=f"area {area}",
    )


def evaluate_area(area: str, dataset: Any, rows: np.ndarray, queries: np.ndarray, maps: np.ndarray,
                  settings: Mapping[str, Any], export: Path | None = None,
                  provenance: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """metrics.json's entry for one test area from its gathered rows (K,), queries (K, D) and maps (K, D).

    Route accuracy needs every location of the area and its ``routes/<area>.npz``; without them it
    is an empty list (and a warning says why).
    """
    metrics: dict[str, Any] = retrieval_metrics(queries, maps, settings["recall_ks"], settings["retrieval_dim"],
                                                what=f"area {area}")
    metrics["route_accuracy"] = []
    metrics["num_queries"] = int(len(rows))
    complete = dataset is not None and len(rows) == len(dataset) and np.array_equal(rows, np.arange(len(dataset)))
    routes = _area_routes(dataset, area) if complete else None
    if not complete:
        log.warning("area %s: %d of %s locations evaluated (limit_test_batches?); no route localisation and no "
                    "embedding file", area, len(rows), len(dataset) if dataset is not None else "?")
        return metrics
    if routes is None:
        log.warning("area %s: no routes/%s.npz in the dataset; route accuracy not computed", area, area)
    if export is not None and routes is not None:
        write_embeddings(export, embedding_file(area, dataset, queries, maps, routes, provenance))
        log.info("area %s: embeddings written to %s", area, export)
    if routes is not None:
        maps16, queries16 = _reduced(np.asarray(maps, np.float64), np.asarray(queries, np.float64),
                                     settings["route_dim"], f"area {area} (routes)")
        result = route_localization(maps16, queries16, routes["neighbor_ptr"], routes["neighbor_idx"],
                                    routes["test_routes"], culling=settings["culling"],
                                    min_candidates=int(settings["culling_min_routes"]))
        metrics["route_accuracy"] = [round(float(a), 6) for a in result.accuracy]
    return metrics
