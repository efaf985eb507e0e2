"""A picture of route localisation converging: one frame per step, side by side for each method, and a GIF.

Each panel shows the area's street graph (grey), the candidates left after the step at their end nodes
(coloured by score: the paper's running L2 sum above the best one, the HMM's posterior probability of
being at that node), the true route so far (blue, a star at the current location) and the method's
best candidate (red, a diamond at its end: the method's location at that step). Frames are PNGs
(``step01.png``, ...), ``route.gif`` plays them, ``steps.json`` lists what was drawn (per method and
step: the best candidate's walk, its end node, whether it localises the route, the candidate count).

Node positions come from the file's lat/lon (equirectangular metres) or, without them (the authors'
published files), from the street graph alone: pivot MDS (Brandes & Pich, 2006) of the hop distances
to 50 pivots, per connected component. Written by hand: networkx's layouts are force-directed (slow
and tangled at 5,000 nodes) or spectral (folds a street grid), scikit-learn's MDS needs all pair
distances and many SMACOF iterations; pivot MDS is a few BFS and one SVD and keeps a grid a grid.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, shortest_path

from geoloc.evaluation.route_graph import RouteGraph
from geoloc.evaluation.route_trace import RouteStep, localised

log = logging.getLogger(__name__)

EARTH_RADIUS_M = 6_371_000.0
PIVOTS = 50
# Posterior probabilities below this share of the step's largest are drawn in the darkest colour.
PROBABILITY_FLOOR = 1e-4


@dataclass(frozen=True)
class Panel:
    """One method's steps in the picture: ``kind`` paper (scores are running sums, lower is better) or hmm
    (posterior probabilities), a title such as ``paper, 50 % culling``."""

    kind: str
    title: str
    steps: Sequence[RouteStep]


def node_layout(graph: RouteGraph, lat: np.ndarray | None = None, lon: np.ndarray | None = None) -> np.ndarray:
    """(K, 2) east/north positions of the nodes: metres from lat/lon when given, else pivot MDS of the graph."""
    if lat is not None and lon is not None and np.ptp(lat) + np.ptp(lon) > 0:
        lat0 = np.radians(np.mean(lat))
        x = np.radians(lon - np.mean(lon)) * np.cos(lat0) * EARTH_RADIUS_M
        y = np.radians(lat - np.mean(lat)) * EARTH_RADIUS_M
        return np.column_stack([x, y])
    return graph_layout(graph)


def graph_layout(graph: RouteGraph, pivots: int = PIVOTS) -> np.ndarray:
    """(K, 2) positions from the graph alone, in units of a median edge; components side by side below the largest."""
    num = graph.num_nodes
    source = np.repeat(np.arange(num), graph.degree)
    adj = sp.csr_matrix((np.ones(len(graph.idx)), (source, graph.idx)), shape=(num, num))
    adj = ((adj + adj.T) > 0).astype(np.float64).tocsr()
    count, label = connected_components(adj, directed=False)
    out = np.zeros((num, 2))
    order = np.argsort(-np.bincount(label, minlength=count), kind="stable")
    cursor = None
    for comp in order:
        nodes = np.flatnonzero(label == comp)
        xy = _pivot_mds(adj[nodes][:, nodes], pivots)
        if cursor is None:  # the largest component: the frame of reference
            lo, hi = xy.min(axis=0), xy.max(axis=0)
            cursor = np.array([lo[0], lo[1] - 0.05 * (hi[1] - lo[1]) - 2.0])
        else:  # the others in a row below it
            xy = xy - [xy[:, 0].min(), xy[:, 1].max()] + cursor
            cursor = cursor + [np.ptp(xy[:, 0]) + 3.0, 0.0]
        out[nodes] = xy
    return out


def _pivot_mds(adj: sp.csr_matrix, pivots: int) -> np.ndarray:
    """(n, 2) classical MDS of hop distances to far-apart pivots (max-min chosen), scaled to a median edge of 1."""
    n = adj.shape[0]
    if n <= 2:
        return np.column_stack([np.arange(n, dtype=np.float64), np.zeros(n)])
    far, nearest, rows_ = 0, np.full(n, np.inf), []
    for _ in range(min(pivots, n)):
        hops = shortest_path(adj, unweighted=True, directed=False, indices=[far])[0]
        rows_.append(hops)
        nearest = np.minimum(nearest, hops)
        far = int(np.argmax(nearest))
    squared = np.stack(rows_, axis=1) ** 2  # (n, k)
    centred = -0.5 * (squared - squared.mean(axis=0) - squared.mean(axis=1)[:, None] + squared.mean())
    u, s, _ = np.linalg.svd(centred, full_matrices=False)
    xy = u[:, :2] * s[:2]
    a, b = adj.nonzero()
    length = np.median(np.linalg.norm(xy[a] - xy[b], axis=1))
    return xy / length if length > 0 else xy


def _edges(graph: RouteGraph, xy: np.ndarray) -> np.ndarray:
    """(E', 2, 2) segments of the undirected street graph."""
    source = np.repeat(np.arange(graph.num_nodes), graph.degree)
    pairs = np.unique(np.sort(np.column_stack([source, graph.idx]), axis=1), axis=0)
    return np.stack([xy[pairs[:, 0]], xy[pairs[:, 1]]], axis=1)


def _node_scores(step: RouteStep, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """End nodes (m,) of the candidates and a colour value each in [0, 1], larger is better.

    hmm: the node's posterior probability (the windows ending there, over all windows left);
    paper: 1 - (the node's lowest running sum - the best sum) / (the median candidate's - the best), at least 0.
    """
    ends = step.walks[:, -1] if len(step.walks) else np.zeros(0, dtype=np.int64)
    nodes, inverse = np.unique(ends, return_inverse=True)
    if not len(nodes):
        return nodes, np.zeros(0)
    if kind == "hmm":
        mass = np.bincount(inverse, weights=step.scores, minlength=len(nodes))
        return nodes, mass / mass.sum() if mass.sum() > 0 else mass
    lowest = np.full(len(nodes), np.inf)
    np.minimum.at(lowest, inverse, step.scores)
    gap = lowest - step.scores.min()
    spread = float(np.median(step.scores) - step.scores.min())
    return nodes, np.clip(1.0 - gap / spread, 0.0, 1.0) if spread > 0 else np.ones(len(nodes))


def _zoom_box(xy: np.ndarray, route: np.ndarray | None, panels: Sequence[Panel], step_length: float) -> np.ndarray:
    """(2, 2) [[x0, y0], [x1, y1]] around the whole true route (or the last best walks), square, with a margin."""
    if route is not None:
        nodes = np.asarray(route)
    else:
        nodes = np.concatenate([p.steps[-1].best_walk for p in panels] + [np.zeros(0, dtype=np.int64)])
    if not len(nodes):
        return np.stack([xy.min(axis=0), xy.max(axis=0)])
    lo, hi = xy[nodes].min(axis=0), xy[nodes].max(axis=0)
    half = max(float((hi - lo).max()) / 2 + 4 * step_length, 8 * step_length)
    centre = (lo + hi) / 2
    return np.stack([centre - half, centre + half])


class _View:
    """The artists of one axes (the overview or the zoom) of one method."""

    def __init__(self, ax, segments, box, cmap, norm, size: float, line: float, edge_width: float, legend: bool,
                 known_route: bool, nodes: np.ndarray | None = None):
        from matplotlib.collections import LineCollection

        ax.add_collection(LineCollection(segments, colors="#c4c4c4", linewidths=edge_width, zorder=1))
        if nodes is not None:  # every location as a small dot: the steps of a route can be counted
            ax.scatter(nodes[:, 0], nodes[:, 1], s=size / 5, color="#a0a0a0", linewidths=0, zorder=1)
        ax.set_xlim(box[0][0], box[1][0])
        ax.set_ylim(box[0][1], box[1][1])
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        self.dots = ax.scatter(np.zeros(0), np.zeros(0), c=np.zeros(0), s=size, cmap=cmap, norm=norm, linewidths=0,
                               zorder=2)
        (self.truth,) = ax.plot([], [], color="tab:blue", lw=line * 2.2, solid_capstyle="round", zorder=3,
                                label="true route")
        (self.here,) = ax.plot([], [], marker="*", ms=7 * line + 8, color="tab:blue", mec="white", mew=1.0, ls="",
                               zorder=5, label="true location")
        (self.walk,) = ax.plot([], [], color="tab:red", lw=line, solid_capstyle="round", zorder=4,
                               label="best candidate")
        (self.guess,) = ax.plot([], [], marker="D", ms=3 * line + 1, color="tab:red", mec="white", mew=1.0, ls="",
                                zorder=6, label="its location")
        if legend:
            handles = [self.truth, self.here, self.walk, self.guess] if known_route else [self.walk, self.guess]
            ax.legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.85, markerscale=0.6)

    def update(self, xy, nodes, value, route_so_far, best) -> None:
        order = np.argsort(value, kind="stable")  # the best drawn last, on top
        self.dots.set_offsets(xy[nodes[order]] if len(nodes) else np.zeros((0, 2)))
        self.dots.set_array(value[order])
        if route_so_far is not None:
            self.truth.set_data(xy[route_so_far, 0], xy[route_so_far, 1])
            self.here.set_data(xy[route_so_far[-1:], 0], xy[route_so_far[-1:], 1])
        self.walk.set_data(xy[best, 0], xy[best, 1])
        self.guess.set_data(xy[best[-1:], 0], xy[best[-1:], 1])


def draw_route_figure(panels: Sequence[Panel], xy: np.ndarray, graph: RouteGraph, out_dir: str | Path, *,
                      route: np.ndarray | None = None, title: str = "", overlap: int = 5,
                      names: Sequence[str] | None = None, frame_ms: int = 700) -> dict:
    """Frames ``step01.png``.. (one per step of the panels, which have as many steps each), ``route.gif`` and
    ``steps.json`` into ``out_dir``; returns the steps.json payload (``frames``, ``gif``, per panel the drawn
    best walks). A row per panel: the whole area and a zoom on the route (the square drawn on the whole area).
    route: (T,) the true route (None: unknown); names: (K,) labels of the nodes for steps.json.
    """
    import matplotlib.colors as mcolors
    from matplotlib import colormaps
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    num_steps = len(panels[0].steps)
    if any(len(p.steps) != num_steps for p in panels):
        raise ValueError("every panel needs the same number of steps")
    segments = _edges(graph, xy)
    step_length = float(np.median(np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1))) if len(segments) else 1.0
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    pad = 0.03 * float(max(hi - lo)) + step_length
    whole = np.stack([lo - pad, hi + pad])
    zoom = _zoom_box(xy, route, panels, step_length)
    zoom = np.stack([np.maximum(zoom[0], whole[0]), np.minimum(zoom[1], whole[1])])  # never wider than the area
    aspect = float(np.clip((whole[1][1] - whole[0][1]) / (whole[1][0] - whole[0][0]), 0.5, 1.5))
    fig = Figure(figsize=(11.5, len(panels) * 5.2 * max(aspect, 0.8) + 0.7), dpi=90, layout="constrained")
    axes = fig.subplots(len(panels), 2, squeeze=False)
    cmap = colormaps["viridis"]
    edge_width = float(np.clip(300.0 / np.sqrt(len(segments) + 1), 0.3, 1.2))
    overview_size = float(np.clip(2000.0 / np.sqrt(graph.num_nodes), 4.0, 60.0))
    views = []
    for row, panel in enumerate(panels):
        if panel.kind == "hmm":
            norm = mcolors.LogNorm(vmin=PROBABILITY_FLOOR, vmax=1.0, clip=True)
            label = "posterior probability\nof the location (log)"
        else:
            norm = mcolors.Normalize(vmin=0.0, vmax=1.0, clip=True)
            label = "1 - (running L2 sum - best)\n/ (median - best)"
        overview = _View(axes[row, 0], segments, whole, cmap, norm, overview_size, 1.5, edge_width, False,
                         route is not None)
        close = _View(axes[row, 1], segments, zoom, cmap, norm, 45.0, 3.0, 1.5, True, route is not None, xy)
        axes[row, 0].add_patch(Rectangle(zoom[0], *(zoom[1] - zoom[0]), fill=False, ec="black", lw=1.0, ls="--",
                                         zorder=7))
        fig.colorbar(close.dots, ax=axes[row, 1], fraction=0.05, pad=0.02, label=label)
        views.append((overview, close))
    heading = fig.suptitle("", fontsize=13)
    payload: dict = {"title": title, "steps": num_steps, "frames": [], "panels": []}
    for panel in panels:
        payload["panels"].append({"kind": panel.kind, "title": panel.title, "best_node": [], "best_walk": [],
                                  "localised": [], "candidates": [], "best_name": []})
    frames = []
    for t in range(num_steps):
        for row, (panel, (overview, close), record) in enumerate(zip(panels, views, payload["panels"], strict=True)):
            step = panel.steps[t]
            nodes, value = _node_scores(step, panel.kind)
            best = step.best_walk
            so_far = None if route is None else np.asarray(route[: t + 1])
            overview.update(xy, nodes, value, so_far, best)
            close.update(xy, nodes, value, so_far, best)
            hit = None if route is None else localised(step, route, t, overlap)
            verdict = "" if hit is None else (": localised" if hit else ": not localised")
            colour = "black" if hit is None else ("darkgreen" if hit else "darkred")
            axes[row, 0].set_title(f"{panel.title}: {len(step.walks):,} candidates at {len(nodes):,} nodes",
                                   fontsize=10)
            axes[row, 1].set_title(f"{panel.title}, around the route{verdict}", fontsize=10, color=colour)
            record["best_node"].append(step.best_node)
            record["best_walk"].append(best.tolist())
            record["localised"].append(hit)
            record["candidates"].append(len(step.walks))
            if names is not None:
                record["best_name"].append(str(names[step.best_node]) if step.best_node >= 0 else None)
        heading.set_text(f"{title}: step {t + 1} of {num_steps}" if title else f"step {t + 1} of {num_steps}")
        if t == 0:  # lay the figure out once: every frame has the same artists, and the same layout keeps it still
            fig.get_layout_engine().execute(fig)
            fig.set_layout_engine("none")
        path = out_dir / f"step{t + 1:02d}.png"
        fig.savefig(path)
        frames.append(path)
    payload["frames"] = [p.name for p in frames]
    payload["gif"] = write_gif(frames, out_dir / "route.gif", frame_ms=frame_ms).name
    (out_dir / "steps.json").write_text(json.dumps(payload, indent=2) + "\n")
    log.info("route figure: %d frames and %s", len(frames), out_dir / "route.gif")
    return payload


def write_gif(frames: Sequence[Path], path: Path, frame_ms: int = 700, last_ms: int = 2500) -> Path:
    """An animated GIF of the PNG ``frames`` (Pillow), looping, the last frame held longer."""
    from PIL import Image

    images = [Image.open(p).convert("RGB") for p in frames]
    palette = [im.quantize(colors=256, method=Image.Quantize.MEDIANCUT) for im in images]
    durations = [frame_ms] * (len(palette) - 1) + [last_ms]
    palette[0].save(path, save_all=True, append_images=palette[1:], duration=durations, loop=0, optimize=False)
    return path


def route_figure(file, route_index: int, panels: Mapping[str, tuple[str, Sequence[RouteStep]]], out_dir: str | Path,
                 *, overlap: int = 5, route: np.ndarray | None = None, title: str | None = None) -> dict:
    """Draw ``panels`` ({kind: (title, steps)}) for route ``route_index`` of an ``EmbeddingFile`` (or the given
    ``route`` (T,), None for an unknown one when route_index is None) on the file's area."""
    from geoloc.evaluation.route_graph import check_graph

    graph = check_graph(file.neighbor_ptr, file.neighbor_idx, file.num_locations, source=file.source)
    xy = node_layout(graph, file.lat, file.lon)
    if route is None and route_index is not None:
        route = np.asarray(file.test_routes[route_index], dtype=np.int64)
    name = file.area or Path(file.source).stem
    heading = title if title is not None else (f"{name}, route {route_index}" if route_index is not None else name)
    steps = min(len(s) for _, s in panels.values())
    drawn = [Panel(kind=kind, title=t, steps=list(s)[:steps]) for kind, (t, s) in panels.items()]
    return draw_route_figure(drawn, xy, graph, out_dir, route=None if route is None else route[:steps],
                             title=heading, overlap=overlap, names=file.pano_id)


def route_search_figure(file, out_dir: str | Path, *, route_index: int | None = 0, routes: np.ndarray | None = None,
                        sequence: np.ndarray | None = None, steps: int | None = None, culling: float | None = 50.0,
                        method=None, min_candidates: int = 100, overlap: int = 5, key: str = "figure") -> dict:
    """Both searches (the paper's with ``culling``, the HMM with ``method``'s settings) along one route of ``file``
    (an ``EmbeddingFile``, already reduced as searched), drawn into ``out_dir`` (see ``draw_route_figure``).

    The route is ``routes[route_index]`` (routes (R, T): None, the file's test routes), or, with ``sequence``
    (T, D) (query embeddings along an unknown route), none. ``key`` names the settings in error messages
    (``figure_route``, ``figure_steps``).
    """
    from geoloc.errors import InputError
    from geoloc.evaluation.route_method import HMMSettings, RouteMethod
    from geoloc.evaluation.route_trace import trace_route

    hmm = RouteMethod(method="hmm", hmm=method.hmm if method is not None else HMMSettings())
    route = None
    if sequence is None:
        routes = file.test_routes if routes is None else routes
        if isinstance(route_index, bool) or not isinstance(route_index, int) or not 0 <= route_index < len(routes):
            raise InputError(f"{key}_route must be a route index in [0, {len(routes)}), got {route_index!r}")
        route = np.asarray(routes[route_index], dtype=np.int64)
    length = len(route) if route is not None else len(sequence)
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= length):
        raise InputError(f"{key}_steps must be a number of steps in [1, {length}] or null (all), got {steps!r}")
    common = dict(route=route, sequence=sequence, min_candidates=min_candidates, overlap=overlap, steps=steps)
    arrays = (file.map_embeddings, file.query_embeddings, file.neighbor_ptr, file.neighbor_idx)
    panels = {
        "paper": (RouteMethod().label(culling), trace_route(*arrays, method=RouteMethod(), culling=culling, **common)),
        "hmm": (hmm.label(), trace_route(*arrays, method=hmm, **common)),
    }
    return route_figure(file, route_index if route is not None else None, panels, out_dir, overlap=overlap,
                        route=route)
