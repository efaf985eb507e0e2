"""Single-image retrieval: where does each query's true map rank among all of the area's maps?

A query is localised within the top k when its true map (query i <-> map i unless ``truth`` says
otherwise) is among the k maps nearest to it in L2. Recall@k is the share of such queries, in %;
top-1 % is recall at k = ceil(N / 100) for N maps, and a top-k % curve is recall at
k = ceil(N * p / 100) for several p.

Ties are broken deterministically: another map at exactly the same distance ranks before the true
map when its index is smaller, as a stable sort of the distances would place it.

Exactness: the search goes through FAISS (``geoloc.evaluation.search``), whose flat index is exact
but computes in float32. For a flat index every candidate whose float32 distance is within a
rounding bound of the true map's is rechecked in float64 (direct differences), and a query whose
list could hide a closer map is recounted against all maps, so the ranks equal those of an exact
float64 search. An IVF-PQ index ranks by its approximate distances instead (documented recall loss).

The published top-1 % quirk: the authors' ``get_recall`` (from PointNetVLAD) adds up hits per
0-based position and reads the cumulative recall at index ``round(N / 100)``, which for N = 5,000
is index 50, i.e. the first 51 positions: top-51, not top-50. geoloc computes k = ceil(N / 100)
exactly; the published README figures for Union Square (e.g. 94.40 for the "2d" model) are the
exact top-50 values, where index 50 would have given 94.54.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import faiss
import numpy as np
from tqdm.auto import tqdm

from geoloc.errors import InputError
from geoloc.evaluation.distances import l2_pairs, rows
from geoloc.evaluation.search import SearchConfig, build_index, search

_EPS32 = float(np.finfo(np.float32).eps)
# Result entries (queries x k) handled per chunk, so that a top-1 % search of 1M maps stays small.
_CHUNK_ENTRIES = 1 << 24


@dataclass(frozen=True)
class TruthRanks:
    """0-based rank of each query's true map (Q,); ``k_max`` stands for "not among the first k_max"."""

    ranks: np.ndarray
    k_max: int
    num_maps: int

    @property
    def num_queries(self) -> int:
        return len(self.ranks)

    def recall(self, k: int) -> float:
        """Recall@k in % (k <= k_max, or k >= N where every query succeeds)."""
        if k >= self.num_maps:
            return 100.0
        if k > self.k_max:
            raise InputError(f"recall@{k} needs ranks searched to k >= {k}, these went to {self.k_max}")
        return 100.0 * float(np.mean(self.ranks < k))

    def recall_curve(self, ks: Sequence[int]) -> np.ndarray:
        """(n,) recall in % at each k of ``ks``."""
        return np.array([self.recall(int(k)) for k in ks])

    def top_percent_curve(self, percents: Sequence[float]) -> np.ndarray:
        """(n,) recall in % at k = ceil(N * p / 100) for each p of ``percents``."""
        return self.recall_curve([top_percent_k(self.num_maps, p) for p in percents])


def top_percent_k(num_maps: int, percent: float) -> int:
    """k = ceil(N * percent / 100), computed in exact decimal arithmetic (1 % of 5,000 is 50)."""
    return max(1, math.ceil(Fraction(str(percent)) * num_maps / 100))


def _squared_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Exact float64 squared distances of rows a[i], b[i] (n, D): the same bits for the same pair."""
    ids = np.arange(len(a))
    return l2_pairs(rows(a), ids, rows(b), ids, squared=True)


def truth_ranks(
    maps: np.ndarray,
    queries: np.ndarray,
    k_max: int,
    *,
    truth: np.ndarray | None = None,
    config: SearchConfig | None = None,
    index=None,
    progress: bool = False,
) -> TruthRanks:
    """Rank of each query's true map among all ``maps`` (N, D) for ``queries`` (Q, D).

    truth: (Q,) index of each query's true map (default: query i <-> map i);
    k_max: ranks are exact below k_max and k_max otherwise;
    config / index: the FAISS search (a prebuilt ``index`` over ``maps`` is used as it is).
    """
    maps = np.asarray(maps)
    queries = np.asarray(queries)
    if maps.ndim != 2 or queries.ndim != 2 or maps.shape[1] != queries.shape[1] or not len(maps):
        raise InputError(f"maps {maps.shape} and queries {queries.shape} must be (N, D) and (Q, D) with the same D")
    num_maps = len(maps)
    truth = np.arange(len(queries)) if truth is None else np.asarray(truth, dtype=np.int64)
    if truth.shape != (len(queries),) or (len(truth) and (truth.min() < 0 or truth.max() >= num_maps)):
        raise InputError(f"truth must be {len(queries)} map indices in [0, {num_maps})")
    if k_max < 1:
        raise InputError(f"k_max must be at least 1, got {k_max}")
    k_max = min(int(k_max), num_maps)
    config = config or SearchConfig()
    if index is None:
        index = build_index(maps, config)
    elif index.metric_type != faiss.METRIC_L2 or index.ntotal != num_maps:
        raise InputError(f"the search index must be an L2 index over the {num_maps} maps")
    exact = isinstance(index, faiss.IndexFlatL2)
    # A few extra neighbours, so that near-ties at the k_max boundary are seen and rechecked.
    k_search = min(num_maps, k_max + 8)
    # Largest squared map norm for the rounding bound (in the maps' own precision: a bound, not a result).
    max_norm = max(float(np.einsum("ij,ij->i", part, part).max()) for part in _blocks(maps, cast=False)) * 1.001
    chunks = -(-len(queries) * k_search // _CHUNK_ENTRIES)
    chunk = max(1, -(-len(queries) // max(chunks, 1)))
    ranks = np.empty(len(queries), dtype=np.int64)
    for lo in tqdm(range(0, len(queries), chunk), desc="retrieval", unit="chunk", disable=not progress, leave=False):
        hi = min(lo + chunk, len(queries))
        dist, ids = search(index, queries[lo:hi], k_search)
        if exact:
            ranks[lo:hi] = _exact_ranks(maps, queries[lo:hi], truth[lo:hi], dist, ids, max_norm, k_max)
        else:
            ranks[lo:hi] = _listed_ranks(dist, ids, truth[lo:hi], k_max)
    return TruthRanks(np.minimum(ranks, k_max), k_max, num_maps)


def _listed_ranks(dist: np.ndarray, ids: np.ndarray, truth: np.ndarray, k_max: int) -> np.ndarray:
    """Ranks from an approximate list: position of the truth by (distance, index); k_max if absent."""
    hit = ids == truth[:, None]
    found = hit.any(axis=1)
    at = np.where(found, hit.argmax(axis=1), 0)
    own = dist[np.arange(len(truth)), at][:, None]
    before = (ids >= 0) & ~hit & ((dist < own) | ((dist == own) & (ids < truth[:, None])))
    return np.where(found, before.sum(axis=1), k_max)


def _exact_ranks(maps, queries, truth, dist, ids, max_norm: float, k_max: int) -> np.ndarray:
    """Exact float64 ranks from a float32 flat-search list (Q, k) with near-ties rechecked."""
    num_maps, dims = maps.shape
    own = _squared_rows(maps[truth], queries)
    q_norm = np.einsum("ij,ij->i", queries, queries, dtype=np.float64)
    # Bound on |float32 FAISS - exact| for squared L2: dot-product rounding plus the float32 inputs.
    tol = (2 * dims + 14) * _EPS32 * (q_norm + max_norm) + 1e-30
    f = dist.astype(np.float64)
    other = (ids >= 0) & (ids != truth[:, None])
    sure = other & (f < (own - tol)[:, None])
    unsure = other & (np.abs(f - own[:, None]) <= tol[:, None])
    rows, cols = np.nonzero(unsure)
    cand = ids[rows, cols]
    d2 = _squared_rows(maps[cand], queries[rows])
    closer = (d2 < own[rows]) | ((d2 == own[rows]) & (cand < truth[rows]))
    ranks = sure.sum(axis=1) + np.bincount(rows[closer], minlength=len(truth))
    # The list holds every map that could be closer unless its last entry is within tol of the truth.
    covered = (ids.shape[1] == num_maps) | (f[:, -1] > own + tol)
    for i in np.flatnonzero(~covered & (ranks < k_max)):
        ranks[i] = _full_rank(maps, queries[i], truth[i], own[i])
    return ranks


def _blocks(maps: np.ndarray, block: int = 1 << 16, cast: bool = True):
    """Consecutive blocks of rows, as float64 when ``cast`` (never the whole map array at once)."""
    for lo in range(0, len(maps), block):
        yield maps[lo : lo + block].astype(np.float64) if cast else maps[lo : lo + block]


def _full_rank(maps: np.ndarray, query: np.ndarray, truth: int, own: float, block: int = 1 << 16) -> int:
    """Exact rank of map ``truth`` for one query (D,) against all maps, in blocks of maps."""
    count, lo = 0, 0
    for part in _blocks(maps, block):
        d2 = _squared_rows(part, np.broadcast_to(query, part.shape))
        idx = np.arange(lo, lo + len(part))
        count += int(np.count_nonzero((d2 < own) | ((d2 == own) & (idx < truth))))
        lo += len(part)
    return count


def retrieval_summary(
    maps: np.ndarray,
    queries: np.ndarray,
    ks: Sequence[int] = (1, 5, 10),
    percent: float = 1.0,
    *,
    truth: np.ndarray | None = None,
    config: SearchConfig | None = None,
    ranks: TruthRanks | None = None,
) -> dict[str, float | int]:
    """``{"recall@1": .., "recall@5": .., "recall@10": .., "recall@1%": .., "k@1%": .., "num_queries": ..}``.

    Recall in %; ``k@1%`` is the k of the top-1 % figure (ceil(N / 100)). ``truth`` as for
    ``truth_ranks``; ``ranks`` reuses a search already made.
    """
    k_pct = top_percent_k(len(maps), percent)
    if ranks is None:
        ranks = truth_ranks(maps, queries, max(max(ks), k_pct), truth=truth, config=config)
    out: dict[str, float | int] = {f"recall@{k}": ranks.recall(k) for k in ks}
    out[f"recall@{percent:g}%"] = ranks.recall(k_pct)
    out[f"k@{percent:g}%"] = k_pct
    out["num_queries"] = ranks.num_queries
    return out
