"""Figures of user trials: GSR and AGT per object and per subject (the paper's Fig. 3 and 4), trial videos.

* :func:`write_trials_figure`: two panels (per object, per subject); bars = AGT mean +- std of the
  successful trials, one bar per method, markers (right axis) = GSR.
* :func:`write_trial_video`: an mp4 of the observer camera and a PNG strip of 8 frames (palm
  camera frames of the approach on a second row when there are any).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from byogg.io.atomic import atomic_path

__all__ = ["METHOD_COLOURS", "write_trials_figure", "write_trial_video"]

METHOD_COLOURS = {"byogg": "#1f77b4", "cc-ssc": "#d62728", "b-ssc": "#2ca02c"}
_OTHER = ["#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"]


def _colour(method: str, i: int) -> str:
    key = method.lower()
    if key in METHOD_COLOURS:
        return METHOD_COLOURS[key]
    if key.startswith("byogg (") and key != "byogg (sensor)":
        return _OTHER[i % len(_OTHER)]
    return METHOD_COLOURS.get(key.split(" (")[0], _OTHER[i % len(_OTHER)])


def _panel(ax, groups: Sequence[str], methods: Sequence[str], stats: dict, title: str) -> None:
    n = len(methods)
    width = 0.8 / max(n, 1)
    x = np.arange(len(groups))
    ax2 = ax.twinx()
    for i, m in enumerate(methods):
        agt = [stats.get((g, m), {}).get("agt_mean", np.nan) for g in groups]
        sd = [stats.get((g, m), {}).get("agt_std", np.nan) for g in groups]
        gsr = [stats.get((g, m), {}).get("gsr", np.nan) for g in groups]
        xs = x - 0.4 + width * (i + 0.5)
        ax.bar(
            xs,
            agt,
            width * 0.9,
            yerr=np.nan_to_num(sd),
            capsize=2,
            color=_colour(m, i),
            alpha=0.75,
            label=f"{m} AGT",
        )
        ax2.plot(xs, gsr, "D", color=_colour(m, i), markeredgecolor="black", markersize=6, label=f"{m} GSR")
    ax.set_xticks(x)
    ax.set_xticklabels([g.replace("_", " ") for g in groups], rotation=20)
    ax.set_ylabel("AGT [s] (bars, mean +- std of successes)")
    ax2.set_ylabel("GSR (diamonds)")
    ax2.set_ylim(0, 1.05)
    ax.set_title(title)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    # below the panel: with high GSRs the diamonds sit where an in-panel legend would be
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3)


def write_trials_figure(
    path: str | Path,
    per_object: dict,
    per_subject: dict,
    objects: Sequence[str],
    subjects: Sequence[str],
    methods: Sequence[str],
    *,
    title: str = "",
) -> Path:
    """Write the per-object / per-subject GSR and AGT figure.

    Args:
        path: output PNG.
        per_object: ``(object, method) -> {"gsr", "agt_mean", "agt_std", "n"}``.
        per_subject: ``(subject, method) -> {...}``.
        objects, subjects, methods: the orders to draw.
        title: figure title.
    """
    # matplotlib (and its Agg backend) is loaded only to draw: it costs ~0.4 s, which commands that draw nothing skip
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.6))
    _panel(axes[0], objects, methods, per_object, "(a) per object")
    _panel(axes[1], subjects, methods, per_subject, "(b) per subject")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path, keep_suffix=True) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def write_trial_video(
    out_dir: Path,
    trial: int,
    frames: Sequence[np.ndarray],
    palm_frames: Sequence[np.ndarray],
    *,
    title: str = "",
    fps: float = 15.0,
) -> tuple[Path | None, Path | None]:
    """``trial_NNNN.mp4`` (observer view) and ``trial_NNNN_strip.png`` (8 observer frames, palm frames below)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    mp4 = strip = None
    if frames:
        h, w = frames[0].shape[:2]
        mp4 = out_dir / f"trial_{trial:04d}.mp4"
        with atomic_path(mp4, keep_suffix=True) as tmp:
            vw = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
            try:
                for f in frames:
                    img = cv2.cvtColor(f, cv2.COLOR_RGB2BGR)
                    if title:
                        cv2.putText(
                            img,
                            title,
                            (8, 18),
                            cv2.FONT_HERSHEY_SIMPLEX,
                            0.45,
                            (255, 255, 255),
                            1,
                            cv2.LINE_AA,
                        )
                    vw.write(img)
            finally:
                vw.release()
        idx = np.linspace(0, len(frames) - 1, min(8, len(frames))).round().astype(int)
        row = np.concatenate([frames[i] for i in idx], axis=1)
        rows = [row]
        if palm_frames:
            pidx = np.linspace(0, len(palm_frames) - 1, len(idx)).round().astype(int)
            ph = [cv2.resize(palm_frames[i], (w, h)) for i in pidx]
            rows.append(np.concatenate(ph, axis=1))
        strip = out_dir / f"trial_{trial:04d}_strip.png"
        img = cv2.cvtColor(np.concatenate(rows, axis=0), cv2.COLOR_RGB2BGR)
        small = cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2))
        with atomic_path(strip, keep_suffix=True) as tmp:
            cv2.imwrite(str(tmp), small)
    return mp4, strip
