"""Retrieval recall on embeddings with known answers: exact ranks, ties, top-1 % at ceil(N / 100)."""

from __future__ import annotations

import numpy as np
import pytest

from geoloc.errors import InputError
from geoloc.evaluation.retrieval import retrieval_summary, top_percent_k, truth_ranks
from geoloc.evaluation.search import SearchConfig


def line(num: int, dims: int = 4) -> np.ndarray:
    """Maps at x = 0, 1, ..., num - 1 on the first axis."""
    maps = np.zeros((num, dims))
    maps[:, 0] = np.arange(num)
    return maps


def at_rank(truth: np.ndarray, rank: np.ndarray, dims: int = 4) -> np.ndarray:
    """Queries on the line of ``line`` whose true maps have exactly the given ranks.

    A query at x = t - (r / 2 + 0.25) is nearer to maps t - 1, ..., t - r than to map t and to no other.
    """
    queries = np.zeros((len(truth), dims))
    queries[:, 0] = truth - (rank / 2 + 0.25)
    return queries


def test_ranks_on_a_line_are_exact():
    maps = line(300)
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 299, size=200)
    truth = rng.integers(0, 300, size=200)
    queries = np.zeros((200, 4))
    queries[:, 0] = x
    expected = np.array([np.sum(np.abs(np.arange(300) - xi) < abs(t - xi)) for xi, t in zip(x, truth, strict=True)])
    ranks = truth_ranks(maps, queries, 300, truth=truth)
    np.testing.assert_array_equal(ranks.ranks, expected)
    capped = truth_ranks(maps, queries, 10, truth=truth)
    np.testing.assert_array_equal(capped.ranks, np.minimum(expected, 10))
    for k in (1, 5, 10):
        assert capped.recall(k) == pytest.approx(100 * np.mean(expected < k))


def test_ties_rank_lower_indices_first():
    maps = line(5)
    queries = np.array([[2.0, 0, 0, 0], [2.0, 0, 0, 0]])  # maps 1 and 3 are both at distance 1
    ranks = truth_ranks(maps, queries, 5, truth=np.array([1, 3]))
    np.testing.assert_array_equal(ranks.ranks, [1, 2])  # map 2 first, then 1 before 3


def test_top_one_percent_is_recall_at_ceil_of_n_over_100():
    assert [top_percent_k(n, 1) for n in (5000, 250, 101, 100, 99)] == [50, 3, 2, 1, 1]
    assert top_percent_k(5000, 0.1) == 5
    # 250 maps: 1 % is k = 3 (not round(2.5) = 2, nor the published index quirk's 4).
    maps = line(250)
    truth = np.arange(10, 130)
    rank = np.repeat(np.arange(6), 20)
    queries = at_rank(truth, rank)
    summary = retrieval_summary(maps, queries, truth=truth)
    np.testing.assert_array_equal(truth_ranks(maps, queries, 20, truth=truth).ranks, rank)
    assert summary["k@1%"] == 3
    assert summary["recall@1%"] == pytest.approx(50.0)
    assert summary["recall@1"] == pytest.approx(100 / 6)
    assert summary["recall@5"] == pytest.approx(500 / 6)
    assert summary["recall@10"] == pytest.approx(100.0)
    assert summary["num_queries"] == 120
    ranks = truth_ranks(maps, queries, 10, truth=truth)
    np.testing.assert_allclose(ranks.recall_curve([1, 2, 3, 4]), [100 / 6, 200 / 6, 300 / 6, 400 / 6])
    np.testing.assert_allclose(ranks.top_percent_curve([0.4, 1, 2]), [100 / 6, 50.0, 500 / 6])  # k = 1, 3, 5


def test_ranks_are_exact_in_float64_beyond_float32():
    # The two nearest maps differ in distance by 1e-12, far below float32's resolution.
    maps = np.zeros((40, 4))
    maps[2:, 0] = np.arange(10.0, 48.0)
    maps[0, 0] = 1.0
    for gap, expected in ((1e-12, 1), (-1e-12, 0)):
        maps[1, 0] = -(1.0 + gap)
        ranks = truth_ranks(maps, np.zeros((1, 4)), 5, truth=np.array([1]))
        assert ranks.ranks[0] == expected


def test_many_exact_ties_beyond_the_search_list_are_counted():
    # 32 maps at exactly distance 1 (+-e_i in 16-D) and 100 far maps: the flat list holds only some of them.
    dims = 16
    maps = np.concatenate([np.eye(dims), -np.eye(dims), 50 + np.random.default_rng(1).normal(size=(100, dims))])
    truth = np.array([0, 2, 7, 31])
    queries = np.zeros((4, dims))
    np.testing.assert_array_equal(truth_ranks(maps, queries, 5, truth=truth).ranks, [0, 2, 5, 5])
    np.testing.assert_array_equal(truth_ranks(maps, queries, 40, truth=truth).ranks, [0, 2, 7, 31])


def test_ivfpq_finds_well_separated_maps():
    rng = np.random.default_rng(0)
    maps = rng.normal(size=(4000, 16))
    queries = maps + 0.01 * rng.normal(size=maps.shape)
    config = SearchConfig(kind="ivfpq", nlist=32, m=8, nbits=8, nprobe=8)
    ranks = truth_ranks(maps, queries, 10, config=config)
    assert ranks.recall(10) >= 99.0
    exact = truth_ranks(maps, queries, 10)
    assert exact.recall(1) == 100.0


def test_bad_requests_are_named():
    maps = line(20)
    queries = at_rank(np.arange(5, 10), np.zeros(5))
    with pytest.raises(InputError, match="same D"):
        truth_ranks(maps, queries[:, :2], 5)
    with pytest.raises(InputError, match="truth"):
        truth_ranks(maps, queries, 5, truth=np.array([0, 1, 2, 3, 40]))
    ranks = truth_ranks(maps, queries, 5, truth=np.arange(5, 10))
    with pytest.raises(InputError, match="recall@6"):
        ranks.recall(6)
    assert ranks.recall(20) == 100.0
