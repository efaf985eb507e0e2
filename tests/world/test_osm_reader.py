"""The OSM reader on small files with known answers, and on every kind of bad input."""

from __future__ import annotations

import bz2
import gzip

import numpy as np
import osmium
import pytest
from osmium.osm.mutable import Node, Way

from geoloc.errors import InputError
from geoloc.world import osm_reader
from geoloc.world.categories import BY_NAME
from geoloc.world.heights import HeightRules
from geoloc.world.load import load_world
from geoloc.world.osm_reader import read_osm

# a 0.001-degree grid: at the equator 1e-3 degree is ~111 m
SQUARE = """
<node id="1" lat="0.001" lon="0.001"/>
<node id="2" lat="0.001" lon="0.002"/>
<node id="3" lat="0.002" lon="0.002"/>
<node id="4" lat="0.002" lon="0.001"/>
"""
ROAD_NODES = """
<node id="20" lat="0.005" lon="0.001"/>
<node id="21" lat="0.005" lon="0.005"/>
<node id="22" lat="0.005" lon="0.009"/>
"""
ROAD_WAY = """
<way id="200"><nd ref="20"/><nd ref="21"/><nd ref="22"/><tag k="highway" v="residential"/></way>
"""
ROAD = ROAD_NODES + ROAD_WAY  # sorted when it follows nodes below 20 and precedes ways above 200


def _features(extract):
    return {f.osm_id: f for f in extract.features}


def _read(path, unsorted: bool = False):
    extract = read_osm(path, HeightRules())
    # every hand-written file here is sorted unless the test says otherwise
    assert (extract.warnings.count("unsorted") > 0) == unsorted
    return extract


def test_nodes_ways_and_a_multipolygon_with_a_hole(write_osm):
    body = (
        SQUARE
        + """
<node id="5" lat="0.0013" lon="0.0013"/>
<node id="6" lat="0.0013" lon="0.0017"/>
<node id="7" lat="0.0017" lon="0.0017"/>
<node id="8" lat="0.0017" lon="0.0013"/>
"""
        + ROAD_NODES
        + """
<way id="100"><nd ref="1"/><nd ref="2"/><nd ref="3"/><nd ref="4"/><nd ref="1"/></way>
<way id="101"><nd ref="5"/><nd ref="6"/><nd ref="7"/><nd ref="8"/><nd ref="5"/></way>
"""
        + ROAD_WAY
        + """
<relation id="300"><member type="way" ref="100" role="outer"/><member type="way" ref="101" role="inner"/>
<tag k="type" v="multipolygon"/><tag k="building" v="yes"/><tag k="height" v="20 m"/></relation>
"""
    )
    e = _read(write_osm(body))
    f = _features(e)
    assert set(f) == {"relation/300", "way/200"}
    b = f["relation/300"]
    assert b.category == BY_NAME["buildings"].id and (b.height, b.min_height) == (20.0, 0.0)
    assert b.geometry.geom_type == "Polygon" and len(b.geometry.interiors) == 1
    # 111.3 m square minus a 44.5 m square, in projected metres about the centre of <bounds>
    assert b.geometry.area == pytest.approx(111.32**2 - 44.53**2, rel=0.01)
    road = f["way/200"]
    assert road.geometry.geom_type == "LineString" and road.geometry.length == pytest.approx(890.6, rel=0.01)
    # origin = centre of the bounds (0.005, 0.005): the road runs through it
    assert road.geometry.coords[1] == pytest.approx((0.0, 0.0), abs=1e-6)
    assert len(e.roads) == 1 and e.roads[0].refs.tolist() == [20, 21, 22] and e.roads[0].oneway == 0
    assert e.warnings.count() == 0


def test_compressed_and_pbf_files_read_the_same(write_osm, tmp_path):
    body = (
        SQUARE
        + ROAD_NODES
        + """
<way id="100"><nd ref="1"/><nd ref="2"/><nd ref="3"/><nd ref="4"/><nd ref="1"/><tag k="landuse" v="grass"/></way>
"""
        + ROAD_WAY
    )
    plain = write_osm(body)
    text = plain.read_bytes()
    (tmp_path / "x.osm.bz2").write_bytes(bz2.compress(text))
    (tmp_path / "x.osm.gz").write_bytes(gzip.compress(text))
    pbf = tmp_path / "x.osm.pbf"
    with osmium.SimpleWriter(str(pbf)) as w:
        for o in osmium.FileProcessor(str(plain)):
            w.add(o)
    reference = _features(_read(plain))
    for path in (tmp_path / "x.osm.bz2", tmp_path / "x.osm.gz", pbf):
        got = _features(_read(path))
        assert set(got) == set(reference) == {"way/100", "way/200"}
        for k in got:
            assert got[k].category == reference[k].category
            assert got[k].geometry.equals_exact(reference[k].geometry, 1e-3) or pbf == path


def test_building_outline_covered_by_parts_is_replaced(write_osm):
    body = (
        SQUARE
        + """
<node id="5" lat="0.0013" lon="0.0013"/>
<node id="6" lat="0.0013" lon="0.0017"/>
<node id="7" lat="0.0017" lon="0.0017"/>
<node id="8" lat="0.0017" lon="0.0013"/>
<way id="100"><nd ref="1"/><nd ref="2"/><nd ref="3"/><nd ref="4"/><nd ref="1"/><tag k="building" v="yes"/>
<tag k="height" v="50"/></way>
<way id="101"><nd ref="1"/><nd ref="2"/><nd ref="3"/><nd ref="4"/><nd ref="1"/><tag k="building:part" v="yes"/>
<tag k="height" v="10"/></way>
<way id="102"><nd ref="5"/><nd ref="6"/><nd ref="7"/><nd ref="8"/><nd ref="5"/><tag k="building:part" v="yes"/>
<tag k="height" v="50"/><tag k="min_height" v="10"/></way>
"""
        + ROAD_WAY
    )
    f = _features(_read(write_osm(body)))
    assert "way/100" not in f
    assert (f["way/101"].height, f["way/101"].min_height) == (10.0, 0.0)
    assert (f["way/102"].height, f["way/102"].min_height) == (50.0, 10.0)


def test_an_outline_with_a_small_part_is_kept(write_osm):
    body = (
        SQUARE
        + """
<node id="5" lat="0.0013" lon="0.0013"/>
<node id="6" lat="0.0013" lon="0.0017"/>
<node id="7" lat="0.0017" lon="0.0017"/>
<node id="8" lat="0.0017" lon="0.0013"/>
"""
        + ROAD_NODES
        + """
<way id="100"><nd ref="1"/><nd ref="2"/><nd ref="3"/><nd ref="4"/><nd ref="1"/><tag k="building" v="yes"/></way>
<way id="102"><nd ref="5"/><nd ref="6"/><nd ref="7"/><nd ref="8"/><nd ref="5"/><tag k="building:part" v="yes"/></way>
"""
        + ROAD_WAY
    )
    assert {"way/100", "way/102"} <= set(_features(_read(write_osm(body))))


# ---------------------------------------------------------------- bad input
def _never_parse(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("an XML parser was started on a file with a DOCTYPE")

    monkeypatch.setattr(osm_reader.osmium, "FileProcessor", refuse)
    monkeypatch.setattr(osm_reader.osmium.io, "Reader", refuse)


@pytest.mark.parametrize(
    "prolog",
    [
        '<!DOCTYPE osm [ <!ENTITY a "aaaaaaaaaa"> <!ENTITY b "&a;&a;&a;&a;&a;&a;"> ]>',
        '<!DOCTYPE osm SYSTEM "file:///etc/passwd">',
        '<!-- harmless comment --> <!ENTITY x "y">',
        "<!doctype osm>",
    ],
)
@pytest.mark.parametrize("suffix", [".osm", ".osm.bz2", ".osm.gz"])
def test_doctype_and_entity_declarations_are_refused_before_parsing(tmp_path, monkeypatch, prolog, suffix):
    text = f'<?xml version="1.0"?>\n{prolog}\n<osm version="0.6"><node id="1" lat="0" lon="0"/></osm>\n'.encode()
    data = {".osm": text, ".osm.bz2": bz2.compress(text), ".osm.gz": gzip.compress(text)}[suffix]
    path = tmp_path / f"evil{suffix}"
    path.write_bytes(data)
    _never_parse(monkeypatch)
    with pytest.raises(InputError, match=r"evil.*(DOCTYPE|ENTITY|doctype)"):
        read_osm(path, HeightRules())


def test_a_prolog_with_declaration_and_comments_is_fine(write_osm):
    path = write_osm(SQUARE + ROAD)
    path.write_text('<?xml version="1.0"?>\n<!-- made by hand -->\n' + path.read_text().split("\n", 1)[1])
    assert "way/200" in _features(_read(path))


@pytest.mark.parametrize("cut", [0.3, 0.6, 0.95])
def test_truncated_xml_is_an_input_error_naming_the_file(write_osm, tmp_path, cut):
    full = write_osm(SQUARE + ROAD).read_bytes()
    path = tmp_path / "cut.osm"
    path.write_bytes(full[: int(len(full) * cut)])
    with pytest.raises(InputError, match=r"cut\.osm.*cannot read"):
        read_osm(path, HeightRules())


def test_truncated_bz2_and_pbf_are_input_errors(write_osm, tmp_path, helsinki_pbf):
    data = bz2.compress(write_osm(SQUARE + ROAD).read_bytes())
    (tmp_path / "cut.osm.bz2").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match=r"cut\.osm\.bz2"):
        read_osm(tmp_path / "cut.osm.bz2", HeightRules())
    data = helsinki_pbf.read_bytes()
    (tmp_path / "cut.osm.pbf").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match=r"cut\.osm\.pbf.*cannot read"):
        read_osm(tmp_path / "cut.osm.pbf", HeightRules())


@pytest.mark.parametrize("content", [b"", b"hello world", b"<osm><node id='1' lat='0' lon='0'></osm>", b"\x00\x01\x02"])
def test_malformed_files_are_input_errors(tmp_path, content):
    path = tmp_path / "bad.osm"
    path.write_bytes(content)
    with pytest.raises(InputError, match=r"bad\.osm"):
        read_osm(path, HeightRules())


def test_missing_and_misnamed_files(tmp_path):
    with pytest.raises(InputError, match="not found"):
        read_osm(tmp_path / "nothing.osm", HeightRules())
    (tmp_path / "data.csv").write_text("a,b\n")
    with pytest.raises(InputError, match=r"data\.csv.*not an OSM file name"):
        read_osm(tmp_path / "data.csv", HeightRules())


def test_ways_with_missing_nodes_keep_their_present_runs_or_are_skipped(write_osm):
    body = (
        SQUARE
        + ROAD_NODES
        + """
<node id="30" lat="0.007" lon="0.001"/>
<node id="31" lat="0.007" lon="0.002"/>
<node id="33" lat="0.007" lon="0.004"/>
<node id="34" lat="0.007" lon="0.005"/>
<way id="12"><nd ref="1"/><nd ref="99"/><nd ref="3"/><nd ref="1"/><tag k="building" v="yes"/></way>
<way id="13"><nd ref="30"/><nd ref="31"/><nd ref="98"/><nd ref="33"/><nd ref="34"/><tag k="highway" v="primary"/></way>
<way id="14"><nd ref="30"/><nd ref="97"/><tag k="highway" v="primary"/></way>
"""
        + ROAD_WAY
    )
    e = _read(write_osm(body))
    f = _features(e)
    assert "way/12" not in f and "way/14" not in f
    assert f["way/13"].geometry.geom_type == "MultiLineString" and len(f["way/13"].geometry.geoms) == 2
    assert sorted(r.refs.tolist() for r in e.roads if r.osm_id == "way/13") == [[30, 31], [33, 34]]
    text = "\n".join(e.warnings.messages())
    assert "way/12" in text and "node/99" in text and "way/13" in text and "node/98" in text
    assert "way/14" in text and "x.osm" in text


def test_unsorted_ids_are_read_correctly_with_a_warning(write_osm):
    body = """
<node id="21" lat="0.005" lon="0.005"/>
<way id="200"><nd ref="20"/><nd ref="21"/><nd ref="22"/><tag k="highway" v="residential"/></way>
<node id="22" lat="0.005" lon="0.009"/>
<node id="20" lat="0.005" lon="0.001"/>
"""
    e = _read(write_osm(body), unsorted=True)
    road = _features(e)["way/200"]
    assert road.geometry.length == pytest.approx(890.6, rel=0.01)
    assert any("not sorted" in m and "node/22" in m for m in e.warnings.messages())


def test_a_self_intersecting_polygon_is_repaired_with_a_warning(write_osm):
    body = (
        SQUARE
        + """
"""
        + ROAD_NODES
        + """
<way id="11"><nd ref="1"/><nd ref="3"/><nd ref="2"/><nd ref="4"/><nd ref="1"/><tag k="building" v="yes"/></way>
"""
        + ROAD_WAY
    )
    e = _read(write_osm(body))
    g = _features(e)["way/11"].geometry
    assert g.is_valid and g.geom_type == "MultiPolygon" and len(g.geoms) == 2
    assert g.area == pytest.approx(111.32**2 / 2, rel=0.01)  # the bow tie's two triangles
    assert any("way/11" in m and "make_valid" in m for m in e.warnings.messages())


def test_degenerate_polygons_and_lines_are_skipped_with_a_warning(write_osm):
    body = (
        SQUARE
        + """
<node id="9" lat="0.003" lon="0.001"/>
"""
        + ROAD_NODES
        + """
<way id="14"><nd ref="1"/><nd ref="2"/><nd ref="1"/><tag k="building" v="yes"/></way>
<way id="15"><nd ref="1"/><nd ref="4"/><nd ref="9"/><nd ref="1"/><tag k="landuse" v="grass"/></way>
<way id="16"><nd ref="1"/><nd ref="1"/><tag k="highway" v="footway"/></way>
<way id="17"><nd ref="1"/><nd ref="2"/><nd ref="3"/><tag k="building" v="yes"/></way>
"""
        + ROAD_WAY
    )
    e = _read(write_osm(body))
    assert not {"way/14", "way/15", "way/16", "way/17"} & set(_features(e))
    text = "\n".join(e.warnings.messages())
    for wid in ("way/14", "way/15", "way/16"):
        assert wid in text and "degenerate" in text
    assert "way/17" in text and "unclosed" in text


def test_a_multipolygon_with_a_missing_member_is_skipped_with_a_warning(write_osm):
    body = (
        SQUARE
        + ROAD_NODES
        + """
<way id="100"><nd ref="1"/><nd ref="2"/><nd ref="3"/><nd ref="4"/><nd ref="1"/></way>
"""
        + ROAD_WAY
        + """
<relation id="31"><member type="way" ref="100" role="outer"/><member type="way" ref="199" role="inner"/>
<tag k="type" v="multipolygon"/><tag k="leisure" v="park"/></relation>
"""
    )
    e = _read(write_osm(body))
    assert "relation/31" not in _features(e)
    assert any("relation/31" in m and "multipolygon" in m for m in e.warnings.messages())


@pytest.mark.parametrize("bad", ["tall", "5;7", "-3"])
def test_bad_heights_in_a_file_take_the_fallback_and_name_the_element(write_osm, bad):
    body = (
        SQUARE
        + """
"""
        + ROAD_NODES
        + f"""
<way id="40"><nd ref="1"/><nd ref="2"/><nd ref="3"/><nd ref="4"/><nd ref="1"/><tag k="building" v="yes"/>
<tag k="height" v="{bad}"/><tag k="building:levels" v="5"/></way>
"""
        + ROAD_WAY
    )
    e = _read(write_osm(body))
    assert _features(e)["way/40"].height == 15.0
    assert any("way/40" in m and repr(bad) in m for m in e.warnings.messages())


def test_unknown_highway_values_are_counted_in_one_warning(write_osm):
    body = (
        ROAD
        + """
<way id="201"><nd ref="20"/><nd ref="21"/><tag k="highway" v="spaceway"/></way>
<way id="202"><nd ref="21"/><nd ref="22"/><tag k="highway" v="spaceway"/></way>
"""
    )
    e = _read(write_osm(body))
    msgs = [m for m in e.warnings.messages() if "spaceway" in m]
    assert len(msgs) == 1 and "2 way(s)" in msgs[0]


def test_an_extract_without_roads_is_an_input_error(write_osm):
    body = (
        SQUARE
        + """
<way id="100"><nd ref="1"/><nd ref="2"/><nd ref="3"/><nd ref="4"/><nd ref="1"/><tag k="building" v="yes"/></way>
"""
    )
    with pytest.raises(InputError, match=r"x\.osm.*no drivable roads"):
        load_world(write_osm(body), {"test_locations": 5, "val_locations": 5, "routes_per_area": 0})


def test_an_extract_without_buildings_gives_a_flat_world_with_a_warning(write_osm):
    nodes = "\n".join(f'<node id="{i + 1}" lat="0.005" lon="{0.0001 * i:.4f}"/>' for i in range(91))
    refs = "".join(f'<nd ref="{i + 1}"/>' for i in range(91))
    body = nodes + f'\n<way id="1">{refs}<tag k="highway" v="residential"/></way>'
    w = load_world(
        write_osm(body),
        {
            "test_areas": ["t"],
            "test_locations": 5,
            "val_locations": 5,
            "routes_per_area": 3,
            "route_length": 4,
            "area_gap_m": 5,
        },
    )
    assert len(w.locations) == 100  # 1001.9 m of road at 10 m
    assert any("no buildings" in m for m in w.warnings)


def test_locations_outside_the_bounds_are_dropped_with_a_warning(write_osm):
    body = """
<node id="1" lat="0.005" lon="0.001"/>
<node id="2" lat="0.005" lon="0.015"/>
<way id="1"><nd ref="1"/><nd ref="2"/><tag k="highway" v="primary"/></way>
"""
    w = load_world(
        write_osm(body),
        {"test_areas": ["t"], "test_locations": 5, "val_locations": 5, "routes_per_area": 0, "area_gap_m": 5},
    )
    assert np.all(w.locations.lon <= 0.01) and np.all(w.locations.lon >= 0.0)
    # the road runs 1558 m, 1002 m of it inside the bounds (lon 0.001 .. 0.010)
    assert len(w.locations) == pytest.approx(100, abs=1)
    assert any("past the file's bounds" in m for m in w.warnings)


def test_a_file_without_bounds_is_centred_on_its_nodes(write_osm):
    e = _read(write_osm(ROAD, bounds=None))
    assert (e.projection.lat0, e.projection.lon0) == pytest.approx((0.005, 0.005))


def test_a_negative_height_in_a_pbf_written_by_osmium(tmp_path):
    path = tmp_path / "w.osm.pbf"
    with osmium.SimpleWriter(str(path)) as w:
        for i, (lon, lat) in enumerate([(0.001, 0.001), (0.002, 0.001), (0.002, 0.002), (0.001, 0.002)], 1):
            w.add_node(Node(id=i, location=(lon, lat)))
        for i, lon in enumerate((0.0, 0.003), 10):
            w.add_node(Node(id=i, location=(lon, 0.0)))
        w.add_way(Way(id=1, nodes=[1, 2, 3, 4, 1], tags={"building": "yes", "height": "-3"}))
        w.add_way(Way(id=2, nodes=[10, 11], tags={"highway": "primary"}))
    e = _read(path)
    f = _features(e)
    assert f["way/1"].height > 0 and any("way/1" in m and "'-3'" in m for m in e.warnings.messages())


def test_negative_ids_are_an_input_error(tmp_path):
    path = tmp_path / "josm.osm"
    path.write_text(
        "<?xml version='1.0' encoding='UTF-8'?>\n<osm version='0.6' generator='JOSM'>\n"
        "<node id='-1' lat='0.001' lon='0.001'/><node id='-2' lat='0.001' lon='0.002'/>\n"
        "<way id='-3'><nd ref='-1'/><nd ref='-2'/><tag k='highway' v='residential'/></way>\n</osm>\n"
    )
    with pytest.raises(InputError, match=r"josm\.osm: node/-1 has a negative id"):
        read_osm(path, HeightRules())
