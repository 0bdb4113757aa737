"""Procedural texture tiles of the analytic ray-caster, mip-mapped and sampled at the pixel footprint.

A :class:`Texture` is a periodic tile of a scalar ``t`` in [0, 1] (generated from an explicit
``rng``) painted between two colours. It is stored with a mip-map pyramid and sampled
trilinearly at the pixel footprint, so it neither aliases when far nor loses all structure when
the camera is a few centimetres away. Three kinds: ``"blobs"`` (thresholded noise: sharp
curved contours, corners at every scale plus fine detail), ``"noise"`` (multi-octave value
noise, 1/f spectrum) and ``"checker"``. Units: metres on the surface, texels in the tile.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from byogg.validate import check_one_of, check_positive, fail

__all__ = ["Texture", "TextureKind", "TEXTURE_KINDS"]

F64 = NDArray[np.float64]
TextureKind = Literal["blobs", "noise", "checker"]
TEXTURE_KINDS: tuple[TextureKind, ...] = ("blobs", "noise", "checker")


def _spectral_noise(
    rng: np.random.Generator, size: int, min_wl_px: float, max_wl_px: float
) -> NDArray[np.float32]:
    """Periodic (size, size) noise with a 1/f amplitude spectrum between two wavelengths; zero mean, unit std."""
    white = rng.standard_normal((size, size))
    fy = np.fft.fftfreq(size)[:, None]
    fx = np.fft.rfftfreq(size)[None, :]
    f = np.hypot(fx, fy)
    f[0, 0] = 1.0
    amp = (1.0 / f) * np.exp(-((f * min_wl_px / 2.0) ** 2)) * (1.0 - np.exp(-((f * max_wl_px) ** 2)))
    amp[0, 0] = 0.0
    out = np.fft.irfft2(np.fft.rfft2(white) * amp, s=(size, size))
    out -= out.mean()
    out /= max(float(out.std()), 1e-12)
    return out.astype(np.float32)


def _mip_pyramid(tile: NDArray[np.float32], min_size: int = 1) -> tuple[NDArray[np.float32], ...]:
    levels = [tile]
    while levels[-1].shape[0] > min_size:
        t = levels[-1]
        levels.append(0.25 * (t[0::2, 0::2] + t[1::2, 0::2] + t[0::2, 1::2] + t[1::2, 1::2]))
    return tuple(np.ascontiguousarray(lv, dtype=np.float32) for lv in levels)


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Texture:
    """A periodic procedural texture tile with two colours.

    The tile holds a scalar ``t`` in [0, 1]; the colour is ``(1 - t) * color_a + t * color_b``.
    Use :meth:`Texture.random` to make one.

    Attributes:
        kind: ``"blobs"``, ``"noise"`` or ``"checker"``.
        color_a_u8: (3,) RGB of ``t = 0``.
        color_b_u8: (3,) RGB of ``t = 1``.
        texel_m: size of one level-0 texel on the surface, metres.
        mips: mip-map pyramid of the tile, level 0 first, each (S/2^l, S/2^l) float32.
        offset_texel: (2,) random offset of the tile origin, texels (decorrelates surfaces).
    """

    kind: TextureKind
    color_a_u8: tuple[int, int, int]
    color_b_u8: tuple[int, int, int]
    texel_m: float
    mips: tuple[NDArray[np.float32], ...]
    offset_texel: tuple[float, float] = (0.0, 0.0)

    @property
    def period_m(self) -> float:
        """Size of the tile on the surface (the texture repeats with this period), metres."""
        return self.mips[0].shape[0] * self.texel_m

    @classmethod
    def random(
        cls,
        rng: np.random.Generator,
        *,
        kind: TextureKind | None = None,
        feature_m: float = 0.008,
        texel_m: float = 0.2e-3,
        size_px: int = 512,
    ) -> Texture:
        """A random texture tile.

        Args:
            rng: random generator (the only source of randomness).
            kind: texture kind; random among the three when None.
            feature_m: characteristic size of the pattern (blob size, checker square), metres.
            texel_m: level-0 texel size on the surface, metres (sets the finest detail).
            size_px: tile side in texels, a power of two.

        Returns:
            The texture.

        Raises:
            ConfigError: on a non power-of-two ``size_px``, non-positive sizes or an unknown kind.
        """
        if size_px < 16 or size_px & (size_px - 1):
            fail("Texture.size_px", "a power of two >= 16", size_px)
        check_positive("Texture.feature_m", feature_m)
        check_positive("Texture.texel_m", texel_m)
        if kind is None:
            kind = TEXTURE_KINDS[int(rng.integers(3))]
        check_one_of("Texture.kind", kind, TEXTURE_KINDS)
        feat_px = float(np.clip(feature_m / texel_m, 4.0, size_px / 2))
        detail = _spectral_noise(rng, size_px, 2.0, feat_px)
        if kind == "blobs":
            low = _spectral_noise(rng, size_px, feat_px * 0.7, feat_px * 1.5)
            blob = 1.0 / (1.0 + np.exp(-6.0 * low))
            t = 0.12 + 0.72 * blob + 0.1 * detail
        elif kind == "noise":
            wide = _spectral_noise(rng, size_px, 2.0, feat_px * 2.0)
            t = 0.5 + 0.2 * wide + 0.06 * detail
        else:  # "checker"
            n = max(2, int(round(size_px / feat_px)))
            n += n % 2  # an even number of squares keeps the tile periodic
            idx = (np.arange(size_px) * n) // size_px
            chk = ((idx[:, None] + idx[None, :]) % 2).astype(np.float32)
            t = 0.15 + 0.65 * chk + 0.08 * detail
        t = np.clip(t, 0.0, 1.0).astype(np.float32)
        # Two colours with a clear luminance difference (trackers work on grey levels).
        while True:
            a = rng.integers(10, 130, size=3)
            b = rng.integers(120, 250, size=3)
            if float(np.dot(b - a, [0.299, 0.587, 0.114])) > 70.0:
                break
        off = tuple(float(x) for x in rng.uniform(0, size_px, size=2))
        return cls(
            kind=kind,
            color_a_u8=tuple(int(x) for x in a),  # type: ignore[arg-type]
            color_b_u8=tuple(int(x) for x in b),  # type: ignore[arg-type]
            texel_m=float(texel_m),
            mips=_mip_pyramid(t),
            offset_texel=off,  # type: ignore[arg-type]
        )

    def sample(
        self, u_m: NDArray[np.float64], v_m: NDArray[np.float64], footprint_m: NDArray[np.float64]
    ) -> NDArray[np.float32]:
        """Trilinear (mip-mapped) lookup of ``t`` at surface coordinates.

        Args:
            u_m: (N,) surface coordinate, metres.
            v_m: (N,) surface coordinate, metres.
            footprint_m: (N,) size of one pixel on the surface, metres (selects the mip level).

        Returns:
            (N,) float32 values in [0, 1].
        """
        n_lv = len(self.mips)
        level = np.log2(np.maximum(footprint_m / self.texel_m, 1.0))
        level = np.minimum(level, n_lv - 1.0)
        lo = np.floor(level).astype(np.int64)
        frac = (level - lo).astype(np.float32)
        x0 = u_m / self.texel_m + self.offset_texel[0]
        y0 = v_m / self.texel_m + self.offset_texel[1]
        out = np.empty(u_m.shape[0], dtype=np.float32)
        for lv in range(int(lo.min()), int(lo.max()) + 1):
            sel = np.flatnonzero(lo == lv)
            if sel.size == 0:
                continue
            a = _bilinear_wrap(self.mips[lv], x0[sel], y0[sel], lv)
            if lv + 1 < n_lv:
                b = _bilinear_wrap(self.mips[lv + 1], x0[sel], y0[sel], lv + 1)
                f = frac[sel]
                out[sel] = a + f * (b - a)
            else:
                out[sel] = a
        return out


def _bilinear_wrap(img: NDArray[np.float32], x0: F64, y0: F64, level: int) -> NDArray[np.float32]:
    """Bilinear lookup with wrap-around in mip level ``level`` of level-0 texel coordinates."""
    s = img.shape[0]
    scale = 0.5**level
    x = (x0 + 0.5) * scale - 0.5
    y = (y0 + 0.5) * scale - 0.5
    xf = np.floor(x)
    yf = np.floor(y)
    fx = (x - xf).astype(np.float32)
    fy = (y - yf).astype(np.float32)
    ix = xf.astype(np.int64) & (s - 1)
    iy = yf.astype(np.int64) & (s - 1)
    ix1 = (ix + 1) & (s - 1)
    iy1 = (iy + 1) & (s - 1)
    flat = img.ravel()
    r0 = iy * s
    r1 = iy1 * s
    v00 = flat[r0 + ix]
    v01 = flat[r0 + ix1]
    v10 = flat[r1 + ix]
    v11 = flat[r1 + ix1]
    top = v00 + fx * (v01 - v00)
    bot = v10 + fx * (v11 - v10)
    return top + fy * (bot - top)

