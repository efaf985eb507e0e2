"""Evaluation routes: random walks without revisits on a test area's own directed street graph.

An area's graph keeps the links between its own locations (links leaving the area are dropped),
re-indexed to rows of ``Area.indices``. A route of T steps starts at a uniformly drawn location and
moves, T - 1 times, to a uniformly drawn out-neighbour not yet on the route. A walk that reaches a
location with no unvisited neighbour in the area (a dead end, the area's border, a one-way loop)
is **discarded and restarted** from a new random location; if ``max_tries_per_route`` x R walks
give fewer than R routes, or the area has fewer than T locations, the area cannot hold routes of T
steps. ``area_routes`` then falls back to the longest length T / 2, T / 4, ... (at least 2) that
the area can hold and records a warning; an area that cannot hold even 2-step routes is an
``InputError`` naming it. The generator is seeded by (seed, area name), so each area's routes
do not depend on the others.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable

import numpy as np

from geoloc.errors import InputError
from geoloc.world.world import Locations

MAX_TRIES_PER_ROUTE = 200
MIN_ROUTE_LENGTH = 2


class RouteError(InputError):
    """An area's street graph cannot hold the routes asked for."""


def area_graph(locations: Locations, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The area's directed graph in its own rows: ``neighbor_ptr`` (K + 1,), ``neighbor_idx`` (E,).

    ``indices`` (K,) are rows of ``locations``; links to locations outside the area are dropped.
    """
    indices = np.asarray(indices, np.int64)
    row = np.full(len(locations), -1, np.int64)
    row[indices] = np.arange(len(indices))
    counts = np.diff(locations.neighbor_ptr)[indices]
    src = np.repeat(np.arange(len(indices)), counts)
    # positions in neighbor_idx of every link leaving the area's locations, in row order
    gather = np.repeat(locations.neighbor_ptr[indices], counts) + (
        np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    )
    dst = row[locations.neighbor_idx[gather]]
    keep = dst >= 0
    src, dst = src[keep], dst[keep]
    ptr = np.zeros(len(indices) + 1, np.int64)
    np.add.at(ptr, src + 1, 1)
    return np.cumsum(ptr), dst.astype(np.int64)


def random_walks(
    neighbor_ptr: np.ndarray,
    neighbor_idx: np.ndarray,
    n_routes: int,
    length: int,
    seed: int,
    area: str,
    max_tries_per_route: int = MAX_TRIES_PER_ROUTE,
) -> np.ndarray:
    """``n_routes`` walks of ``length`` locations without revisits -> (R, T) int64 rows of the graph."""
    k = len(neighbor_ptr) - 1
    if n_routes == 0:
        return np.zeros((0, length), np.int64)
    if k < length:
        raise RouteError(
            f"area {area!r} has {k} locations, too few for a {length}-step route "
            "(lower world.route_length or enlarge the area)"
        )
    adjacency = [neighbor_idx[neighbor_ptr[i] : neighbor_ptr[i + 1]].tolist() for i in range(k)]
    rng = np.random.default_rng([seed, zlib.crc32(area.encode())])
    routes: list[list[int]] = []
    tries = 0
    budget = max_tries_per_route * n_routes
    while len(routes) < n_routes:
        if tries >= budget:
            raise RouteError(
                f"area {area!r}: only {len(routes)} of {n_routes} walks of {length} steps without revisits found in "
                f"{tries} tries; its street graph is too small or fragmented (lower world.route_length)"
            )
        tries += 1
        walk = [int(rng.integers(k))]
        visited = {walk[0]}
        while len(walk) < length:
            options = [j for j in adjacency[walk[-1]] if j not in visited]
            if not options:
                break
            step = options[int(rng.integers(len(options)))] if len(options) > 1 else options[0]
            walk.append(step)
            visited.add(step)
        if len(walk) == length:
            routes.append(walk)
    return np.asarray(routes, np.int64)


def area_routes(
    locations: Locations,
    indices: np.ndarray,
    n_routes: int,
    length: int,
    seed: int,
    area: str,
    warn: Callable[[str], None] | None = None,
) -> np.ndarray:
    """Routes of one area as rows of ``indices``: (R, T) int64, T shortened (with a warning) if it must be."""
    ptr, idx = area_graph(locations, indices)
    tried, first_error = length, ""
    while True:
        try:
            routes = random_walks(ptr, idx, n_routes, tried, seed, area)
        except RouteError as e:
            if tried == length:
                first_error = str(e)
            if tried // 2 < MIN_ROUTE_LENGTH:
                raise RouteError(f"{first_error}; not even {tried}-step routes fit") from None
            tried //= 2
            continue
        if tried != length and warn is not None:
            warn(f"area {area!r}: routes shortened from {length} to {tried} steps ({first_error})")
        return routes
