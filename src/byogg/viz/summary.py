"""``summary.png``: one picture a person reads at a glance.

Panels: F0 with the grasp candidates drawn (the selected one highlighted), the depth D0 used,
a top view (camera x-z plane, F0 frame) with the scene points, the camera trajectory and the
selected grasp, and a text box with the status and the hand command.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import inverse, transform_points
from byogg.types import GraspSet

__all__ = ["gripper_polylines", "write_summary_png"]

# Panda finger geometry in the gripper frame (Contact-GraspNet control points), metres.
_FINGER_BASE_Z_M = 0.0584
_FINGER_TIP_Z_M = 0.10527


def gripper_polylines(grasps: GraspSet) -> NDArray[np.float64]:
    """(N, 7, 3) gripper outline per grasp in the grasps' frame: origin, mid-base, base1, tip1, base1, base2, tip2."""
    n = len(grasps)
    if n == 0:
        return np.zeros((0, 7, 3))
    T = grasps.poses()
    hw = 0.5 * grasps.widths_m
    pts = np.zeros((n, 7, 3))
    pts[:, 1, 2] = _FINGER_BASE_Z_M
    pts[:, 2] = np.stack([hw, np.zeros(n), np.full(n, _FINGER_BASE_Z_M)], 1)
    pts[:, 3] = np.stack([hw, np.zeros(n), np.full(n, _FINGER_TIP_Z_M)], 1)
    pts[:, 4] = pts[:, 2]
    pts[:, 5] = np.stack([-hw, np.zeros(n), np.full(n, _FINGER_BASE_Z_M)], 1)
    pts[:, 6] = np.stack([-hw, np.zeros(n), np.full(n, _FINGER_TIP_Z_M)], 1)
    return np.einsum("nij,nkj->nki", T[:, :3, :3], pts) + T[:, None, :3, 3]


def write_summary_png(
    path: str | Path,
    *,
    image0_rgb_u8: NDArray[np.uint8],
    depth0_m: NDArray[np.float32],
    intrinsics: Intrinsics,
    grasps: GraspSet,
    selected: int | None,
    T_world_cams: Sequence[NDArray[np.float64]],
    tracking_ok: Sequence[bool],
    points_m: NDArray[np.float32] | None = None,
    gt_T_world_cams: NDArray[np.float64] | None = None,
    text_lines: Sequence[str] = (),
    title: str = "",
    T_world_image: NDArray[np.float64] | None = None,
    image_label: str = "F0",
) -> None:
    """Render the summary figure to ``path`` (PNG).

    Args:
        image0_rgb_u8: (H, W, 3) the reference frame (F0, or the later frame the grasps came from).
        depth0_m: (H, W) its depth used for the grasps, metres (0 = invalid).
        intrinsics: its camera.
        grasps: candidates in the F0 frame.
        selected: index of the selected grasp or None.
        T_world_cams: camera poses of the processed frames (F0 frame).
        tracking_ok: per pose, whether tracking was good.
        points_m: optional (N, 3) scene points (F0 frame) for the top view.
        gt_T_world_cams: optional ground-truth poses for comparison.
        text_lines: lines for the text box (status, command, timings).
        T_world_image: (4, 4) the image's camera in the F0 frame (None: the image is F0).
        image_label: what the image is called in its title.
    """
    # matplotlib (and its Agg backend) is loaded only to draw: it costs ~0.4 s, which commands that draw nothing skip
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    fig = plt.figure(figsize=(17, 8.5), dpi=100)
    gs = fig.add_gridspec(2, 3, height_ratios=[1.0, 0.42], width_ratios=[1.0, 1.0, 0.95], hspace=0.08, wspace=0.22)
    ax_img = fig.add_subplot(gs[0, 0])
    ax_depth = fig.add_subplot(gs[0, 1])
    ax_top = fig.add_subplot(gs[:, 2])
    ax_txt = fig.add_subplot(gs[1, :2])

    lines = gripper_polylines(grasps)  # (N, L, 3) world (F0)
    _draw_image(ax_img, image0_rgb_u8, intrinsics, grasps, selected, lines, T_world_image, image_label,
                plt.cm.autumn)
    _draw_depth(fig, ax_depth, depth0_m)
    _draw_top_view(ax_top, grasps, selected, lines, T_world_cams, tracking_ok, points_m, gt_T_world_cams)
    handles = [Line2D([], [], color="lime", lw=3, label="selected grasp")]
    ax_top.legend(handles=ax_top.get_legend_handles_labels()[0] + handles, loc="upper right", fontsize=8)

    ax_txt.axis("off")
    wrapped = [w for line in text_lines for w in textwrap.wrap(line, 92, subsequent_indent="    ")]
    ax_txt.text(0.0, 1.0, "\n".join(wrapped), va="top", ha="left", family="monospace", fontsize=10.5,
                transform=ax_txt.transAxes)
    if title:
        fig.suptitle(title, fontsize=14)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)


def _draw_image(
    ax: Any,
    image_rgb_u8: NDArray[np.uint8],
    intrinsics: Intrinsics,
    grasps: GraspSet,
    selected: int | None,
    lines: NDArray[np.float64],
    T_world_image: NDArray[np.float64] | None,
    image_label: str,
    score_cmap: Any,
) -> None:
    """The reference image with the gripper outlines ``lines`` (F0 frame) projected: by score, the selected green."""
    ax.imshow(image_rgb_u8)
    lines_img = lines
    if T_world_image is not None:  # the image is a later reference frame: draw the grasps in its camera
        lines_img = transform_points(inverse(T_world_image), lines.reshape(-1, 3)).reshape(lines.shape)
    for i in range(len(grasps)):
        if i == selected:
            continue
        uv, z = intrinsics.project(lines_img[i])
        if np.all(z > 0):
            ax.plot(uv[:, 0], uv[:, 1], "-", color=score_cmap(1 - grasps.scores[i]), lw=0.9, alpha=0.75)
    if selected is not None:
        uv, z = intrinsics.project(lines_img[selected])
        if np.all(z > 0):
            ax.plot(uv[:, 0], uv[:, 1], "-", color="lime", lw=3.0)
            ax.plot(uv[:, 0], uv[:, 1], "-", color="black", lw=0.8)
    ax.set_xlim(0, intrinsics.width_px)
    ax.set_ylim(intrinsics.height_px, 0)
    ax.set_title(f"{image_label} with {len(grasps)} grasp candidates (selected: green)")
    ax.axis("off")


def _draw_depth(fig: Any, ax: Any, depth_m: NDArray[np.float32]) -> None:
    """The depth map (0 = no value, drawn white) with a colour bar."""
    valid = depth_m > 0
    vmax = float(np.percentile(depth_m[valid], 98)) if valid.any() else 1.0
    dshow = np.where(valid, depth_m, np.nan)
    im = ax.imshow(dshow, cmap="turbo_r", vmin=0.0, vmax=max(vmax, 0.1))
    ax.set_title("depth D0 used for the grasps (white = no value)")
    ax.axis("off")
    cb = fig.colorbar(im, ax=ax, orientation="horizontal", fraction=0.05, pad=0.03)
    cb.set_label("depth [m]")


def _draw_top_view(
    ax: Any,
    grasps: GraspSet,
    selected: int | None,
    lines: NDArray[np.float64],
    T_world_cams: Sequence[NDArray[np.float64]],
    tracking_ok: Sequence[bool],
    points_m: NDArray[np.float32] | None,
    gt_T_world_cams: NDArray[np.float64] | None,
) -> None:
    """Top view, x right and z forward (F0 camera frame seen from above): points, grasp centres, trajectories."""
    if points_m is not None and len(points_m):
        p = np.asarray(points_m)
        step = max(1, len(p) // 6000)
        ax.scatter(p[::step, 0], p[::step, 2], s=0.6, c="0.65", linewidths=0)
    if len(grasps):
        c = grasps.centres_m()
        ax.scatter(c[:, 0], c[:, 2], s=8, c="tab:orange", label="grasp centres", zorder=3)
    if gt_T_world_cams is not None and len(gt_T_world_cams):
        g = np.asarray(gt_T_world_cams)[:, :3, 3]
        ax.plot(g[:, 0], g[:, 2], "--", color="k", lw=1.2, label="ground truth", zorder=4)
    if len(T_world_cams):
        P = np.asarray(T_world_cams)[:, :3, 3]
        ok = np.asarray(tracking_ok, dtype=bool)
        ax.plot(P[:, 0], P[:, 2], "-", color="tab:blue", lw=2.0, label="camera trajectory", zorder=5)
        if (~ok).any():
            ax.scatter(P[~ok, 0], P[~ok, 2], marker="x", c="red", s=25, label="tracking lost", zorder=6)
        ax.scatter([P[0, 0]], [P[0, 2]], marker="s", c="tab:blue", s=40, zorder=6)
        ax.annotate("F0", (P[0, 0], P[0, 2]), textcoords="offset points", xytext=(6, -4))
    if selected is not None:
        L = lines[selected]
        ax.plot(L[:, 0], L[:, 2], "-", color="lime", lw=3, zorder=7)
        ax.plot(L[:, 0], L[:, 2], "-", color="k", lw=0.8, zorder=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m] (right)")
    ax.set_ylabel("z [m] (forward from F0)")
    ax.set_title("top view (F0 camera frame)")
    ax.grid(True, alpha=0.3)


