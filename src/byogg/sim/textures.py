"""Procedural textures (numpy + OpenCV): noise, wood grain, marble, patterns, labels.

Every texture is an (S, S, 3) uint8 RGB image that tiles seamlessly (the value noise is
built on a periodic lattice), so materials may repeat it (``texrepeat``) without seams.
All randomness comes from the ``rng`` argument. The point of these textures is *detail*:
the visual odometry downstream tracks KLT corners, and uniform colours give it nothing to
track. Every generator mixes a pattern with multi-octave noise.
"""

from __future__ import annotations

import colorsys

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "value_noise",
    "fbm",
    "random_colour",
    "wood",
    "marble",
    "plaster",
    "tiles",
    "fabric",
    "label",
    "speckle",
    "stitched_ball",
    "plain",
    "repetitive",
    "REPETITIVE_MOTIFS",
    "random_texture",
    "TEXTURE_KINDS",
]

F32 = NDArray[np.float32]
U8 = NDArray[np.uint8]


def _periodic_upsample(img: F32, factor: int, interpolation: int) -> F32:
    """Upsample a periodic image by an integer factor so that the result is periodic too."""
    if factor == 1:
        return img
    pad = 2
    n = img.shape[0]
    padded = np.pad(img, pad, mode="wrap")
    big = cv2.resize(padded, ((n + 2 * pad) * factor, (n + 2 * pad) * factor), interpolation=interpolation)
    return big[pad * factor : (pad + n) * factor, pad * factor : (pad + n) * factor]


def value_noise(size_px: int, cells: int, rng: np.random.Generator) -> F32:
    """Tileable value noise in [0, 1]: a ``cells`` x ``cells`` periodic lattice, bicubic-upsampled.

    Args:
        size_px: output side S in pixels.
        cells: lattice cells per side (>= 1); larger means finer noise. Tileable when S is a multiple of it.
        rng: random generator.

    Returns:
        (S, S) float32 in [0, 1].
    """
    cells = int(max(1, min(cells, size_px)))
    grid = rng.random((cells, cells), dtype=np.float32)
    # bicubic at 8 px per cell at most (cheap for coarse octaves), then a periodic linear stretch to S
    k = max(1, min(8, size_px // cells))
    out = _periodic_upsample(grid, k, cv2.INTER_CUBIC)
    res = cells * k
    if res != size_px:
        if size_px % res == 0:
            out = _periodic_upsample(out, size_px // res, cv2.INTER_LINEAR)
        else:
            out = cv2.resize(out, (size_px, size_px), interpolation=cv2.INTER_LINEAR)
    return np.clip(out, 0.0, 1.0)


def fbm(size_px: int, rng: np.random.Generator, *, base_cells: int = 4, octaves: int = 5, gain: float = 0.5) -> F32:
    """Fractal (multi-octave) tileable value noise normalised to [0, 1], (S, S) float32."""
    acc = np.zeros((size_px, size_px), np.float32)
    amp, total = 1.0, 0.0
    for o in range(octaves):
        acc += amp * value_noise(size_px, base_cells * 2**o, rng)
        total += amp
        amp *= gain
    acc /= total
    lo, hi = float(acc.min()), float(acc.max())
    return (acc - lo) / max(hi - lo, 1e-6)


def random_colour(rng: np.random.Generator, *, hue: float | None = None, sat: tuple[float, float] = (0.35, 0.95),
                  val: tuple[float, float] = (0.35, 0.95)) -> NDArray[np.float32]:
    """A random RGB colour (3,) in [0, 1]; ``hue`` in [0, 1) fixes the hue (jittered slightly)."""
    h = rng.random() if hue is None else (hue + rng.normal(0, 0.02)) % 1.0
    s = rng.uniform(*sat)
    v = rng.uniform(*val)
    return np.array(colorsys.hsv_to_rgb(h, s, v), np.float32)


def _mix(c0: NDArray[np.float32], c1: NDArray[np.float32], t: F32) -> F32:
    return c0[None, None, :] * (1.0 - t[..., None]) + c1[None, None, :] * t[..., None]


def _to_u8(img: F32) -> U8:
    return np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)


def _grid(size_px: int) -> tuple[F32, F32]:
    y, x = np.mgrid[0:size_px, 0:size_px].astype(np.float32) / size_px
    return x, y


def wood(size_px: int, rng: np.random.Generator, *, base: NDArray[np.float32] | None = None) -> U8:
    """Wood grain: stretched rings warped by noise, with fine streaks. Tileable."""
    x, y = _grid(size_px)
    c_light = base if base is not None else random_colour(rng, hue=rng.uniform(0.05, 0.11), sat=(0.35, 0.7), val=(0.55, 0.85))
    c_dark = c_light * rng.uniform(0.45, 0.7)
    warp = fbm(size_px, rng, base_cells=2, octaves=4)
    rings = int(rng.integers(6, 16))
    t = 0.5 + 0.5 * np.sin(2 * np.pi * (rings * y + 1.5 * warp))
    t = t ** rng.uniform(1.5, 4.0)
    # fine streaks along the grain: noise that varies quickly across the grain (y), slowly along it (x)
    streak_col = value_noise(size_px, size_px // 2, rng)[:, :1]
    streak = np.repeat(streak_col, size_px, axis=1) * (0.7 + 0.3 * value_noise(size_px, 4, rng))
    img = _mix(c_light, c_dark, np.clip(0.75 * t + 0.3 * streak, 0, 1))
    img *= (0.85 + 0.3 * fbm(size_px, rng, base_cells=16, octaves=3))[..., None]
    return _to_u8(img)


def marble(size_px: int, rng: np.random.Generator) -> U8:
    """Marble / stone: veins from a sine of turbulent noise. Tileable."""
    x, y = _grid(size_px)
    c0 = random_colour(rng, sat=(0.0, 0.25), val=(0.7, 0.95))
    c1 = random_colour(rng, sat=(0.0, 0.4), val=(0.15, 0.5))
    turb = fbm(size_px, rng, base_cells=3, octaves=6)
    k = int(rng.integers(1, 4))
    t = np.abs(np.sin(2 * np.pi * (k * x + k * y + 2.5 * turb)))
    t = 1.0 - t ** rng.uniform(0.15, 0.4)
    img = _mix(c0, c1, t)
    img *= (0.9 + 0.2 * fbm(size_px, rng, base_cells=32, octaves=2))[..., None]
    return _to_u8(img)


def plaster(size_px: int, rng: np.random.Generator, *, base: NDArray[np.float32] | None = None) -> U8:
    """Painted wall / plaster: a soft colour with blotchy and fine noise. Tileable."""
    c = base if base is not None else random_colour(rng, sat=(0.05, 0.5), val=(0.5, 0.95))
    n = 0.6 * fbm(size_px, rng, base_cells=4, octaves=6) + 0.4 * value_noise(size_px, size_px // 4, rng)
    img = c[None, None, :] * (0.7 + 0.5 * n[..., None])
    return _to_u8(img)


def tiles(size_px: int, rng: np.random.Generator) -> U8:
    """Tiles or a checkerboard with grout lines and per-tile shade. Tileable."""
    n = int(rng.choice([2, 4, 8]))
    x, y = _grid(size_px)
    ix, iy = np.floor(x * n).astype(int), np.floor(y * n).astype(int)
    c0 = random_colour(rng)
    c1 = random_colour(rng) if rng.random() < 0.6 else c0 * rng.uniform(0.5, 0.8)
    checker = ((ix + iy) % 2).astype(np.float32)
    shade = rng.uniform(0.85, 1.15, (n, n)).astype(np.float32)[iy, ix]
    img = _mix(c0, c1, checker) * shade[..., None]
    fx, fy = (x * n) % 1.0, (y * n) % 1.0
    grout_w = rng.uniform(0.02, 0.06)
    grout = (fx < grout_w) | (fy < grout_w)
    img[grout] = random_colour(rng, sat=(0, 0.2), val=(0.3, 0.8))
    img *= (0.85 + 0.3 * fbm(size_px, rng, base_cells=8, octaves=4))[..., None]
    return _to_u8(img)


def fabric(size_px: int, rng: np.random.Generator) -> U8:
    """Woven cloth: two crossing thread sine patterns over noise. Tileable."""
    x, y = _grid(size_px)
    k = int(rng.integers(24, 64))
    c0 = random_colour(rng)
    c1 = c0 * rng.uniform(0.55, 0.85) if rng.random() < 0.7 else random_colour(rng)
    warp = 0.5 + 0.5 * np.sin(2 * np.pi * k * x)
    weft = 0.5 + 0.5 * np.sin(2 * np.pi * k * y)
    sel = ((np.floor(k * x) + np.floor(k * y)) % 2).astype(np.float32)
    t = sel * warp + (1 - sel) * weft
    img = _mix(c0, c1, t)
    img *= (0.8 + 0.4 * fbm(size_px, rng, base_cells=4, octaves=5))[..., None]
    return _to_u8(img)


def speckle(size_px: int, rng: np.random.Generator, *, base: NDArray[np.float32] | None = None) -> U8:
    """Fruit skin / painted metal: base colour with pores, blotches and fine speckle. Tileable."""
    c = base if base is not None else random_colour(rng)
    c2 = c * rng.uniform(0.6, 0.85)
    blotch = fbm(size_px, rng, base_cells=3, octaves=5)
    pores = value_noise(size_px, size_px // 3, rng)
    t = np.clip(0.6 * blotch + 0.5 * (pores > 0.75), 0, 1)
    img = _mix(c, c2, t)
    img *= (0.85 + 0.3 * value_noise(size_px, size_px // 2, rng))[..., None]
    return _to_u8(img)


def label(size_px: int, rng: np.random.Generator, *, base: NDArray[np.float32] | None = None) -> U8:
    """A packaging label: colour bands, graphics, many rows of 'text', fine print grain. Not tileable in v.

    Rendered on bottles, cans and boxes. Detail at every scale (bands, shapes, words, letters, grain)
    keeps corners trackable from half a metre down to the last centimetres of a reach.
    """
    c = base if base is not None else random_colour(rng)
    S = min(size_px, 512)  # draw the artwork at <= 512 px, then upscale it with crisp edges
    img = np.empty((S, S, 3), np.float32)
    img[:] = c
    # horizontal bands
    for _ in range(int(rng.integers(1, 5))):
        y0 = int(rng.integers(0, S))
        img[y0 : y0 + int(rng.integers(S // 24, S // 5))] = random_colour(rng)
    # graphics: ellipses and rectangles
    for _ in range(int(rng.integers(2, 7))):
        col = random_colour(rng).tolist()
        centre = (int(rng.integers(0, S)), int(rng.integers(0, S)))
        if rng.random() < 0.5:
            axes = (int(rng.integers(S // 20, S // 5)), int(rng.integers(S // 24, S // 6)))
            cv2.ellipse(img, centre, axes, float(rng.uniform(0, 180)), 0, 360, col, -1, cv2.LINE_AA)
        else:
            w, h = int(rng.integers(S // 20, S // 4)), int(rng.integers(S // 24, S // 6))
            cv2.rectangle(img, centre, (centre[0] + w, centre[1] + h), col, -1)
    # rows of words made of letters
    ink = random_colour(rng, val=(0.05, 0.4)) if rng.random() < 0.7 else random_colour(rng, sat=(0, 0.1), val=(0.9, 1.0))
    rows = int(rng.integers(8, 20))
    for _ in range(rows):
        y = int(rng.integers(0, S))
        h = int(rng.integers(max(3, S // 90), max(4, S // 28)))
        x = int(rng.integers(0, S // 6))
        while x < S:
            n_letters = int(rng.integers(2, 9))
            lw = max(2, int(h * rng.uniform(0.5, 0.8)))
            for _ in range(n_letters):
                if x + lw > S:
                    break
                if rng.random() < 0.85:
                    top = y + int(rng.integers(0, max(1, h // 3)))
                    img[top : y + h, x : x + lw - 1] = ink
                x += lw
            x += int(rng.integers(lw, 3 * lw))
    if S != size_px:
        img = cv2.resize(img, (size_px, size_px), interpolation=cv2.INTER_NEAREST)
    # print grain and soft shading
    grain = value_noise(size_px, max(1, size_px // 2), rng)
    img *= (0.82 + 0.25 * fbm(size_px, rng, base_cells=8, octaves=4) + 0.16 * (grain - 0.5))[..., None]
    return _to_u8(img)


def stitched_ball(size_px: int, rng: np.random.Generator, *, base: NDArray[np.float32] | None = None,
                  seam: NDArray[np.float32] | None = None) -> U8:
    """A ball cover in spherical (u, v) coordinates: leather/felt grain, scuffs, stamps and two stitched seams."""
    x, y = _grid(size_px)
    c = base if base is not None else random_colour(rng, sat=(0, 0.15), val=(0.8, 0.95))
    s = seam if seam is not None else random_colour(rng)
    grain = 0.55 * fbm(size_px, rng, base_cells=8, octaves=5) + 0.45 * value_noise(size_px, size_px // 3, rng)
    img = c[None, None, :] * (0.6 + 0.55 * grain)[..., None]
    # scuffs: dark blotches
    scuff = fbm(size_px, rng, base_cells=6, octaves=4)
    img *= np.where(scuff > 0.7, 0.65 + 0.5 * (1 - scuff), 1.0)[..., None]
    # printed stamps (logo / text blocks)
    ink = random_colour(rng, val=(0.1, 0.5))
    for _ in range(int(rng.integers(2, 5))):
        x0, y0 = int(rng.integers(0, size_px)), int(rng.integers(size_px // 5, 4 * size_px // 5))
        for j in range(int(rng.integers(3, 8))):
            w, h = int(rng.integers(2, max(3, size_px // 40))), int(rng.integers(2, max(3, size_px // 60)))
            img[y0 : y0 + h, x0 + j * (w + 2) : x0 + j * (w + 2) + w] = ink
    curve = 0.5 + 0.22 * np.sin(2 * np.pi * 2 * x)
    d = np.abs(y - curve)
    width = 0.012
    seam_mask = d < width
    stitches = (np.sin(2 * np.pi * 90 * x) > 0.2) & (np.abs(d - width * 1.8) < width * 0.9)
    img[seam_mask] *= 0.75
    img[stitches] = s
    return _to_u8(img)


def plain(size_px: int, colour: NDArray[np.float32]) -> U8:
    """A textureless surface: (S, S, 3) uint8 of one colour (``colour`` (3,) RGB in [0, 1])."""
    img = np.empty((size_px, size_px, 3), np.float32)
    img[:] = np.asarray(colour, np.float32)
    return _to_u8(img)


#: the motifs of :func:`repetitive`
REPETITIVE_MOTIFS = ("checker", "dots", "grid", "stripes", "crosses")


def repetitive(size_px: int, rng: np.random.Generator, *, cells: int | None = None, motif: str | None = None,
               base: NDArray[np.float32] | None = None) -> U8:
    """A repetitive surface: one motif repeated exactly on a ``cells`` x ``cells`` grid, no noise. Tileable.

    Every cell is identical (a printed tablecloth, a tiled counter, a checked label): each corner has many
    look-alikes a cell away, which is what a feature tracker finds hardest. Drawn without anti-aliasing at
    an integer cell size, so cells are pixel-identical.

    Args:
        size_px: the largest side S; the image is ``cells * (S // cells)`` pixels square (cells are pixel-identical).
        rng: random generator (motif, colours, cells when not given).
        cells: motifs per side (default: 4..16).
        motif: one of :data:`REPETITIVE_MOTIFS` (default: drawn).
        base: the motif's colour (default: drawn); the ground is a lighter or darker shade or a second colour.
    """
    n = int(cells) if cells is not None else int(rng.choice([4, 6, 8, 12, 16]))
    kind = motif if motif is not None else str(rng.choice(REPETITIVE_MOTIFS))
    if kind not in REPETITIVE_MOTIFS:
        raise ValueError(f"repetitive motif: expected one of {REPETITIVE_MOTIFS}, got {kind!r}")
    c0 = base if base is not None else random_colour(rng)
    c1 = random_colour(rng, val=(0.85, 1.0), sat=(0.0, 0.2)) if rng.random() < 0.6 else random_colour(rng)
    cs = max(4, size_px // n)  # the cell side in pixels
    cell = np.empty((cs, cs, 3), np.float32)
    cell[:] = c1
    y, x = np.mgrid[0:cs, 0:cs]
    if kind == "checker":
        cell[: cs // 2, : cs // 2] = c0
        cell[cs // 2 :, cs // 2 :] = c0
    elif kind == "dots":
        cell[(x - cs / 2 + 0.5) ** 2 + (y - cs / 2 + 0.5) ** 2 <= (cs * rng.uniform(0.2, 0.35)) ** 2] = c0
    elif kind == "grid":
        w = max(1, int(cs * rng.uniform(0.08, 0.2)))
        cell[(x < w) | (y < w)] = c0
    elif kind == "stripes":
        cell[: cs // 2] = c0
    else:  # crosses
        w = max(1, int(cs * rng.uniform(0.1, 0.2)))
        arm = (np.abs(x - cs // 2) < w) | (np.abs(y - cs // 2) < w)
        cell[arm & (np.abs(x - cs // 2) < cs // 3) & (np.abs(y - cs // 2) < cs // 3)] = c0
    return _to_u8(np.tile(cell, (n, n, 1)))


def random_texture(kind: str, size_px: int, rng: np.random.Generator, base: NDArray[np.float32] | None = None) -> U8:
    """Texture of a named kind (see :data:`TEXTURE_KINDS`), (S, S, 3) uint8 RGB."""
    if kind == "wood":
        return wood(size_px, rng, base=base)
    if kind == "marble":
        return marble(size_px, rng)
    if kind == "plaster":
        return plaster(size_px, rng, base=base)
    if kind == "tiles":
        return tiles(size_px, rng)
    if kind == "fabric":
        return fabric(size_px, rng)
    if kind == "label":
        return label(size_px, rng, base=base)
    if kind == "speckle":
        return speckle(size_px, rng, base=base)
    if kind == "ball":
        return stitched_ball(size_px, rng, base=base)
    raise ValueError(f"texture kind: expected one of {TEXTURE_KINDS}, got {kind!r}")


TEXTURE_KINDS = ("wood", "marble", "plaster", "tiles", "fabric", "label", "speckle", "ball")
