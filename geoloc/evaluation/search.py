"""Nearest-map search through FAISS: exact flat L2 by default, IVF-PQ for large maps.

``flat`` (``faiss.IndexFlatL2``) compares every query with every map: exact up to float32
rounding, which ``geoloc.evaluation.retrieval`` removes by rechecking near-ties in float64.
``ivfpq`` (``faiss.IndexIVFPQ``) clusters the maps into ``nlist`` cells, searches the ``nprobe``
nearest cells and compares product-quantised codes (``m`` sub-vectors of ``nbits`` bits): far
less memory and time on millions of maps, at a recall cost that grows as ``nprobe`` shrinks
(measured by ``benchmarks/retrieval_search.py`` and recorded in docs/performance.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import faiss
import numpy as np

from geoloc.errors import InputError

KINDS = ("flat", "ivfpq")


@dataclass(frozen=True)
class SearchConfig:
    """How maps are indexed. nlist None: about 4 sqrt(N) cells; train_size None: what FAISS asks for
    (64 maps per cell and 39 per PQ code), capped at N."""

    kind: str = "flat"
    nlist: int | None = None
    m: int = 16
    nbits: int = 8
    nprobe: int = 16
    train_size: int | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise InputError(f"search.kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        for name in ("m", "nbits", "nprobe"):
            if getattr(self, name) < 1:
                raise InputError(f"search.{name} must be positive, got {getattr(self, name)}")

    @property
    def exact(self) -> bool:
        return self.kind == "flat"


def as_float32(array: np.ndarray, name: str) -> np.ndarray:
    """(N, D) embeddings as the C-contiguous float32 FAISS reads."""
    array = np.asarray(array)
    if array.ndim != 2 or array.dtype.kind not in "fiu":
        raise InputError(f"{name} must be a (N, D) numeric array, got {array.dtype} {array.shape}")
    return np.ascontiguousarray(array, dtype=np.float32)


def build_index(maps: np.ndarray, config: SearchConfig | None = None) -> faiss.Index:
    """A FAISS index over ``maps`` (N, D)."""
    config = config or SearchConfig()
    data = as_float32(maps, "map_embeddings")
    num, dim = data.shape
    if config.kind == "flat":
        index = faiss.IndexFlatL2(dim)
        index.add(data)
        return index
    if dim % config.m:
        raise InputError(f"search.m = {config.m} must divide the embedding size {dim} for IVF-PQ")
    nlist = config.nlist or max(1, int(4 * math.sqrt(num)))
    train_size = min(num, config.train_size or max(64 * nlist, 39 * 2**config.nbits))
    if nlist > train_size or 2**config.nbits > train_size:
        raise InputError(
            f"IVF-PQ needs more training maps than cells (nlist {nlist}) and codes (2^{config.nbits}); "
            f"only {train_size} maps: lower search.nlist / search.nbits or use search.kind=flat"
        )
    quantizer = faiss.IndexFlatL2(dim)
    index = faiss.IndexIVFPQ(quantizer, dim, nlist, config.m, config.nbits)
    rng = np.random.default_rng(config.seed)
    sample = data if train_size == num else data[np.sort(rng.choice(num, size=train_size, replace=False))]
    index.cp.seed = config.seed
    index.pq.cp.seed = config.seed
    index.train(sample)
    index.add(data)
    index.nprobe = min(config.nprobe, nlist)
    return index


def search(index: faiss.Index, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` nearest maps of each query (Q, D): squared L2 (Q, k) float32 and ids (Q, k) int64.

    Ids are -1 where the index returns fewer than k maps (IVF-PQ with few probed cells).
    """
    data = as_float32(queries, "query_embeddings")
    if data.shape[1] != index.d:
        raise InputError(f"query_embeddings have {data.shape[1]} dimensions, the map index {index.d}")
    k = int(min(k, index.ntotal))
    if k < 1:
        raise InputError("search needs k >= 1 and at least one map")
    return index.search(data, k)
