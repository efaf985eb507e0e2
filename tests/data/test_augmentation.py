"""Augmentations: the yaw shift is a circular interpolated shift, views equal the torchvision composition, every part
switches off, points jitter and drop."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from PIL import Image, ImageChops
from torchvision import transforms
from torchvision.transforms import functional as TF
from torchvision.transforms import v2

from geoloc.data.augmentation import (
    IMAGENET_MEAN,
    IMAGENET_STD,
    Erasing,
    ImageAugmentation,
    ImageTransform,
    augmentation_from_config,
    jitter_points,
    remove_random_points,
    yaw_shift,
)
from geoloc.errors import InputError

PAPER = {
    "panorama": {"yaw_shift_deg": 5.0, "color_jitter": {"brightness": 0.2, "contrast": 0.2, "saturation": 0.2,
                                                         "hue": 0.1},
                 "erasing": {"p": 0.75, "scale": [0.01, 0.10], "ratio": [0.2, 0.8], "value": "random"},
                 "noise_std": 0.01},
    "tile": {"erasing": {"p": 0.75, "scale": [0.01, 0.10], "ratio": [0.2, 0.8], "value": "random"}, "noise_std": 0.01},
    "points": {"shuffle": True, "jitter_sigma_m": 1.0, "jitter_clip_m": 2.0, "remove_fraction": [0.01, 0.10]},
}


def pil_yaw_shift(image: Image.Image, shift_px: float) -> Image.Image:
    """The yaw shift as PIL computes it: two circular offsets, blended."""
    whole = int(np.floor(shift_px))
    frac = shift_px - whole
    out = ImageChops.offset(image, -whole, 0)
    return Image.blend(out, ImageChops.offset(image, -(whole + 1), 0), frac) if frac > 0 else out


def reference_views(image: Image.Image, aug: ImageAugmentation, rng: np.random.Generator, count: int) -> torch.Tensor:
    """The views as the torchvision composition computes them on PIL images (the published recipe)."""
    jitter = transforms.ColorJitter(*aug.color_jitter) if aug.color_jitter else None
    e = aug.erasing
    erasing = transforms.RandomErasing(p=e.p, scale=e.scale, ratio=e.ratio, value=e.value, inplace=True) if e else None
    noise = v2.GaussianNoise(mean=0.0, sigma=aug.noise_std, clip=False) if aug.noise_std > 0 else None
    views = []
    for _ in range(count):
        view = image
        if aug.yaw_shift_deg > 0:
            view = pil_yaw_shift(view, rng.uniform(-aug.yaw_shift_deg, aug.yaw_shift_deg) / 360.0 * view.width)
        if jitter is not None:
            view = jitter(view)
        x = TF.normalize(TF.to_tensor(view), IMAGENET_MEAN, IMAGENET_STD, inplace=True)
        if erasing is not None:
            x = erasing(x)
        if noise is not None:
            x = noise(x)
        views.append(x)
    return torch.stack(views)


def planar(pixels: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(pixels.transpose(2, 0, 1))


def test_yaw_shift_is_a_circular_interpolated_shift():
    pixels = planar(np.arange(2 * 8 * 3, dtype=np.uint8).reshape(2, 8, 3) * 5)

    def shifted(s):
        return yaw_shift(pixels, s).astype(np.float64)

    np.testing.assert_array_equal(shifted(3.0), np.roll(pixels, -3, axis=2))
    np.testing.assert_array_equal(shifted(-2.0), np.roll(pixels, 2, axis=2))
    np.testing.assert_array_equal(shifted(8.0), pixels)
    expected = 0.75 * np.roll(pixels, -2, axis=2) + 0.25 * np.roll(pixels, -3, axis=2)
    assert np.all((shifted(2.25) - expected <= 1e-9) & (shifted(2.25) - expected > -1.0))  # whole levels
    # the last column interpolates towards the first: the shift wraps around
    last = 0.5 * pixels[0, 0, -1] + 0.5 * pixels[0, 0, 0]
    assert last - 1.0 < shifted(0.5)[0, 0, -1] <= last


def test_yaw_shift_equals_pils_offset_and_blend():
    pixels = np.random.default_rng(4).integers(0, 256, size=(16, 40, 3), dtype=np.uint8)
    image = Image.fromarray(pixels)
    for shift in (0.0, 0.37, 3.5, -6.2, 41.9, -0.01, 12.0):
        expected = np.asarray(pil_yaw_shift(image, shift))
        np.testing.assert_array_equal(yaw_shift(planar(pixels), shift), planar(expected), err_msg=str(shift))


@pytest.mark.parametrize("which", ["panorama", "tile"])
def test_views_equal_the_torchvision_composition(which):
    aug = getattr(augmentation_from_config(PAPER), which)
    pixels = np.random.default_rng(5).integers(0, 256, size=(24, 48, 3), dtype=np.uint8)
    pixels[:, :20] //= 3  # darker and smoother parts too, as a panorama has
    image = Image.fromarray(pixels)
    transform = ImageTransform(aug)
    for seed in range(6):
        torch.manual_seed(seed)
        got = transform.views(image, np.random.default_rng(seed), 2)
        after = torch.rand(1)
        torch.manual_seed(seed)
        want = reference_views(image, aug, np.random.default_rng(seed), 2)
        assert torch.equal(got, want), seed
        assert torch.equal(after, torch.rand(1))  # the same number of draws from torch's generator
        assert not torch.equal(got[0], got[1])
    # a planar array is the same input as the PIL image
    torch.manual_seed(0)
    a = transform.views(planar(pixels), np.random.default_rng(0), 2)
    torch.manual_seed(0)
    assert torch.equal(a, transform.views(image, np.random.default_rng(0), 2))


def test_config_parses_the_paper_settings():
    aug = augmentation_from_config(PAPER)
    assert aug.panorama.color_jitter == (0.2, 0.2, 0.2, 0.1)
    assert aug.panorama.erasing == Erasing(0.75, (0.01, 0.10), (0.2, 0.8), "random")
    assert aug.tile.yaw_shift_deg == 0.0 and aug.tile.color_jitter is None
    assert aug.points.remove_fraction == (0.01, 0.10) and aug.points.jitter_clip_m == 2.0
    with pytest.raises(InputError, match=r"unknown key\(s\) \['color_jitter'\] in data.augmentation.tile"):
        augmentation_from_config({"tile": {"color_jitter": {"hue": 0.1}}})
    with pytest.raises(InputError, match="remove_fraction: expected"):
        augmentation_from_config({"points": {"remove_fraction": [0.2, 0.1]}})


def test_everything_off_gives_exact_normalised_values():
    pixels = np.random.default_rng(0).integers(0, 256, size=(6, 10, 3), dtype=np.uint8)
    out = ImageTransform(ImageAugmentation())(Image.fromarray(pixels), np.random.default_rng(0))
    expected = (pixels.astype(np.float64) / 255.0 - np.array(IMAGENET_MEAN)) / np.array(IMAGENET_STD)
    np.testing.assert_allclose(out.numpy(), expected.transpose(2, 0, 1), atol=1e-6)
    raw = ImageTransform(ImageAugmentation(), normalize=False)(Image.fromarray(pixels), np.random.default_rng(0))
    np.testing.assert_allclose(raw.numpy(), pixels.transpose(2, 0, 1) / 255.0, atol=1e-7)


def test_each_image_augmentation_changes_the_view():
    pixels = np.random.default_rng(1).integers(0, 256, size=(32, 64, 3), dtype=np.uint8)
    image = Image.fromarray(pixels)
    plain = ImageTransform(ImageAugmentation())(image, np.random.default_rng(0))
    torch.manual_seed(0)
    for aug in (ImageAugmentation(yaw_shift_deg=5.0), ImageAugmentation(color_jitter=(0.2, 0.2, 0.2, 0.1)),
                ImageAugmentation(erasing=Erasing(p=1.0)), ImageAugmentation(noise_std=0.01)):
        out = ImageTransform(aug)(image, np.random.default_rng(3))
        assert out.shape == plain.shape and not torch.equal(out, plain), aug
    noisy = ImageTransform(ImageAugmentation(noise_std=0.01))(image, np.random.default_rng(3))
    assert float((noisy - plain).std()) == pytest.approx(0.01, rel=0.05)


def test_point_jitter_is_clipped_and_removal_keeps_the_share():
    rng = np.random.default_rng(0)
    xyz = np.zeros((20000, 3), np.float32)
    moved = jitter_points(xyz, rng, sigma=1.0, clip=2.0)
    assert np.abs(moved).max() == pytest.approx(2.0) and moved.std() == pytest.approx(0.96, abs=0.02)
    for _ in range(20):
        kept = remove_random_points(1000, rng, (0.01, 0.10))
        assert 900 <= kept.size <= 990 and np.all(np.diff(kept) > 0)
    assert remove_random_points(1, rng, (0.5, 0.5)).tolist() == [0]
