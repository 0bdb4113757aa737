"""Procedural textures of the pybullet world: plain, wood-like, and repetitive patterns.

Every texture is an (S, S, 3) uint8 RGB image that tiles seamlessly (patterns have an integer
number of periods per tile; the noise is periodic), so a surface may repeat it. All randomness
comes from the ``rng`` argument.

These generators are written for this world on purpose and differ from the MuJoCo world's
(:mod:`byogg.sim.textures`, where every surface carries multi-octave noise for the odometry to
track): here a surface may be perfectly plain (no texture at all), carry a strongly repetitive
pattern (checker, stripes, dots, grid: self-similar matches), or a wood grain of long
parallel fibres, so that the figures measured on this world do not come from the textures the
components were tuned on. Colours are drawn in HSV over the whole hue circle.
"""

from __future__ import annotations

import colorsys

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.validate import check_int, check_one_of

__all__ = ["TEXTURE_KINDS", "STRUCTURE_KINDS", "random_rgb", "make_texture", "periodic_noise"]

F32 = NDArray[np.float32]
U8 = NDArray[np.uint8]

#: kinds of :func:`make_texture`
TEXTURE_KINDS = ("plain", "wood", "checker", "stripes", "dots", "grid", "brushed", "speckle")
#: kinds drawn for the table top (and their weights): plain, wood-like and repetitive patterns
STRUCTURE_KINDS = {"plain": 0.25, "wood": 0.3, "checker": 0.1, "stripes": 0.1, "dots": 0.05, "grid": 0.1,
                   "brushed": 0.1}


def random_rgb(rng: np.random.Generator, *, sat: tuple[float, float] = (0.2, 0.9),
               val: tuple[float, float] = (0.25, 0.95)) -> NDArray[np.float32]:
    """(3,) RGB colour in [0, 1]: a uniform hue, saturation and value in the given ranges."""
    h, s, v = rng.uniform(0, 1), rng.uniform(*sat), rng.uniform(*val)
    return np.array(colorsys.hsv_to_rgb(h, s, v), dtype=np.float32)


def periodic_noise(size_px: int, cells: int, rng: np.random.Generator) -> F32:
    """(S, S) smooth noise in [0, 1] with period ``size_px`` in both axes (a random ``cells`` x ``cells`` lattice,
    bicubically interpolated on a wrapped copy)."""
    g = rng.uniform(0, 1, (cells, cells)).astype(np.float32)
    big = cv2.resize(np.tile(g, (3, 3)), (3 * size_px, 3 * size_px), interpolation=cv2.INTER_CUBIC)
    n = big[size_px:2 * size_px, size_px:2 * size_px]
    lo, hi = float(n.min()), float(n.max())
    return (n - lo) / max(hi - lo, 1e-6)


def _uv(size_px: int) -> tuple[F32, F32]:
    t = (np.arange(size_px, dtype=np.float32) + 0.5) / size_px
    return np.meshgrid(t, t)  # x along columns, y along rows, both in (0, 1)


def _blend(c0: NDArray[np.float32], c1: NDArray[np.float32], t: F32) -> F32:
    return c0[None, None, :] * (1 - t[..., None]) + c1[None, None, :] * t[..., None]


def _pair(rng: np.random.Generator, base: NDArray[np.float32] | None) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """A colour and a second one for a pattern: a contrasting value, sometimes a second hue."""
    c0 = base if base is not None else random_rgb(rng)
    if rng.random() < 0.5:
        c1 = random_rgb(rng)
    else:
        h, s, v = colorsys.rgb_to_hsv(*[float(x) for x in c0])
        v2 = v * rng.uniform(0.35, 0.7) if v > 0.5 else min(1.0, v + rng.uniform(0.3, 0.6))
        c1 = np.array(colorsys.hsv_to_rgb(h, s * rng.uniform(0.5, 1.0), v2), dtype=np.float32)
    return c0, c1


def make_texture(kind: str, size_px: int, rng: np.random.Generator, *, base: NDArray[np.float32] | None = None) -> U8:
    """One tileable texture.

    Args:
        kind: one of :data:`TEXTURE_KINDS`.
        size_px: side S of the square image.
        rng: the only source of randomness.
        base: (3,) RGB in [0, 1] for the main colour (None: drawn).

    Returns:
        (S, S, 3) uint8 RGB.
    """
    check_one_of("texture kind", kind, TEXTURE_KINDS)
    check_int("size_px", size_px, min_value=8)
    S = int(size_px)
    c0, c1 = _pair(rng, base)
    x, y = _uv(S)
    if kind == "plain":
        img = np.broadcast_to(c0, (S, S, 3)).astype(np.float32)
    elif kind == "wood":
        # long fibres along x: a sine across y whose phase wanders with periodic noise, and darker late wood
        n_rings = int(rng.integers(6, 18))
        warp = periodic_noise(S, int(rng.integers(2, 5)), rng) * rng.uniform(0.5, 2.0)
        fine = periodic_noise(S, int(rng.integers(24, 48)), rng)
        t = 0.5 + 0.5 * np.sin(2 * np.pi * (n_rings * y + warp))
        t = t ** rng.uniform(1.5, 4.0) * 0.8 + 0.2 * fine
        dark = c0 * rng.uniform(0.45, 0.75)
        img = _blend(c0, dark, t)
    elif kind == "checker":
        k = 2 * int(rng.integers(1, 5))  # an even number of squares per tile, so that tiles continue the pattern
        img = _blend(c0, c1, ((np.floor(k * x) + np.floor(k * y)) % 2).astype(np.float32))
    elif kind == "stripes":
        k = int(rng.integers(3, 16))
        duty = rng.uniform(0.25, 0.75)
        along = x if rng.random() < 0.5 else y
        img = _blend(c0, c1, ((k * along) % 1.0 < duty).astype(np.float32))
    elif kind == "dots":
        k = int(rng.integers(3, 10))
        r = rng.uniform(0.15, 0.4)
        fx, fy = (k * x) % 1.0 - 0.5, (k * y) % 1.0 - 0.5
        img = _blend(c0, c1, (np.hypot(fx, fy) < r).astype(np.float32))
    elif kind == "grid":
        k = int(rng.integers(2, 10))
        w = rng.uniform(0.04, 0.15)
        line = ((k * x) % 1.0 < w) | ((k * y) % 1.0 < w)
        img = _blend(c0, c1, line.astype(np.float32))
    elif kind == "brushed":
        # anisotropic streaks: noise stretched along x (brushed metal, a laminate)
        g = rng.uniform(0, 1, (int(rng.integers(64, 160)), 4)).astype(np.float32)
        big = cv2.resize(np.tile(g, (3, 3)), (3 * S, 3 * S), interpolation=cv2.INTER_LINEAR)[S:2 * S, S:2 * S]
        img = _blend(c0, c0 * rng.uniform(0.7, 0.9), big)
    else:  # speckle: fine granules of the second colour on the first
        n = periodic_noise(S, int(rng.integers(S // 8, S // 3)), rng)
        img = _blend(c0, c1, (n > rng.uniform(0.65, 0.85)).astype(np.float32))
    return np.clip(np.rint(img * 255.0), 0, 255).astype(np.uint8)
