"""Benchmark of the maps stage: map tiles per second (PNG encoding included) and the city cloud.

    .venv/bin/python benchmarks/prepare_maps.py [--locations 5000] [--processes 1 2] [--figure PATH]

The world is built by hand here (a Manhattan-like grid of streets with blocks of lots, parks,
forest, water behind a coastline, a railway, footways, cycleways and service roads), sized so that
its drivable roads carry ``--locations`` locations every 10 m, each heading along its road. The
issue's goal is a 5,000-location area (graph, city cloud, tiles) prepared in under 60 s on a
2-core machine; this script times the two maps parts of it:

- tiles: ``TileRenderer.render_png`` for every location, in 1 and in N forked worker processes
  (each builds its own renderer, as ``geoloc-prepare`` does), and PNG sizes per zlib level;
- the city cloud: ``sample_city_cloud`` at the default 0.1 points/m^2 (and 0.2, the published
  clouds' real density): seconds, points, points per second.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import platform
import resource
import time
from datetime import date
from pathlib import Path

import numpy as np
from shapely.geometry import LineString, Point, box

from geoloc.maps.point_cloud import sample_city_cloud
from geoloc.maps.tiles import TileRenderer
from geoloc.world.categories import BY_NAME
from geoloc.world.projection import LocalProjection
from geoloc.world.world import Feature, Locations, World

BLOCK_X, BLOCK_Y = 90.0, 70.0  # street spacing, metres (centre to centre)
SPACING_M = 10.0  # between locations along a road


def grid_city(n_locations: int, seed: int = 0) -> World:
    """A hand-built grid city whose drivable streets hold about ``n_locations`` locations."""
    rng = np.random.default_rng(seed)
    # Each block adds BLOCK_X + BLOCK_Y metres of street: pick a square grid of that many blocks.
    side = max(2, math.ceil(math.sqrt(n_locations * SPACING_M / (BLOCK_X + BLOCK_Y))))
    width, height = side * BLOCK_X, side * BLOCK_Y
    features: list[Feature] = []
    cat = {name: c.id for name, c in BY_NAME.items()}
    streets = []
    for i in range(side + 1):
        x = i * BLOCK_X
        kind = "roads_primary" if i % 5 == 0 else "roads_secondary" if i % 5 == 2 else "roads_tertiary"
        streets.append(Feature(f"way/av{i}", cat[kind], LineString([(x, 0), (x, height)])))
    for j in range(side + 1):
        y = j * BLOCK_Y
        kind = "roads_trunk" if j == side // 2 else "roads_residential" if j % 3 else "roads_unclassified"
        streets.append(Feature(f"way/st{j}", cat[kind], LineString([(0, y), (width, y)])))
    features += streets
    for i in range(side):
        for j in range(side):
            x0, y0 = i * BLOCK_X + 7.0, j * BLOCK_Y + 7.0
            x1, y1 = (i + 1) * BLOCK_X - 7.0, (j + 1) * BLOCK_Y - 7.0
            roll = rng.random()
            if roll < 0.06:
                features.append(Feature(f"way/park{i}_{j}", cat["vegetation"], box(x0, y0, x1, y1)))
                features.append(Feature(f"way/fw{i}_{j}", cat["paths_footway"], LineString([(x0, y0), (x1, y1)])))
                features.append(Feature(f"way/ped{i}_{j}", cat["areas_pedestrian"], Point(x0 + 12, y1 - 12).buffer(8)))
                continue
            if roll < 0.09:
                features.append(Feature(f"way/wood{i}_{j}", cat["forest"], box(x0, y0, x1, y1)))
                features.append(Feature(f"way/br{i}_{j}", cat["paths_bridleway"], LineString([(x0, y1), (x1, y0)])))
                continue
            if roll < 0.12:
                features.append(Feature(f"way/lot{i}_{j}", cat["areas_service"], box(x0, y0, x1, y1)))
                features.append(
                    Feature(f"way/sv{i}_{j}", cat["roads_service"], LineString([(x0, y0 + 10), (x1, y0 + 10)]))
                )
                continue
            # lots along both long sides of the block, 12-25 m wide, 4-60 m tall
            for y_lo, y_hi in ((y0, y0 + 22.0), (y1 - 22.0, y1)):
                x = x0
                while x < x1 - 8.0:
                    w = min(float(rng.uniform(12.0, 25.0)), x1 - x)
                    h = float(
                        rng.choice([rng.uniform(4, 15), rng.uniform(15, 35), rng.uniform(35, 60)], p=[0.5, 0.4, 0.1])
                    )
                    features.append(
                        Feature(f"way/b{len(features)}", cat["buildings"], box(x, y_lo, x + w - 1.0, y_hi), height=h)
                    )
                    x += w
            features.append(
                Feature(f"way/cy{i}_{j}", cat["paths_cycleway"], LineString([(x0, y0 + 30), (x1, y0 + 30)]))
            )
    # water to the north behind a coastline, a railway across the city, steps and a track
    features.append(Feature("way/water", cat["water"], box(-200.0, height + 10.0, width + 200.0, height + 300.0)))
    features.append(
        Feature("way/coast", cat["coastlines"], LineString([(-200.0, height + 10.0), (width + 200.0, height + 10.0)]))
    )
    features.append(Feature("way/rail", cat["railways"], LineString([(0.0, 0.3 * height), (width, 0.7 * height)])))
    features.append(
        Feature("way/railyard", cat["areas_railways"], box(0.0, 0.3 * height - 20, 80.0, 0.3 * height + 15))
    )
    features.append(Feature("way/steps", cat["paths_steps"], LineString([(10.0, height - 5), (10.0, height + 8)])))
    features.append(Feature("way/track", cat["roads_track"], LineString([(-150.0, 0.0), (-150.0, height)])))
    features.append(Feature("way/veg", cat["vegetation"], box(-200.0, 0.0, -100.0, height)))

    # locations every 10 m along the streets, heading along the street (either way)
    xy, heading = [], []
    for f in streets:
        (xa, ya), (xb, yb) = f.geometry.coords
        n = int(f.geometry.length // SPACING_M)
        t = (np.arange(n) + 0.5) / n
        xy.append(np.column_stack([xa + t * (xb - xa), ya + t * (yb - ya)]))
        along = math.degrees(math.atan2(xb - xa, yb - ya)) % 360.0
        heading.append((along + 180.0 * rng.integers(0, 2, n)) % 360.0)
    xy_all, heading_all = np.concatenate(xy)[:n_locations], np.concatenate(heading)[:n_locations]
    proj = LocalProjection(40.7, -74.0)
    lat, lon = proj.to_latlon(xy_all[:, 0], xy_all[:, 1])
    locations = Locations(
        pano_id=np.array([f"loc{i:06d}" for i in range(len(xy_all))]),
        xy=xy_all,
        lat=lat,
        lon=lon,
        heading=heading_all,
        neighbor_ptr=np.zeros(len(xy_all) + 1, np.int64),
        neighbor_idx=np.zeros(0, np.int64),
    )
    return World("benchcity", Path("benchmarks/prepare_maps.py"), proj, features, locations, [])


# -- tiles in worker processes (the renderer is built in each worker, after the fork) ----------

_WORLD: World | None = None
_RENDERER: TileRenderer | None = None


def _init_worker(png_compression: int) -> None:
    global _RENDERER
    _RENDERER = TileRenderer(_WORLD, png_compression=png_compression)


def _render_rows(rows: np.ndarray) -> int:
    loc = _WORLD.locations
    return sum(len(_RENDERER.render_png((loc.xy[g, 0], loc.xy[g, 1]), loc.heading[g])) for g in rows.tolist())


def _cpu_seconds() -> float:
    """CPU time of this process and its finished children (a shared machine's steal does not count)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def time_tiles(world: World, processes: int, png_compression: int) -> tuple[float, float, int]:
    """Wall seconds and CPU seconds to render every location's PNG with ``processes`` workers, and the PNG bytes."""
    global _WORLD
    _WORLD = world
    rows = np.arange(len(world.locations))
    chunks = np.array_split(rows, max(1, len(rows) // 64))
    start, cpu = time.perf_counter(), _cpu_seconds()
    if processes == 1:
        _init_worker(png_compression)
        total = sum(_render_rows(c) for c in chunks)
    else:
        with multiprocessing.get_context("fork").Pool(processes, _init_worker, (png_compression,)) as pool:
            total = sum(pool.imap_unordered(_render_rows, chunks))
            pool.close()
            pool.join()  # reaped, so their CPU time is counted
    return time.perf_counter() - start, _cpu_seconds() - cpu, total


def figure(world: World, xyz: np.ndarray, labels: np.ndarray, path: Path) -> None:
    """A few tiles beside a top view of the city cloud around them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from geoloc.world.categories import colors

    renderer = TileRenderer(world)
    picks = np.linspace(0, len(world.locations) - 1, 4).astype(int)
    fig, axes = plt.subplots(2, 4, figsize=(16, 8))
    loc = world.locations
    for ax_tile, ax_cloud, g in zip(axes[0], axes[1], picks, strict=True):
        cx, cy, h = loc.xy[g, 0], loc.xy[g, 1], loc.heading[g]
        ax_tile.imshow(renderer.render((cx, cy), h))
        ax_tile.set_title(f"{loc.pano_id[g]}  heading {h:.0f} deg")
        near = (np.abs(xyz[:, 0] - cx) < 76) & (np.abs(-xyz[:, 2] - cy) < 76)
        order = np.argsort(xyz[near, 1])  # higher points drawn last, like a view from above
        ax_cloud.scatter(xyz[near, 0][order], -xyz[near, 2][order], s=0.3, c=colors(labels[near][order]) / 255.0)
        ax_cloud.set_aspect("equal")
        ax_cloud.set_title("city cloud, north up")
    for ax in axes.ravel():
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--locations", type=int, default=5000)
    parser.add_argument("--processes", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--png-levels", type=int, nargs="+", default=[1, 3, 6])
    parser.add_argument("--figure", type=Path, default=None, help="write a PNG of tiles and the cloud here")
    args = parser.parse_args()

    start = time.perf_counter()
    world = grid_city(args.locations)
    n = len(world.locations)
    print(
        f"machine: {platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"load {os.getloadavg()[0]:.1f}; {date.today()}"
    )
    n_buildings = len(world.features_of(BY_NAME["buildings"].id))
    print(
        f"world: {n} locations, {len(world.features)} features ({n_buildings} buildings), "
        f"built in {time.perf_counter() - start:.1f} s"
    )

    print("\ncity cloud (sample_city_cloud):")
    for density in (0.1, 0.2):
        t, cpu = time.perf_counter(), _cpu_seconds()
        xyz, labels = sample_city_cloud(world, density=density, progress=False)
        s, cpu = time.perf_counter() - t, _cpu_seconds() - cpu
        print(f"  density {density}: {len(xyz):,} points in {s:.2f} s ({cpu:.2f} CPU-s) = {len(xyz) / s:,.0f} points/s")
        if density == 0.1:
            cloud = (xyz, labels)

    print("\ntiles (render_png, PNG encoding included):")
    default_level = TileRenderer([]).png_compression
    for level in args.png_levels:
        for p in args.processes:
            if p > 1 and level != default_level:
                continue
            s, cpu, nbytes = time_tiles(world, p, level)
            print(
                f"  {p} process(es), zlib level {level}: {n} tiles in {s:.2f} s = {n / s:,.0f} tiles/s "
                f"({cpu / n * 1e3:.2f} CPU-ms/tile), {nbytes / n / 1024:.1f} KiB/tile"
            )
    if args.figure is not None:
        figure(world, *cloud, args.figure)
        print(f"\nfigure: {args.figure}")


if __name__ == "__main__":
    main()
