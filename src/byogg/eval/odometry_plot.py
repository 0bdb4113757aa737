"""The figure of one sequence's odometry (``byogg eval odometry``): trajectories from above, error over time."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from byogg.eval.odometry import OdometryTrack, SequenceOdometry
from byogg.eval.trajectory import ape_errors
from byogg.io.atomic import atomic_path

__all__ = ["plot_odometry"]


def plot_odometry(path: str | Path, track: OdometryTrack, report: SequenceOdometry, *, title: str = "") -> Path:
    """Write a PNG with (a) the true and estimated camera paths seen from above, in frame 0's camera
    (x right, z forward; y, down, is left out), lost frames marked, and (b) the position error of each
    tracked frame over time, without alignment and after the SE(3) one, lost frames shaded.

    Args:
        path: output PNG (written atomically).
        track: the odometry's poses (:func:`byogg.eval.odometry.track_sequence`).
        report: its figures (:func:`byogg.eval.odometry.evaluate_track`), for the legend.
        title: figure title (default: the sequence's name).
    """
    # matplotlib is loaded only to draw: it costs ~0.4 s, which an evaluation without --out skips
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    idx = track.tracked
    gt, est = track.T_gt[:, :3, 3], track.T_est[idx, :3, 3]
    t = track.timestamps_s - track.timestamps_s[0]
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(12.5, 5.2), gridspec_kw={"width_ratios": [1, 1.35]})
    ax0.plot(gt[:, 0], gt[:, 2], color="0.35", lw=1.6, label=f"ground truth ({report.path_length_m:.2f} m)")
    ax0.plot(est[:, 0], est[:, 2], color="tab:blue", lw=1.2, label="estimate (tracked frames, no alignment)")
    lost = ~track.tracking_ok
    if lost.any():
        ax0.scatter(gt[lost, 0], gt[lost, 2], s=10, color="tab:red", zorder=3, label=f"lost ({int(lost.sum())} frames)")
    ax0.scatter([0], [0], marker="o", s=40, color="k", zorder=4, label="frame 0")
    ax0.set_xlabel("x (m, right)")
    ax0.set_ylabel("z (m, forward)")
    ax0.set_aspect("equal", adjustable="datalim")
    ax0.grid(alpha=0.3)
    ax0.legend(fontsize=8, loc="best")
    ax0.set_title("(a) camera path from above (frame 0's camera)", fontsize=10)

    e_none = 1e3 * report.ate_per_frame_m
    ax1.plot(t[idx], e_none, color="tab:blue", lw=1.2,
             label=f"no alignment (RMSE {1e3 * report.ate['none'].rmse:.1f} mm)")
    if len(idx) >= 3:
        e_se3 = 1e3 * ape_errors(track.T_est[idx], track.T_gt[idx], "se3")
        ax1.plot(t[idx], e_se3, color="tab:green", lw=1.0, ls="--",
                 label=f"SE(3) aligned (RMSE {1e3 * report.ate['se3'].rmse:.1f} mm)")
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    for i in np.flatnonzero(lost):
        ax1.axvspan(t[i] - dt / 2, t[i] + dt / 2, color="tab:red", alpha=0.15, lw=0)
    ax1.set_xlabel("time (s)")
    ax1.set_ylabel("position error (mm)")
    ax1.grid(alpha=0.3)
    ax1.legend(fontsize=8, loc="upper left")
    ax1.set_title(f"(b) error over time; tracked {100 * report.tracked_fraction:.1f} % (red: lost)", fontsize=10)
    fig.suptitle(title or report.sequence)
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path, keep_suffix=True) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)
    return path
