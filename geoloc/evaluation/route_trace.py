"""One route's search, step by step: every candidate left after each step and the method's best (for pictures).

``trace_route`` follows one route (its node ids, or a sequence of query embeddings along an unknown
route) with the method of a ``RouteMethod`` and returns a ``RouteStep`` per step:

    paper: the published list search on one route (every location a seed; running L2 sums added in
           step order in float64 through ``geoloc.evaluation.distances``; a stable sort; the first
           floor(n / 100 x culling) kept while n > min_candidates; each kept candidate extended by
           its unvisited neighbours in the graph's order), so its first candidate is, at every step,
           the top route of ``route_localization`` (the fast batched search; tested equal);
    hmm:   ``route_hmm.filter_route``: the windows left after each step with their posterior
           probabilities, the best being the most probable (equals: the lower window id), as in
           ``hmm_route_localization``.

Written by hand: the batched searches hold many routes at once in shared arrays; a picture needs one
route's candidates, which this list search of a few thousand candidates gives directly.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from geoloc.errors import InputError
from geoloc.evaluation.distances import l2_pairs, rows
from geoloc.evaluation.route_graph import Paths, RouteGraph, check_graph, check_routes, children
from geoloc.evaluation.route_hmm import filter_route
from geoloc.evaluation.route_localization import MAX_UNCULLED_PATHS, check_culling, keep_count
from geoloc.evaluation.route_method import RouteMethod


@dataclass(frozen=True)
class RouteStep:
    """The candidates of one route after one step.

    walks: (n, w) nodes of each candidate, oldest first (paper: the whole route so far; hmm: its window);
    scores: (n,) paper: running sum of L2 distances (lower is better); hmm: posterior probability (higher);
    best: index of the method's top candidate in ``walks`` (-1 when none is left).
    """

    walks: np.ndarray
    scores: np.ndarray
    best: int

    @property
    def best_walk(self) -> np.ndarray:
        """(w,) the top candidate's nodes (empty when none is left)."""
        return self.walks[self.best] if self.best >= 0 else np.zeros(0, dtype=np.int64)

    @property
    def best_node(self) -> int:
        """The top candidate's last node: the method's location at this step (-1 when none is left)."""
        return int(self.walks[self.best, -1]) if self.best >= 0 else -1


def paper_steps(map_embeddings: np.ndarray, sequence: np.ndarray, graph: RouteGraph, *,
                culling: float | None = 50.0, min_candidates: int = 100) -> Iterator[RouteStep]:
    """The paper's search for one query sequence (T, D) on maps (K, D): a ``RouteStep`` per step, the
    candidates in the published list order (the first is the top route)."""
    culling = check_culling(culling, min_candidates, 1)
    maps, queries = rows(map_embeddings), rows(sequence)
    seeds = np.arange(graph.num_nodes, dtype=np.int32)
    paths, sums = Paths(last=seeds, hist=seeds[:, None]), np.zeros(graph.num_nodes)
    for step in range(len(queries)):
        if step:
            if int(graph.degree[paths.last].sum()) > MAX_UNCULLED_PATHS:
                raise InputError(f"the street graph has too many walks of {step + 1} nodes to search without "
                                 "culling; use culling=50")
            owner, paths = children(paths, np.arange(len(paths.last)), graph)
            sums = sums[owner]
        sums = sums + l2_pairs(maps, paths.last, queries, np.full(len(paths.last), step))
        order = np.argsort(sums, kind="stable")[: int(keep_count(len(sums), culling, min_candidates))]
        paths, sums = Paths(last=paths.last[order], hist=paths.hist[order]), sums[order]
        yield RouteStep(walks=paths.hist.astype(np.int64), scores=sums, best=0 if len(sums) else -1)


def hmm_steps(map_embeddings: np.ndarray, query_embeddings: np.ndarray, graph: RouteGraph, *,
              route: np.ndarray | None = None, sequence: np.ndarray | None = None, method: RouteMethod,
              min_candidates: int = 100, overlap: int = 5) -> Iterator[RouteStep]:
    """The HMM filter along ``route`` (T,) or a query ``sequence`` (T, D): a ``RouteStep`` per step."""
    hmm = method.hmm
    steps = filter_route(map_embeddings, query_embeddings, graph.ptr, graph.idx, route, sequence=sequence,
                         temperature=hmm.temperature, window=hmm.window, culling=hmm.culling,
                         sinkhorn=hmm.sinkhorn, min_candidates=min_candidates, overlap=overlap)
    for walks, prob in steps:
        yield RouteStep(walks=np.asarray(walks, dtype=np.int64), scores=prob,
                        best=int(np.argmax(prob)) if len(prob) else -1)


def trace_route(map_embeddings: np.ndarray, query_embeddings: np.ndarray, neighbor_ptr: np.ndarray,
                neighbor_idx: np.ndarray, *, route: np.ndarray | None = None, sequence: np.ndarray | None = None,
                method: RouteMethod | None = None, culling: float | None = 50.0, min_candidates: int = 100,
                overlap: int = 5, steps: int | None = None) -> list[RouteStep]:
    """The first ``steps`` steps (None: all) of ``method``'s search along one route.

    map_embeddings, query_embeddings: (K, D); the route's queries are ``query_embeddings[route]`` for a
    route (T,) of node ids, or ``sequence`` (T, D) (panoramas along an unknown route); culling: the paper's
    (the HMM uses ``method.hmm.culling``).
    """
    method = method or RouteMethod()
    maps = np.asarray(map_embeddings)
    graph = check_graph(neighbor_ptr, neighbor_idx, len(maps))
    if (route is None) == (sequence is None):
        raise InputError("trace_route: give either a route (T,) of node ids or a query sequence (T, D)")
    if route is not None:
        route = check_routes(np.asarray(route)[None, :], graph, source="route")[0]
    length = len(route) if route is not None else len(sequence)
    if steps is not None:
        if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= length:
            raise InputError(f"steps must be an integer in [1, {length}] (the route's length) or null, got {steps!r}")
        length = steps
        route = None if route is None else route[:length]
        sequence = None if sequence is None else np.asarray(sequence)[:length]
    if method.method == "paper":
        queries = np.asarray(query_embeddings)[route] if route is not None else np.asarray(sequence)
        found = paper_steps(maps, queries, graph, culling=culling, min_candidates=min_candidates)
    else:
        found = hmm_steps(maps, query_embeddings, graph, route=route, sequence=sequence, method=method,
                          min_candidates=min_candidates, overlap=overlap)
    return list(found)


def localised(step: RouteStep, route: np.ndarray, index: int, overlap: int = 5) -> bool:
    """Whether ``step`` (the ``index``-th, 0-based) localises ``route`` (T,): the best walk's last
    min(overlap, index + 1) nodes are the truth's (the success criterion of both searches)."""
    width = min(overlap, index + 1)
    walk = step.best_walk
    return len(walk) >= width and bool(np.array_equal(walk[-width:], np.asarray(route)[index + 1 - width : index + 1]))
