"""D0 as a surface: where the ray of a current pixel first meets the metric depth of F0.

New features of the ``anchored`` odometer get their 3D world position here. Each new pixel's
ray is cast, with the current pose, against D0 seen as a height field over F0's image. The ray
segment (a depth bracket, clipped to F0's frustum) is sampled with perspective-correct steps of
``raymarch_step_px`` *F0 pixels* along its epipolar line; the first front-to-back crossing of the
D0 surface (bilinear D0) is refined by regula falsi. D0 is unusable on depth edges (where its
inverse depth is not locally affine: a silhouette, not a plane seen at a grazing angle) and
where it has no value. Ambiguity rejects the feature: a crossing not bracketed by two usable
samples, a ray that starts behind the surface, a ray that reaches the nearest raw surface of a
depth-edge band it passes over (it may have gone behind something there), or a stretch longer
than ``raymarch_max_gap_px`` without any depth before the crossing.

Why this and not the alternatives:

* A z-buffer of D0's points rendered into the current view leaves holes as soon as the
  camera is much closer than at F0 (at the end of an approach from 45 cm to 3 cm a F0 pixel
  covers about 15x15 current pixels), and the splat size/filling then decides the depth. The
  ray cast is exact at any magnification (it interpolates the D0 surface, not its samples),
  needs no full-image rendering (only the new pixels are processed) and handles occlusions:
  surfaces hidden in F0 have no D0 and are rejected instead of being given a wrong depth.
* Triangulating from two views is ill-conditioned exactly where it matters: in an approach
  the camera moves along its optical axis toward the target, so the target sits at the focus
  of expansion where the parallax is zero. It would also make the new points' scale depend on
  the estimated baseline instead of D0.

Known limits: surfaces not seen in F0 cannot be used, and an occluder of the current view that
F0 did not see gets the depth of the surface behind it (such points, 1-3 % of the new ones in
the MuJoCo approaches, are rejected by RANSAC in the next frames).

Frames: world = camera frame of F0; poses are ``T_world_cam``; pixels ``(u, v) = (column, row)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.geometry.camera import Intrinsics
from byogg.odometry.anchored.config import AnchoredConfig
from byogg.types import DepthMap

__all__ = ["D0Surface", "usable_depth"]

F64 = NDArray[np.float64]


def usable_depth(d: NDArray[np.float32], cfg: AnchoredConfig) -> NDArray[np.bool_]:
    """(H, W) pixels of depth ``d`` (H, W) in range and away from depth edges (the support of anchored points).

    A depth edge is where the inverse depth is not locally affine: its second difference
    across a pixel (horizontally or vertically) exceeds ``depth_edge_rel`` times the pixel's
    inverse depth. A plane seen at a grazing angle (a table far away) has a steep but affine
    inverse depth and stays usable; a silhouette or a missing value does not. Pixels within
    ``depth_edge_window_px // 2`` of an edge or of a missing value are unusable too.
    """
    valid = (d >= cfg.min_depth_m) & (d <= cfg.max_depth_m)
    inv = np.where(valid, 1.0 / np.where(valid, d, 1.0), 0.0).astype(np.float32)
    edge = ~valid
    thr = cfg.depth_edge_rel * inv
    d2u = np.abs(inv[:, :-2] + inv[:, 2:] - 2.0 * inv[:, 1:-1])
    d2v = np.abs(inv[:-2, :] + inv[2:, :] - 2.0 * inv[1:-1, :])
    edge[:, 1:-1] |= d2u > thr[:, 1:-1]
    edge[1:-1, :] |= d2v > thr[1:-1, :]
    k = np.ones((cfg.depth_edge_window_px, cfg.depth_edge_window_px), np.uint8)
    near_edge = cv2.dilate(edge.astype(np.uint8), k, borderType=cv2.BORDER_CONSTANT, borderValue=0) > 0
    return valid & ~near_edge


def _interval_ge0(alpha: F64, beta: F64, lo: F64, hi: F64) -> tuple[F64, F64]:
    """Intersect ``[lo, hi]`` with ``{z : alpha + beta z >= 0}`` elementwise."""
    with np.errstate(divide="ignore", invalid="ignore"):
        root = -alpha / beta
    lo = np.where(beta > 0, np.maximum(lo, root), lo)
    hi = np.where(beta < 0, np.minimum(hi, root), hi)
    never = (beta == 0) & (alpha < 0)
    hi = np.where(never, -np.inf, hi)
    return lo, hi


@dataclass(frozen=True, eq=False)
class D0Surface:
    """The metric depth D0 of F0 as a surface to cast rays against.

    Attributes:
        depth_m: (H, W) float32 D0, metres, 0 where it has no value.
        usable: (H, W) bool, :func:`usable_depth` of ``depth_m``.
        cell_ok: (H-1, W-1) bool, the bilinear cell whose four corners are usable.
        cell_near_m: (H-1, W-1) float32, the nearest raw depth of each cell (edges included), NaN
            where a corner has no depth in range: what a ray crossing a depth-edge band must stay
            in front of.
        intrinsics: F0's camera.
        config: the odometer's parameters.
    """

    depth_m: NDArray[np.float32]
    usable: NDArray[np.bool_]
    cell_ok: NDArray[np.bool_]
    cell_near_m: NDArray[np.float32]
    intrinsics: Intrinsics
    config: AnchoredConfig

    @classmethod
    def from_depth(cls, depth0: DepthMap, cfg: AnchoredConfig) -> D0Surface:
        """Build from F0's metric depth (its values outside ``valid_mask`` count as no depth)."""
        d = np.where(depth0.valid_mask, depth0.depth_m, 0.0).astype(np.float32)
        usable = usable_depth(d, cfg)
        cell = usable[:-1, :-1] & usable[1:, :-1] & usable[:-1, 1:] & usable[1:, 1:]
        valid = (d >= cfg.min_depth_m) & (d <= cfg.max_depth_m)
        near = np.minimum(np.minimum(d[:-1, :-1], d[1:, :-1]), np.minimum(d[:-1, 1:], d[1:, 1:]))
        known = valid[:-1, :-1] & valid[1:, :-1] & valid[:-1, 1:] & valid[1:, 1:]
        near_m = np.where(known, near, np.nan).astype(np.float32)
        return cls(d, usable, cell, near_m, depth0.intrinsics, cfg)

    def sample(self, u: F64, v: F64) -> F64:
        """Bilinear D0 at F0 pixels; NaN where a corner of the cell is unusable or out of the image."""
        return self.sample_near(u, v)[0]

    def sample_near(self, u: F64, v: F64) -> tuple[F64, F64]:
        """(bilinear D0, nearest raw depth of the cell) at F0 pixels ``u``, ``v`` (any equal shapes).

        The first is NaN where a corner of the cell is unusable (depth edge, no depth) or out of the
        image, the second only where a corner has no depth or out of the image.
        """
        d = self.depth_m
        h, w = d.shape
        x0 = np.floor(u)
        y0 = np.floor(v)
        inside = (x0 >= 0) & (y0 >= 0) & (x0 < w - 1) & (y0 < h - 1)
        xi = np.where(inside, x0, 0).astype(np.int64)
        yi = np.where(inside, y0, 0).astype(np.int64)
        ok = inside & self.cell_ok[yi, xi]
        fx = u - x0
        fy = v - y0
        flat = d.ravel()
        i00 = yi * w + xi
        d00 = flat[i00]
        d01 = flat[i00 + 1]
        d10 = flat[i00 + w]
        d11 = flat[i00 + w + 1]
        val = (d00 * (1 - fx) + d01 * fx) * (1 - fy) + (d10 * (1 - fx) + d11 * fx) * fy
        near = np.where(inside, self.cell_near_m[yi, xi], np.nan)
        return np.where(ok, val, np.nan), near

    def raycast(self, uv: F64, T_world_cam: F64, z_lo: F64, z_hi: F64, step_px: float | None = None) -> F64:
        """World points (M, 3) where the rays of current pixels ``uv`` (M, 2) first meet D0; NaN rows if none.

        Args:
            uv: (M, 2) pixels of the current frame.
            T_world_cam: (4, 4) pose of the current frame.
            z_lo: (M,) nearest current-camera depth searched, metres (at least ``min_depth_m``).
            z_hi: (M,) farthest, metres (at most ``max_depth_m``).
            step_px: sample spacing in F0 pixels (default ``raymarch_step_px``).
        """
        cfg = self.config
        K = self.intrinsics
        R, t = T_world_cam[:3, :3], T_world_cam[:3, 3]
        m = len(uv)
        out = np.full((m, 3), np.nan)
        z_lo = np.maximum(np.asarray(z_lo, dtype=np.float64), cfg.min_depth_m)
        z_hi = np.minimum(np.asarray(z_hi, dtype=np.float64), cfg.max_depth_m)
        rc = np.stack([(uv[:, 0] - K.cx) / K.fx, (uv[:, 1] - K.cy) / K.fy, np.ones(m)], axis=1)
        b = rc @ R.T  # direction in F0 per unit current depth; X0(z) = t + z b
        z_lo, z_hi = self._clip_to_frustum(t, b, z_lo, z_hi)
        valid = z_hi > z_lo
        if not valid.any():
            return out
        idx = np.flatnonzero(valid)
        z_lo, z_hi, b = z_lo[idx], z_hi[idx], b[idx]
        X_lo = t + z_lo[:, None] * b
        X_hi = t + z_hi[:, None] * b
        found = self._first_crossing(X_lo, X_hi, cfg.raymarch_step_px if step_px is None else step_px)
        if found is None:
            return out
        rows, la, lb, fa, fb = found
        X, ok = self._regula_falsi(X_lo[rows], (X_hi - X_lo)[rows], la, lb, fa, fb)
        out[idx[rows[ok]]] = X[ok]
        return out

    def _clip_to_frustum(self, a: F64, b: F64, z_lo: F64, z_hi: F64) -> tuple[F64, F64]:
        """Clip the rays ``a + z b`` (F0 frame) to ``[z_lo, z_hi]`` inside F0's frustum.

        Inside: X0z >= min_depth and 0 <= u0 <= W-1, 0 <= v0 <= H-1 (strictly inside for bilinear).
        """
        K = self.intrinsics
        m = len(b)
        z_lo, z_hi = _interval_ge0(np.full(m, a[2] - self.config.min_depth_m), b[:, 2], z_lo, z_hi)
        umax, vmax = K.width_px - 1.001, K.height_px - 1.001
        # u0 >= 0 <=> fx X + cx Z >= 0; u0 <= umax <=> (umax - cx) Z - fx X >= 0; the same for v.
        for ax, f, c, mx in ((0, K.fx, K.cx, umax), (1, K.fy, K.cy, vmax)):
            z_lo, z_hi = _interval_ge0(
                np.full(m, f * a[ax] + c * a[2]), f * b[:, ax] + c * b[:, 2], z_lo, z_hi
            )
            z_lo, z_hi = _interval_ge0(
                np.full(m, (mx - c) * a[2] - f * a[ax]), (mx - c) * b[:, 2] - f * b[:, ax], z_lo, z_hi
            )
        return z_lo, z_hi

    def _first_crossing(
        self, X_lo: F64, X_hi: F64, step_px: float
    ) -> tuple[NDArray[np.int64], F64, F64, F64, F64] | None:
        """March the segments ``X_lo -> X_hi`` (F0 frame, (M, 3)) and bracket their first crossing of D0.

        Returns:
            (rows with a crossing, and per row the ray parameters ``la < lb`` in ``[0, 1]`` and the
            signed distances ``fa < 0 <= fb`` to D0 at them), or None when no ray crosses.
        """
        cfg = self.config
        K = self.intrinsics
        q_lo = np.stack([K.fx * X_lo[:, 0] / X_lo[:, 2] + K.cx, K.fy * X_lo[:, 1] / X_lo[:, 2] + K.cy], 1)
        q_hi = np.stack([K.fx * X_hi[:, 0] / X_hi[:, 2] + K.cx, K.fy * X_hi[:, 1] / X_hi[:, 2] + K.cy], 1)
        length = float(np.max(np.linalg.norm(q_hi - q_lo, axis=1)))
        n_s = int(np.clip(math.ceil(length / step_px) + 1, 2, cfg.raymarch_max_samples))
        s = np.linspace(0.0, 1.0, n_s)[None, :]
        w_lo, w_hi = X_lo[:, 2:3], X_hi[:, 2:3]
        lam = s * w_lo / ((1.0 - s) * w_hi + s * w_lo)  # perspective-correct: uniform steps in F0 pixels
        dX = X_hi - X_lo

        X = X_lo[:, None, :] + lam[..., None] * dX[:, None, :]
        zx = X[..., 2]
        dd, near = self.sample_near(
            (K.fx * X[..., 0] / zx + K.cx).ravel(), (K.fy * X[..., 1] / zx + K.cy).ravel()
        )
        f = zx - dd.reshape(zx.shape)  # F0 depth of the ray point minus D0 (NaN where D0 is unusable)
        f_near = zx - near.reshape(zx.shape)  # ... minus the cell's nearest raw depth (NaN: no depth)
        finite = np.isfinite(f)
        # The crossing: the first valid sample at or behind the surface, right after a valid sample in front
        # of it. Valid samples before it are in front of the surface by construction. Samples on a depth
        # edge band of F0 (no usable bilinear D0, but raw depth) must be in front of the cell's nearest
        # raw surface, or the ray may have passed behind something there. Runs of samples with no depth at
        # all before the crossing are allowed up to raymarch_max_gap_px F0 pixels.
        behind = finite & (f >= 0)
        first = np.argmax(behind, axis=1)
        rows = np.arange(len(X_lo))
        has = behind.any(axis=1) & (first > 0)
        has &= finite[rows, np.maximum(first - 1, 0)]
        pos = np.arange(n_s)[None, :]
        before = pos < first[:, None]
        blocked = ~finite & ~(f_near < 0)  # on a band at/behind its nearest surface, or no depth known
        unknown = ~finite & ~np.isfinite(f_near)
        has &= ~np.any(before & blocked & ~unknown, axis=1)
        last_known = np.maximum.accumulate(np.where(unknown, -1, pos), axis=1)
        gap = np.where(before, pos - last_known, 0).max(axis=1)  # longest run of samples with no depth
        spacing_px = np.linalg.norm(q_hi - q_lo, axis=1) / (n_s - 1)
        has &= gap * spacing_px <= cfg.raymarch_max_gap_px
        if not has.any():
            return None
        rows = rows[has]
        j = first[has]
        return rows, lam[rows, j - 1], lam[rows, j], f[rows, j - 1], f[rows, j]

    def _regula_falsi(
        self, X_lo: F64, dX: F64, la: F64, lb: F64, fa: F64, fb: F64
    ) -> tuple[F64, NDArray[np.bool_]]:
        """Refine the crossings ``X_lo + lam dX`` inside the brackets ``[la, lb]``: (points (M, 3), usable (M,))."""
        K = self.intrinsics
        ok = np.ones(len(la), bool)
        for _ in range(4):
            denom = fb - fa
            lm = np.where(
                np.abs(denom) > 1e-15, la - fa * (lb - la) / np.where(denom == 0, 1.0, denom), 0.5 * (la + lb)
            )
            X = X_lo + lm[:, None] * dX
            u0 = K.fx * X[:, 0] / X[:, 2] + K.cx
            v0 = K.fy * X[:, 1] / X[:, 2] + K.cy
            fm = X[:, 2] - self.sample(u0, v0)
            ok &= np.isfinite(fm)
            fm = np.where(np.isfinite(fm), fm, 0.0)
            left = fm < 0
            la = np.where(left, lm, la)
            fa = np.where(left, fm, fa)
            lb = np.where(left, lb, lm)
            fb = np.where(left, fb, fm)
        lam_star = np.where(
            np.abs(fb - fa) > 1e-15, la - fa * (lb - la) / np.where(fb == fa, 1.0, fb - fa), la
        )
        return X_lo + lam_star[:, None] * dX, ok

    def on_smooth_surface(self, uv: F64, X_world: F64, T_world_cam: F64) -> NDArray[np.bool_]:
        """(M,) whether the KLT window around each new pixel ``uv`` (M, 2) sees one smooth D0 surface.

        ``X_world`` (M, 3) are the pixels' anchored points, ``T_world_cam`` the current pose. The rays
        ``surface_check_px`` left, right, above and below each pixel are cast against D0 from
        ``search_depth_factor`` times nearer than the centre's depth (an occluder in front of the
        centre is found) to ``surface_depth_span`` farther; on a smooth surface the inverse depth is
        close to affine in the pixel coordinates (exactly so on a plane), so its second differences
        across the pixel are small. A corner on a silhouette of the current view (the window
        straddles a foreground edge and the background behind it, often a surface point that is not
        a depth edge in F0) fails: one neighbour has no crossing near the centre's depth or its
        inverse depth jumps.
        """
        cfg = self.config
        T = T_world_cam
        z = (X_world - T[:3, 3]) @ T[:3, 2]
        r = float(cfg.surface_check_px)
        offsets = np.array([[r, 0.0], [-r, 0.0], [0.0, r], [0.0, -r]])
        nb = (uv[None, :, :] + offsets[:, None, :]).reshape(-1, 2)
        zz = np.tile(z, 4)
        span = 1.0 + cfg.surface_depth_span
        Xn = self.raycast(nb, T, zz / cfg.search_depth_factor, zz * span, step_px=2.0 * cfg.raymarch_step_px)
        zn = ((Xn - T[:3, 3]) @ T[:3, 2]).reshape(4, -1)  # NaN where no crossing
        with np.errstate(invalid="ignore"):
            d2u = np.abs(z / zn[0] + z / zn[1] - 2.0)
            d2v = np.abs(z / zn[2] + z / zn[3] - 2.0)
            return (d2u <= cfg.depth_edge_rel) & (d2v <= cfg.depth_edge_rel)
