"""PCA of embeddings, fitted on an area's map embeddings and applied to its maps and queries.

The paper reduces its 4096-D embeddings to 128-D for single-image retrieval and to 16-D for route
localisation, fitting the PCA on the area's reference (map) embeddings. Computed exactly in float64:
the top eigenvectors of the smaller of the D x D covariance and the N x N Gram matrix
(``scipy.linalg.eigh`` restricted to the wanted eigenpairs), with each component's sign fixed so
that its largest-magnitude entry is positive, so a fit is reproducible bit for bit. (The authors'
sklearn PCA chose its randomized solver for these shapes; exact and randomized agree up to
sign and rounding, and L2 distances do not depend on signs.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from geoloc.errors import InputError

PAPER_DIMS = (16, 32, 64, 128)


@dataclass(frozen=True)
class PCA:
    """mean (D,), components (d, D) with orthonormal rows, explained_variance (d,) descending."""

    mean: np.ndarray
    components: np.ndarray
    explained_variance: np.ndarray

    @property
    def dim(self) -> int:
        return len(self.components)

    def transform(self, embeddings: np.ndarray) -> np.ndarray:
        """(N, D) -> (N, d) in the input's float precision (float64 for integer input)."""
        x = np.asarray(embeddings)
        if x.ndim != 2 or x.shape[1] != self.mean.shape[0]:
            raise InputError(f"PCA expects (N, {self.mean.shape[0]}) embeddings, got {x.shape}")
        out = (x.astype(np.float64, copy=False) - self.mean) @ self.components.T
        return out.astype(x.dtype if x.dtype.kind == "f" else np.float64, copy=False)


def fit_pca(maps: np.ndarray, dim: int) -> PCA:
    """Fit a ``dim``-component PCA on map embeddings (N, D), dim <= min(N, D)."""
    x = np.asarray(maps, dtype=np.float64)
    if x.ndim != 2:
        raise InputError(f"PCA needs (N, D) map embeddings, got shape {x.shape}")
    num, width = x.shape
    if isinstance(dim, bool) or not isinstance(dim, int | np.integer) or not 1 <= dim <= min(num, width):
        raise InputError(
            f"pca_dim must be an integer in [1, {min(num, width)}] for {num} maps of {width} dimensions, got {dim!r}"
        )
    mean = x.mean(axis=0)
    centred = x - mean
    if width <= num:
        values, vectors = scipy.linalg.eigh(centred.T @ centred, subset_by_index=[width - dim, width - 1])
        components = vectors.T
    else:  # fewer maps than dimensions: the Gram matrix is the smaller problem
        values, vectors = scipy.linalg.eigh(centred @ centred.T, subset_by_index=[num - dim, num - 1])
        components = (centred.T @ vectors).T
        components /= np.maximum(np.linalg.norm(components, axis=1, keepdims=True), np.finfo(float).tiny)
    values, components = np.maximum(values[::-1], 0.0), components[::-1]
    biggest = np.argmax(np.abs(components), axis=1)
    components = components * np.sign(components[np.arange(dim), biggest])[:, None]
    return PCA(mean=mean, components=np.ascontiguousarray(components), explained_variance=values / max(num - 1, 1))


def reduce_embeddings(maps: np.ndarray, queries: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray, PCA]:
    """Fit on ``maps`` (N, D), apply to both: (N, dim), (Q, dim) and the fitted PCA."""
    pca = fit_pca(maps, dim)
    return pca.transform(maps), pca.transform(queries), pca
