"""One route's search step by step (route_trace) equals the batched searches; the picture of it (route_figure)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from geoloc.errors import InputError
from geoloc.evaluation.embeddings import EmbeddingFile, read_embeddings
from geoloc.evaluation.route_figure import graph_layout, node_layout, route_search_figure
from geoloc.evaluation.route_graph import check_graph
from geoloc.evaluation.route_hmm import hmm_route_localization
from geoloc.evaluation.route_localization import route_localization
from geoloc.evaluation.route_method import HMMSettings, RouteMethod
from geoloc.evaluation.route_trace import localised, trace_route
from tests.evaluation.route_reference import reference_route_localization
from tests.evaluation.test_route_localization import chain_grid, random_graph, random_walks

PNG = b"\x89PNG\r\n\x1a\n"


def traced(maps, queries, ptr, idx, route, method=None, **kw):
    """(best node (T,), success (T,), candidates (T,)) of ``trace_route`` along ``route``."""
    steps = trace_route(maps, queries, ptr, idx, route=route, method=method, **kw)
    overlap = kw.get("overlap", 5)
    return (np.array([s.best_node for s in steps]), np.array([localised(s, route, t, overlap)
                                                             for t, s in enumerate(steps)]),
            np.array([len(s.walks) for s in steps]))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("culling,min_candidates", [(50, 10), (30, 5), (100, 10), (None, 100)])
def test_the_paper_trace_is_the_published_search_route_by_route(seed, culling, min_candidates):
    rng = np.random.default_rng(seed)
    num = int(rng.integers(60, 160))
    if seed % 2:  # integer embeddings: equal running sums at the cut and at the top
        maps = rng.integers(0, 3, size=(num, 2)).astype(float)
        queries = maps + rng.integers(0, 2, size=maps.shape)
    else:
        maps = rng.normal(size=(num, 3))
        queries = maps + 0.6 * rng.normal(size=maps.shape)
    ptr, idx = random_graph(rng, num)
    routes = random_walks(rng, ptr, idx, 5, 7)
    fast = route_localization(maps, queries, ptr, idx, routes, culling=culling, min_candidates=min_candidates)
    slow = reference_route_localization(maps, queries, ptr, idx, routes, culling=culling,
                                        min_candidates=min_candidates)
    np.testing.assert_array_equal(fast.best_node, slow.best_node)  # the paper's search itself is unchanged
    for r, route in enumerate(routes):
        best, success, count = traced(maps, queries, ptr, idx, route, culling=culling, min_candidates=min_candidates)
        np.testing.assert_array_equal(best, fast.best_node[r])
        np.testing.assert_array_equal(success, fast.success[r])
        np.testing.assert_array_equal(count, fast.num_candidates[r])


@pytest.mark.parametrize("culling", [None, 50.0])
def test_the_hmm_trace_is_the_filter_route_by_route(culling):
    rng = np.random.default_rng(3)
    ptr, idx = chain_grid(9, 9)
    maps = rng.normal(size=(81, 4))
    queries = maps + 0.5 * rng.normal(size=maps.shape)
    routes = random_walks(rng, ptr, idx, 6, 8)
    method = RouteMethod(method="hmm", hmm=HMMSettings(temperature=0.3, culling=culling))
    full = hmm_route_localization(maps, queries, ptr, idx, routes, temperature=0.3, culling=culling,
                                  min_candidates=10)
    for r, route in enumerate(routes):
        best, success, count = traced(maps, queries, ptr, idx, route, method=method, min_candidates=10)
        np.testing.assert_array_equal(best, full.best_node[r])
        np.testing.assert_array_equal(success, full.success[r])
        np.testing.assert_array_equal(count, full.num_candidates[r])


def test_a_query_sequence_is_traced_as_the_route_of_its_queries():
    rng = np.random.default_rng(5)
    ptr, idx = chain_grid(7, 7)
    maps = rng.normal(size=(49, 4))
    queries = maps + 0.4 * rng.normal(size=maps.shape)
    route = random_walks(rng, ptr, idx, 1, 6)[0]
    for method in (RouteMethod(), RouteMethod(method="hmm", hmm=HMMSettings(temperature=0.2))):
        by_route = trace_route(maps, queries, ptr, idx, route=route, method=method, min_candidates=10)
        by_sequence = trace_route(maps, queries, ptr, idx, sequence=queries[route], method=method, min_candidates=10)
        for a, b in zip(by_route, by_sequence, strict=True):
            np.testing.assert_array_equal(a.walks, b.walks)
            np.testing.assert_array_equal(a.scores, b.scores)
            assert a.best == b.best
    with pytest.raises(InputError, match="either a route"):
        trace_route(maps, queries, ptr, idx)
    with pytest.raises(InputError, match="steps must be"):
        trace_route(maps, queries, ptr, idx, route=route, steps=7)


def test_the_traces_equal_the_searches_on_the_published_files(published_routes):
    f = read_embeddings(published_routes / "unionsquare5k_2d.npz")
    arrays = (f.map_embeddings, f.query_embeddings, f.neighbor_ptr, f.neighbor_idx)
    paper = route_localization(*arrays, f.test_routes[:40])
    hmm = hmm_route_localization(*arrays, f.test_routes[:40], culling=50.0)
    np.testing.assert_array_equal(paper.success, f.rankings["culling50"][:40].astype(bool))
    for r in (0, 7, 39):
        assert traced(*arrays, f.test_routes[r], steps=12)[0].tolist() == paper.best_node[r, :12].tolist()
        assert traced(*arrays, f.test_routes[r], method=RouteMethod(method="hmm"), steps=12)[0].tolist() == \
            hmm.best_node[r, :12].tolist()


def test_the_layout_of_a_grid_is_a_grid():
    ptr, idx = chain_grid(8, 11)
    graph = check_graph(ptr, idx, 88)
    xy = graph_layout(graph)
    truth = np.array([(c, -r) for r in range(8) for c in range(11)], dtype=float)
    # equal to the true grid up to a rotation, reflection and shift (orthogonal Procrustes), in edge units
    a, b = xy - xy.mean(axis=0), truth - truth.mean(axis=0)
    u, _, vt = np.linalg.svd(a.T @ b)
    residual = np.linalg.norm(a @ (u @ vt) - b, axis=1)
    assert np.median(residual) < 0.5 and residual.max() < 1.5
    # lat/lon, when known, are metres east and north
    lat = 40.0 + np.array([0.0, 0.0, 0.001])
    lon = -74.0 + np.array([0.0, 0.001, 0.0])
    small = check_graph(np.array([0, 1, 2, 2]), np.array([1, 2], dtype=np.int32), 3)
    xy = node_layout(small, lat, lon)
    assert xy[2, 1] - xy[0, 1] == pytest.approx(111.2, abs=0.2) and xy[1, 0] - xy[0, 0] == pytest.approx(85.2, abs=0.3)
    # several components: each laid out, none on top of another
    ptr2 = np.r_[ptr, ptr[-1] + np.array([1, 2, 2])]
    idx2 = np.r_[idx, [89, 90]].astype(np.int32)
    xy = graph_layout(check_graph(ptr2, idx2, 91))
    assert np.min(np.linalg.norm(xy[88:][:, None] - xy[None, :88], axis=2)) > 1.0


def grid_embeddings(path, side: int = 8, seed: int = 0) -> EmbeddingFile:
    rng = np.random.default_rng(seed)
    ptr, idx = chain_grid(side, side)
    maps = rng.normal(size=(side * side, 6))
    routes = random_walks(rng, ptr, idx, 4, 6)
    return EmbeddingFile(map_embeddings=maps, query_embeddings=maps + 0.6 * rng.normal(size=maps.shape),
                         neighbor_ptr=ptr, neighbor_idx=idx, test_routes=routes, yaw=np.zeros(side * side),
                         pano_id=np.array([f"p{i}" for i in range(side * side)]), area="grid", source=str(path))


def test_the_figure_draws_what_each_search_returns(tmp_path):
    file = grid_embeddings(tmp_path / "grid.npz")
    method = RouteMethod(method="hmm", hmm=HMMSettings(temperature=0.3, culling=50.0))
    drawn = route_search_figure(file, tmp_path / "fig", route_index=2, steps=3, culling=50.0, method=method,
                                min_candidates=10)
    frames = sorted((tmp_path / "fig").glob("step*.png"))
    assert [p.name for p in frames] == ["step01.png", "step02.png", "step03.png"] == drawn["frames"]
    assert all(p.read_bytes()[:8] == PNG for p in frames)
    with Image.open(tmp_path / "fig" / "route.gif") as gif:
        assert gif.n_frames == 3
    assert json.loads((tmp_path / "fig" / "steps.json").read_text()) == drawn
    arrays = (file.map_embeddings, file.query_embeddings, file.neighbor_ptr, file.neighbor_idx, file.test_routes)
    paper = route_localization(*arrays, culling=50.0, min_candidates=10)
    hmm = hmm_route_localization(*arrays, temperature=0.3, culling=50.0, min_candidates=10)
    by_kind = {p["kind"]: p for p in drawn["panels"]}
    for kind, result in (("paper", paper), ("hmm", hmm)):
        assert by_kind[kind]["best_node"] == result.best_node[2, :3].tolist()
        assert by_kind[kind]["localised"] == result.success[2, :3].tolist()
        assert by_kind[kind]["candidates"] == result.num_candidates[2, :3].tolist()
        assert [w[-1] for w in by_kind[kind]["best_walk"]] == by_kind[kind]["best_node"]
        assert by_kind[kind]["best_name"] == [f"p{n}" for n in by_kind[kind]["best_node"]]
    with pytest.raises(InputError, match="figure_route must be a route index in \\[0, 4\\)"):
        route_search_figure(file, tmp_path / "bad", route_index=4)
    with pytest.raises(InputError, match="figure_steps must be"):
        route_search_figure(file, tmp_path / "bad", route_index=0, steps=0)
