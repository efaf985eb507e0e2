"""geoloc-eval on a tiny checkpoint: metrics from the exported files, the cache, a new city, a sweep, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from geoloc.apps.eval import evaluate, path_key
from geoloc.evaluation.embeddings import read_embeddings
from geoloc.evaluation.pca import fit_pca
from tests.conftest import compose_config
from tests.evaluation.eval_runs import QUICK_EVAL, REPO, eval_env
from tests.evaluation.route_reference import reference_route_localization

PNG = b"\x89PNG\r\n\x1a\n"
INTERFACE = ("recall@1", "recall@5", "recall@10", "recall@1%", "route_accuracy", "num_queries")


def run_eval(where: Path, *overrides: str) -> tuple[Path, dict, float | None]:
    """geoloc-eval in process with outputs under ``where``: (run folder, metrics.json, returned value)."""
    cfg = compose_config("eval", [*QUICK_EVAL, *overrides], output_dir=where)
    value = evaluate(cfg)
    run = where / "run"
    return run, json.loads((run / "metrics.json").read_text()), value


def brute_ranks(maps: np.ndarray, queries: np.ndarray, dim: int | None) -> np.ndarray:
    """0-based rank of each query's own map by L2 after PCA (SVD of the centred maps), ties by index."""
    maps, queries = maps.astype(np.float64), queries.astype(np.float64)
    if dim is not None and min(dim, len(maps) - 1) < maps.shape[1]:
        mean = maps.mean(axis=0)
        _, _, vt = np.linalg.svd(maps - mean, full_matrices=False)
        basis = vt[: min(dim, len(maps) - 1)].T
        maps, queries = (maps - mean) @ basis, (queries - mean) @ basis
    d2 = ((queries[:, None, :] - maps[None, :, :]) ** 2).sum(-1)
    own = d2[np.arange(len(maps)), np.arange(len(maps))][:, None]
    idx = np.arange(len(maps))
    return ((d2 < own - 1e-9) | ((np.abs(d2 - own) <= 1e-9) & (idx[None, :] < idx[:, None]))).sum(axis=1)


def recall(ranks: np.ndarray, k: int) -> float:
    return 100.0 * float(np.mean(ranks < k))


@pytest.fixture(scope="module")
def first_eval(checkpoint, prepared_dataset, tmp_path_factory):
    """One full evaluation: every area, PCA 16/32/64/128, culling 50 and 100, figures, complexity, TensorBoard."""
    where = tmp_path_factory.mktemp("eval")
    run, metrics, value = run_eval(where, f"ckpt_path={checkpoint}", f"dataset_dir={prepared_dataset}",
                                   "complexity=true", "complexity_options.repeats=3", "complexity_options.warmup=1",
                                   "logger=tensorboard", "figures.examples=2")
    return where, run, metrics, value


def test_metrics_shape_and_values_from_the_exported_files(first_eval, trained, checkpoint):
    where, run, metrics, value = first_eval
    assert metrics["config_name"] == "model=tiny"
    assert metrics["ckpt_path"] == str(checkpoint.resolve())
    training = json.loads((trained / "metrics.json").read_text())["areas"]
    assert set(metrics["areas"]) == set(training) == {"test_grid", "test_irregular", "test_riverside"}
    for area, m in metrics["areas"].items():
        assert all(key in m for key in INTERFACE)
        # the training run's own test metrics of the same checkpoint, exactly
        assert {k: m[k] for k in INTERFACE} == training[area]
        file = read_embeddings(m["embeddings"])
        assert Path(m["embeddings"]).parent == where / "outputs" / "eval" / "cache" / path_key(str(checkpoint)) / \
            path_key(str(metrics["dataset_dir"]))
        assert file.area == area and file.dim == 64 and m["num_queries"] == file.num_locations
        np.testing.assert_array_equal(file.test_routes, np.load(Path(metrics["dataset_dir"]) / "routes" /
                                                                f"{area}.npz")["test_routes"])
        # retrieval at every size, recomputed by brute force from the file
        assert set(m["retrieval"]) == {"full", "pca16", "pca32", "pca64", "pca128"}
        for name, r in m["retrieval"].items():
            dim = None if name == "full" else int(name[3:])
            ranks = brute_ranks(file.map_embeddings, file.query_embeddings, dim)
            k1 = int(np.ceil(file.num_locations / 100))
            expected = [recall(ranks, 1), recall(ranks, 5), recall(ranks, 10), recall(ranks, k1)]
            assert [r["recall@1"], r["recall@5"], r["recall@10"], r["recall@1%"]] == pytest.approx(expected, abs=1e-6)
            assert r["recall_at_k"]["recall"] == pytest.approx([recall(ranks, k) for k in r["recall_at_k"]["k"]],
                                                               abs=1e-6)
        assert m["retrieval_dim"] == min(128, file.num_locations - 1, 64)
        assert m["recall@1"] == m["retrieval"]["pca128"]["recall@1"]
        # routes at 16-D with 50 % culling, recomputed by the literal published search
        pca = fit_pca(file.map_embeddings.astype(np.float64), 16)
        ref = reference_route_localization(pca.transform(file.map_embeddings.astype(np.float64)),
                                           pca.transform(file.query_embeddings.astype(np.float64)),
                                           file.neighbor_ptr, file.neighbor_idx, file.test_routes, culling=50.0)
        assert m["route_accuracy"] == pytest.approx(ref.accuracy, abs=1e-6)
        assert m["routes"]["culling50"]["route_accuracy"] == m["route_accuracy"]
        assert len(m["route_accuracy"]) == file.route_length
    # without culling: searched where the street graph allows it, skipped (with the reason) where it does not
    grid = metrics["areas"]["test_grid"]["routes"]["culling100"]
    assert len(grid["route_accuracy"]) == 20
    irregular = metrics["areas"]["test_irregular"]["routes"]["culling100"]
    assert irregular["route_accuracy"] is None and "too many to search without culling" in irregular["skipped"]
    assert value == pytest.approx(np.mean([m["recall@1"] for m in metrics["areas"].values()]))
    md = (run / "metrics.md").read_text()
    assert md.count("| test_") == 3 and "## test_irregular" in md and "culling100 skipped" in md


def test_unculled_routes_equal_the_exhaustive_search(first_eval):
    _, _, metrics, _ = first_eval
    m = metrics["areas"]["test_riverside"]
    file = read_embeddings(m["embeddings"])
    pca = fit_pca(file.map_embeddings.astype(np.float64), 16)
    ref = reference_route_localization(pca.transform(file.map_embeddings.astype(np.float64)),
                                       pca.transform(file.query_embeddings.astype(np.float64)),
                                       file.neighbor_ptr, file.neighbor_idx, file.test_routes, culling=None)
    assert m["routes"]["culling100"]["route_accuracy"] == pytest.approx(ref.accuracy, abs=1e-6)


def test_complexity_keys(first_eval, checkpoint):
    from geoloc.training.module import GeolocLightningModule

    _, run, metrics, _ = first_eval
    c = metrics["complexity"]
    model = GeolocLightningModule.from_checkpoint(checkpoint).model
    assert c["params"] == sum(p.numel() for p in model.parameters())
    assert c["batch_size"] == 1 and c["device"] == "cpu"
    assert c["size_mb"] > 0 and c["median_ms"] > 0 and c["peak_memory_mb"] > 0
    assert "## Complexity" in (run / "metrics.md").read_text()


def test_figures_are_written_and_logged(first_eval):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    _, run, metrics, _ = first_eval
    names = set(metrics["figures"])
    for area in metrics["areas"]:
        assert {f"recall_at_k/{area}", f"top_percent/{area}", f"retrievals/{area}"} <= names
    assert "route_accuracy" in names
    for rel in metrics["figures"].values():
        data = (run / rel).read_bytes()
        assert data[:8] == PNG and len(data) > 5000
    events = EventAccumulator(str(run / "tensorboard"), size_guidance={"images": 0}).Reload()
    assert set(events.Tags()["images"]) == {f"eval/{name}" for name in names}
    assert "eval/test_grid/recall@1" in events.Tags()["scalars"]


def test_the_cache_is_reused_refused_and_recomputed(checkpoint, prepared_dataset, tmp_path, monkeypatch):
    import geoloc.evaluation.export as export

    common = [f"ckpt_path={checkpoint}", f"dataset_dir={prepared_dataset}", "data.test_areas=[test_grid]",
              "figures.enabled=false", "evaluation.pca_dims=[]", "evaluation.culling=50"]
    _, first, _ = run_eval(tmp_path / "a", *common, f"evaluation.cache_dir={tmp_path / 'cache'}")
    cached = tmp_path / "cache" / "test_grid.npz"
    stamp = cached.stat().st_mtime_ns
    digest = read_embeddings(cached).provenance["config_digest"]
    assert first["areas"]["test_grid"]["exported"] is True

    def no_export(*args, **kwargs):
        raise AssertionError("the area was embedded again")

    monkeypatch.setattr(export, "embed_area", no_export)
    _, again, _ = run_eval(tmp_path / "b", *common, f"evaluation.cache_dir={tmp_path / 'cache'}")
    assert again["areas"]["test_grid"]["exported"] is False and cached.stat().st_mtime_ns == stamp
    assert again["areas"]["test_grid"]["recall@5"] == first["areas"]["test_grid"]["recall@5"]

    # another panorama size: the cached embeddings no longer fit, and say why
    changed = [*common, f"evaluation.cache_dir={tmp_path / 'cache'}", "checkpoint_data=[tile_size,modalities]",
               "data.panorama_size=[16,32]"]
    with pytest.raises(SystemExit) as exit_info:
        run_eval(tmp_path / "c", *changed)
    assert exit_info.value.code == 2
    assert cached.stat().st_mtime_ns == stamp
    monkeypatch.undo()
    _, redone, _ = run_eval(tmp_path / "d", *changed, "overwrite=true")
    assert redone["areas"]["test_grid"]["exported"] is True and redone["data"]["panorama_size"] == [16, 32]
    assert read_embeddings(cached).provenance["config_digest"] != digest
    _, reused, _ = run_eval(tmp_path / "e", *changed)
    assert reused["areas"]["test_grid"]["exported"] is False


def test_refusal_names_what_changed(checkpoint, prepared_dataset, tmp_path, capsys):
    common = [f"ckpt_path={checkpoint}", f"dataset_dir={prepared_dataset}", "data.test_areas=[test_riverside]",
              "figures.enabled=false", "evaluation.pca_dims=[]", "evaluation.culling=50",
              f"evaluation.cache_dir={tmp_path / 'cache'}"]
    run_eval(tmp_path / "a", *common)
    capsys.readouterr()
    with pytest.raises(SystemExit):
        run_eval(tmp_path / "b", *common, "checkpoint_data=[panorama_size,modalities]", "data.tile_size=16")
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("geoloc-eval: error: ")
    assert "data.tile_size (32 -> 16)" in err[0] and "overwrite=true" in err[0]


def test_a_city_the_checkpoint_never_saw(checkpoint, second_city, tmp_path):
    manifest = json.loads((second_city / "manifest.json").read_text())
    tests = {a["name"]: a["count"] for a in manifest["areas"] if a["split"] == "test"}
    _, metrics, _ = run_eval(tmp_path, f"ckpt_path={checkpoint}", f"dataset_dir={second_city}",
                             "figures.examples=1")
    assert metrics["dataset_dir"] == str(second_city.resolve())
    assert metrics["data"]["panorama_size"] == [32, 64] and metrics["data"]["tile_size"] == 32
    assert {a: m["num_queries"] for a, m in metrics["areas"].items()} == tests
    for area, m in metrics["areas"].items():
        file = read_embeddings(m["embeddings"])
        assert file.pano_id.tolist() == [line.split(",")[0] for line in
                                         (second_city / "csv" / f"{area}.csv").read_text().splitlines()]
        assert len(m["route_accuracy"]) == 8 and len(m["routes"]["culling100"]["route_accuracy"]) == 8
        ranks = brute_ranks(file.map_embeddings, file.query_embeddings, 128)
        assert m["recall@1"] == pytest.approx(recall(ranks, 1), abs=1e-6)


def test_multirun_over_evaluation_keys(checkpoint, prepared_dataset, tmp_path):
    cmd = [sys.executable, "-m", "geoloc.apps.eval", "-m", f"ckpt_path={checkpoint}", f"dataset_dir={prepared_dataset}",
           "data.test_areas=[test_grid]", "figures.enabled=false", "evaluation.pca_dims=[]",
           "evaluation.culling=50,100", f"paths.output_root={tmp_path}", *QUICK_EVAL]
    done = subprocess.run(cmd, cwd=REPO, env=eval_env(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    sweep = tmp_path / "eval" / "multirun" / path_key(str(checkpoint)) / "adhoc"
    jobs = sorted(sweep.glob("*/metrics.json"), key=lambda p: int(p.parent.name.split("_")[0]))
    assert len(jobs) == 2 and all("evaluation.culling=" in p.parent.name for p in jobs)
    m50, m100 = (json.loads(p.read_text())["areas"]["test_grid"] for p in jobs)
    assert m50["culling"] == 50 and m100["culling"] == 100
    assert m50["exported"] is True and m100["exported"] is False  # one export serves the whole sweep
    assert m100["route_accuracy"] == m100["routes"]["culling100"]["route_accuracy"]
    assert m50["embeddings"] == m100["embeddings"]


# -- bad input ---------------------------------------------------------------------------------------
def _error(capsys, where: Path, *overrides: str) -> str:
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_info:
        run_eval(where, *overrides)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("geoloc-eval: error: "), err
    return err[0]


def test_bad_checkpoints_and_areas(checkpoint, prepared_dataset, tmp_path, capsys):
    data = f"dataset_dir={prepared_dataset}"
    assert "checkpoint not found" in _error(capsys, tmp_path / "a", f"ckpt_path={tmp_path / 'none.ckpt'}", data)
    assert "ckpt_path=<file.ckpt> is required" in _error(capsys, tmp_path / "b", data)
    corrupt = tmp_path / "corrupt.ckpt"
    corrupt.write_bytes(checkpoint.read_bytes()[:5000])
    assert "cannot read the checkpoint" in _error(capsys, tmp_path / "c", f"ckpt_path={corrupt}", data)
    # a checkpoint whose weights belong to another model config: the mismatched keys are named
    saved = torch.load(checkpoint, weights_only=True)
    saved["hyper_parameters"]["model"]["embedding_dim"] = 8
    other = tmp_path / "other.ckpt"
    torch.save(saved, other)
    message = _error(capsys, tmp_path / "d", f"ckpt_path={other}", data)
    assert "written for another model config" in message and "shape mismatch" in message
    assert "model.pano.6.weight" in message
    message = _error(capsys, tmp_path / "e", f"ckpt_path={checkpoint}", data, "data.test_areas=[downtown]")
    assert "unknown area 'downtown'" in message and "test_grid" in message
    message = _error(capsys, tmp_path / "f", f"ckpt_path={checkpoint}", f"dataset_dir={tmp_path / 'nowhere'}")
    assert f"dataset_dir={tmp_path / 'nowhere'}: dataset folder not found" in message
    assert "evaluation.culling" in _error(capsys, tmp_path / "g", f"ckpt_path={checkpoint}", data,
                                          "evaluation.culling=150")


def test_ivfpq_search_and_complexity_only(checkpoint, prepared_dataset, tmp_path):
    common = [f"ckpt_path={checkpoint}", f"dataset_dir={prepared_dataset}", "data.test_areas=[test_grid]",
              "figures.enabled=false", "evaluation.pca_dims=[]", "evaluation.culling=50"]
    # one cell and 16 PQ codes of 4 bits: the 46 maps can train it; distances are approximate
    _, metrics, _ = run_eval(tmp_path / "a", *common, "evaluation.retrieval_dim=null", "evaluation.search.kind=ivfpq",
                             "evaluation.search.nlist=1", "evaluation.search.nbits=4", "evaluation.search.m=16")
    m = metrics["areas"]["test_grid"]
    assert metrics["evaluation"]["search"]["kind"] == "ivfpq"
    assert 0 <= m["recall@1"] <= m["recall@5"] <= m["recall@10"] <= 100 and m["num_queries"] == 46
    assert m["retrieval"]["full"]["recall_at_k"]["k"] == list(range(1, 21))
    # complexity only: no area is embedded
    run, only, _ = run_eval(tmp_path / "b", *common, "evaluate=false", "complexity=true",
                            "complexity_options.repeats=2", "complexity_options.warmup=0")
    assert only["areas"] == {} and only["complexity"]["params"] > 0
    assert not (tmp_path / "b" / "outputs" / "eval" / "cache").exists()


def test_the_value_returned_to_sweepers():
    from geoloc.apps.eval import optimized_value

    payload = {"areas": {"a": {"recall@1": 10.0, "route_accuracy": [1.0, 30.0]},
                         "b": {"recall@1": 20.0, "route_accuracy": [3.0, 50.0]}}}
    assert optimized_value(payload, "recall@1") == 15.0
    assert optimized_value(payload, "route@2") == 40.0
    assert optimized_value(payload, "route@3") is None and optimized_value(payload, None) is None


def test_the_hmm_search_end_to_end_with_its_picture(checkpoint, prepared_dataset, tmp_path):
    from PIL import Image

    from geoloc.evaluation.route_hmm import hmm_route_localization
    from geoloc.evaluation.route_localization import route_localization

    run, metrics, _ = run_eval(tmp_path, f"ckpt_path={checkpoint}", f"dataset_dir={prepared_dataset}",
                               "data.test_areas=[test_grid]", "figures.enabled=false", "evaluation.pca_dims=[]",
                               "evaluation.culling=50", "evaluation.route.method=hmm", "figure=true",
                               "figure_route=1", "figure_steps=3")
    m = metrics["areas"]["test_grid"]
    file = read_embeddings(m["embeddings"])
    pca = fit_pca(file.map_embeddings.astype(np.float64), 16)
    arrays = (pca.transform(file.map_embeddings.astype(np.float64)),
              pca.transform(file.query_embeddings.astype(np.float64)), file.neighbor_ptr, file.neighbor_idx,
              file.test_routes)
    hmm = hmm_route_localization(*arrays, temperature=0.11, culling=50.0)
    paper = route_localization(*arrays, culling=50.0)
    # the headline is the HMM's, the paper's stays beside it
    assert m["route_method"] == "hmm" and m["route_accuracy"] == pytest.approx(hmm.accuracy, abs=1e-6)
    assert m["routes"]["hmm"]["route_accuracy"] == m["route_accuracy"]
    assert m["routes"]["culling50"]["route_accuracy"] == pytest.approx(paper.accuracy, abs=1e-6)
    gif = run / metrics["route_figures"]["test_grid"]
    with Image.open(gif) as image:
        assert image.n_frames == 3
    assert len(list(gif.parent.glob("step*.png"))) == 3
    drawn = {p["kind"]: p for p in json.loads((gif.parent / "steps.json").read_text())["panels"]}
    assert drawn["hmm"]["best_node"] == hmm.best_node[1, :3].tolist()
    assert drawn["paper"]["best_node"] == paper.best_node[1, :3].tolist()
    assert drawn["hmm"]["best_name"] == [str(file.pano_id[n]) for n in hmm.best_node[1, :3]]
