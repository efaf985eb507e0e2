"""A tiny dataset in the exact released format, with a city cloud of known geometry.

City ``tinycity`` (cloud frame: x = east, y = up, z = -north):
- ground: label 13 (roads_residential) every 4 m on x, z in [-200, 200] at height 0 (10,201 points);
- a building post 10 m north of the origin, (0, 1..5, -10), label 4;
- a tree 10 m east of the origin, (10, 3, 0), label 18 (vegetation);
- a pond: 5 points about (-50, 0, 50), label 19 (water), and one coastline point (label 5).

Areas (split csv files):
- ``tinyarea``: A (0, 0) heading 0; B (20, -30) heading 90; C (-30, 10) heading 217;
  D (0, 0) heading 45; E (0, 0) heading 0 (A again under another pano id);
- ``farthere``: F at (1000, 1000), outside the cloud (an empty crop);
- ``partA_partB``: the training-area naming of the release, crop files split over ``partA_idx``
  and ``partB_idx``.
Crop files (int64 indices of a +-114 m square, like the release) exist for A, B and C of ``tinyarea``
only, so D and E go through the grid index. Panoramas: A is a real-size 1664 x 832 JPEG, the others
448 x 224. Tiles: 256 x 256 RGBA PNGs of one colour with alpha 128 (so dropping alpha is visible).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from geoloc.data.formats import AreaSplit, Links, Nodes, write_area_split, write_links, write_nodes
from geoloc.data.layout import DatasetLayout

CITY = "tinycity"
PUBLISHED_CROP_HALF = 114.0
TILE_RGBA = (200, 100, 50, 128)

# pano_id, x (east), minus_y (-north), heading, area
LOCATIONS = [
    ("locA", 0.0, 0.0, 0.0, "tinyarea"),
    ("locB", 20.0, -30.0, 90.0, "tinyarea"),
    ("locC", -30.0, 10.0, 217.0, "tinyarea"),
    ("locD", 0.0, 0.0, 45.0, "tinyarea"),
    ("locE", 0.0, 0.0, 0.0, "tinyarea"),
    ("locF", 1000.0, 1000.0, 0.0, "farthere"),
    ("locG", 4.0, 4.0, 10.0, "partA_partB"),
    ("locH", -8.0, 12.0, 300.0, "partA_partB"),
]
CROP_FILES = {"tinyarea": {"locA", "locB", "locC"}}
SPLIT_CROP_FILES = {"locG": "partA_idx", "locH": "partB_idx"}


def tiny_cloud() -> tuple[np.ndarray, np.ndarray]:
    """The city cloud (P, 3) float32 and labels (P,) int of the module docstring."""
    g = np.arange(-200.0, 200.0 + 1e-9, 4.0)
    gx, gz = np.meshgrid(g, g, indexing="ij")
    ground = np.stack([gx.ravel(), np.zeros(gx.size), gz.ravel()], axis=1)
    post = np.array([[0.0, float(h), -10.0] for h in range(1, 6)])
    tree = np.array([[10.0, 3.0, 0.0]])
    pond = np.array([[-50.0, 0.0, 50.0], [-51.0, 0.0, 50.0], [-49.0, 0.0, 50.0], [-50.0, 0.0, 51.0],
                     [-50.0, 0.0, 49.0]])
    coast = np.array([[-55.0, 0.0, 55.0]])
    xyz = np.concatenate([ground, post, tree, pond, coast]).astype(np.float32)
    labels = np.concatenate([np.full(len(ground), 13), np.full(5, 4), [18], np.full(5, 19), [5]])
    return xyz, labels


def _panorama(width: int, height: int, seed: int) -> Image.Image:
    """A smooth but non-uniform panorama (a JPEG of it decodes close to its pixels)."""
    rng = np.random.default_rng(seed)
    cols = np.linspace(0, 2 * np.pi, width, endpoint=False)
    rows = np.linspace(0, 1, height)[:, None]
    phase = rng.uniform(0, 2 * np.pi, 3)
    channels = [127 + 100 * np.sin(cols[None, :] * (k + 1) + phase[k]) * (0.5 + 0.5 * rows) for k in range(3)]
    return Image.fromarray(np.clip(np.stack(channels, -1), 0, 255).astype(np.uint8))


def write_tiny_dataset(root: Path) -> Path:
    """Write the dataset of the module docstring under ``root`` and return ``root``."""
    layout = DatasetLayout(root)
    xyz, labels = tiny_cloud()
    layout.cloud_xyz(CITY).parent.mkdir(parents=True)
    np.save(layout.cloud_xyz(CITY), xyz)
    layout.cloud_labels(CITY).write_text("".join(f"{float(v)}\n" for v in labels))

    ids = [loc[0] for loc in LOCATIONS]
    layout.jpeg_dir(CITY).mkdir(parents=True)
    write_nodes(layout.nodes_txt(CITY), Nodes(
        pano_id=np.array(ids, dtype=object), yaw=np.array([loc[3] for loc in LOCATIONS]),
        lat=np.array([40.0 + 1e-4 * i for i in range(len(ids))]),
        lon=np.array([-73.0 - 1e-4 * i for i in range(len(ids))]),
    ))
    write_links(layout.links_txt(CITY), Links(
        source=np.array(ids[:-1], dtype=object), bearing=np.zeros(len(ids) - 1), target=np.array(ids[1:], dtype=object),
    ))
    for area in sorted({loc[4] for loc in LOCATIONS}):
        rows = [(g, loc) for g, loc in enumerate(LOCATIONS) if loc[4] == area]
        write_area_split(layout, AreaSplit(
            name=area,
            pano_id=np.array([loc[0] for _, loc in rows], dtype=object),
            lat=np.array([40.0 + 1e-4 * g for g, _ in rows]),
            lon=np.array([-73.0 - 1e-4 * g for g, _ in rows]),
            heading=np.array([loc[3] for _, loc in rows]),
            city=np.array([CITY] * len(rows), dtype=object),
            x=np.array([loc[1] for _, loc in rows]),
            minus_y=np.array([loc[2] for _, loc in rows]),
            global_index=np.array([g for g, _ in rows]),
        ))

    layout.tile_dir(CITY).mkdir(parents=True)
    for g, (pano_id, x, my, _, area) in enumerate(LOCATIONS):
        Image.new("RGBA", (256, 256), TILE_RGBA).save(layout.tile(CITY, g))
        size = (1664, 832) if pano_id == "locA" else (448, 224)
        _panorama(*size, seed=g).save(layout.panorama(CITY, pano_id), quality=95)
        folder = None
        if pano_id in CROP_FILES.get(area, set()):
            folder = layout.crop_index_dir(area)
        elif pano_id in SPLIT_CROP_FILES:
            folder = root / SPLIT_CROP_FILES[pano_id]
        if folder is not None:
            inside = (np.abs(xyz[:, 0] - x) <= PUBLISHED_CROP_HALF) & (np.abs(xyz[:, 2] - my) <= PUBLISHED_CROP_HALF)
            folder.mkdir(exist_ok=True)
            np.save(folder / f"{pano_id}.npy", np.flatnonzero(inside).astype(np.int64))

    manifest = {
        "format": 1, "complete": True, "city": CITY,
        "areas": [{"name": "tinyarea", "split": "train", "count": 5},
                  {"name": "partA_partB", "split": "val", "count": 2},
                  {"name": "tinyarea", "split": "test", "count": 5},
                  {"name": "partA_partB", "split": "test", "count": 2}],
        "config": {"maps": {"tile_extent_m": 152.0}},
    }
    layout.manifest.write_text(json.dumps(manifest))
    return root


@pytest.fixture(scope="session")
def tiny_dataset_template(tmp_path_factory) -> Path:
    return write_tiny_dataset(tmp_path_factory.mktemp("tiny") / "datasets")


@pytest.fixture
def tiny_dataset(tiny_dataset_template, tmp_path) -> Path:
    """A private copy of the tiny dataset (tests may break or extend it)."""
    return Path(shutil.copytree(tiny_dataset_template, tmp_path / "datasets"))
