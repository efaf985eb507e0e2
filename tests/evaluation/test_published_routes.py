"""geoloc's evaluation on the authors' own published Union Square embeddings reproduces their results.

The files (``../shared/reference/published-routes/``) hold the authors' 16-D embeddings of three
models, the street graph, the 500 test routes and their route search's result per route and step;
the README's figures are the single-image recall they reproduce.
"""

from __future__ import annotations

import numpy as np
import pytest

from geoloc.evaluation.embeddings import read_embeddings
from geoloc.evaluation.retrieval import retrieval_summary
from geoloc.evaluation.route_localization import route_localization
from tests.evaluation.route_reference import reference_route_localization

# README of published-routes: R@1, R@5, R@10, top-1 % (top-50 of 5,000), and route accuracy at steps 1 / 5 / 10.
PUBLISHED = {
    "2d": ((42.14, 71.90, 81.44, 94.40), (37.2, 70.6, 89.0)),
    "2dsafapolar": ((47.38, 76.22, 84.82, 96.22), (46.0, 81.6, 95.6)),
    "dgcnn2to3": ((63.68, 87.82, 92.82, 98.58), (61.6, 88.4, 96.8)),
}


def load(published_routes, model: str):
    return read_embeddings(published_routes / f"unionsquare5k_{model}.npz")


def search(f, routes: np.ndarray, culling: float):
    return route_localization(
        f.map_embeddings, f.query_embeddings, f.neighbor_ptr, f.neighbor_idx, routes, culling=culling
    )


@pytest.mark.parametrize("model", sorted(PUBLISHED))
def test_route_search_with_50_percent_culling_equals_the_published_ranking(published_routes, model):
    f = load(published_routes, model)
    result = search(f, f.test_routes, 50)
    np.testing.assert_array_equal(result.success, f.rankings["culling50"].astype(bool))
    np.testing.assert_allclose(result.accuracy[[0, 4, 9]], PUBLISHED[model][1])


@pytest.mark.parametrize("model", sorted(PUBLISHED))
def test_route_search_without_culling_equals_the_published_ranking_where_culling_mattered(published_routes, model):
    # Every route the two published searches disagree on, plus the first 20: routes are searched independently.
    f = load(published_routes, model)
    differ = np.flatnonzero((f.rankings["culling50"] != f.rankings["culling100"]).any(axis=1))
    rows = np.union1d(differ, np.arange(20))
    result = search(f, f.test_routes[rows], 100)
    np.testing.assert_array_equal(result.success, f.rankings["culling100"][rows].astype(bool))


@pytest.mark.slow
@pytest.mark.parametrize("model", sorted(PUBLISHED))
def test_route_search_without_culling_equals_the_published_ranking(published_routes, model):
    f = load(published_routes, model)
    result = search(f, f.test_routes, 100)
    np.testing.assert_array_equal(result.success, f.rankings["culling100"].astype(bool))


@pytest.mark.parametrize("model", sorted(PUBLISHED))
def test_retrieval_gives_the_published_recall(published_routes, model):
    f = load(published_routes, model)
    summary = retrieval_summary(f.map_embeddings, f.query_embeddings)
    assert summary["k@1%"] == 50
    assert summary["num_queries"] == 5000
    got = [round(summary[k], 2) for k in ("recall@1", "recall@5", "recall@10", "recall@1%")]
    assert got == list(PUBLISHED[model][0])


def test_the_literal_published_loop_reproduces_the_published_ranking(published_routes):
    # The oracle the fast search is tested against must itself give the authors' results.
    f = load(published_routes, "2d")
    rows = np.array([0, 1, 2, 3, 137])  # routes 2 and 137 differ between 50 % culling and none
    result = reference_route_localization(
        f.map_embeddings, f.query_embeddings, f.neighbor_ptr, f.neighbor_idx, f.test_routes[rows], culling=50
    )
    np.testing.assert_array_equal(result.success, f.rankings["culling50"][rows].astype(bool))


@pytest.mark.parametrize("model", sorted(PUBLISHED))
def test_the_hmm_search_is_never_worse_than_the_published_one(published_routes, model):
    # Beyond the paper (geoloc.evaluation.route_hmm, the configs' temperature and Sinkhorn iterations): at no step
    # below the authors' own 50 %-culling ranking, and on the 2-D models at least 5 points better on average over
    # steps 3-10.
    from geoloc.evaluation.route_hmm import hmm_route_localization

    f = load(published_routes, model)
    paper = 100 * f.rankings["culling50"].mean(axis=0)
    hmm = hmm_route_localization(f.map_embeddings, f.query_embeddings, f.neighbor_ptr, f.neighbor_idx,
                                 f.test_routes, culling=50).accuracy
    assert (hmm >= paper).all()
    assert (hmm[:10] > paper[:10]).all()
    if model in ("2d", "2dsafapolar"):
        assert (hmm[2:10] - paper[2:10]).mean() >= 5.0
