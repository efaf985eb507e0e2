"""Schemas of the ``evaluation`` sections: training's test metrics, geoloc-eval's, geoloc-localize's, and the
FAISS search and route settings that geoloc-routes shares with them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from geoloc.config_schema.fields import listed, node, one_of, ranged

ROUTE_METHODS = ("paper", "hmm")
SEARCH_KINDS = ("flat", "ivfpq")


def culling(default: Any) -> Any:
    """% of candidates kept per step: in (0, 100], null never culls; one value or a list (a sweep)."""
    return ranged(default, gt=0, le=100, null=True, each=True)


@dataclass
class HmmSchema:
    temperature: float = ranged(0.11, gt=0)
    window: int | None = ranged(None, ge=1, null=True)
    culling: float | None = ranged(50.0, gt=0, le=100, null=True)
    sinkhorn: int = ranged(1, ge=0)


@dataclass
class RouteMethodSchema:
    method: str = one_of("paper", *ROUTE_METHODS)
    hmm: HmmSchema = node(HmmSchema)


@dataclass
class SearchSchema:
    """FAISS search: flat (exact) or ivfpq."""

    kind: str = one_of("flat", *SEARCH_KINDS)
    nlist: int | None = ranged(None, ge=1, null=True)
    m: int = ranged(16, ge=1)
    nbits: int = ranged(8, ge=1, le=16)
    nprobe: int = ranged(16, ge=1)
    train_size: int | None = ranged(None, ge=1, null=True)
    seed: int = 0


@dataclass
class RouteDrawSchema:
    """Routes drawn on an area's street graph where the dataset has none."""

    draw: bool = True
    count: int = ranged(500, ge=1)
    length: int = ranged(40, ge=1)
    seed: int = 0


@dataclass
class TrainEvaluationSchema:
    """``evaluation`` of conf/train.yaml: the test metrics of geoloc-train."""

    retrieval_dim: int | None = ranged(128, ge=1, null=True)
    route_dim: int | None = ranged(16, ge=1, null=True)
    culling: Any = culling(50.0)
    min_candidates: int = ranged(100, ge=1)
    route: RouteMethodSchema = node(RouteMethodSchema)
    recall_ks: list[int] = listed(1, 5, 10, ge=1)
    export_embeddings: bool = True


@dataclass
class EvalEvaluationSchema:
    """``evaluation`` of conf/eval.yaml."""

    retrieval_dim: int | None = ranged(128, ge=1, null=True)
    pca_dims: Any = ranged(None, ge=1, null=True, each=True)
    route_dim: int | None = ranged(16, ge=1, null=True)
    culling: Any = culling(None)
    min_candidates: int = ranged(100, ge=1)
    overlap: int = ranged(5, ge=1)
    route: RouteMethodSchema = node(RouteMethodSchema)
    recall_ks: list[int] = listed(1, 5, 10, ge=1)
    percent: float = ranged(1.0, gt=0, le=100)
    curve_max_k: int = ranged(20, ge=1)
    curve_max_percent: float = ranged(5.0, gt=0, le=100)
    search: SearchSchema = node(SearchSchema)
    routes: RouteDrawSchema = node(RouteDrawSchema)
    cache_dir: str | None = None


@dataclass
class LocalizeEvaluationSchema:
    """``evaluation`` of conf/localize.yaml: the cache of exported embeddings (and routes of an area without)."""

    routes: RouteDrawSchema = node(RouteDrawSchema)
    cache_dir: str | None = None


@dataclass
class RetrievalSummarySchema:
    """``retrieval`` of conf/routes.yaml."""

    ks: list[int] = listed(1, 5, 10, ge=1)
    percent: float = ranged(1.0, gt=0, le=100)
    curve_max_percent: float = ranged(1.0, gt=0, le=100)
