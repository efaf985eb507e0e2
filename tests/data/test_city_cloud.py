"""The city cloud: labels parsed from float text, binary caches rebuilt when stale, the grid index."""

from __future__ import annotations

import os
import pickle

import numpy as np
import pytest

from geoloc.data.city_cloud import CityCloud, GridIndex, read_labels_text
from geoloc.data.formats import DatasetFormatError
from geoloc.data.layout import DatasetLayout

from .conftest import CITY, tiny_cloud


def test_labels_are_read_from_float_text(tmp_path):
    path = tmp_path / "cityU.csv"
    path.write_text("4.0\n13.0\n\n0.0\n24.0\n")
    labels = read_labels_text(path, expected=4)
    assert labels.dtype == np.uint8 and labels.tolist() == [4, 13, 0, 24]


@pytest.mark.parametrize(
    ("text", "match"),
    [("4.0\n13.0\nbuilding\n", r"cityU.csv:3: label 'building' is not a number"),
     ("4.0\n4.5\n", r"cityU.csv:2: label '4.5' is not a semantic id"),
     ("4.0\n25.0\n", r"cityU.csv:2: label '25.0' is not a semantic id"),
     ("4.0\n-1.0\n", r"cityU.csv:2: label '-1.0' is not a semantic id")],
)
def test_a_bad_label_line_is_named(tmp_path, text, match):
    path = tmp_path / "cityU.csv"
    path.write_text(text)
    with pytest.raises(DatasetFormatError, match=match):
        read_labels_text(path)


def test_cloud_and_labels_of_different_length_are_an_error(tiny_dataset):
    layout = DatasetLayout(tiny_dataset)
    with open(layout.cloud_labels(CITY), "a") as f:
        f.write("4.0\n")
    cloud = CityCloud(layout, CITY)
    with pytest.raises(DatasetFormatError, match=r"tinycityU.csv: 10214 labels for a cloud of 10213 points"):
        _ = cloud.labels


def test_missing_or_malformed_cloud_is_named(tiny_dataset):
    layout = DatasetLayout(tiny_dataset)
    np.save(layout.cloud_xyz(CITY), np.zeros((4, 2), np.float32))
    with pytest.raises(DatasetFormatError, match=r"tinycityU.npy: expected a \(P, 3\) float array"):
        _ = CityCloud(layout, CITY).xyz
    layout.cloud_xyz(CITY).unlink()
    with pytest.raises(DatasetFormatError, match=r"tinycityU.npy: city point cloud not found"):
        _ = CityCloud(layout, CITY).xyz


def test_label_cache_is_binary_memory_mapped_and_rebuilt_when_stale(tiny_dataset):
    layout = DatasetLayout(tiny_dataset)
    xyz, labels = tiny_cloud()
    cloud = CityCloud(layout, CITY)
    assert isinstance(cloud.labels, np.memmap)
    assert np.array_equal(cloud.labels, labels)
    cached = list((layout.cache_dir / CITY).glob("labels.*.npy"))
    assert len(cached) == 1
    # a cloud whose labels changed: the old cache is stale and replaced
    changed = labels.copy()
    changed[0] = 4
    layout.cloud_labels(CITY).write_text("".join(f"{float(v)}\n" for v in changed))
    st = layout.cloud_labels(CITY).stat()
    os.utime(layout.cloud_labels(CITY), ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    again = CityCloud(layout, CITY)
    assert again.labels[0] == 4
    assert [p for p in (layout.cache_dir / CITY).glob("labels.*.npy")] != cached
    assert len(list((layout.cache_dir / CITY).glob("labels.*.npy"))) == 1


def test_grid_square_holds_exactly_the_cells_it_touches():
    rng = np.random.default_rng(3)
    ground = rng.uniform(-100, 100, size=(5000, 2))
    grid = GridIndex.build(ground, cell_m=10.0)
    assert np.array_equal(np.sort(grid.order), np.arange(5000))
    for center, half in [((0.0, 0.0), 25.0), ((95.0, -95.0), 12.0), ((-300.0, 0.0), 10.0)]:
        got = np.sort(grid.square(center, half))
        inside = np.all(np.abs(ground - np.asarray(center)) <= half, axis=1)
        assert set(np.flatnonzero(inside)) <= set(got.tolist())
        # every returned point lies in a touched cell: within one cell of the square
        assert np.all(np.abs(ground[got] - np.asarray(center)) <= half + 10.0)
    assert grid.square((-300.0, 0.0), 10.0).size == 0


def test_cloud_caches_survive_pickling_without_copying_arrays(tiny_dataset):
    cloud = CityCloud(DatasetLayout(tiny_dataset), CITY)
    cloud.prepare()
    state = pickle.dumps(cloud)
    assert len(state) < 5000  # paths only, not 10k points
    back = pickle.loads(state)
    assert np.array_equal(back.grid.order, cloud.grid.order)
    assert isinstance(back.xyz, np.memmap)
