"""Where the user aims the hand: the selected grasp in the MuJoCo world, and its centre as the user sees it.

Frames: a grasp is in its reference camera's frame (F0, OpenCV: x right, y down, z forward, metres);
``T_mj_F0`` (4, 4) is where that camera really was in the MuJoCo world.
"""

from __future__ import annotations

import numpy as np

from byogg.types import DepthMap, Grasp

__all__ = ["grasp_centre_F0", "grasp_in_mj", "seen_grasp_centre"]


def grasp_centre_F0(g: Grasp) -> np.ndarray:
    """(3,) the point between a grasp's finger contacts, in its own (F0) frame."""
    return g.contact_m + 0.5 * float(g.width_m) * g.T_grasp[:3, 0]


def grasp_in_mj(g: Grasp, T_mj_F0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The selected grasp in the MuJoCo world: the point between its finger contacts (where the hand should
    close: the contact plus half the width along the closing axis) and the hand rotation it asks for, the
    rotation of ``Grasp.T_grasp`` (columns closing axis = baseline, approach x baseline, approach) turned by
    the camera pose at F0. Returns ``(G (3,), R (3, 3))``."""
    R, T_g = T_mj_F0[:3, :3], g.T_grasp
    G = R @ grasp_centre_F0(g) + T_mj_F0[:3, 3]
    # column by column (matrix-vector products: the float operations of the reference studies)
    return G, np.stack([R @ T_g[:3, k] for k in range(3)], 1)


def seen_grasp_centre(
    g: Grasp, depth_true_m: np.ndarray | None, depth0: DepthMap, half_window_px: int = 4
) -> tuple[np.ndarray, float]:
    """Where the user puts the selected grasp's centre when they see the real object (F0 frame).

    The centre (the point between the finger contacts) is moved along its viewing ray in F0 by the median
    difference of the true and the estimated depth over the ``2 * half_window_px + 1`` pixels square around its
    projection (pixels valid in both). The grasp's other properties are the pipeline's.

    Args:
        g: the selected grasp (F0 frame).
        depth_true_m: (H, W) true depth of F0 (metres, 0 = none), or None.
        depth0: the pipeline's D0.

    Returns:
        ``(centre_F0 (3,), shift_m)``: the moved centre and the depth shift along z (0 where no pixel is valid).
    """
    c = grasp_centre_F0(g)
    if depth_true_m is None:
        return c, 0.0
    K = depth0.intrinsics
    uv, _ = K.project(c[None])
    if not np.isfinite(uv).all():  # behind the camera
        return c, 0.0
    u, v = (int(round(x)) for x in uv[0])
    if not (0 <= u < K.width_px and 0 <= v < K.height_px):
        return c, 0.0
    r = half_window_px
    win = np.s_[max(0, v - r) : v + r + 1, max(0, u - r) : u + r + 1]
    t, e, ok = np.asarray(depth_true_m)[win], depth0.depth_m[win], depth0.valid_mask[win]
    ok = ok & (t > 0) & np.isfinite(t)
    if not ok.any():
        return c, 0.0
    shift = float(np.median(t[ok].astype(np.float64) - e[ok].astype(np.float64)))
    if shift == 0.0:
        return c, 0.0
    return c * (1.0 + shift / c[2]), shift
