"""Images as the data stage carries them: planar (3, H, W) uint8 RGB, from PIL to the network's float view.

- ``planar_rgb``: a PIL image as a planar array (one copy);
- ``resize_planar``: to the network size with torchvision's antialiased bilinear resize of uint8
  tensors, the filter of PIL's ``resize(BILINEAR)`` (a triangle stretched over the scale) in
  16-bit instead of 22-bit fixed point: within one grey level of PIL (about 3 % of the pixels of a
  StreetLearn panorama differ, by one) and 2x faster (0.8 against 1.7 ms for 832 x 416 -> 448 x 224,
  the draft-mode decode of a 1664 x 832 JPEG). The Dataset resizes panoramas with it; tiles keep
  PIL's resize (exact, and a tenth of the cost);
- ``to_tensor_table``: torchvision's ``to_tensor`` (+ ``normalize``) of all 256 levels per channel,
  computed by torchvision itself, so a gather gives its exact float values in one pass.
"""

from __future__ import annotations

import os

import numpy as np
import torch
from PIL import Image
from torchvision.transforms import InterpolationMode
from torchvision.transforms import functional as TF
from torchvision.transforms.v2 import functional as F2


def planar_rgb(image: Image.Image) -> np.ndarray:
    """A PIL image (converted to RGB if needed) as a planar (3, H, W) uint8 array (a copy)."""
    if image.mode != "RGB":
        image = image.convert("RGB")
    return np.ascontiguousarray(np.asarray(image).transpose(2, 0, 1))


def resize_planar(image: Image.Image, size_wh: tuple[int, int]) -> np.ndarray:
    """An RGB PIL image at ``size_wh`` = (W, H) as planar (3, H, W) uint8; antialiased bilinear, as PIL filters.

    An image of that size already is only converted.
    """
    w, h = int(size_wh[0]), int(size_wh[1])
    if image.mode != "RGB":
        image = image.convert("RGB")
    if image.size == (w, h):
        return planar_rgb(image)
    # (H, W, 3) seen as (3, H, W) channels-last: torch's vectorised uint8 path (a writable copy for from_numpy)
    channels_last = torch.from_numpy(np.array(image)).permute(2, 0, 1)
    out = F2.resize(channels_last, [h, w], interpolation=InterpolationMode.BILINEAR, antialias=True)
    return np.ascontiguousarray(out.numpy())


def to_tensor_table(normalize: bool, mean: tuple[float, ...], std: tuple[float, ...]) -> np.ndarray:
    """(3, 256) float32: ``to_tensor`` (and ``normalize``) of every level per channel, by torchvision itself."""
    ramp = np.repeat(np.arange(256, dtype=np.uint8)[None, :, None], 3, axis=2)  # a 256 x 1 RGB image
    x = TF.to_tensor(Image.fromarray(ramp))
    if normalize:
        x = TF.normalize(x, mean, std, inplace=True)
    return np.ascontiguousarray(x.reshape(3, 256).numpy())


def decode_panorama(path: str | os.PathLike, size_wh: tuple[int, int]) -> np.ndarray:
    """A panorama file at the network size ``(W, H)``: planar RGB (3, H, W) uint8.

    JPEGs decode in draft mode (at 1/2, 1/4 or 1/8 scale when that still covers the size) and are
    resized with ``resize_planar``: the one way geoloc reads a panorama, for the dataset and for
    query files alike. Errors are the decoder's (FileNotFoundError, OSError, ...): callers name them.
    """
    with Image.open(path) as image:
        image.draft("RGB", size_wh)
        image.load()
        return resize_planar(image, size_wh)
