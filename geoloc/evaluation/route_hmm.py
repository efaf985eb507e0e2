"""Route localisation as a hidden Markov model: a forward filter over the street graph (``method=hmm``).

Beyond the paper, on the same embeddings. The hidden state after step t is the window of the walk's
last L nodes (``window``, default the success criterion's ``overlap`` L = 5; the whole walk while
t < L), so the most probable state is itself the guess the criterion scores.
- start: each of the K nodes with probability 1 / K;
- transition: a window moves on to each continuation (an out-neighbour of its last node that is not
  in the window: no U-turn, no short loop) with equal probability, as the published routes are
  uniform random walks without revisits; a window without continuation is a dead end and its
  probability leaves the filter;
- emission: p(q | n) = exp(-d(q, m_n) / T) / Z_n with Z_n the sum over all the area's queries q' of
  exp(-d(q', m_n) / T): a softmax over queries for each map (the "inverted softmax" of Smith et al.,
  ICLR 2017), so a map near many queries (a hub) explains each of them less. T = ``temperature`` x the
  area's median distance from a map to its nearest query: a scale read without labels, so one
  value serves embeddings of any scale;
- culling (optional): after each step only the floor(n x culling / 100) most probable of the n
  windows left are kept while n > ``min_candidates`` (the paper's rule, applied to windows; equal
  probabilities keep the lower window id).
The filter alpha_t = (P alpha_{t-1}) * e_t is renormalised every step; the sum of the log normalisers
is a route's log evidence log p(q_1..q_T) (``route_calibration`` maximises it over the temperature
without labels). Dense (routes x windows) arrays while most windows are candidates; flat
(route, window, probability) arrays once culling has thinned them.

Written by hand: HMM libraries (hmmlearn, pomegranate) take a dense state x state transition matrix
and parametric emissions; here the transitions are a sparse window graph (scipy.sparse) of about K
states and the emissions a softmax over the queries.
"""

from __future__ import annotations

import functools
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from threadpoolctl import threadpool_limits
from tqdm.auto import tqdm

from geoloc.errors import InputError
from geoloc.evaluation.distances import l2_matrix, l2_pairs, rows, transposed
from geoloc.evaluation.route_graph import PathTree, RouteGraph, check_graph, check_routes, ragged_arange
from geoloc.evaluation.route_localization import RouteLocalization, check_culling, keep_count

# The calibrated temperature (evaluation.route.hmm.temperature in conf/*.yaml): fitted by maximum evidence,
# without labels (docs/performance.md, "Route localisation beyond the paper").
DEFAULT_TEMPERATURE = 0.11
# Sinkhorn iterations of the emission kernel (evaluation.route.hmm.sinkhorn): one lifts the routes' mean log
# evidence on every published file (label-free; docs/performance.md).
DEFAULT_SINKHORN = 1
# Sinkhorn's balancing keeps the (maps x queries) float32 kernel in memory up to this many entries (256 MB).
KERNEL_CELLS = 64_000_000
# The routes are filtered in parts side by side on up to this many cores, each part at least this many routes.
MAX_THREADS = 4
MIN_ROUTES_PER_THREAD = 64
# Maps that measure the emission scale (evenly spaced ids): the median of 1,024 distances is steady to ~1 %.
SCALE_MAPS = 1024


@dataclass(frozen=True)
class HMMRouteLocalization(RouteLocalization):
    """``RouteLocalization`` of the HMM search, plus log_evidence (R,): log p(route r's queries) under the
    model (-inf when every window died), and temperature: T in embedding units (``temperature`` x ``scale``)."""

    log_evidence: np.ndarray | None = None
    temperature: float = 0.0
    scale: float = 0.0

    @property
    def method(self) -> str:
        return "hmm"


class WindowChain:
    """The states and transitions of the filter on ``graph`` for windows of ``window`` nodes.

    ``last[t]`` (S_t,): last node of each state of step t (walks of t + 1 nodes while t < window - 1,
    then the S windows); ``into[t]`` (S_t, S_{t-1}) and ``out_of[t]`` (S_{t-1}, S_t): the transition
    as sparse matrices, row- and column-major for the dense and the flat filter; ``windows`` (S, window);
    ``parent[t]`` (S_t,) and ``share[t]`` (S_t,) while the windows grow (t < window), where a state has one
    parent: the dense filter gathers instead of multiplying by ``into[t]`` (the same products, 5x faster).
    """

    def __init__(self, graph: RouteGraph, window: int):
        tree = PathTree(graph)
        self.window, self.tree = window, tree
        self.last = [tree.level(t)[0] for t in range(window)]
        self.windows = tree.history(window - 1, np.arange(len(self.last[-1])), window)
        self.into, self.out_of, self.parent, self.share = [None], [None], [None], [None]
        for t in range(1, window + 1):
            last, parent = tree.level(t)
            continuations = np.bincount(parent, minlength=len(tree.level(t - 1)[0]))
            if t < window:  # while the windows grow, a walk's child is a state of its own
                target, size = np.arange(len(last)), len(last)
            else:  # a walk of L + 1 nodes moves into the window of its last L
                target, size = self._index(tree.history(t, np.arange(len(last)), window)), len(self.last[-1])
            into = sp.csr_matrix((1.0 / continuations[parent], (target, parent)), shape=(size, len(continuations)))
            self.into.append(into)
            self.out_of.append(into.T.tocsr())
            self.parent.append(parent if t < window else None)
            self.share.append(1.0 / continuations[parent] if t < window else None)
        # the first step's states are the nodes themselves, in order: its emissions need no gather
        self.nodes_in_order = np.array_equal(self.last[0], np.arange(graph.num_nodes))

    def _index(self, walks: np.ndarray) -> np.ndarray:
        """State of step ``window - 1`` of each walk (n, window) of the tree."""
        index = walks[:, 0].astype(np.int64)
        num = self.tree.graph.num_nodes
        for t in range(1, walks.shape[1]):
            last, parent = self.tree.level(t)
            keys = parent.astype(np.int64) * num + last
            order = np.argsort(keys, kind="stable")
            index = order[np.searchsorted(keys[order], index * num + walks[:, t])]
        return index

    def level(self, step: int) -> int:
        return min(step, self.window - 1)

    def transition(self, step: int) -> int:
        """Index into ``into`` / ``out_of`` of the transition into ``step`` (>= 1)."""
        return min(step, self.window)

    def walk(self, step: int, state: np.ndarray) -> np.ndarray:
        """(n, min(step + 1, window)) nodes of the states ``state`` of ``step``, oldest first."""
        if step >= self.window - 1:
            return self.windows[state]
        return self.tree.history(step, state, step + 1)


class Emission:
    """log p(q | n) for queries (K, D) and maps (K, D): for each map a softmax over all K queries.

    ``scale``: the median distance from a map to its nearest query (nearest other, where one equals it);
    ``temperature``: T in embedding units; ``sinkhorn``: iterations of Sinkhorn's balancing after the
    inverted softmax (0: none): p(q | n) = exp(-d(q, m_n) / T + u_q) / Z_n, with the query weights u (K,)
    chosen so that every query's kernel sums to one over the maps, then the Z_n renormalised over queries
    (each area has one query per map: the balanced kernel is the doubly stochastic one). u_q is constant
    within a step, so it moves the evidence, not the posterior's shape.
    The per-map normalisers (and the scale) come from float32 BLAS blocks; the emissions themselves are
    float64 through ``geoloc.evaluation.distances`` (the same bits in a block and in pairs).
    """

    def __init__(self, maps: np.ndarray, queries: np.ndarray, temperature: float, scale: float | None = None,
                 sinkhorn: int = 0, threads: int = 1):
        # One BLAS thread: the products are ~1 MB blocks, where a second OpenBLAS thread spins more than it helps
        # (2.6x the CPU on a loaded 2-core machine; docs/performance.md); ``threads`` share the blocks instead
        with threadpool_limits(1, user_api="blas"):
            self._build(maps, queries, temperature, scale, sinkhorn, threads)

    def _build(self, maps, queries, temperature, scale, sinkhorn, threads) -> None:
        self.maps, self.queries, self.map_t = rows(maps), rows(queries), transposed(maps)
        blocks = functools.partial(_squared_blocks, threads=threads)
        if scale is None:  # evenly spaced maps (at most SCALE_MAPS) say it as well as all of them
            some = np.unique(np.linspace(0, len(maps) - 1, min(len(maps), SCALE_MAPS)).astype(np.int64))
            scale = float(np.median(np.sqrt(blocks(self.maps[some], self.queries, _positive_min))))
        if not scale > 0:
            raise InputError(f"hmm: the emission scale must be positive, got {scale!r} (maps equal to queries?)")
        self.scale = float(scale)
        self.temperature = float(temperature) * self.scale
        factor = np.float32(-1.0 / self.temperature)

        # Sinkhorn on a small area balances the kernel held in memory (two products per round), else in passes
        in_memory = sinkhorn and len(maps) * len(queries) <= KERNEL_CELLS
        kernel = np.empty((len(maps), len(queries)), np.float32) if in_memory else None
        shifts = np.empty(len(maps))

        def log_sum_exp(squared: np.ndarray, rows: slice) -> np.ndarray:
            shift = np.sqrt(squared.min(axis=1)) * factor  # the largest logit of each map
            logits = np.sqrt(squared, out=squared)
            logits *= factor
            logits -= shift[:, None]
            np.exp(logits, out=logits)  # exp(-(d - d_min) / T): the map's kernel (rows of ``kernel``), largest 1
            shifts[rows] = shift
            return np.log(logits.sum(axis=1, dtype=np.float64)) + shift

        self.log_norm = blocks(self.maps, self.queries, log_sum_exp, into=kernel)  # (K,) log Z_n
        self.query_weight = None  # (K,) u_q, with sinkhorn > 0
        if kernel is not None:
            sinkhorn = self._balance(kernel, shifts, sinkhorn)

        def weighted_log_sum_exp(weights: np.ndarray):
            weights = weights.astype(np.float32)

            def reduce(squared: np.ndarray, rows: slice) -> np.ndarray:
                logits = np.sqrt(squared, out=squared)
                logits *= factor
                logits += weights
                shift = logits.max(axis=1)
                logits -= shift[:, None]
                return np.log(np.exp(logits, out=logits).sum(axis=1, dtype=np.float64)) + shift
            return reduce

        for _ in range(sinkhorn):  # one pass over queries (u), one over maps (Z), each recomputing the distances
            self.query_weight = -blocks(self.queries, self.maps, weighted_log_sum_exp(-self.log_norm))
            self.log_norm = blocks(self.maps, self.queries, weighted_log_sum_exp(self.query_weight))

    def _balance(self, kernel: np.ndarray, shifts: np.ndarray, rounds: int) -> int:
        """Sinkhorn's rounds on the kernel (K maps, K queries) exp(-(d - d_min) / T) of each map, whose log is the
        logit less ``shifts`` (K,); returns the rounds left to the passes (all of them if a query's kernel
        underflows in float32, none otherwise)."""
        log_norm = self.log_norm
        for _ in range(rounds):
            mass = np.exp(shifts - log_norm).astype(np.float32) @ kernel  # (queries,) sum over maps of p(q | n)
            if not (np.isfinite(mass).all() and mass.min() > 1e-30):
                return rounds
            weight = -np.log(mass.astype(np.float64))
            log_norm = np.log((kernel @ np.exp(weight).astype(np.float32)).astype(np.float64)) + shifts
        self.query_weight, self.log_norm = weight, log_norm
        return 0

    def block(self, query_ids: np.ndarray) -> np.ndarray:
        """(R, K) log p(q | n) - u_q of the queries ``query_ids`` (R,) at every node (u_q: ``weight``)."""
        return self.vectors(self.queries[query_ids])

    def vectors(self, queries: np.ndarray) -> np.ndarray:
        """(R, K) log p(q | n) - u_q of query embeddings (R, D) at every node (normalised over the area's queries).

        The query's weight u_q is left out: constant within a step, it changes the evidence, not the posterior,
        so a query sequence is filtered with the same bits as the area's queries at the same places."""
        out = l2_matrix(self.map_t, queries)
        out *= -1.0 / self.temperature
        out -= self.log_norm
        return out

    def pairs(self, query_ids: np.ndarray, nodes: np.ndarray) -> np.ndarray:
        """(N,) log p(q | n) - u_q of given (query, node) pairs, equal to the matching entries of ``block``."""
        return l2_pairs(self.maps, nodes, self.queries, query_ids) * (-1.0 / self.temperature) - self.log_norm[nodes]

    def weight(self, query_ids: np.ndarray) -> np.ndarray:
        """(R,) u_q of the area's queries ``query_ids`` (zeros without Sinkhorn)."""
        return np.zeros(len(query_ids)) if self.query_weight is None else self.query_weight[query_ids]

    def sequence_weight(self, logits: np.ndarray) -> np.ndarray:
        """(R,) u_q of queries not in the area, from their ``vectors`` (R, K): what balances each over the maps."""
        if self.query_weight is None:
            return np.zeros(len(logits))
        shift = logits.max(axis=1)
        return -(np.log(np.exp(logits - shift[:, None]).sum(axis=1)) + shift)


def _positive_min(squared: np.ndarray, rows: slice) -> np.ndarray:
    """The smallest positive entry of each row (a query equal to its map says nothing of the scale)."""
    low = squared.min(axis=1)
    zero = np.flatnonzero(low == 0)
    if len(zero):
        low[zero] = np.where(squared[zero] > 0, squared[zero], np.inf).min(axis=1)
    return low


def _squared_blocks(maps: np.ndarray, queries: np.ndarray, reduce, into: np.ndarray | None = None,
                    threads: int = 1) -> np.ndarray:
    """(B,) ``reduce(squared distances (b, Q) float32, rows)`` of maps (B, D) to all queries (Q, D), in blocks.

    |m - q|^2 as one float32 product of [m, |m|^2, 1] and [-2q, 1, |q|^2] (BLAS), clipped at 0. A block is ~1 MB,
    so that ``reduce``'s passes over it stay in the core's cache (1,024-row blocks of 20 MB ran the passes 1.3x
    slower); ``rows`` is the block's slice of the maps. into: a (B, Q) float32 array whose rows hold each block
    (and what ``reduce`` leaves in it), else each thread reuses one buffer (a fresh 20 MB array per block cost
    its page faults). threads: the blocks are shared out to this many threads (each block is one thread's).
    """
    m32 = np.hstack([maps, np.einsum("ij,ij->i", maps, maps)[:, None], np.ones((len(maps), 1))]).astype(np.float32)
    q32 = np.hstack([-2.0 * queries, np.ones((len(queries), 1)), np.einsum("ij,ij->i", queries, queries)[:, None]])
    q32 = np.ascontiguousarray(q32.T, dtype=np.float32)
    rows_per_block = max(16, (1 << 18) // max(len(queries), 1))
    out = np.empty(len(maps))

    def run(starts: range) -> None:
        buffer = None if into is not None else np.empty((min(rows_per_block, len(maps)), len(queries)), np.float32)
        for lo in starts:
            hi = min(lo + rows_per_block, len(maps))
            squared = into[lo:hi] if into is not None else buffer[: hi - lo]
            np.matmul(m32[lo:hi], q32, out=squared)
            out[lo:hi] = reduce(np.maximum(squared, 0.0, out=squared), slice(lo, hi))

    starts = range(0, len(maps), rows_per_block)
    threads = max(1, min(threads, len(starts)))
    if threads == 1:
        run(starts)
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(run, [starts[i::threads] for i in range(threads)]))
    return out


def check_hmm(temperature: float, window: int | None, overlap: int, sinkhorn: int = 0) -> int:
    """Validate the HMM parameters; returns the window length (InputError naming the parameter at fault)."""
    if isinstance(temperature, bool) or not isinstance(temperature, int | float) or not temperature > 0:
        raise InputError(f"hmm.temperature must be a positive number, got {temperature!r}")
    if isinstance(sinkhorn, bool) or not isinstance(sinkhorn, int) or sinkhorn < 0:
        raise InputError(f"hmm.sinkhorn must be a non-negative integer (balancing iterations), got {sinkhorn!r}")
    window = overlap if window is None else window
    if isinstance(window, bool) or not isinstance(window, int) or window < overlap:
        raise InputError(f"hmm.window must be an integer >= overlap ({overlap}) or null, got {window!r}")
    return int(window)


def hmm_route_localization(
    map_embeddings: np.ndarray,
    query_embeddings: np.ndarray,
    neighbor_ptr: np.ndarray,
    neighbor_idx: np.ndarray,
    routes: np.ndarray,
    *,
    temperature: float = DEFAULT_TEMPERATURE,
    window: int | None = None,
    culling: float | None = None,
    min_candidates: int = 100,
    overlap: int = 5,
    scale: float | None = None,
    sinkhorn: int = DEFAULT_SINKHORN,
    progress: bool = False,
    dense_fraction: float = 0.25,
    threads: int | None = None,
) -> HMMRouteLocalization:
    """Localise each test route with the forward filter (see the module docstring).

    map_embeddings, query_embeddings: (K, D); neighbor_ptr (K + 1,), neighbor_idx (E,): the directed
    street graph; routes (R, T); temperature: in units of ``scale`` (None: the median distance from a
    map to its nearest query); window: states are the last ``window`` nodes (None: ``overlap``);
    sinkhorn: balancing iterations of the emission kernel (``Emission``; 0: the inverted softmax alone);
    culling: percentage of windows kept per step (None: none); dense_fraction: the filter goes flat
    once fewer than this share of the (routes x windows) matrix are candidates (0: never); threads: the
    emission's blocks and the routes are shared out to this many threads (None: one per core, at most
    ``MAX_THREADS``; route parts of at least ``MIN_ROUTES_PER_THREAD``). Routes are independent: the same
    candidates and verdicts whatever the count (a part may go flat a step earlier: evidence equal to rounding).
    """
    cores = _thread_count(threads)
    culling, emission, chain, routes = _prepare(map_embeddings, query_embeddings, neighbor_ptr, neighbor_idx, routes,
                                                temperature, window, culling, min_candidates, overlap, scale,
                                                sinkhorn, cores)
    parts = np.array_split(np.arange(len(routes)), max(1, min(cores, len(routes) // MIN_ROUTES_PER_THREAD)))
    outs = [_Outcome(routes[part], overlap, len(emission.maps)) for part in parts]
    bar = tqdm(total=routes.shape[1] * len(parts), desc="hmm route search", unit="step", disable=not progress,
               leave=False)
    with bar:
        if len(parts) == 1:
            _search(chain, emission, outs[0], culling, min_candidates, dense_fraction, bar)
        else:  # numpy releases the GIL in its array loops: the parts' steps overlap on the cores
            with ThreadPoolExecutor(len(parts)) as pool:
                list(pool.map(lambda o: _search(chain, emission, o, culling, min_candidates, dense_fraction, bar),
                              outs))
    out = _Outcome.joined(outs, routes)
    return HMMRouteLocalization(out.success, out.best_node, out.num_candidates, culling, min_candidates, overlap,
                                log_evidence=out.evidence, temperature=emission.temperature, scale=emission.scale)


def _thread_count(threads: int | None) -> int:
    """``threads`` validated; None: this process's cores, at most ``MAX_THREADS``."""
    if threads is None:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        return max(1, min(cores, MAX_THREADS))
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise InputError(f"hmm: threads must be a positive integer or None, got {threads!r}")
    return threads


def _search(chain: WindowChain, emission: Emission, out: _Outcome, culling: float | None, min_candidates: int,
            dense_fraction: float, bar) -> None:
    """The filter over all steps of the routes ``out.routes`` (R, T): dense, then flat once culling has thinned it."""
    routes = out.routes
    alpha = None
    for step in range(routes.shape[1]):
        alpha = _dense_step(chain, emission, routes, step, alpha, out)
        counts = np.count_nonzero(alpha, axis=1)
        if culling is not None:
            counts = _cull_dense(alpha, counts, keep_count(counts, culling, min_candidates))
        out.record(step, counts, chain.walk(step, np.argmax(alpha, axis=1)), counts > 0)
        bar.update(1)
        if culling is not None and step + 1 < routes.shape[1] and counts.sum() < dense_fraction * alpha.size:
            route, state = np.nonzero(alpha)
            _flat_filter(chain, emission, routes, step + 1, (route, state, alpha[route, state]), out,
                         culling, min_candidates, bar)
            break


def filter_route(map_embeddings: np.ndarray, query_embeddings: np.ndarray, neighbor_ptr: np.ndarray,
                 neighbor_idx: np.ndarray, route: np.ndarray | None = None, *, sequence: np.ndarray | None = None,
                 temperature: float = DEFAULT_TEMPERATURE, window: int | None = None, culling: float | None = None,
                 min_candidates: int = 100, overlap: int = 5, scale: float | None = None,
                 sinkhorn: int = DEFAULT_SINKHORN, threads: int | None = None):
    """The filter along one route, step by step (for pictures): yields the candidate windows' walks (n, w)
    and their probabilities (n,) after each step, as ``hmm_route_localization`` holds them.

    The route's queries are ``query_embeddings[route]`` for a route (T,) of node ids, or ``sequence`` (T, D):
    query embeddings of panoramas taken along an unknown route (the area's ``query_embeddings`` still give
    the emission's normalisers and scale).
    """
    if (route is None) == (sequence is None):
        raise InputError("filter_route: give either a route (T,) of node ids or a query sequence (T, D)")
    routes = None if route is None else np.asarray(route)[None, :]
    culling, emission, chain, routes = _prepare(map_embeddings, query_embeddings, neighbor_ptr, neighbor_idx,
                                                routes, temperature, window, culling, min_candidates, overlap, scale,
                                                sinkhorn, _thread_count(threads))
    if sequence is not None:
        sequence = rows(sequence)
        if sequence.ndim != 2 or sequence.shape[1] != emission.maps.shape[1] or not np.isfinite(sequence).all():
            raise InputError(f"the query sequence must be a finite (T, {emission.maps.shape[1]}) array, "
                             f"got {sequence.shape}")
        routes = np.zeros((1, len(sequence)), dtype=np.int64)  # no truth: only the evidence is kept in ``out``
    out = _Outcome(routes, overlap, len(emission.maps))
    alpha = None
    for step in range(routes.shape[1]):
        log_e = None if sequence is None else emission.vectors(sequence[step : step + 1])
        alpha = _dense_step(chain, emission, routes, step, alpha, out, log_e)
        if culling is not None:
            counts = np.count_nonzero(alpha, axis=1)
            _cull_dense(alpha, counts, keep_count(counts, culling, min_candidates))
        alive = np.flatnonzero(alpha[0])
        yield chain.walk(step, alive), alpha[0, alive]


def _prepare(map_embeddings, query_embeddings, neighbor_ptr, neighbor_idx, routes, temperature, window, culling,
             min_candidates, overlap, scale, sinkhorn, threads=1):
    """Validated parameters, the emission model (its blocks on ``threads`` threads), the window chain and the
    routes (R, T) int64."""
    culling = check_culling(culling, min_candidates, overlap)
    window = check_hmm(temperature, window, overlap, sinkhorn)
    maps, queries = np.asarray(map_embeddings), np.asarray(query_embeddings)
    if maps.ndim != 2 or queries.shape != maps.shape or not (np.isfinite(maps).all() and np.isfinite(queries).all()):
        raise InputError(f"map_embeddings {maps.shape} and query_embeddings {queries.shape} must be finite (K, D) "
                         "arrays of the same shape")
    graph = check_graph(neighbor_ptr, neighbor_idx, len(maps))
    routes = None if routes is None else check_routes(routes, graph)
    emission = Emission(maps, queries, temperature, scale, sinkhorn, threads)
    return culling, emission, WindowChain(graph, window), routes


class _Outcome:
    """The (R, T) results being filled in, and each route's log evidence (R,)."""

    def __init__(self, routes: np.ndarray, overlap: int, num_nodes: int):
        num_routes, steps = routes.shape
        self.routes, self.overlap = routes, overlap
        self.success = np.zeros((num_routes, steps), dtype=bool)
        self.best_node = np.full((num_routes, steps), -1, dtype=np.int64)
        self.num_candidates = np.zeros((num_routes, steps), dtype=np.int64)
        self.evidence = np.full(num_routes, -np.log(num_nodes))

    @classmethod
    def joined(cls, parts: list[_Outcome], routes: np.ndarray) -> _Outcome:
        """The outcome of all ``routes`` (R, T) from those of consecutive parts of them."""
        if len(parts) == 1:
            return parts[0]
        out = cls.__new__(cls)
        out.routes, out.overlap = routes, parts[0].overlap
        for name in ("success", "best_node", "num_candidates", "evidence"):
            setattr(out, name, np.concatenate([getattr(part, name) for part in parts]))
        return out

    def add_evidence(self, total: np.ndarray, shift: np.ndarray, routes: slice | np.ndarray = slice(None)) -> None:
        with np.errstate(divide="ignore"):
            self.evidence[routes] += np.log(total) + shift

    def record(self, step: int, counts: np.ndarray, top_walks: np.ndarray, alive: np.ndarray,
               routes: slice | np.ndarray = slice(None)) -> None:
        """Step ``step`` of the routes ``routes``: their candidate counts and top states' walks (n, w)."""
        width = min(self.overlap, step + 1)
        guess = top_walks[:, -width:]
        truth = self.routes[routes, step + 1 - width : step + 1]
        self.num_candidates[routes, step] = counts
        self.best_node[routes, step] = np.where(alive, guess[:, -1], -1)
        self.success[routes, step] = alive & (guess == truth).all(axis=1)


def _dense_step(chain: WindowChain, emission: Emission, routes, step: int, alpha, out: _Outcome,
                block: np.ndarray | None = None) -> np.ndarray:
    """alpha (R, S_step) after ``step``: the transition, the emission, renormalised (evidence added to ``out``).

    block: (R, K) log emissions (less u_q) of the step's queries (None: those of ``routes[:, step]``)."""
    if block is None:
        block, weight = emission.block(routes[:, step]), emission.weight(routes[:, step])
    else:
        weight = emission.sequence_weight(block)
    if step == 0 and chain.nodes_in_order:
        new = block if block.flags.writeable else block.copy()
    else:
        new = np.take(block, chain.last[chain.level(step)], axis=1)
    shift = new.max(axis=1)
    new -= shift[:, None]
    np.exp(new, out=new)
    if step > 0:
        into = chain.transition(step)
        if chain.parent[into] is not None:  # one parent per state: alpha_t = e_t * alpha_{t-1}[parent] * share
            prior = np.take(alpha, chain.parent[into], axis=1)
            prior *= chain.share[into]
        else:
            prior = (chain.into[into] @ alpha.T).T
        new *= prior
    total = new.sum(axis=1)
    out.add_evidence(total, shift + weight)
    new /= np.where(total > 0, total, 1.0)[:, None]
    return new


def _cull_dense(alpha: np.ndarray, counts: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Zero all but the ``keep[r]`` most probable windows of each route r of alpha (R, S) (ties: lower ids)."""
    over = np.flatnonzero(keep < counts)
    if len(over) == len(alpha):  # every route over its quota (the first step): in place
        alpha *= _top_rows(alpha, keep)
    elif len(over):
        alpha[over] *= _top_rows(alpha[over], keep[over])
    return np.minimum(counts, keep)


def _flat_filter(chain: WindowChain, emission: Emission, routes, first_step: int, state, out: _Outcome,
                 culling: float, min_candidates: int, bar) -> None:
    """Continue the filter from ``first_step`` on flat candidates (route, window, probability) sorted by route."""
    num_routes, steps = routes.shape
    route, window, prob = state
    for step in range(first_step, steps):
        move = chain.out_of[chain.transition(step)]
        children = move[window]  # the candidates' rows of the transition (scipy's row gather: 1.7x a ragged one)
        degree = np.diff(children.indptr)
        route, window, prob = np.repeat(route, degree), children.indices, np.repeat(prob, degree) * children.data
        if step >= chain.window:  # windows that drop different first nodes merge; while they grow, a child is unique
            size = move.shape[1]
            keys, prob = _merge(route.astype(np.int64) * size + window, prob)
            route, window = np.divmod(keys, size)
        log_e = emission.pairs(routes[route, step], chain.last[chain.level(step)][window])
        starts = np.flatnonzero(np.r_[True, route[1:] != route[:-1]]) if len(route) else np.zeros(0, np.int64)
        lengths, owners = np.diff(np.r_[starts, len(route)]), route[starts]
        shift = np.maximum.reduceat(log_e, starts) if len(route) else np.zeros(0)
        log_e -= np.repeat(shift, lengths)
        prob *= np.exp(log_e, out=log_e)
        total = np.add.reduceat(prob, starts) if len(route) else np.zeros(0)
        dead = np.ones(num_routes, dtype=bool)
        dead[owners] = False
        out.evidence[dead] = -np.inf
        out.add_evidence(total, shift + emission.weight(routes[owners, step]), owners)
        prob /= np.repeat(np.where(total > 0, total, 1.0), lengths)
        counts = np.zeros(num_routes, dtype=np.int64)
        counts[owners] = lengths
        keep = keep_count(counts, culling, min_candidates)
        if (keep < counts).any():
            kept = _keep_most_probable(prob, counts, keep)
            route, window, prob = route[kept], window[kept], prob[kept]
            counts = np.minimum(counts, keep)
        top = _first_max(route, prob, num_routes)
        alive = top >= 0
        walks = np.zeros((num_routes, min(step + 1, chain.window)), dtype=np.int64)
        walks[alive] = chain.walk(step, window[top[alive]])
        out.record(step, counts, walks, alive)
        bar.update(1)


def _merge(keys: np.ndarray, prob: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct keys (n,) int64 >= 0, sorted, and the sum of ``prob`` over each, in input order (the bits of
    ``np.bincount``). One sort of the keys packed with their positions (numpy's SIMD sort of int64 values is ~3x
    its argsort, which ``np.unique`` runs), else a stable argsort where the keys are too large to pack."""
    if not len(keys):
        return keys, prob
    bits = max(1, (len(keys) - 1).bit_length())
    if int(keys.max()) < 1 << (62 - bits):
        packed = np.sort((keys << bits) | np.arange(len(keys)))
        ordered, order = packed >> bits, packed & ((1 << bits) - 1)
    else:
        order = np.argsort(keys, kind="stable")
        ordered = keys[order]
    starts = np.flatnonzero(np.r_[True, ordered[1:] != ordered[:-1]])
    return ordered[starts], np.add.reduceat(prob[order], starts)


def _keep_most_probable(prob: np.ndarray, counts: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Mask of the ``keep[r]`` most probable candidates of each route r (flat, sorted by route, then window id).

    The routes over their quota are laid out as rows padded with -inf and cut by ``_top_rows``: equal
    probabilities at the cut keep the lower window id.
    """
    mask = np.ones(len(prob), dtype=bool)
    over = np.flatnonzero(keep < counts)
    if not len(over):
        return mask
    at = np.flatnonzero(np.repeat(keep < counts, counts))  # the candidates of those routes, in order
    row, col = np.repeat(np.arange(len(over)), counts[over]), ragged_arange(counts[over])
    padded = np.full((len(over), int(counts[over].max())), -np.inf)
    padded[row, col] = prob[at]
    mask[at] = _top_rows(padded, keep[over])[row, col]
    return mask


def _top_rows(values: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Mask (n, C) of the ``keep[i]`` largest entries of each row i of values (n, C); equals at the cut: the first.

    One row-wise sort finds every row's cut (numpy's SIMD sort; a partition per row in a Python loop cost 5-10x
    more at 500 routes); ties at the cut, rare with continuous probabilities, are resolved by a running count."""
    width = values.shape[1]
    keep = np.asarray(keep, dtype=np.int64)
    cut = np.sort(values, axis=1)[np.arange(len(values)), np.clip(width - keep, 0, width - 1)][:, None]
    mask = values > cut
    need = keep - mask.sum(axis=1)  # entries equal to the cut still to take
    equal = values == cut
    tied = np.flatnonzero(equal.sum(axis=1) > need)
    if len(tied):  # more equals than places: the first ones in column order
        equal[tied] &= np.cumsum(equal[tied], axis=1) <= need[tied, None]
    mask |= equal
    mask[keep <= 0] = False
    return mask


def _first_max(route: np.ndarray, prob: np.ndarray, num_routes: int) -> np.ndarray:
    """(R,) position of each route's most probable candidate (the first of equals; -1 for none)."""
    top = np.full(num_routes, -1, dtype=np.int64)
    if not len(route):
        return top
    starts = np.flatnonzero(np.r_[True, route[1:] != route[:-1]])
    best = np.maximum.reduceat(prob, starts)
    hits = np.flatnonzero(prob == np.repeat(best, np.diff(np.r_[starts, len(route)])))
    first = hits[np.r_[True, route[hits][1:] != route[hits][:-1]]]
    top[route[first]] = first
    return top
