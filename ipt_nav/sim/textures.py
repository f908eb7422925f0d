"""Procedural, seeded, seamlessly tiling textures (numpy + cv2, no downloads).

Every generator returns an (N, N, 3) uint8 RGB image; the same arguments give
the same pixels.
"""

from typing import Sequence

import cv2
import numpy as np

from ipt_nav.sim.world import TEXTURES

SIZE_PX = 512


def _blurred_noise(rng: np.random.Generator, n: int, sigma_x: float,
                   sigma_y: float) -> np.ndarray:
    """Periodic Gaussian-filtered white noise, (n, n) float, zero mean, unit std."""
    f = np.fft.fftfreq(n)
    gy, gx = np.meshgrid(f, f, indexing='ij')
    kernel = np.exp(-2.0 * np.pi ** 2 * ((gx * sigma_x) ** 2 + (gy * sigma_y) ** 2))
    field = np.real(np.fft.ifft2(np.fft.fft2(rng.standard_normal((n, n))) * kernel))
    return (field - field.mean()) / (field.std() + 1e-12)


def _terrazzo(rng, base, n):
    img = np.broadcast_to(base, (n, n, 3)).astype(np.float64).copy()
    for sigma, thr, spread in ((5.0, 1.3, 0.5), (2.0, 1.6, 0.7), (1.0, 2.0, 0.9)):
        mask = (_blurred_noise(rng, n, sigma, sigma) > thr).astype(np.uint8)
        count, labels = cv2.connectedComponents(mask, connectivity=8)
        shade = rng.uniform(1.0 - spread, 1.0 + spread, (count, 1)) * \
            rng.uniform(0.85, 1.15, (count, 3))
        chips = labels > 0
        img[chips] = np.clip(base * shade[labels[chips]], 0.0, 1.0)
    return img + 0.03 * rng.standard_normal((n, n, 1))


def _tiles(rng, base, n, per_side=4):
    side = n // per_side
    tile = np.arange(n) // side
    ids = tile[:, None] * per_side + tile[None, :]
    shade = rng.uniform(0.85, 1.15, (per_side * per_side, 1))
    img = base * shade[ids] + 0.06 * _blurred_noise(rng, n, 1.5, 1.5)[..., None]
    img += 0.04 * rng.standard_normal((n, n, 1))
    grout = (np.arange(n) % side) < max(2, side // 40)
    img[grout, :] = base * 0.45
    img[:, grout] = base * 0.45
    return img


def _wood(rng, base, n, planks=4):
    rows = np.arange(n)
    plank = rows // (n // planks)
    shade = rng.uniform(0.8, 1.2, (planks, 1))
    grain = _blurred_noise(rng, n, 40.0, 1.5)
    rings = np.sin(2.0 * np.pi * (rows[:, None] / 9.0 + 0.8 * _blurred_noise(rng, n, 30, 8)))
    img = base * shade[plank][:, None] * (1.0 + 0.12 * grain + 0.06 * rings)[..., None]
    gap = (rows % (n // planks)) < 2
    img[gap] = base * 0.35
    return img


def _print(rng, base, n):
    levels = np.stack([_blurred_noise(rng, n, 6.0, 6.0) for _ in range(3)], axis=-1)
    poster = np.round(np.clip(levels, -1.5, 1.5)) / 3.0
    img = base * (1.0 + 0.8 * poster)
    stripes = _blurred_noise(rng, n, 2.0, 12.0) > 1.4
    img[stripes] *= 0.25
    return img


def _plaster(rng, base, n):
    mottle = 0.05 * _blurred_noise(rng, n, 30.0, 30.0) + 0.03 * _blurred_noise(rng, n, 4.0, 4.0)
    img = base * (1.0 + mottle)[..., None] + 0.02 * rng.standard_normal((n, n, 1))
    marks = _blurred_noise(rng, n, 1.5, 1.5) > 2.6
    img[marks] *= 0.55
    return img


def make_texture(kind: str, color: Sequence[float], seed: int, size_px: int = SIZE_PX
                 ) -> np.ndarray:
    """Return the (size_px, size_px, 3) uint8 RGB texture ``kind`` tinted by ``color``.

    Args:
        kind: one of ``world.TEXTURES``.
        color: base RGB in [0, 1].
        seed: random seed (same seed, same texture).
    """
    if kind not in TEXTURES:
        raise ValueError(f"unknown texture {kind!r} (known: {', '.join(TEXTURES)})")
    rng = np.random.default_rng(seed)
    base = np.asarray(color, np.float64).reshape(1, 1, 3)
    if kind == 'plain':
        img = np.broadcast_to(base, (size_px, size_px, 3))
    else:
        img = {'terrazzo': _terrazzo, 'tiles': _tiles, 'wood': _wood,
               'print': _print, 'plaster': _plaster}[kind](rng, base, size_px)
    return np.clip(np.round(img * 255.0), 0, 255).astype(np.uint8)
