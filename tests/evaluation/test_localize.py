"""geoloc-localize: the ranking on embeddings with known answers, the query reading, the app end to end."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from geoloc.apps.localize import localize as localize_app
from geoloc.data.config import SampleConfig
from geoloc.data.dataset import GeolocDataset
from geoloc.data.formats import read_area_split
from geoloc.data.layout import DatasetLayout
from geoloc.evaluation.embeddings import EmbeddingFile, read_embeddings
from geoloc.evaluation.query_ranking import (
    embed_queries,
    load_query_panorama,
    localize,
    query_files,
    rank_locations,
    true_rank,
)
from tests.conftest import compose_config
from tests.evaluation.eval_runs import QUICK_LOCALIZE

PNG = b"\x89PNG\r\n\x1a\n"


def unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def chain_file(maps: np.ndarray, queries: np.ndarray) -> EmbeddingFile:
    """An embedding file of K locations on a one-way chain, with pano ids loc0, loc1, ..."""
    k = len(maps)
    return EmbeddingFile(map_embeddings=maps, query_embeddings=queries, neighbor_ptr=np.r_[np.arange(k), k - 1],
                         neighbor_idx=np.arange(1, k), test_routes=np.array([[0, 1]]), yaw=np.zeros(k),
                         pano_id=np.array([f"loc{i}" for i in range(k)]), lat=40.7 + np.arange(k) * 1e-4,
                         lon=-74.0 + np.arange(k) * 1e-4, area="chain")


def test_an_exact_model_finds_every_query_at_rank_one():
    rng = np.random.default_rng(0)
    maps = unit(rng.normal(size=(200, 12)))
    file = chain_file(maps, maps.copy())
    order = rng.permutation(200)[:7]
    paths = [Path(f"/queries/loc{i}.jpg") for i in order]
    results = localize(maps[order], paths, file, top_k=5)
    for i, r in zip(order, results, strict=True):
        assert r.rows[0] == i and r.true_row == i and r.true_rank == 0
        assert r.similarity[0] == pytest.approx(1.0)
        assert np.all(np.diff(r.similarity) <= 0)


def test_ranking_against_brute_force_with_ties_and_noise():
    rng = np.random.default_rng(1)
    maps = rng.normal(size=(50, 6))
    maps[10] = maps[3]  # two locations with the same map embedding: the lower row ranks first
    maps[30] = 4.0 * maps[3]  # and a copy scaled by a power of two: exactly the same cosine similarity
    queries = np.vstack([maps[3], maps[[5, 7, 9]] + 0.3 * rng.normal(size=(3, 6))])
    rows, sims = rank_locations(queries, maps, top_k=4)
    assert rows[0, :3].tolist() == [3, 10, 30]
    cos = unit(queries) @ unit(maps).T
    for q in range(len(queries)):
        order = sorted(range(50), key=lambda j: (-round(cos[q, j], 12), j))
        assert rows[q].tolist() == order[:4]
        np.testing.assert_allclose(sims[q], cos[q, order[:4]], atol=1e-12)
        assert [true_rank(queries[q], maps, j) for j in range(50)] == [order.index(j) for j in range(50)]
    assert rank_locations(queries, maps, top_k=80)[0].shape == (4, 50)  # k is capped at the area size


def test_query_files_and_bad_queries(tmp_path):
    from geoloc.errors import InputError

    (tmp_path / "b.jpg").write_bytes(b"x")
    (tmp_path / "a.png").write_bytes(b"x")
    (tmp_path / "notes.txt").write_text("x")
    assert [p.name for p in query_files(tmp_path)] == ["a.png", "b.jpg"]
    with pytest.raises(InputError, match="no such file or folder"):
        query_files(tmp_path / "missing.jpg")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="holds no image files"):
        query_files(tmp_path / "empty")
    with pytest.raises(InputError, match="b.jpg: not an image"):
        load_query_panorama(tmp_path / "b.jpg", (32, 64))


def test_a_query_file_is_read_as_the_dataset_reads_its_panoramas(prepared_dataset):
    layout = DatasetLayout(prepared_dataset)
    dataset = GeolocDataset(prepared_dataset, "test_grid", train=False,
                            config=SampleConfig(modalities=["panorama"], panorama_size=(32, 64)))
    split = read_area_split(layout, "test_grid")
    sample = dataset[3]["panorama"][0]
    path = layout.panorama("synthetic", str(split.pano_id[3]))

    class Echo(torch.nn.Module):  # a "model" whose query embedding is its input
        def embed_panorama(self, panorama):
            return panorama.flatten(1)

    module = torch.nn.Module()
    module.model = Echo()
    embedded = embed_queries(module, [path], (32, 64))
    np.testing.assert_array_equal(embedded[0], sample.flatten().numpy())


@pytest.fixture(scope="module")
def localized(checkpoint, prepared_dataset, tmp_path_factory):
    """geoloc-localize on three of test_riverside's own panoramas, named by their pano ids."""
    where = tmp_path_factory.mktemp("localize")
    layout = DatasetLayout(prepared_dataset)
    split = read_area_split(layout, "test_riverside")
    queries = where / "queries"
    queries.mkdir()
    rows = [0, 17, 40]
    for i in rows:
        shutil.copy(layout.panorama("synthetic", str(split.pano_id[i])), queries / f"{split.pano_id[i]}.jpg")
    cfg = compose_config("localize", [*QUICK_LOCALIZE, f"ckpt_path={checkpoint}", f"dataset_dir={prepared_dataset}",
                                      f"queries={queries}", "area=test_riverside", "top_k=5"], output_dir=where)
    records = localize_app(cfg)
    return where / "run", records, split, rows


def test_localize_app_end_to_end(localized):
    run, records, split, rows = localized
    payload = json.loads((run / "localize.json").read_text())
    assert payload["area"] == "test_riverside" and len(payload["queries"]) == 3
    cached = read_embeddings(payload["embeddings"])
    by_id = {str(p): i for i, p in enumerate(cached.pano_id)}
    for q in payload["queries"]:
        row = by_id[Path(q["query"]).stem]
        assert q["true_pano_id"] == str(split.pano_id[row])
        # the app's query embedding is the one geoloc-eval exported for this panorama: same ranking
        expected_rows, expected_sims = rank_locations(cached.query_embeddings[[row]], cached.map_embeddings, 5)
        assert [c["row"] for c in q["candidates"]] == expected_rows[0].tolist()
        assert [c["similarity"] for c in q["candidates"]] == pytest.approx(expected_sims[0], abs=1e-5)
        assert q["true_rank"] == true_rank(cached.query_embeddings[row], cached.map_embeddings, row) + 1
        for c in q["candidates"]:
            assert c["pano_id"] == str(split.pano_id[c["row"]])
            assert (c["lat"], c["lon"]) == (pytest.approx(split.lat[c["row"]]), pytest.approx(split.lon[c["row"]]))
            assert c["is_true"] == (c["row"] == row)
        assert (run / q["figure"]).read_bytes()[:8] == PNG
    with open(run / "localize.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert len(table) == 15 == len(records)
    assert [int(r["rank"]) for r in table[:5]] == [1, 2, 3, 4, 5]


def _error(capsys, cfg) -> str:
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_info:
        localize_app(cfg)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("geoloc-localize: error: "), err
    return err[0]


def test_localize_bad_input(checkpoint, prepared_dataset, tmp_path, capsys):
    text = tmp_path / "notes.jpg"
    text.write_text("not a panorama")
    base = [*QUICK_LOCALIZE, f"ckpt_path={checkpoint}", f"dataset_dir={prepared_dataset}", "area=test_grid"]
    cfg = compose_config("localize", [*base, f"queries={text}"], output_dir=tmp_path / "a")
    assert f"{text}: not an image" in _error(capsys, cfg)
    panorama = next((prepared_dataset / "jpegs_synthetic_2019").glob("*.jpg"))
    cfg = compose_config("localize", [*base, f"queries={panorama}", "area=harbour"], output_dir=tmp_path / "b")
    assert "unknown area 'harbour'" in _error(capsys, cfg)
    cfg = compose_config("localize", [*base[:-1], f"queries={tmp_path / 'none'}"], output_dir=tmp_path / "c")
    assert "no such file or folder" in _error(capsys, cfg)


def test_localize_a_sequence_along_a_route(checkpoint, prepared_dataset, tmp_path):
    """Four of test_riverside's panoramas along one of its routes, given as a list in route order."""
    from PIL import Image

    from geoloc.evaluation.pca import fit_pca
    from geoloc.evaluation.route_hmm import hmm_route_localization
    from geoloc.evaluation.route_localization import route_localization

    layout = DatasetLayout(prepared_dataset)
    split = read_area_split(layout, "test_riverside")
    route = np.load(prepared_dataset / "routes" / "test_riverside.npz")["test_routes"][2, :4]
    files = []
    for row in route:
        files.append(tmp_path / "queries" / f"{split.pano_id[row]}.jpg")
        files[-1].parent.mkdir(exist_ok=True)
        shutil.copy(layout.panorama("synthetic", str(split.pano_id[row])), files[-1])
    listed = ",".join(f"'{f}'" for f in files)
    cfg = compose_config("localize", [*QUICK_LOCALIZE, f"ckpt_path={checkpoint}", f"dataset_dir={prepared_dataset}",
                                      f"queries=[{listed}]", "area=test_riverside", "sequence=true",
                                      "min_candidates=10"], output_dir=tmp_path)
    localize_app(cfg)
    run = tmp_path / "run"
    payload = json.loads((run / "localize.json").read_text())
    record = payload["route"]
    assert record["true_route"] == route.tolist()
    assert [Path(s["query"]).name for s in record["steps"]] == [f.name for f in files]
    # each step's best location is the searches' on the exported file (PCA-16) for this route
    cached = read_embeddings(payload["embeddings"])
    pca = fit_pca(cached.map_embeddings.astype(np.float64), 16)
    arrays = (pca.transform(cached.map_embeddings.astype(np.float64)),
              pca.transform(cached.query_embeddings.astype(np.float64)), cached.neighbor_ptr, cached.neighbor_idx,
              route[None, :])
    paper = route_localization(*arrays, culling=50.0, min_candidates=10)
    hmm = hmm_route_localization(*arrays, temperature=0.11, culling=50.0, min_candidates=10)
    for kind, result in (("paper", paper), ("hmm", hmm)):
        assert [s[kind]["row"] for s in record["steps"]] == result.best_node[0].tolist()
        assert [s[kind]["localised"] for s in record["steps"]] == result.success[0].tolist()
        assert [s[kind]["pano_id"] for s in record["steps"]] == [str(split.pano_id[n]) for n in result.best_node[0]]
    with Image.open(run / record["figure"]) as gif:
        assert gif.n_frames == 4
    assert len(list((run / "route_figure").glob("step*.png"))) == 4
