"""The published text formats are read as released and written back identically."""

from __future__ import annotations

import numpy as np
import pytest

from geoloc.data.formats import (
    AreaSplit,
    DatasetFormatError,
    Links,
    Nodes,
    read_area_split,
    read_links,
    read_nodes,
    write_area_split,
    write_links,
    write_nodes,
)
from geoloc.data.layout import DatasetLayout


def test_reads_the_published_union_square_split(published_examples):
    layout = DatasetLayout(published_examples)
    split = read_area_split(layout, "unionsquare5kU")
    assert len(split) == 5000
    # row 2 of the released files is the example location
    assert split.pano_id[1] == "_dlEF8O77LTsFm2G9m7EiA"
    assert split.global_index[1] == 46265
    assert split.heading[1] == 217.0
    assert split.lat[1] == pytest.approx(40.734815)
    assert split.x[1] == pytest.approx(-770.1668387537234)
    assert set(split.city) == {"manhattan"}
    assert layout.tile("manhattan", 46265).is_file()
    assert layout.panorama("manhattan", split.pano_id[1]).is_file()
    crop = np.load(layout.crop_index("unionsquare5kU", split.pano_id[1]))
    assert crop.dtype == np.int64 and crop.shape == (31365,)


def test_split_round_trip(tmp_path):
    layout = DatasetLayout(tmp_path)
    split = AreaSplit(
        name="test_grid",
        pano_id=np.array(["a-1", "_b2"], dtype=object),
        lat=np.array([60.1, 60.2]),
        lon=np.array([24.9, -0.1 / 3]),
        heading=np.array([0.0, 271.25]),
        city=np.array(["synthetic", "synthetic"], dtype=object),
        x=np.array([1.5, -2.0 / 7]),
        minus_y=np.array([-3.0, 4.0]),
        global_index=np.array([0, 12345]),
    )
    write_area_split(layout, split)
    back = read_area_split(layout, "test_grid")
    for field in ("pano_id", "lat", "lon", "heading", "city", "x", "minus_y", "global_index"):
        assert np.array_equal(getattr(back, field), getattr(split, field)), field
    assert layout.area_set_csv("test_grid").read_text() == "synthetic,0\nsynthetic,12345\n"


def test_nodes_and_links_round_trip_and_negative_yaw(tmp_path):
    nodes = Nodes(np.array(["p0", "p1"], dtype=object), np.array([10.0, 350.5]), np.array([1.0, 2.0]),
                  np.array([3.0, 4.0]))
    write_nodes(tmp_path / "nodes.txt", nodes)
    back = read_nodes(tmp_path / "nodes.txt")
    assert back.pano_id.tolist() == ["p0", "p1"] and back.yaw.tolist() == [10.0, 350.5]
    (tmp_path / "neg.txt").write_text("p0,-90,1,2\n")
    assert read_nodes(tmp_path / "neg.txt").yaw.tolist() == [270.0]
    links = Links(np.array(["p0"], dtype=object), np.array([12.5]), np.array(["p1"], dtype=object))
    write_links(tmp_path / "links.txt", links)
    back_links = read_links(tmp_path / "links.txt")
    assert back_links.target.tolist() == ["p1"] and back_links.bearing.tolist() == [12.5]


def test_malformed_files_name_the_file_and_line(tmp_path):
    path = tmp_path / "nodes.txt"
    path.write_text("p0,10,1,2\np1,ten,1,2\n")
    with pytest.raises(DatasetFormatError, match=r"nodes.txt: row 2: yaw 'ten'"):
        read_nodes(path)
    path.write_text("p0,10,1\n")
    with pytest.raises(DatasetFormatError, match=r"nodes.txt:1: expected 4"):
        read_nodes(path)
    with pytest.raises(DatasetFormatError, match="missing.txt: file not found"):
        read_links(tmp_path / "missing.txt")


def test_split_files_that_disagree_are_rejected(tmp_path):
    layout = DatasetLayout(tmp_path)
    layout.csv_dir.mkdir()
    layout.area_csv("a").write_text("p0,1,2,3,c\np1,1,2,3,c\n")
    layout.area_xy_csv("a").write_text("p0,1,2,3,c\n")
    layout.area_set_csv("a").write_text("c,0\n")
    with pytest.raises(DatasetFormatError, match="disagree in length"):
        read_area_split(layout, "a")
    layout.area_xy_csv("a").write_text("p0,1,2,3,c\npX,1,2,3,c\n")
    layout.area_set_csv("a").write_text("c,0\nc,1\n")
    with pytest.raises(DatasetFormatError, match="disagree at row 2"):
        read_area_split(layout, "a")
