"""Planar images: PIL to (3, H, W), the resize to the network size within a grey level of PIL's, to_tensor tables."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from torchvision.transforms import functional as TF

from geoloc.data.augmentation import IMAGENET_MEAN, IMAGENET_STD
from geoloc.data.planar import planar_rgb, resize_planar, to_tensor_table


def smooth_and_noisy(height: int, width: int, seed: int = 0) -> np.ndarray:
    """(H, W, 3) uint8: a colour gradient on the left half, uniform noise on the right."""
    rng = np.random.default_rng(seed)
    pixels = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
    ramp = np.linspace(0, 1, width // 2)[None, :, None] * np.array([200, 90, 30])
    ramp = ramp + np.linspace(0, 40, height)[:, None, None]
    pixels[:, : width // 2] = ramp.astype(np.uint8)
    return pixels


def test_planar_rgb_is_the_image_channel_first():
    pixels = smooth_and_noisy(6, 10)
    np.testing.assert_array_equal(planar_rgb(Image.fromarray(pixels)), pixels.transpose(2, 0, 1))
    rgba = np.concatenate([pixels, np.full((6, 10, 1), 9, np.uint8)], axis=2)
    np.testing.assert_array_equal(planar_rgb(Image.fromarray(rgba)), pixels.transpose(2, 0, 1))  # alpha dropped


@pytest.mark.parametrize(("source", "target"), [((832, 416), (448, 224)), ((1664, 832), (448, 224)),
                                                ((256, 256), (224, 224)), ((300, 150), (448, 224))])
def test_resize_is_within_a_grey_level_of_pils_bilinear(source, target):
    image = Image.fromarray(smooth_and_noisy(source[1], source[0], seed=source[0]))
    expected = np.asarray(image.resize(target, Image.Resampling.BILINEAR)).transpose(2, 0, 1).astype(np.int64)
    got = resize_planar(image, target)
    assert got.shape == (3, target[1], target[0]) and got.dtype == np.uint8
    difference = np.abs(got.astype(np.int64) - expected)
    assert difference.max() <= 1
    assert (difference > 0).mean() < 0.1  # the same filter: only fixed-point rounding differs


def test_resize_of_an_image_of_the_network_size_is_exact():
    pixels = smooth_and_noisy(224, 448)
    np.testing.assert_array_equal(resize_planar(Image.fromarray(pixels), (448, 224)), pixels.transpose(2, 0, 1))
    grey = resize_planar(Image.fromarray(pixels[..., 0]), (448, 224))  # an L image becomes three equal channels
    assert grey.shape == (3, 224, 448) and np.array_equal(grey[0], grey[2])


def test_to_tensor_table_is_torchvisions_to_tensor_and_normalize():
    planar = smooth_and_noisy(48, 96, seed=6).transpose(2, 0, 1)
    image = Image.fromarray(np.ascontiguousarray(planar.transpose(1, 2, 0)))
    table = to_tensor_table(True, IMAGENET_MEAN, IMAGENET_STD)
    expected = TF.normalize(TF.to_tensor(image), IMAGENET_MEAN, IMAGENET_STD)
    assert np.array_equal(np.stack([table[c][planar[c]] for c in range(3)]), expected.numpy())
    raw = to_tensor_table(False, IMAGENET_MEAN, IMAGENET_STD)
    assert np.array_equal(np.stack([raw[c][planar[c]] for c in range(3)]), TF.to_tensor(image).numpy())
