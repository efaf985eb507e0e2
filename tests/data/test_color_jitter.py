"""The numpy ColorJitter equals torchvision's PIL ColorJitter pixel for pixel, and draws the same parameters."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from PIL import Image
from torchvision import transforms
from torchvision.transforms import _functional_pil as FP

from geoloc.data import color_jitter as cj


def interleaved(planar: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(planar.transpose(1, 2, 0))


def pil_of(planar: np.ndarray, mode: str = "RGB") -> Image.Image:
    return Image.fromarray(interleaved(planar), mode)


def planar_of(image: Image.Image) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(image).transpose(2, 0, 1))


def colours_to_check(seed: int = 0, n: int = 1 << 17) -> np.ndarray:
    """(3, 1, K) uint8: random colours, every grey, and colours with ties and extremes of each channel."""
    rng = np.random.default_rng(seed)
    levels = np.arange(256, dtype=np.uint8)
    special = [np.stack([levels] * 3)]  # greys
    for c in range(3):  # one channel at each level, the others at 0 / 255 / equal pairs
        for other in (0, 255):
            block = np.full((3, 256), other, np.uint8)
            block[c] = levels
            special.append(block)
        tie = np.stack([levels] * 3)
        tie[c] = rng.integers(0, 256, 256)
        special.append(tie)
    colours = np.concatenate([rng.integers(0, 256, (3, n), dtype=np.uint8), *special], axis=1)
    return colours[:, None, :]


def sample_image(seed: int = 1) -> np.ndarray:
    """A planar (3, 48, 96) uint8 image: a smooth gradient (like sky) beside noise (like texture)."""
    rng = np.random.default_rng(seed)
    image = rng.integers(0, 256, (3, 48, 96), dtype=np.uint8)
    ramp = np.linspace(0, 1, 48)[:, None] * np.array([60, 120, 220])[:, None, None] + 20
    image[:, :, :40] = np.broadcast_to(ramp, (3, 48, 40)).astype(np.uint8)
    return image


@pytest.mark.parametrize("alpha", [0.0, 0.25, 0.5, 0.8, 0.9137, 1.0, 1.0563, 1.2, 1.7, -0.3])
def test_blend_equals_pil_blend_for_every_pair_of_levels(alpha):
    a, b = (g.astype(np.uint8) for g in np.meshgrid(np.arange(256), np.arange(256), indexing="ij"))
    expected = np.asarray(Image.blend(Image.fromarray(a), Image.fromarray(b), alpha))
    np.testing.assert_array_equal(cj.blend(a, b, alpha), expected)
    # a constant and a black degenerate image, as contrast and brightness use
    for level in (0, 1, 117, 255):
        expected = np.asarray(Image.blend(Image.new("L", (256, 256), level), Image.fromarray(b), alpha))
        np.testing.assert_array_equal(cj.blend(np.float32(level), b, alpha), expected)


def test_luma_equals_pils_grey():
    colours = colours_to_check()
    np.testing.assert_array_equal(cj.luma(colours), np.asarray(pil_of(colours).convert("L")))


def test_rgb_to_hsv_equals_pil_on_random_and_edge_colours():
    colours = colours_to_check(seed=2)
    np.testing.assert_array_equal(cj.rgb_to_hsv(colours), planar_of(pil_of(colours).convert("HSV")))


def test_hsv_to_rgb_equals_pil_on_random_and_edge_colours():
    hsv = colours_to_check(seed=3)
    hsv[0, 0, :256] = np.arange(256)  # every hue, every sector boundary, h = 255 (sector 6 = 0)
    np.testing.assert_array_equal(cj.hsv_to_rgb(hsv), planar_of(pil_of(hsv, "HSV").convert("RGB")))


def test_each_step_equals_torchvision_pil():
    planar = sample_image()
    image = pil_of(planar)
    for factor in (0.8, 0.8731, 1.0, 1.2, 0.5, 1.6):
        for ours, theirs in ((cj.adjust_brightness, FP.adjust_brightness), (cj.adjust_contrast, FP.adjust_contrast),
                             (cj.adjust_saturation, FP.adjust_saturation)):
            np.testing.assert_array_equal(ours(planar, factor), planar_of(theirs(image, factor)),
                                          err_msg=f"{ours.__name__} {factor}")
    colours = colours_to_check(seed=4)
    for factor in (-0.5, -0.1, -0.0392, -0.001, 0.0, 0.0371, 0.1, 0.5):
        np.testing.assert_array_equal(cj.adjust_hue(planar, factor), planar_of(FP.adjust_hue(image, factor)),
                                      err_msg=str(factor))
        np.testing.assert_array_equal(cj.adjust_hue(colours, factor),
                                      planar_of(FP.adjust_hue(pil_of(colours), factor)), err_msg=str(factor))
    with pytest.raises(ValueError, match="hue factor 0.6 is not in"):
        cj.adjust_hue(planar, 0.6)


def test_color_jitter_equals_torchvision_for_the_same_seed():
    planar = sample_image(seed=5)
    image = pil_of(planar)
    ours, theirs = cj.ColorJitter(0.2, 0.2, 0.2, 0.1), transforms.ColorJitter(0.2, 0.2, 0.2, 0.1)
    # the paper's parameter ranges, as torchvision stores them
    assert ours.reference.brightness == ours.reference.contrast == ours.reference.saturation == (0.8, 1.2)
    assert ours.reference.hue == (-0.1, 0.1)
    outputs = []
    for seed in range(12):
        torch.manual_seed(seed)
        got = ours(planar)
        after = torch.rand(1)
        torch.manual_seed(seed)
        np.testing.assert_array_equal(got, planar_of(theirs(image)), err_msg=str(seed))
        assert torch.equal(after, torch.rand(1))  # the same draws, no more, no fewer
        outputs.append(got)
    assert not np.array_equal(outputs[0], outputs[1])
    # switched off: no step, the image itself
    np.testing.assert_array_equal(cj.ColorJitter()(planar), planar)


@pytest.mark.slow
def test_hsv_conversions_and_hue_equal_pil_for_every_colour():
    every = np.arange(1 << 24, dtype=np.uint32)
    for chunk in np.split(every, 8):
        colours = np.stack([(chunk >> 16) & 255, (chunk >> 8) & 255, chunk & 255]).astype(np.uint8)
        colours = colours.reshape(3, 512, 4096)
        image = pil_of(colours)
        np.testing.assert_array_equal(cj.rgb_to_hsv(colours), planar_of(image.convert("HSV")))
        np.testing.assert_array_equal(cj.hsv_to_rgb(colours), planar_of(pil_of(colours, "HSV").convert("RGB")))
        for factor in (-0.1, 0.0471):
            np.testing.assert_array_equal(cj.adjust_hue(colours, factor), planar_of(FP.adjust_hue(image, factor)))
