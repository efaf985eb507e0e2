"""Exact L2 distances that give every (query, point) pair the same bits whatever the batch shape.

Route localisation sorts running sums of distances and resolves ties between equal sums, so one
pair must always get the same float64 value: from a dense block, from a gather of candidate pairs,
and when an order is recomputed from a route's history. BLAS (``|a|^2 + |b|^2 - 2 a.b``) and
numpy reductions change their summation order with the shapes, so the squares are accumulated here
one dimension at a time, in dimension order, as plain element-wise float64 operations. Written by
hand because no library offers a shape-independent pairwise kernel; FAISS (float32) serves the
large retrieval searches instead (``geoloc.evaluation.search``).
"""

from __future__ import annotations

import numpy as np


def rows(points: np.ndarray) -> np.ndarray:
    """(N, D) embeddings as C-contiguous float64, the layout ``l2_pairs`` reads."""
    return np.ascontiguousarray(points, dtype=np.float64)


def transposed(points: np.ndarray) -> np.ndarray:
    """(N, D) embeddings -> (D, N) contiguous float64, the layout ``l2_matrix`` reads."""
    return np.ascontiguousarray(np.asarray(points, dtype=np.float64).T)


# Work in cache-sized blocks: the kernels are memory-bound, blocking makes them 2-4x faster.
_BLOCK = 1 << 16


def l2_matrix(points_t: np.ndarray, queries: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Distances of every query to every point.

    points_t: (D, N) from ``transposed``; queries: (Q, D). Returns (Q, N) float64 (into ``out``
    when given, a (Q, N) float64 array).
    """
    queries = np.asarray(queries, dtype=np.float64)
    dims, num_points = points_t.shape
    if out is None:
        out = np.empty((len(queries), num_points))
    rows = max(1, _BLOCK // max(num_points, 1))
    tmp = np.empty((rows, num_points))
    for lo in range(0, len(queries), rows):
        hi = min(lo + rows, len(queries))
        acc, t = out[lo:hi], tmp[: hi - lo]
        for k in range(dims):
            target = acc if k == 0 else t
            np.subtract(points_t[k][None, :], queries[lo:hi, k][:, None], out=target)
            np.multiply(target, target, out=target)
            if k:
                np.add(acc, t, out=acc)
    return np.sqrt(out, out=out)


def l2_pairs(
    points: np.ndarray, point_ids: np.ndarray, queries: np.ndarray, query_ids: np.ndarray, squared: bool = False
) -> np.ndarray:
    """Distances of given (point, query) pairs.

    points: (N, D), queries: (Q, D), float64 C-contiguous; point_ids, query_ids: (n,) indices.
    Returns (n,) float64, bit-identical to the matching entries of ``l2_matrix`` (their squares,
    before the square root, with ``squared``). Rows are gathered whole: one or two cache lines per
    pair instead of D scattered reads.
    """
    dims = points.shape[1]
    out = np.empty(len(point_ids))
    step = max(1, _BLOCK // max(dims, 1))
    for lo in range(0, len(point_ids), step):
        hi = min(lo + step, len(point_ids))
        diff = np.take(points, point_ids[lo:hi], axis=0)
        np.subtract(diff, np.take(queries, query_ids[lo:hi], axis=0), out=diff)
        np.multiply(diff, diff, out=diff)
        acc = out[lo:hi]
        acc[...] = diff[:, 0]
        for k in range(1, dims):
            np.add(acc, diff[:, k], out=acc)
    return out if squared else np.sqrt(out, out=out)
