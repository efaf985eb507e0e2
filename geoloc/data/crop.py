"""The map crop of a location: the city cloud rotated about it by its heading, cut to the tile's square.

As in the published loader: rotate the cloud-frame points about the location ``(x, 0, -y)`` by the
heading (``world/frames.heading_rotation``, the published ``expm`` matrix), then keep the points
strictly inside ``+-half`` metres on the two ground axes (``half`` = tile extent / 2 = 76 m), any
height. The result is in the heading frame relative to the location: x = right, y = up (the
cloud's height), z = -ahead.

Candidates come from the published per-location crop files ``{area}_idx/{pano_id}.npy`` when they
exist (int64 indices into the city cloud, an axis-aligned +-114 m square that contains the rotated
+-76 m square), and otherwise from the city's grid index, queried for the rotated square's
bounding square (+-half * sqrt 2).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from geoloc.data.formats import DatasetFormatError
from geoloc.data.layout import DatasetLayout
from geoloc.world.frames import heading_rotation


def bounding_half(half: float) -> float:
    """Half side of the axis-aligned square that holds a +-``half`` square at any rotation."""
    return half * math.sqrt(2.0)


def crop_rotated(
    points: np.ndarray, center: np.ndarray, heading_deg: float, half: float
) -> tuple[np.ndarray, np.ndarray]:
    """Rotate cloud-frame ``points`` (M, 3) about ``center`` (3,) into the heading frame and crop.

    Returns ``xyz`` (K, 3) float32, heading frame relative to the centre (x right, y up, z -ahead),
    and ``keep`` (K,) int64, the rows of ``points`` kept: those with ``|x| < half`` and ``|z| < half``.
    """
    # offsets in float64: city coordinates reach kilometres, where float32 keeps only ~0.5 mm
    offsets = np.asarray(points, np.float64) - np.asarray(center, np.float64)
    rotated = offsets @ heading_rotation(heading_deg)
    inside = (np.abs(rotated[:, 0]) < half) & (np.abs(rotated[:, 2]) < half)
    keep = np.flatnonzero(inside)
    return rotated[keep].astype(np.float32), keep


def crop_file_dirs(layout: DatasetLayout, area: str) -> list[Path]:
    """The folders that may hold an area's published crop files, in the order they are tried.

    ``{area}_idx`` first; for a combined area such as ``trainstreetlearnU_cmu5kU`` the release keeps
    the files of each part in its own folder (``trainstreetlearnU_idx``, ``cmu5kU_idx``), as its
    loader looks them up. Only folders that exist are returned.
    """
    names = [f"{area}_idx"]
    parts = area.split("_")
    if len(parts) > 1:
        names += [f"{part}_idx" for part in parts]
    return [layout.root / name for name in names if (layout.root / name).is_dir()]


def find_crop_file(dirs: list[Path], pano_id: str) -> Path | None:
    """The first ``{dir}/{pano_id}.npy`` that exists, else None."""
    for folder in dirs:
        path = folder / f"{pano_id}.npy"
        if path.is_file():
            return path
    return None


def read_crop_file(path: Path, cloud_size: int) -> np.ndarray:
    """Indices (M,) int64 into a cloud of ``cloud_size`` points, from a published crop file."""
    try:
        indices = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as e:
        raise DatasetFormatError(f"{path}: not a readable .npy crop index ({e})") from None
    if indices.ndim != 1 or indices.dtype.kind not in "iu":
        raise DatasetFormatError(f"{path}: expected a 1-D integer array of cloud indices, found {indices.shape} "
                                 f"{indices.dtype}")
    if indices.size and (int(indices.min()) < 0 or int(indices.max()) >= cloud_size):
        raise DatasetFormatError(
            f"{path}: indices {int(indices.min())}..{int(indices.max())} outside a city cloud of {cloud_size} points"
        )
    return indices.astype(np.int64, copy=False)
