"""torchvision's ``ColorJitter`` of a PIL image, computed bit for bit in numpy on planar uint8 arrays.

The paper jitters panoramas with ``ColorJitter(0.2, 0.2, 0.2, 0.1)`` on PIL images. torchvision's PIL
path is exact but slow where it matters: the hue step converts RGB -> HSV -> RGB per pixel in scalar
C (two divisions and an ``fmod`` a pixel), ~3.7 ms of a 448 x 224 view, more than the rest of the
view together. No library computes PIL's quantised HSV round trip any faster (torchvision's tensor
path is a float HSV, a few grey levels away from the PIL result), so it is written here, vectorised:

- **brightness, contrast, saturation** are PIL's ``ImageEnhance``: ``Image.blend(degenerate, image,
  factor)`` with a black image, the image's rounded mean grey (ITU-R 601-2 luma, PIL's integer
  formula) or its own grey version; ``blend`` reproduces PIL's float32 ``ImagingBlend``
  (``a + alpha * (b - a)``, truncated, clipped only when extrapolating);
- **hue** is torchvision's PIL ``adjust_hue``: PIL's uint8 HSV, the hue channel shifted by
  ``int(hue_factor * 255)`` with wrap-around, back to RGB. The RGB -> HSV tables are computed by
  PIL itself at first use (PIL's hue is a function of the channel differences, its saturation of
  (max - min, max): a 3 x 64k and a 64k table hold them exactly); HSV -> RGB reproduces PIL's arithmetic
  (float32 and float64 where its C code uses them).

Parameters are drawn by ``torchvision.transforms.ColorJitter.get_params`` from torch's generator,
the same draws in the same order as torchvision's ``forward``, so with the same torch seed the
output equals torchvision's, pixel for pixel (``tests/data/test_color_jitter.py`` checks it on
random images, every 8-bit colour for the HSV round trip, and every pair of levels for ``blend``).
For a 448 x 224 view (one CPU thread, loaded build VM): hue 1.0 against PIL's 3.7 ms, the whole
jitter 1.9 against 4.9 ms.
"""

from __future__ import annotations

from functools import cache

import numpy as np
from PIL import Image
from torchvision import transforms

# -- blends (ImageEnhance) -------------------------------------------------------------------------

def blend(degenerate: np.ndarray | float, image: np.ndarray, alpha: float) -> np.ndarray:
    """PIL's ``Image.blend(degenerate, image, alpha)`` of uint8 arrays: ``image``'s shape, uint8.

    ``degenerate`` broadcasts against ``image`` (a constant, an (H, W) grey, or the same shape).
    """
    a = np.float32(alpha)  # PIL takes alpha as a C float
    out = image.astype(np.float32)
    black = np.ndim(degenerate) == 0 and float(degenerate) == 0.0  # x - 0 and y + 0 are exact: skip them
    if not black:
        out -= degenerate
    out *= a
    if not black:
        out += degenerate
    if not 0.0 <= a <= 1.0:  # PIL clips only when extrapolating
        np.clip(out, 0.0, 255.0, out=out)
    return out.astype(np.uint8)  # truncation, as PIL's (UINT8) cast


def luma(planar: np.ndarray) -> np.ndarray:
    """PIL's ``convert("L")`` of planar RGB (3, H, W) uint8: (H, W) int32 (ITU-R 601-2, 16-bit fixed point)."""
    acc = planar[0].astype(np.int32)
    acc *= 19595
    term = planar[1].astype(np.int32)
    term *= 38470
    acc += term
    np.multiply(planar[2], 7471, out=term, dtype=np.int32)
    acc += term
    acc += 0x8000
    acc >>= 16
    return acc


def adjust_brightness(planar: np.ndarray, factor: float) -> np.ndarray:
    """torchvision's PIL ``adjust_brightness``: (3, H, W) uint8 -> (3, H, W) uint8."""
    return blend(np.float32(0.0), planar, factor)


def adjust_contrast(planar: np.ndarray, factor: float) -> np.ndarray:
    """torchvision's PIL ``adjust_contrast`` (a blend with the rounded mean grey): (3, H, W) uint8."""
    grey = luma(planar)
    mean = int(int(grey.sum(dtype=np.int64)) / grey.size + 0.5)  # ImageStat's mean, rounded as ImageEnhance does
    return blend(np.float32(mean), planar, factor)


def adjust_saturation(planar: np.ndarray, factor: float) -> np.ndarray:
    """torchvision's PIL ``adjust_saturation`` (a blend with the image's grey): (3, H, W) uint8."""
    return blend(luma(planar).astype(np.float32), planar, factor)


# -- hue (PIL's HSV) -------------------------------------------------------------------------------

@cache
def _hsv_tables() -> dict[str, np.ndarray]:
    """Tables of PIL's HSV conversions; the RGB -> HSV ones are PIL's own output on crafted colours."""
    x, y = (g.ravel() for g in np.meshgrid(np.arange(256), np.arange(256), indexing="ij"))
    top = np.full(x.size, 255)
    # hue of the pixel whose maximum is channel k (first of r, g, b), with the cyclically next
    # channel x and the previous one y below it: [k, x, y] -> uint8 hue
    colours = np.concatenate([
        np.stack([top, 255 - x, 255 - y], 1),  # r max: g = max - x, b = max - y
        np.stack([255 - y, top, 255 - x], 1),  # g max: b = max - x, r = max - y
        np.stack([255 - x, 255 - y, top], 1),  # b max: r = max - x, g = max - y
    ]).astype(np.uint8)
    hue = _pil_hsv(colours)[:, 0]
    # saturation from (max - min, max): [cr, v] -> uint8; rows with cr > v never occur
    cr, v = x, y
    valid = cr <= v
    sat = np.zeros(x.size, np.uint8)
    sat[valid] = _pil_hsv(np.stack([v, v - cr, v - cr], 1)[valid].astype(np.uint8))[:, 1]
    # HSV -> RGB as PIL computes it: i = floor(h * 6 / 255), f its remainder (float), fs = s / 255 (float)
    h, s = x, y
    sixths = h.astype(np.float32).astype(np.float64) * 6.0 / 255.0
    sector = np.floor(sixths)
    f = (sixths - sector).astype(np.float32)
    fs = (s.astype(np.float32).astype(np.float64) / 255.0).astype(np.float32)
    q = 1.0 - (fs * f).astype(np.float64)  # q = round(v * (1 - fs * f))
    t = 1.0 - fs.astype(np.float64) * (1.0 - f.astype(np.float64))  # t = round(v * (1 - fs * (1 - f)))
    sector = sector.astype(np.int64) % 6
    # the falling value q appears in odd sectors, the rising t in even ones: one factor per (h, s)
    rising = np.where(sector % 2 == 0, t, q)
    # p = round(v * (1 - fs)) from (s, v); and (s, p) packed in one uint16 from (max - min, v)
    fs_x = (x.astype(np.float32).astype(np.float64) / 255.0).astype(np.float32)  # [s, v] -> fs
    p_sv = np.floor(y * (1.0 - fs_x.astype(np.float64)) + 0.5).astype(np.uint8)
    p_crv = np.where(valid, p_sv[sat.astype(np.int64) * 256 + y], 0).astype(np.uint16)
    sector = sector[np.arange(0, 65536, 256)]  # [h]
    # the sector rises with h except at h = 255 (6 -> 0): five thresholds give every sector's mask
    steps = np.flatnonzero(np.diff(sector[:255])) + 1
    if not (np.array_equal(sector[steps], np.arange(1, 6)) and sector[0] == 0 and sector[255] == 0):
        raise AssertionError(f"unexpected HSV sectors {sector.tolist()}")
    return {
        "hue": hue, "saturation": sat, "rising": rising, "p_sv": p_sv, "sp": sat.astype(np.uint16) | (p_crv << 8),
        "steps": [np.uint8(t) for t in steps],
    }


def _pil_hsv(rgb: np.ndarray) -> np.ndarray:
    """PIL's ``convert("HSV")`` of (K, 3) uint8 RGB colours: (K, 3) uint8."""
    return np.asarray(Image.fromarray(rgb[None]).convert("HSV"))[0]


def _key(high: np.ndarray, low: np.ndarray) -> np.ndarray:
    """``high * 256 + low`` of two uint8 planes, uint16 (a 64k-table index)."""
    key = high.astype(np.uint16)
    key <<= 8
    key |= low
    return key


def _hue_and_key(planar: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """PIL's HSV hue (H, W) uint8 of planar RGB, the key ``(max - min) * 256 + max`` (H, W) uint16, and v = max."""
    tables = _hsv_tables()
    r, g, b = planar
    v = np.maximum(np.maximum(r, g), b)
    dr, dg, db = v - r, v - g, v - b
    # which channel is the maximum, the first of r, g, b (as PIL tests them): masks of 0 / 1
    is_r = (dr == 0).view(np.uint8)
    is_g = (dg == 0).view(np.uint8) & (1 - is_r)
    is_b = 1 - is_r - is_g
    # the next and previous channel's distance below the maximum (one term of each sum is non-zero)
    x = is_r * dg + is_g * db + is_b * dr
    y = is_r * db + is_g * dr + is_b * dg
    key = (is_g + 2 * is_b).astype(np.int32)
    key <<= 8
    key |= x
    key <<= 8
    key |= y
    hue = np.take(tables["hue"], key, mode="clip")
    return hue, _key(v - np.minimum(np.minimum(r, g), b), v), v


def _rgb(h: np.ndarray, s: np.ndarray, v: np.ndarray, p: np.ndarray) -> np.ndarray:
    """PIL's HSV -> RGB of (H, W) planes (s uint8 or uint16), given p = round(v * (1 - s / 255)): (3, H, W) uint8."""
    tables = _hsv_tables()
    key = h.astype(np.uint16)
    key <<= 8
    key |= s
    w = np.take(tables["rising"], key, mode="clip")
    w *= v
    w += 0.5  # C's round() of a non-negative value
    w = w.astype(np.uint8)
    # sector -> (R, G, B): 0 (v, t, p), 1 (q, v, p), 2 (p, v, t), 3 (p, q, v), 4 (t, p, v), 5 (v, p, q);
    # w is t or q; each output channel is v, w or p, picked by 0 / 1 masks (one term of each sum is non-zero)
    ge1, ge2, ge3, ge4, ge5 = ((h >= step).view(np.uint8) for step in tables["steps"])
    top = (h == 255).view(np.uint8)  # sector 6 is sector 0
    # masks of sector pairs, sector k = [h >= step k] - [h >= step k + 1] (modular uint8 sums of 0 / 1)
    m05, m14, m23 = 1 - ge1 + ge5, ge1 - ge2 + ge4 - ge5, ge2 - ge4
    m12, m03, m45 = ge1 - ge3, 1 - ge1 + ge3 - ge4 + top, ge4 - top
    m34, m25, m01 = ge3 - ge5, ge2 - ge3 + ge5 - top, 1 - ge2 + top
    out = np.empty((3, *h.shape), np.uint8)
    out[0] = v * m05 + w * m14 + p * m23
    out[1] = v * m12 + w * m03 + p * m45
    out[2] = v * m34 + w * m25 + p * m01
    return out


def rgb_to_hsv(planar: np.ndarray) -> np.ndarray:
    """PIL's ``convert("HSV")`` of planar RGB (3, H, W) uint8: planar HSV (3, H, W) uint8."""
    hue, key, v = _hue_and_key(planar)
    return np.stack([hue, np.take(_hsv_tables()["saturation"], key, mode="clip"), v])


def hsv_to_rgb(hsv: np.ndarray) -> np.ndarray:
    """PIL's ``convert("RGB")`` of an HSV image, planar (3, H, W) uint8 -> planar RGB (3, H, W) uint8."""
    h, s, v = hsv
    return _rgb(h, s, v, np.take(_hsv_tables()["p_sv"], _key(s, v), mode="clip"))


def adjust_hue(planar: np.ndarray, factor: float) -> np.ndarray:
    """torchvision's PIL ``adjust_hue``: (3, H, W) uint8 -> (3, H, W) uint8, ``factor`` in [-0.5, 0.5].

    RGB -> HSV, the hue shifted by ``int(factor * 255)`` with wrap-around (torchvision's uint8 sum), back.
    """
    if not -0.5 <= factor <= 0.5:
        raise ValueError(f"hue factor {factor} is not in [-0.5, 0.5]")
    hue, key, v = _hue_and_key(planar)
    hue += np.int32(factor * 255).astype(np.uint8)
    sp = np.take(_hsv_tables()["sp"], key, mode="clip")  # s and p, both functions of (max - min, max)
    p = (sp >> 8).astype(np.uint8)
    sp &= 0xFF
    return _rgb(hue, sp, v, p)


# -- the transform ---------------------------------------------------------------------------------

class ColorJitter:
    """``torchvision.transforms.ColorJitter(brightness, contrast, saturation, hue)`` on planar uint8 arrays.

    Same parameter ranges (torchvision validates and stores them), same draws from torch's global
    generator, same random order of the four steps, the same output as torchvision on the PIL image.
    """

    def __init__(self, brightness: float = 0.0, contrast: float = 0.0, saturation: float = 0.0,
                 hue: float = 0.0) -> None:
        self.reference = transforms.ColorJitter(brightness, contrast, saturation, hue)
        if self.reference.hue is not None:
            _hsv_tables()  # built now (55 ms): DataLoader workers forked later share them

    def __call__(self, planar: np.ndarray) -> np.ndarray:
        """(3, H, W) uint8 RGB -> (3, H, W) uint8 RGB, jittered."""
        j = self.reference
        order, b, c, s, h = transforms.ColorJitter.get_params(j.brightness, j.contrast, j.saturation, j.hue)
        for step in order.tolist():
            if step == 0 and b is not None:
                planar = adjust_brightness(planar, b)
            elif step == 1 and c is not None:
                planar = adjust_contrast(planar, c)
            elif step == 2 and s is not None:
                planar = adjust_saturation(planar, s)
            elif step == 3 and h is not None:
                planar = adjust_hue(planar, h)
        return planar

    def __repr__(self) -> str:
        return f"exact numpy {self.reference!r}"


__all__ = [
    "ColorJitter", "adjust_brightness", "adjust_contrast", "adjust_hue", "adjust_saturation", "blend", "hsv_to_rgb",
    "luma", "rgb_to_hsv",
]
