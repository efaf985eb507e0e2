"""geoloc-routes: route localisation and retrieval on an embedding file, with metrics.json and figures."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from geoloc.apps.routes import routes
from geoloc.evaluation.embeddings import EmbeddingFile, write_embeddings

REPO = Path(__file__).resolve().parents[2]


def grid_file(path: Path, side: int = 12, seed: int = 0) -> Path:
    """A small embedding file: a one-way grid (right and down links), noisy queries, 30 routes of 8 steps."""
    ptr, idx = [0], []
    for r in range(side):
        for c in range(side):
            idx += [r * side + c + 1] if c + 1 < side else []
            idx += [(r + 1) * side + c] if r + 1 < side else []
            ptr.append(len(idx))
    rng = np.random.default_rng(seed)
    maps = rng.normal(size=(side * side, 32))
    queries = maps + 0.7 * rng.normal(size=maps.shape)
    walks = []
    while len(walks) < 30:
        w = [int(rng.integers(side * (side - 8)))]
        for _ in range(7):
            w.append(int(rng.choice(idx[ptr[w[-1]] : ptr[w[-1] + 1]])))
        walks.append(w)
    f = EmbeddingFile(
        map_embeddings=maps,
        query_embeddings=queries,
        neighbor_ptr=np.array(ptr),
        neighbor_idx=np.array(idx, dtype=np.int32),
        test_routes=np.array(walks),
        yaw=np.zeros(side * side),
        area="grid",
    )
    return write_embeddings(path, f)


def test_routes_app_on_a_published_file(cfg_factory, published_routes, tmp_path):
    cfg = cfg_factory("routes", [f"embeddings={published_routes / 'unionsquare5k_2d.npz'}", "progress=false"])
    step10 = routes(cfg)
    run = tmp_path / "run"
    metrics = json.loads((run / "metrics.json").read_text())
    assert len(metrics["route_accuracy"]) == 40
    published = np.load(published_routes / "unionsquare5k_2d.npz")["ranking_culling50"]
    np.testing.assert_allclose(metrics["route_accuracy"], 100 * published.mean(axis=0))
    assert step10 == pytest.approx(89.0)
    assert [round(metrics[k], 2) for k in ("recall@1", "recall@5", "recall@10", "recall@1%")] == [
        42.14,
        71.9,
        81.44,
        94.4,
    ]
    assert metrics["num_queries"] == 5000
    assert metrics["published_agreement"]["equal_steps"] == 20000
    for name in ("route_accuracy.png", "top_percent.png"):
        assert (run / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| 37.2 |" in (run / "metrics.md").read_text()


def test_routes_app_options(cfg_factory, tmp_path):
    file = grid_file(tmp_path / "grid.npz")
    other = np.load(file)["test_routes"][:5]
    np.save(tmp_path / "five.npy", other)
    cfg = cfg_factory(
        "routes",
        [
            f"embeddings={file}",
            "culling=null",
            "pca_dim=8",
            f"routes={tmp_path / 'five.npy'}",
            "progress=false",
            "figures=false",
        ],
    )
    routes(cfg)
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["num_routes"] == 5 and metrics["route_length"] == 8
    assert metrics["pca_dim"] == 8 and metrics["embedding_dim"] == 8 and metrics["culling"] is None
    assert metrics["area"] == "grid" and "published_agreement" not in metrics
    assert not (tmp_path / "run" / "route_accuracy.png").exists()


def test_routes_app_reports_bad_input_in_one_line(cfg_factory, tmp_path, capsys):
    for overrides, message in (
        ([], "embeddings=<file.npz> is required"),
        ([f"embeddings={tmp_path / 'none.npz'}"], "no such embedding file"),
        ([f"embeddings={grid_file(tmp_path / 'g.npz')}", "culling=0"], "culling must be"),
    ):
        with pytest.raises(SystemExit) as stop:
            routes(cfg_factory("routes", [*overrides, "progress=false"]))
        assert stop.value.code == 2
        assert message in capsys.readouterr().err


def test_routes_app_runs_as_a_command(tmp_path):
    file = grid_file(tmp_path / "grid.npz")
    run = tmp_path / "cli"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "geoloc.apps.routes",
            f"embeddings={file}",
            "culling=100",
            f"hydra.run.dir={run}",
            "progress=false",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    metrics = json.loads((run / "metrics.json").read_text())
    assert len(metrics["route_accuracy"]) == 8
    assert "step  8: route top-1 accuracy" in done.stdout + done.stderr


def test_routes_app_runs_the_hmm_search_and_calibrates_it(cfg_factory, tmp_path):
    file = grid_file(tmp_path / "grid.npz")
    cfg = cfg_factory("routes", [f"embeddings={file}", "method=hmm", "progress=false", "figures=false"])
    routes(cfg)
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["route_method"] == "hmm" and metrics["culling"] == 50.0 and len(metrics["route_accuracy"]) == 8
    cfg = cfg_factory("routes", [f"embeddings={file}", "calibrate=true", "progress=false"])
    temperature = routes(cfg)
    fit = json.loads((tmp_path / "run" / "calibration.json").read_text())
    assert fit["temperature"] == pytest.approx(temperature, abs=1e-4)
    best = max(fit["tried"], key=lambda t: t[1])  # the value returned is the most probable one tried
    assert best[0] == pytest.approx(temperature, rel=0.05)


def test_routes_app_draws_both_searches_along_a_route(cfg_factory, tmp_path, capsys):
    from PIL import Image

    from geoloc.evaluation.embeddings import read_embeddings
    from geoloc.evaluation.route_hmm import hmm_route_localization
    from geoloc.evaluation.route_localization import route_localization

    file = grid_file(tmp_path / "grid.npz")
    cfg = cfg_factory("routes", [f"embeddings={file}", "method=hmm", "figure=true", "figure_route=3",
                                 "figure_steps=3", "progress=false", "figures=false"])
    routes(cfg)
    run = tmp_path / "run"
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["route_figure"] == "route_figure/route.gif"
    assert sorted(p.name for p in (run / "route_figure").glob("step*.png")) == ["step01.png", "step02.png",
                                                                               "step03.png"]
    with Image.open(run / metrics["route_figure"]) as gif:
        assert gif.n_frames == 3
    drawn = {p["kind"]: p for p in json.loads((run / "route_figure" / "steps.json").read_text())["panels"]}
    f = read_embeddings(file)
    arrays = (f.map_embeddings, f.query_embeddings, f.neighbor_ptr, f.neighbor_idx, f.test_routes)
    assert drawn["paper"]["best_node"] == route_localization(*arrays, culling=50.0).best_node[3, :3].tolist()
    hmm = hmm_route_localization(*arrays, temperature=0.11, culling=50.0)
    assert drawn["hmm"]["best_node"] == hmm.best_node[3, :3].tolist()
    assert drawn["hmm"]["localised"] == hmm.success[3, :3].tolist()
    with pytest.raises(SystemExit) as stop:
        routes(cfg_factory("routes", [f"embeddings={file}", "figure=true", "figure_route=30", "progress=false"]))
    assert stop.value.code == 2
    assert "figure_route must be a route index in [0, 30), got 30" in capsys.readouterr().err
