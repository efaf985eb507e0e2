"""PCA fitted on the maps and applied to both; FAISS indexes (flat exact, IVF-PQ) and their errors."""

from __future__ import annotations

import numpy as np
import pytest

from geoloc.errors import InputError
from geoloc.evaluation.pca import fit_pca, reduce_embeddings
from geoloc.evaluation.search import SearchConfig, build_index, search


@pytest.mark.parametrize("shape", [(300, 40), (30, 64)])  # more maps than dimensions, and fewer
def test_pca_matches_the_svd_of_the_centred_maps(shape):
    rng = np.random.default_rng(0)
    maps = rng.normal(size=shape) @ rng.normal(size=(shape[1], shape[1]))
    pca = fit_pca(maps, 8)
    centred = maps - maps.mean(axis=0)
    _, s, vt = np.linalg.svd(centred, full_matrices=False)
    np.testing.assert_allclose(np.abs(pca.components), np.abs(vt[:8]), atol=1e-8)
    np.testing.assert_allclose(pca.explained_variance, s[:8] ** 2 / (shape[0] - 1), rtol=1e-9)
    np.testing.assert_allclose(pca.components @ pca.components.T, np.eye(8), atol=1e-10)
    # The sign convention: each component's largest entry is positive.
    assert (pca.components[np.arange(8), np.abs(pca.components).argmax(axis=1)] > 0).all()
    np.testing.assert_allclose(pca.transform(maps), centred @ pca.components.T, atol=1e-9)


def test_pca_is_fitted_on_the_maps_and_applied_to_the_queries():
    rng = np.random.default_rng(1)
    maps = rng.normal(size=(200, 10)) * np.arange(1, 11)
    queries = rng.normal(size=(50, 10)) + 100.0
    reduced_maps, reduced_queries, pca = reduce_embeddings(maps, queries, 4)
    np.testing.assert_allclose(pca.mean, maps.mean(axis=0))
    np.testing.assert_allclose(reduced_queries, (queries - maps.mean(axis=0)) @ pca.components.T)
    assert reduced_maps.shape == (200, 4) and reduced_queries.shape == (50, 4)
    # The first component follows the map axis of largest spread (the last one).
    assert np.abs(pca.components[0]).argmax() == 9
    # Full dimension: a rotation, so distances (and thus retrieval) do not change.
    full_maps, full_queries, _ = reduce_embeddings(maps, queries, 10)
    np.testing.assert_allclose(
        np.linalg.norm(full_maps[:, None] - full_queries[None], axis=-1),
        np.linalg.norm(maps[:, None] - queries[None], axis=-1),
        rtol=1e-9,
    )
    assert fit_pca(maps.astype(np.float32), 3).transform(maps.astype(np.float32)).dtype == np.float32


def test_pca_rejects_impossible_sizes():
    with pytest.raises(InputError, match="pca_dim"):
        fit_pca(np.zeros((5, 3)), 4)
    with pytest.raises(InputError, match="pca_dim"):
        fit_pca(np.zeros((5, 3)), 0)
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        fit_pca(np.random.default_rng(0).normal(size=(5, 3)), 2).transform(np.zeros((2, 4)))


def test_flat_index_returns_the_exact_neighbours():
    rng = np.random.default_rng(2)
    maps = rng.normal(size=(500, 8))
    queries = rng.normal(size=(20, 8))
    dist, ids = search(build_index(maps), queries, 5)
    brute = ((queries[:, None] - maps[None]) ** 2).sum(-1)
    np.testing.assert_array_equal(ids, np.argsort(brute, axis=1)[:, :5])
    np.testing.assert_allclose(dist, np.sort(brute, axis=1)[:, :5], rtol=1e-4)


def test_ivfpq_index_uses_its_parameters():
    rng = np.random.default_rng(3)
    maps = rng.normal(size=(3000, 16)).astype(np.float32)
    index = build_index(maps, SearchConfig(kind="ivfpq", nlist=20, m=4, nbits=6, nprobe=5))
    assert (index.nlist, index.nprobe, index.pq.M, index.pq.nbits, index.ntotal) == (20, 5, 4, 6, 3000)
    _, ids = search(index, maps[:10], 3)
    assert (ids[:, 0] == np.arange(10)).mean() >= 0.8


def test_search_config_errors_are_named():
    maps = np.random.default_rng(4).normal(size=(100, 6))
    with pytest.raises(InputError, match="search.kind"):
        SearchConfig(kind="hnsw")
    with pytest.raises(InputError, match="search.m"):
        build_index(maps, SearchConfig(kind="ivfpq", m=4))
    with pytest.raises(InputError, match="training maps"):
        build_index(maps, SearchConfig(kind="ivfpq", m=3, nlist=200))
    with pytest.raises(InputError, match="dimensions"):
        search(build_index(maps), np.zeros((2, 5)), 1)
