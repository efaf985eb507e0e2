"""Procedural textures: periodic fractal noise tiles looked up at world or facade coordinates.

A tile is white noise shaped by a 1/f^beta spectrum (numpy's FFT), so it tiles seamlessly and has
detail at every scale; looking it up at metres / texel_m (wrapped) textures ground, facades,
foliage and clouds without any image file. Written by hand (numpy's FFT): no library here makes
tileable noise.
"""

from __future__ import annotations

import numpy as np


def fractal_noise(size: int, beta: float, rng: np.random.Generator) -> np.ndarray:
    """A periodic (size, size) float32 tile in [0, 1] with power spectrum ~ 1 / f^beta."""
    white = rng.standard_normal((size, size))
    fy = np.fft.fftfreq(size)[:, None]
    fx = np.fft.rfftfreq(size)[None, :]
    f = np.sqrt(fx * fx + fy * fy)
    f[0, 0] = 1.0
    spectrum = np.fft.rfft2(white) / f ** (beta / 2.0)
    spectrum[0, 0] = 0.0
    tile = np.fft.irfft2(spectrum, s=(size, size))
    lo, hi = np.percentile(tile, [1.0, 99.0])
    return np.clip((tile - lo) / (hi - lo), 0.0, 1.0).astype(np.float32)


def sample(tile: np.ndarray, x: np.ndarray, y: np.ndarray, texel: float) -> np.ndarray:
    """Nearest-texel lookup of a periodic tile (side a power of two) at coordinates in metres, with
    ``texel`` metres per texel. (N,) x, y -> (N,) float32."""
    n = tile.shape[0]
    if n & (n - 1):
        raise ValueError(f"texture tiles must have a power-of-two side, got {n}")
    scale = np.float32(1.0 / texel)
    # Truncation towards zero then a bit mask: periodic for negative coordinates too (two's complement).
    i = (np.asarray(x, np.float32) * scale).astype(np.int32) & (n - 1)
    j = (np.asarray(y, np.float32) * scale).astype(np.int32) & (n - 1)
    return tile.reshape(-1)[j * n + i]
