"""The street graph: panorama locations every ~10 m along drivable roads, linked like StreetLearn.

The drivable ways (``Category.drivable``) are cut at their **junctions**: OSM nodes that more
than one drivable way uses (or one way twice), and every way's two ends. Each piece (an edge of
length L) holds ``k = max(1, round(L / spacing))`` locations at ``(i + 0.5) L / k``, so
neighbours are ~``spacing`` apart along the edge and across a junction alike.

- **Heading**: the compass bearing of the road segment under the location, in the way's
  direction of travel (node order; reversed for ``oneway=-1``; two-way roads take the node order).
- **Links** (directed): along an edge, location i -> i + 1 where travel forward is allowed and
  i + 1 -> i where travel backward is; a one-way street's locations link only forward. Across a
  junction, the location nearest the junction on every edge one can arrive by links to the one
  nearest the junction on every other edge one can leave by (U-turns onto the same edge end are
  not links). Ways that cross without sharing a node (bridges) are not joined.
- **Pano ids**: 22 characters of StreetLearn's URL-safe base64 alphabet, from a SHA-256 of the city
  name and the location's position in centimetres; a repeated position gets a counter appended
  before hashing, so ids are unique and the same world always gives the same ids.

Locations outside the file's bounds (ways run past an extract's border) are dropped with their
links. Placement, headings and along-edge links are vectorised numpy; only the junction pairing
loops over junctions.
"""

from __future__ import annotations

import base64
import hashlib
from dataclasses import dataclass

import numpy as np

from geoloc.world.frames import bearing_deg
from geoloc.world.osm_reader import RoadWay
from geoloc.world.projection import LocalProjection
from geoloc.world.world import Locations


@dataclass
class StreetGraph:
    """The locations and, per location, what it was placed on (L locations).

    ``way`` (L,) str osm id of the road; ``oneway`` (L,) int8: +1 the location's heading is the
    only direction of travel, 0 two-way; ``segment_bearing`` (L,) bearing of the road segment in
    node order (the heading is this, or this + 180 for ``oneway=-1``).
    """

    locations: Locations
    way: np.ndarray
    oneway: np.ndarray
    segment_bearing: np.ndarray
    dropped_outside: int = 0


@dataclass
class _Edges:
    """Pieces of the drivable ways between junctions (M edges, Nv vertices in all)."""

    vertices: np.ndarray  # (Nv, 2)
    first_vertex: np.ndarray  # (M + 1,) CSR into vertices
    start_node: np.ndarray  # (M,) OSM node id
    end_node: np.ndarray  # (M,)
    forward: np.ndarray  # (M,) bool: travel in node order allowed
    backward: np.ndarray  # (M,) bool
    reversed_heading: np.ndarray  # (M,) bool: oneway=-1, the heading points against node order
    road: np.ndarray  # (M,) index into the road list


def pano_ids(city: str, xy: np.ndarray) -> np.ndarray:
    """Unique, deterministic 22-character ids for positions ``xy`` (L, 2) -> (L,) object array."""
    out = np.empty(len(xy), dtype=object)
    seen: set[str] = set()
    for i, (x, y) in enumerate(np.round(np.asarray(xy, np.float64) * 100.0).astype(np.int64)):
        counter = 0
        while True:
            key = f"{city}/{x}/{y}" + (f"/{counter}" if counter else "")
            pid = base64.urlsafe_b64encode(hashlib.sha256(key.encode()).digest()[:16]).decode()[:22]
            if pid not in seen:
                break
            counter += 1
        seen.add(pid)
        out[i] = pid
    return out


def _split_at_junctions(roads: list[RoadWay]) -> _Edges:
    all_refs = np.concatenate([r.refs for r in roads]) if roads else np.zeros(0, np.int64)
    uniq, counts = np.unique(all_refs, return_counts=True)
    shared = uniq[counts >= 2]
    verts, first, start, end, fwd, bwd, rev, road_ix = [], [0], [], [], [], [], [], []
    for ri, r in enumerate(roads):
        cut = np.flatnonzero(np.isin(r.refs, shared))
        cut = np.unique(np.concatenate([[0, len(r.refs) - 1], cut]))
        for a, b in zip(cut[:-1], cut[1:], strict=True):
            seg = r.xy[a : b + 1]
            verts.append(seg)
            first.append(first[-1] + len(seg))
            start.append(r.refs[a])
            end.append(r.refs[b])
            fwd.append(r.oneway >= 0)
            bwd.append(r.oneway <= 0)
            rev.append(r.oneway < 0)
            road_ix.append(ri)
    return _Edges(
        vertices=np.concatenate(verts) if verts else np.zeros((0, 2)),
        first_vertex=np.asarray(first, np.int64),
        start_node=np.asarray(start, np.int64),
        end_node=np.asarray(end, np.int64),
        forward=np.asarray(fwd, bool),
        backward=np.asarray(bwd, bool),
        reversed_heading=np.asarray(rev, bool),
        road=np.asarray(road_ix, np.int64),
    )


def place_locations(
    vertices: np.ndarray, first_vertex: np.ndarray, spacing_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Locations along M polylines (CSR ``first_vertex`` (M + 1,) into ``vertices`` (Nv, 2)).

    Returns ``xy`` (L, 2), ``bearing`` (L,) of the segment under each location (node order),
    ``edge`` (L,) polyline of each location, and ``count`` (M,) locations per polyline.
    """
    m = len(first_vertex) - 1
    edge_of_vertex = np.repeat(np.arange(m), np.diff(first_vertex))
    step = np.zeros(len(vertices))
    if len(vertices) > 1:
        step[1:] = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
    step[first_vertex[:-1]] = 0.0  # no length between the last vertex of one edge and the next's first
    cum = np.cumsum(step)
    start_cum = cum[first_vertex[:-1]]
    lengths = cum[first_vertex[1:] - 1] - start_cum
    count = np.maximum(1, np.rint(lengths / spacing_m)).astype(np.int64)
    edge = np.repeat(np.arange(m), count)
    within = np.arange(len(edge)) - np.repeat(np.cumsum(count) - count, count)
    s = (within + 0.5) * (lengths / count)[edge]
    # a global abscissa that separates edges by one unit so a search never crosses between them
    gap = np.arange(m, dtype=np.float64)
    g = cum + gap[edge_of_vertex]
    t = start_cum[edge] + gap[edge] + s
    j = np.searchsorted(g, t, side="right") - 1
    j = np.clip(j, first_vertex[:-1][edge], first_vertex[1:][edge] - 2)
    seg = vertices[j + 1] - vertices[j]
    seg_len = np.linalg.norm(seg, axis=1)
    frac = np.where(seg_len > 0, (t - g[j]) / np.where(seg_len > 0, seg_len, 1.0), 0.0)
    xy = vertices[j] + frac[:, None] * seg
    bearing = bearing_deg(seg[:, 0], seg[:, 1])
    return xy, bearing, edge, count


def _junction_links(edges: _Edges, first_loc: np.ndarray, last_loc: np.ndarray) -> np.ndarray:
    """Directed links (E, 2) between the end locations of edges meeting at a node."""
    node = np.concatenate([edges.start_node, edges.end_node])
    loc = np.concatenate([first_loc, last_loc])
    enter = np.concatenate([edges.backward, edges.forward])
    leave = np.concatenate([edges.forward, edges.backward])
    order = np.argsort(node, kind="stable")
    node, loc, enter, leave = node[order], loc[order], enter[order], leave[order]
    bounds = np.flatnonzero(np.diff(node)) + 1
    starts = np.concatenate([[0], bounds])
    stops = np.concatenate([bounds, [len(node)]])
    out = []
    for a, b in zip(starts, stops, strict=True):
        if b - a < 2:
            continue
        src = np.flatnonzero(enter[a:b])
        dst = np.flatnonzero(leave[a:b])
        if not len(src) or not len(dst):
            continue
        p, q = np.meshgrid(src, dst, indexing="ij")
        p, q = p.ravel(), q.ravel()
        keep = p != q
        out.append(np.stack([loc[a:b][p[keep]], loc[a:b][q[keep]]], axis=1))
    return np.concatenate(out) if out else np.zeros((0, 2), np.int64)


def _csr(n: int, links: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    links = links[links[:, 0] != links[:, 1]]
    links = np.unique(links, axis=0) if len(links) else links.reshape(0, 2)
    ptr = np.zeros(n + 1, np.int64)
    np.add.at(ptr, links[:, 0] + 1, 1)
    return np.cumsum(ptr), links[:, 1].astype(np.int64)


def build_street_graph(
    roads: list[RoadWay],
    spacing_m: float,
    city: str,
    projection: LocalProjection,
    bounds_lonlat: tuple[float, float, float, float] | None = None,
) -> StreetGraph:
    """Locations and links of the drivable ``roads`` (see the module docstring)."""
    edges = _split_at_junctions(roads)
    xy, bearing, edge, count = place_locations(edges.vertices, edges.first_vertex, spacing_m)
    n = len(xy)
    first_loc = np.cumsum(count) - count
    last_loc = first_loc + count - 1
    reversed_heading = edges.reversed_heading[edge]
    heading = np.mod(bearing + np.where(reversed_heading, 180.0, 0.0), 360.0)

    nxt = np.arange(max(n - 1, 0))
    nxt = nxt[edge[nxt] == edge[nxt + 1]]  # consecutive locations of one edge
    pairs = [np.zeros((0, 2), np.int64)]
    fw = edges.forward[edge[nxt]]
    bw = edges.backward[edge[nxt]]
    pairs.append(np.stack([nxt[fw], nxt[fw] + 1], axis=1))
    pairs.append(np.stack([nxt[bw] + 1, nxt[bw]], axis=1))
    pairs.append(_junction_links(edges, first_loc, last_loc))
    links = np.concatenate(pairs).astype(np.int64)

    lat, lon = projection.to_latlon(xy[:, 0], xy[:, 1]) if n else (np.zeros(0), np.zeros(0))
    keep = np.ones(n, bool)
    n_placed = n
    if bounds_lonlat is not None and n:
        min_lon, min_lat, max_lon, max_lat = bounds_lonlat
        keep = (lon >= min_lon) & (lon <= max_lon) & (lat >= min_lat) & (lat <= max_lat)
    if not keep.all():
        new_index = np.cumsum(keep) - 1
        links = links[keep[links[:, 0]] & keep[links[:, 1]]]
        links = new_index[links]
        xy, lat, lon, heading = xy[keep], lat[keep], lon[keep], heading[keep]
        bearing, edge, reversed_heading = bearing[keep], edge[keep], reversed_heading[keep]
        n = int(keep.sum())
    ptr, idx = _csr(n, links)
    oneway = (edges.forward[edge] != edges.backward[edge]).astype(np.int8)
    locations = Locations(
        pano_id=pano_ids(city, xy),
        xy=xy,
        lat=np.asarray(lat, np.float64),
        lon=np.asarray(lon, np.float64),
        heading=heading,
        neighbor_ptr=ptr,
        neighbor_idx=idx,
    )
    way = np.array([roads[r].osm_id for r in edges.road[edge]], dtype=object) if n else np.zeros(0, object)
    return StreetGraph(locations, way, oneway, bearing, n_placed - n)
