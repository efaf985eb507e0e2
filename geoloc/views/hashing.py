"""Counter-based random numbers keyed by identity: the same building looks the same in every view.

A panorama draws its own randomness from ``np.random.default_rng(SeedSequence([seed, i, stream]))``.
Properties of things that several panoramas see (a building's facade, whether a street-tree slot
holds a tree) must instead depend only on the seed and the thing's identity, whatever the order in
which panoramas are rendered or how locations are split over processes. ``hash_uniform`` gives
those draws: splitmix64 of (seed, key, salt), vectorised in numpy. Written by hand because numpy's
generators are sequential streams, not keyed functions.
"""

from __future__ import annotations

import zlib

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def _mix(z: np.ndarray) -> np.ndarray:
    """The splitmix64 finaliser on a uint64 array (wraps modulo 2**64 by design)."""
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def hash_keys(*parts: np.ndarray | int) -> np.ndarray:
    """Combine integer arrays (broadcast together) into one uint64 key per element."""
    arrays = np.broadcast_arrays(*[np.asarray(p).astype(np.uint64) for p in parts])
    key = np.zeros(arrays[0].shape, np.uint64)
    with np.errstate(over="ignore"):
        for a in arrays:
            key = _mix(key + _GOLDEN + a)
    return key


def hash_uniform(key: np.ndarray, salt: int | np.ndarray) -> np.ndarray:
    """Uniform floats in [0, 1), one per key, independent for different salts. Key and salt
    broadcast: (N,) keys and a scalar salt -> (N,); (1, N) keys and (S, 1) salts -> (S, N)."""
    with np.errstate(over="ignore"):
        z = _mix(np.asarray(key, np.uint64) + _GOLDEN * (np.asarray(salt).astype(np.uint64) + np.uint64(1)))
    return (z >> np.uint64(11)).astype(np.float64) / float(1 << 53)


def string_key(text: str) -> int:
    """A stable 32-bit integer for an identifier such as an OSM id (Python's hash() is salted)."""
    return zlib.crc32(text.encode("utf-8"))
