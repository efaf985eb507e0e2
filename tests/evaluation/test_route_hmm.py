"""The HMM route search: equal to a brute-force sum over every walk, and known answers on hand-made graphs."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from geoloc.errors import InputError
from geoloc.evaluation.route_hmm import Emission, _keep_most_probable, _top_rows, filter_route, hmm_route_localization
from geoloc.evaluation.route_localization import route_localization
from geoloc.evaluation.route_method import RouteMethod, localize_routes
from tests.evaluation.test_route_localization import chain_grid, random_graph, random_walks


def csr(num_nodes: int, edges) -> tuple[np.ndarray, np.ndarray]:
    """CSR arrays of a directed graph given as (source, target) pairs (neighbours in the order given)."""
    out = [[] for _ in range(num_nodes)]
    for a, b in edges:
        out[a].append(b)
    ptr = np.cumsum([0] + [len(o) for o in out])
    return ptr, np.array([b for o in out for b in o], dtype=np.int32)


def two_way_grid(rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """A street grid whose every street runs both ways (U-turns possible, so windows matter)."""
    edges = []
    for r, c in itertools.product(range(rows), range(cols)):
        for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)):
            if 0 <= r + dr < rows and 0 <= c + dc < cols:
                edges.append((r * cols + c, (r + dr) * cols + c + dc))
    return csr(rows * cols, edges)


def log_emission(maps: np.ndarray, queries: np.ndarray, temperature: float, sinkhorn: int = 0) -> np.ndarray:
    """(Q, K) log p(q | n): for each map a softmax over all queries, computed the plain way in float64; with
    ``sinkhorn``, that many rounds of scaling each query's row to sum 1 over maps, then each map's column over
    queries."""
    d = np.linalg.norm(queries[:, None, :] - maps[None, :, :], axis=2)
    logits = -d / temperature
    logits = logits - np.logaddexp.reduce(logits, axis=0)
    for _ in range(sinkhorn):
        logits = logits - np.logaddexp.reduce(logits, axis=1)[:, None]
        logits = logits - np.logaddexp.reduce(logits, axis=0)
    return logits


def brute_force(maps, queries, ptr, idx, route, temperature, window, sinkhorn=0):
    """Every walk whose next node is never one of its last ``window`` nodes, weighted by prior x emissions.

    Returns per step the window (last min(t + 1, window) nodes) of highest total probability and the log
    evidence log sum_walks p(walk, queries).
    """
    k = len(maps)
    log_e = log_emission(maps, queries, temperature, sinkhorn)
    walks = {(n,): -np.log(k) + log_e[route[0], n] for n in range(k)}
    best, evidence = [], []
    for step in range(len(route)):
        if step:
            grown = {}
            for walk, lp in walks.items():
                nexts = [b for b in idx[ptr[walk[-1]] : ptr[walk[-1] + 1]] if b not in walk[-window:]]
                for b in nexts:
                    grown[(*walk, int(b))] = lp - np.log(len(nexts)) + log_e[route[step], b]
            walks = grown
        marginal: dict[tuple, float] = {}
        for walk, lp in walks.items():
            key = walk[-window:]
            marginal[key] = np.logaddexp(marginal.get(key, -np.inf), lp)
        best.append(max(marginal, key=marginal.get) if marginal else None)
        evidence.append(np.logaddexp.reduce(list(walks.values())) if walks else -np.inf)
    return best, evidence


@pytest.mark.parametrize("seed", range(6))
def test_hmm_equals_the_sum_over_every_walk(seed):
    rng = np.random.default_rng(seed)
    if seed % 2:
        ptr, idx = two_way_grid(3, 4)  # U-turns and short loops for the window to forbid
    else:
        ptr, idx = random_graph(rng, 14, max_degree=3)
    k = len(ptr) - 1
    maps = rng.normal(size=(k, 3))
    queries = maps + 0.7 * rng.normal(size=maps.shape)
    routes = random_walks(rng, ptr, idx, 3, 6)
    temperature, window, sinkhorn = 0.5, 3, seed % 3  # the inverted softmax, and one or two Sinkhorn rounds
    result = hmm_route_localization(maps, queries, ptr, idx, routes, temperature=temperature, window=window,
                                    overlap=window, scale=1.0, sinkhorn=sinkhorn)
    for r, route in enumerate(routes):
        best, evidence = brute_force(maps, queries, ptr, idx, route, temperature, window, sinkhorn)
        np.testing.assert_allclose(result.log_evidence[r], evidence[-1], rtol=1e-5)
        for step, walk in enumerate(best):
            assert result.best_node[r, step] == walk[-1]
            truth = tuple(route[max(0, step + 1 - window) : step + 1])
            assert result.success[r, step] == (walk == truth)


def test_a_unique_path_is_followed_and_its_candidates_are_the_walks_left():
    # One one-way street 0 -> 1 -> ... -> 9: at step t the candidates are the 10 - t walks of t + 1 nodes.
    ptr, idx = csr(10, [(i, i + 1) for i in range(9)])
    maps = np.random.default_rng(0).normal(size=(10, 4))
    routes = np.array([[2, 3, 4, 5, 6, 7]])
    result = hmm_route_localization(maps, maps.copy(), ptr, idx, routes)
    np.testing.assert_array_equal(result.num_candidates, [[10, 9, 8, 7, 6, 5]])
    np.testing.assert_array_equal(result.best_node, routes)
    assert result.success.all()


def test_on_an_ambiguous_grid_the_filter_is_the_prior_of_the_walks():
    # All maps alike: every emission is the same, so each 2-node walk (a, b) has probability 1 / (K deg(a)):
    # the walks out of the grid's corners (degree 2) are the most probable, those out of its centre the least.
    ptr, idx = two_way_grid(3, 3)
    maps = np.ones((9, 2))
    steps = list(filter_route(maps, maps.copy(), ptr, idx, np.array([4, 1, 0]), temperature=0.3, overlap=3))
    walks, prob = steps[1]
    degree = np.diff(ptr)
    np.testing.assert_allclose(prob, 1.0 / (9 * degree[walks[:, 0]]))
    assert prob.sum() == pytest.approx(1.0)
    # after three steps: 1 / K x 1 / deg(a) x 1 / (deg(b) - 1), the U-turn excluded
    walks, prob = steps[2]
    np.testing.assert_allclose(prob, 1.0 / (9 * degree[walks[:, 0]] * (degree[walks[:, 1]] - 1)))


def test_two_alike_streets_stay_tied_until_they_differ():
    # Two one-way streets 0..4 and 5..9 whose maps are equal except at the ends (4 and 9); the truth is 5..9.
    ptr, idx = csr(10, [(i, i + 1) for i in (0, 1, 2, 3, 5, 6, 7, 8)])
    maps = np.tile(np.random.default_rng(1).normal(size=(5, 3)), (2, 1))
    maps[9] += 3.0
    route = np.array([5, 6, 7, 8, 9])
    steps = list(filter_route(maps, maps.copy(), ptr, idx, route, temperature=0.2))
    for t in range(4):  # the same walk on either street: exactly half of the two best windows' probability each
        walks, prob = steps[t]
        order = np.argsort(-prob, kind="stable")[:2]
        assert prob[order[0]] == prob[order[1]]
        assert sorted(walks[order, 0].tolist()) == [0, 5]
    walks, prob = steps[4]
    assert walks[np.argmax(prob)].tolist() == [5, 6, 7, 8, 9] and prob.max() > 0.9
    result = hmm_route_localization(maps, maps.copy(), ptr, idx, route[None])
    # equal probabilities go to the lower window id, the street 0..4, until the ends tell them apart
    np.testing.assert_array_equal(result.success, [[False, False, False, False, True]])
    np.testing.assert_array_equal(result.best_node, [[0, 1, 2, 3, 9]])


def test_a_dead_end_loses_its_probability():
    # 0 -> 1 -> 2 -> 3 and a dead end 1 -> 4 whose map equals map 2: tied at the fork, gone one step later.
    ptr, idx = csr(5, [(0, 1), (1, 2), (1, 4), (2, 3)])
    maps = np.random.default_rng(2).normal(size=(5, 3))
    maps[4] = maps[2]
    route = np.array([0, 1, 2, 3])
    steps = list(filter_route(maps, maps.copy(), ptr, idx, route, temperature=0.3))
    walks, prob = steps[2]
    at = {tuple(w): p for w, p in zip(walks.tolist(), prob, strict=True)}
    assert at[(0, 1, 2)] == at[(0, 1, 4)] == max(prob)
    walks, prob = steps[3]
    assert walks.tolist() == [[0, 1, 2, 3]] and prob.tolist() == [1.0]  # the only walk of four nodes
    result = hmm_route_localization(maps, maps.copy(), ptr, idx, route[None])
    np.testing.assert_array_equal(result.num_candidates, [[5, 4, 3, 1]])  # walks of 1, 2, 3, 4 nodes
    assert result.success[0, [0, 1, 3]].all()


def noisy_grid(seed: int, side: int, num_routes: int, steps: int):
    """A one-way chain grid of side x side nodes, 4-D maps, queries 0.8 sigma off them, and random walks."""
    rng = np.random.default_rng(seed)
    ptr, idx = chain_grid(side, side)
    maps = rng.normal(size=(side * side, 4))
    queries = maps + 0.8 * rng.normal(size=maps.shape)
    return rng, maps, queries, ptr, idx, random_walks(rng, ptr, idx, num_routes, steps)


def assert_same_search(a, b) -> None:
    """Two HMM searches with the same candidates and verdicts at every step, evidence equal to rounding."""
    np.testing.assert_array_equal(a.num_candidates, b.num_candidates)
    np.testing.assert_array_equal(a.best_node, b.best_node)
    np.testing.assert_array_equal(a.success, b.success)
    np.testing.assert_allclose(a.log_evidence, b.log_evidence, rtol=1e-12)


def test_the_flat_filter_equals_the_dense_one_with_culling():
    _, maps, queries, ptr, idx, routes = noisy_grid(5, 14, 12, 9)
    for culling, floor in ((50, 20), (30, 5), (100, 10)):
        args = dict(temperature=0.2, culling=culling, min_candidates=floor, overlap=3)
        dense = hmm_route_localization(maps, queries, ptr, idx, routes, dense_fraction=0.0, **args)
        flat = hmm_route_localization(maps, queries, ptr, idx, routes, dense_fraction=1.0, **args)
        assert_same_search(flat, dense)
        assert (dense.num_candidates[:, 0] == int(196 * culling / 100)).all() or culling == 100


def test_culling_keeps_the_most_probable_windows():
    rng = np.random.default_rng(6)
    ptr, idx = two_way_grid(4, 4)
    maps = rng.normal(size=(16, 3))
    queries = maps + 0.5 * rng.normal(size=maps.shape)
    route = random_walks(rng, ptr, idx, 1, 5)[0]
    full = list(filter_route(maps, queries, ptr, idx, route, temperature=0.4, overlap=2))
    culled = list(filter_route(maps, queries, ptr, idx, route, temperature=0.4, overlap=2, culling=50,
                               min_candidates=4))
    kept = {tuple(w) for w in culled[0][0].tolist()}
    assert kept == {tuple(w) for w in full[0][0][np.argsort(-full[0][1], kind="stable")[:8]].tolist()}


def test_the_cut_keeps_the_largest_and_the_first_of_equals():
    values = np.array([[0.1, 0.5, 0.5, 0.2, 0.5], [3.0, 1.0, 2.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0, 1.0]])
    mask = _top_rows(values, np.array([2, 1, 3]))
    np.testing.assert_array_equal(mask, [[0, 1, 1, 0, 0], [1, 0, 0, 0, 0], [1, 1, 1, 0, 0]])
    np.testing.assert_array_equal(_top_rows(values[:1], np.array([0])), [[0, 0, 0, 0, 0]])
    # flat candidates sorted by route: route 0 keeps 2 of 4 (its tie at 0.3 goes to the earlier one), route 1 all
    prob = np.array([0.3, 0.1, 0.3, 0.9, 0.4, 0.6])
    kept = _keep_most_probable(prob, np.array([4, 2]), np.array([2, 2]))
    np.testing.assert_array_equal(kept, [True, False, False, True, True, True])


def test_threads_split_the_routes_without_changing_the_result():
    rng, maps, queries, ptr, idx, routes = noisy_grid(8, 16, 300, 8)
    args = dict(temperature=0.2, culling=50, min_candidates=20, overlap=3, sinkhorn=1)
    one = hmm_route_localization(maps, queries, ptr, idx, routes, threads=1, **args)
    for threads in (2, 3):
        assert_same_search(hmm_route_localization(maps, queries, ptr, idx, routes, threads=threads, **args), one)
    # the emission's blocks (128 maps each here) shared out to threads give the same normalisers
    many = rng.normal(size=(2048, 4))
    noisy = many + 0.5 * rng.normal(size=many.shape)
    for sinkhorn in (0, 1):
        a, b = (Emission(many, noisy, 0.2, sinkhorn=sinkhorn, threads=t) for t in (1, 3))
        np.testing.assert_array_equal(a.log_norm, b.log_norm)
        assert a.scale == b.scale
    with pytest.raises(InputError, match="threads must be a positive integer"):
        hmm_route_localization(maps, queries, ptr, idx, routes, threads=0)


def test_the_emission_scale_is_the_median_distance_to_the_nearest_query():
    rng = np.random.default_rng(3)
    maps, queries = rng.normal(size=(300, 5)), rng.normal(size=(300, 5))
    nearest = np.linalg.norm(maps[:, None] - queries[None], axis=2).min(axis=1)
    emission = Emission(maps, queries, 0.1)
    assert emission.scale == pytest.approx(np.median(nearest), rel=1e-5)
    assert emission.temperature == pytest.approx(0.1 * emission.scale)
    # the normalisers come from float32 blocks: equal to the float64 softmax to ~1e-4 of a logit of ~-100
    np.testing.assert_allclose(emission.block(np.arange(300)), log_emission(maps, queries, emission.temperature),
                               rtol=1e-5, atol=1e-3)


def test_sinkhorn_balances_the_kernel_and_gives_each_query_its_own_map():
    # Query 2 lies far from every map, nearest to map 2. Under the inverted softmax map 2's softmax over queries
    # is then mostly query 0's, and query 0 picks map 2 over its own map 0. Balancing each query's row over the
    # maps gives the far query 2 a large weight, map 2's softmax becomes mostly query 2's, and query 0 goes home.
    maps = np.array([[1.2, 1.2], [0.9, 0.4], [1.7, 1.1]])
    queries = np.array([[1.2, 1.8], [0.6, 1.2], [2.6, 2.0]])
    for sinkhorn in (0, 1, 30):
        emission = Emission(maps, queries, 0.2, scale=1.0, sinkhorn=sinkhorn)
        block = emission.block(np.arange(3)) + emission.weight(np.arange(3))[:, None]
        np.testing.assert_allclose(block, log_emission(maps, queries, 0.2, sinkhorn), atol=1e-4)
        np.testing.assert_allclose(np.logaddexp.reduce(block, axis=0), 0.0, atol=1e-5)  # p(. | n) sums to 1
        np.testing.assert_array_equal(emission.pairs(np.repeat(np.arange(3), 3), np.tile(np.arange(3), 3)),
                                      emission.block(np.arange(3)).ravel())  # the same bits as the block
        assert block.argmax(axis=1).tolist() == ([2, 1, 2] if sinkhorn == 0 else [0, 1, 2])
    balanced = Emission(maps, queries, 0.2, scale=1.0, sinkhorn=30)
    full = balanced.block(np.arange(3)) + balanced.weight(np.arange(3))[:, None]
    # after many rounds the kernel is doubly stochastic: each query's row sums to 1 over the maps as well
    np.testing.assert_allclose(np.logaddexp.reduce(full, axis=1), 0.0, atol=1e-4)
    # a query sequence gets the balanced weight of an area query at the same place
    np.testing.assert_allclose(balanced.sequence_weight(balanced.vectors(queries)), balanced.weight(np.arange(3)),
                               atol=1e-4)


def test_sinkhorn_in_memory_equals_sinkhorn_in_passes(monkeypatch):
    import geoloc.evaluation.route_hmm as route_hmm

    rng = np.random.default_rng(8)
    maps = rng.normal(size=(300, 4))
    queries = maps + 0.6 * rng.normal(size=maps.shape)
    held = Emission(maps, queries, 0.1, sinkhorn=3)
    monkeypatch.setattr(route_hmm, "KERNEL_CELLS", 0)  # too large to hold: each round recomputes the distances
    passes = Emission(maps, queries, 0.1, sinkhorn=3)
    np.testing.assert_allclose(held.log_norm, passes.log_norm, rtol=1e-5)
    np.testing.assert_allclose(held.query_weight, passes.query_weight, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(held.block(np.arange(300)) + held.weight(np.arange(300))[:, None],
                               log_emission(maps, queries, held.temperature, 3), atol=1e-3)


def test_exact_queries_are_localised_at_every_step():
    ptr, idx = chain_grid(12, 12)
    rng = np.random.default_rng(3)
    maps = rng.normal(size=(144, 8))
    routes = random_walks(rng, ptr, idx, 20, 10)
    for culling in (50, None):
        result = hmm_route_localization(maps, maps.copy(), ptr, idx, routes, culling=culling)
        np.testing.assert_array_equal(result.best_node, routes)
        assert result.success.all()


def test_the_method_is_chosen_by_the_config():
    ptr, idx = chain_grid(6, 6)
    rng = np.random.default_rng(4)
    maps = rng.normal(size=(36, 3))
    queries = maps + 0.5 * rng.normal(size=maps.shape)
    routes = random_walks(rng, ptr, idx, 4, 5)
    paper = localize_routes(maps, queries, ptr, idx, routes, culling=50, min_candidates=10)
    exact = route_localization(maps, queries, ptr, idx, routes, culling=50, min_candidates=10)
    np.testing.assert_array_equal(paper.success, exact.success)
    assert paper.method == "paper"
    method = RouteMethod.from_config({"method": "hmm", "hmm": {"temperature": 0.3, "culling": None}})
    hmm = localize_routes(maps, queries, ptr, idx, routes, method=method, culling=50, min_candidates=10)
    same = hmm_route_localization(maps, queries, ptr, idx, routes, temperature=0.3, min_candidates=10)
    assert hmm.method == "hmm" and hmm.culling is None
    np.testing.assert_array_equal(hmm.best_node, same.best_node)


def test_bad_settings_are_named():
    maps = np.eye(3)
    ptr, idx = csr(3, [(0, 1), (1, 2)])
    routes = np.array([[0, 1, 2]])
    with pytest.raises(InputError, match="hmm.temperature"):
        hmm_route_localization(maps, maps, ptr, idx, routes, temperature=0)
    with pytest.raises(InputError, match="hmm.window"):
        hmm_route_localization(maps, maps, ptr, idx, routes, window=2, overlap=3)
    with pytest.raises(InputError, match="culling"):
        hmm_route_localization(maps, maps, ptr, idx, routes, culling=0)
    with pytest.raises(InputError, match="not an edge"):
        hmm_route_localization(maps, maps, ptr, idx, np.array([[0, 2, 1]]))
    with pytest.raises(InputError, match="evaluation.route.method must be one of paper, hmm"):
        RouteMethod.from_config({"method": "viterbi"})
    with pytest.raises(InputError, match="evaluation.route: unknown key 'temperature'"):
        RouteMethod.from_config({"temperature": 1})
    with pytest.raises(InputError, match="evaluation.route.hmm: unknown key 'beam'"):
        RouteMethod.from_config({"method": "hmm", "hmm": {"beam": 3}})
    with pytest.raises(InputError, match="evaluation.route.hmm.temperature must be a positive number"):
        RouteMethod.from_config({"method": "hmm", "hmm": {"temperature": -1}})
    with pytest.raises(InputError, match="evaluation.route.hmm.sinkhorn must be a non-negative integer"):
        RouteMethod.from_config({"method": "hmm", "hmm": {"sinkhorn": -1}})
    with pytest.raises(InputError, match="evaluation.route.hmm.culling must be"):
        RouteMethod.from_config({"method": "hmm", "hmm": {"culling": 300}})
