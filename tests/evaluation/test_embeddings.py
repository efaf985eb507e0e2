"""The one embedding file format: round trip, the published files as they are, clear errors."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

from geoloc.errors import InputError
from geoloc.evaluation.embeddings import EmbeddingFile, read_embeddings, write_embeddings


def small_file(**changes) -> EmbeddingFile:
    rng = np.random.default_rng(0)
    fields = dict(
        map_embeddings=rng.normal(size=(4, 3)),
        query_embeddings=rng.normal(size=(4, 3)).astype(np.float32),
        neighbor_ptr=np.array([0, 1, 2, 3, 3]),
        neighbor_idx=np.array([1, 2, 3], dtype=np.int32),
        test_routes=np.array([[0, 1, 2], [1, 2, 3]], dtype=np.int32),
        yaw=np.array([0.0, 90.0, 180.0, 270.0]),
    )
    fields.update(changes)
    return EmbeddingFile(**fields)


def raw_npz(path, **arrays):
    np.savez(path, **arrays)
    return path


def test_round_trip_keeps_every_key(tmp_path):
    original = small_file(
        rankings={"culling50": np.array([[1, 0, 1], [0, 0, 1]], dtype=np.int16)},
        pano_id=np.array(["a", "bb", "ccc", "d"]),
        lat=np.array([40.7, 40.71, 40.72, 40.73]),
        lon=np.array([-74.0, -74.01, -74.02, -74.03]),
        area="unionsquare5kU",
        provenance={"checkpoint": "/runs/best.ckpt", "config_digest": "abc123", "model": "pixel_to_point"},
    )
    path = write_embeddings(tmp_path / "area.npz", original)
    back = read_embeddings(path)
    for key, value in original.arrays().items():
        np.testing.assert_array_equal(back.arrays()[key], value)
        assert back.arrays()[key].dtype == value.dtype
    assert back.area == "unionsquare5kU"
    assert back.provenance == original.provenance
    assert set(back.rankings) == {"culling50"}
    assert (back.num_locations, back.dim, back.num_routes, back.route_length) == (4, 3, 2, 3)
    assert not list(tmp_path.glob(".*part"))  # nothing half-written left beside it


def test_published_files_read_as_they_are(published_routes):
    for path in sorted(published_routes.glob("*.npz")):
        f = read_embeddings(path)
        assert f.map_embeddings.shape == (5000, 16)
        assert f.test_routes.shape == (500, 40)
        assert set(f.rankings) == {"culling50", "culling100"}
        assert f.area is None and f.pano_id is None


def test_missing_key_names_the_file_and_key(tmp_path):
    arrays = small_file().arrays()
    del arrays["yaw"]
    path = raw_npz(tmp_path / "x.npz", **arrays)
    with pytest.raises(InputError, match=r"x\.npz: missing key 'yaw'"):
        read_embeddings(path)


def test_wrong_shapes_are_named(tmp_path):
    arrays = small_file().arrays()
    bad = {**arrays, "query_embeddings": np.zeros((4, 2))}
    with pytest.raises(InputError, match=r"x\.npz: key 'query_embeddings' has shape \(4, 2\), expected \(4, 3\)"):
        read_embeddings(raw_npz(tmp_path / "x.npz", **bad))
    bad = {**arrays, "yaw": np.zeros(3)}
    with pytest.raises(InputError, match=r"key 'yaw' must be floats of shape \(4,\)"):
        read_embeddings(raw_npz(tmp_path / "y.npz", **bad))
    bad = {**arrays, "neighbor_ptr": np.array([0, 1, 2, 3])}
    with pytest.raises(InputError, match=r"z\.npz: neighbor_ptr"):
        read_embeddings(raw_npz(tmp_path / "z.npz", **bad))
    bad = {**arrays, "ranking_culling50": np.zeros((2, 4), dtype=np.int16)}
    with pytest.raises(InputError, match="ranking_culling50"):
        read_embeddings(raw_npz(tmp_path / "w.npz", **bad))


def test_bad_contents_are_named(tmp_path):
    arrays = small_file().arrays()
    with pytest.raises(InputError, match="unknown key 'extra'"):
        read_embeddings(raw_npz(tmp_path / "a.npz", **arrays, extra=np.zeros(2)))
    nan = arrays["map_embeddings"].copy()
    nan[1, 1] = np.nan
    with pytest.raises(InputError, match="'map_embeddings' has NaN"):
        read_embeddings(raw_npz(tmp_path / "b.npz", **{**arrays, "map_embeddings": nan}))
    with pytest.raises(InputError, match="key 'test_routes'.*not an edge"):
        read_embeddings(raw_npz(tmp_path / "c.npz", **{**arrays, "test_routes": np.array([[0, 2, 3]])}))
    with pytest.raises(InputError, match="key 'area' must be a single string"):
        read_embeddings(raw_npz(tmp_path / "d.npz", **arrays, area=np.array([1, 2])))
    np.savez(tmp_path / "e.npz", **arrays, pano_id=np.array([object()] * 4, dtype=object))
    with pytest.raises(InputError, match="key 'pano_id' cannot be read without pickle"):
        read_embeddings(tmp_path / "e.npz")


def test_files_that_are_not_embedding_files(tmp_path):
    with pytest.raises(InputError, match="no such embedding file"):
        read_embeddings(tmp_path / "absent.npz")
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(InputError, match=r"text\.npz: not an \.npz"):
        read_embeddings(tmp_path / "text.npz")
    with zipfile.ZipFile(tmp_path / "empty.npz", "w"):
        pass
    with pytest.raises(InputError, match="missing key 'map_embeddings'"):
        read_embeddings(tmp_path / "empty.npz")
    with pytest.raises(InputError, match=r"must end in \.npz"):
        write_embeddings(tmp_path / "area.npy", small_file())


def test_constructing_validates(tmp_path):
    with pytest.raises(InputError, match="query_embeddings"):
        small_file(query_embeddings=np.zeros((3, 3)))
    with pytest.raises(InputError, match="unknown provenance key 'owner'"):
        small_file(provenance={"owner": "me"})
    with pytest.raises(InputError, match="map_embeddings"):
        small_file(map_embeddings=np.zeros((4, 3), dtype=np.int64))
