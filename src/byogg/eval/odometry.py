"""An odometry component against a sequence's ground truth (``byogg eval odometry``).

:func:`track_sequence` drives the component as the pipeline does in a run (``Pipeline.on_trigger``
and ``Pipeline.track``): the depth component's D0 of frame 0, ``odometry.start(F0, D0)``, then
``odometry.update(frame)`` on every later frame, timed around that call alone. The world is the
camera of frame 0; the ground truth (``poses.txt``) is re-expressed in it (a no-op for the
sequence contract, whose world already is frame 0's camera).

:func:`evaluate_track` gives, over the frames the odometry reports as tracked
(``tracking_ok``; a lost frame's pose means nothing, ``byogg.types.OdometryResult``):

* ATE (metres): RMSE, median, mean, max of the position errors with no alignment (the raw
  estimate in frame 0's camera), and after SE(3) and Sim(3) Umeyama alignments (the Sim(3) scale);
* RPE per ``rpe_delta_s`` (1 s): translation (metres) and rotation (degrees) over every pair of
  tracked frames that far apart in time (TUM's ``evaluate_rpe.py --fixed_delta --delta 1
  --delta_unit s``; :mod:`byogg.eval.trajectory`), not aligned (an SE(3) alignment does not change it);
* the fraction of frames tracked and the first lost frame;
* the milliseconds of ``update`` per frame (median, p95) and of D0 + ``start``.

The files :func:`write_tum_pair` writes (``estimate.tum``: the tracked frames; ``groundtruth.tum``:
every frame, both at the sequence's frame times) are what ``evo_ape tum groundtruth.tum
estimate.tum`` reads; evo associates them by time and gives the same ATE (its ``-a``/``-as`` the
SE(3)/Sim(3) rows).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from byogg.depth.base import DepthEstimator
from byogg.errors import InputError
from byogg.eval.trajectory import ALIGNMENTS, TrajectoryError, ape_errors, rpe_errors, rpe_pairs, umeyama
from byogg.io.sequence import Sequence
from byogg.io.trajectory import write_tum
from byogg.odometry.base import Odometry

__all__ = [
    "OdometryTrack",
    "SequenceOdometry",
    "check_ground_truth",
    "evaluate_track",
    "summarise_odometry",
    "table_lines",
    "track_sequence",
    "write_tum_pair",
]


@dataclass(frozen=True)
class OdometryTrack:
    """What the odometry gave on one sequence.

    Attributes:
        name: the sequence's name (its folder).
        timestamps_s: (N,) frame times, seconds.
        T_est: (N, 4, 4) estimated ``T_world_cam`` (world = frame 0's camera); lost frames hold
            whatever the component returned.
        tracking_ok: (N,) bool, the component's ``tracking_ok`` (frame 0: True).
        T_gt: (N, 4, 4) ground truth ``T_world_cam``, re-expressed in frame 0's camera.
        update_ms: (N - 1,) time of each ``update`` call, milliseconds.
        start_ms: time of D0 (the depth component on frame 0) and ``start``, milliseconds.
    """

    name: str
    timestamps_s: NDArray[np.float64]
    T_est: NDArray[np.float64]
    tracking_ok: NDArray[np.bool_]
    T_gt: NDArray[np.float64]
    update_ms: NDArray[np.float64]
    start_ms: float

    @property
    def tracked(self) -> NDArray[np.intp]:
        """Indices of the tracked frames."""
        return np.flatnonzero(self.tracking_ok)


def check_ground_truth(seq: Sequence) -> NDArray[np.float64]:
    """The sequence's ground truth re-expressed in frame 0's camera, (N, 4, 4).

    Raises:
        InputError: no ``poses.txt``, or not one pose per frame.
    """
    if seq.poses_gt is None:
        raise InputError(f"{seq.root}: odometry evaluation needs ground-truth poses.txt")
    if len(seq.poses_gt) != len(seq):
        raise InputError(f"{seq.root / 'poses.txt'}: {len(seq.poses_gt)} poses for {len(seq)} frames (one per frame)")
    if len(seq) < 2:
        raise InputError(f"{seq.root}: odometry evaluation needs at least 2 frames")
    G = np.asarray(seq.poses_gt, dtype=np.float64)
    return np.einsum("ij,njk->nik", np.linalg.inv(G[0]), G)


def track_sequence(
    seq: Sequence,
    odometry: Odometry,
    depth: DepthEstimator,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> OdometryTrack:
    """Run ``odometry`` over every frame of ``seq`` from frame 0 (D0 from ``depth`` on frame 0).

    Raises:
        InputError: no usable ground truth (:func:`check_ground_truth`), or the components' own errors
            (e.g. the ``sensor`` depth on a sequence without ``depth/``).
    """
    T_gt = check_ground_truth(seq)
    n = len(seq)
    T_est = np.tile(np.eye(4), (n, 1, 1))
    ok = np.zeros(n, dtype=bool)
    ts = np.array([seq.timestamp_s(i) for i in range(n)], dtype=np.float64)
    update_ms = np.zeros(max(n - 1, 0))
    odometry.reset()
    start_ms = 0.0
    for frame in seq.frames():
        i = frame.index
        t0 = time.perf_counter()
        if i == 0:
            res = odometry.start(frame, depth.predict(frame))
            start_ms = 1e3 * (time.perf_counter() - t0)
        else:
            res = odometry.update(frame)
            update_ms[i - 1] = 1e3 * (time.perf_counter() - t0)
        T_est[i] = np.asarray(res.T_world_cam, dtype=np.float64)
        ok[i] = bool(res.tracking_ok)
        if progress:
            progress(i + 1, n)
    return OdometryTrack(name=seq.root.name, timestamps_s=ts, T_est=T_est, tracking_ok=ok, T_gt=T_gt,
                         update_ms=update_ms, start_ms=start_ms)


def _path_length(T: NDArray[np.float64]) -> float:
    return float(np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1).sum()) if len(T) > 1 else 0.0


@dataclass(frozen=True)
class SequenceOdometry:
    """The figures of one sequence (metres, degrees, milliseconds); ``asdict`` is its results.json entry.

    Attributes:
        ate: alignment (``none``, ``se3``, ``sim3``) -> statistics of the position errors, metres.
        rpe_trans_m, rpe_rot_deg: statistics of the RPE over ``rpe_delta_s``.
        ate_per_frame_m: (tracked frames,) position errors without alignment (for the plot).
    """

    sequence: str
    n_frames: int
    n_tracked: int
    tracked_fraction: float
    first_lost_frame: int | None
    duration_s: float
    path_length_m: float
    path_length_tracked_m: float
    ate: dict[str, TrajectoryError]
    sim3_scale: float | None
    rpe_delta_s: float
    rpe_trans_m: TrajectoryError
    rpe_rot_deg: TrajectoryError
    update_ms_median: float | None
    update_ms_p95: float | None
    start_ms: float
    ate_per_frame_m: NDArray[np.float64] = field(repr=False, default_factory=lambda: np.empty(0))

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("ate_per_frame_m")
        return d


def evaluate_track(track: OdometryTrack, *, rpe_delta_s: float = 1.0) -> SequenceOdometry:
    """The figures of ``track`` over its tracked frames (see the module docstring)."""
    idx = track.tracked
    P, Q, t = track.T_est[idx], track.T_gt[idx], track.timestamps_s[idx]
    ate = {}
    for mode in ALIGNMENTS:
        ate[mode] = TrajectoryError.of(ape_errors(P, Q, mode) if mode == "none" or len(idx) >= 3 else np.empty(0))
    scale = None
    if len(idx) >= 3:
        scale = umeyama(P[:, :3, 3], Q[:, :3, 3], with_scale=True)[1]
    pairs = rpe_pairs(P, rpe_delta_s, "s", timestamps_s=t)
    et, er = rpe_errors(P, Q, pairs)
    lost = np.flatnonzero(~track.tracking_ok)
    ms = track.update_ms
    n = len(track.tracking_ok)
    return SequenceOdometry(
        sequence=track.name,
        n_frames=n,
        n_tracked=int(len(idx)),
        tracked_fraction=float(len(idx) / n),
        first_lost_frame=int(lost[0]) if lost.size else None,
        duration_s=float(track.timestamps_s[-1] - track.timestamps_s[0]),
        path_length_m=_path_length(track.T_gt),
        path_length_tracked_m=_path_length(Q),
        ate=ate,
        sim3_scale=scale,
        rpe_delta_s=float(rpe_delta_s),
        rpe_trans_m=TrajectoryError.of(et),
        rpe_rot_deg=TrajectoryError.of(np.degrees(er)),
        update_ms_median=float(np.median(ms)) if ms.size else None,
        update_ms_p95=float(np.percentile(ms, 95)) if ms.size else None,
        start_ms=float(track.start_ms),
        ate_per_frame_m=ape_errors(P, Q, "none"),
    )


def _median(v: list[float]) -> float | None:
    a = np.asarray([x for x in v if x is not None and np.isfinite(x)], dtype=np.float64)
    return float(np.median(a)) if a.size else None


def summarise_odometry(reports: list[SequenceOdometry], update_ms: list[NDArray[np.float64]]) -> dict[str, Any]:
    """Overall figures: medians over the sequences of their ATE and RPE RMSEs, the pooled tracked
    fraction, and the median and p95 of every ``update`` call (``update_ms``: one array per sequence)."""
    ms = np.concatenate(update_ms) if update_ms else np.empty(0)
    n = sum(r.n_frames for r in reports)
    out: dict[str, Any] = {
        "n_sequences": len(reports),
        "n_frames": n,
        "tracked_fraction": (sum(r.n_tracked for r in reports) / n) if n else None,
        "sequences_fully_tracked": sum(r.n_tracked == r.n_frames for r in reports),
    }
    for mode in ALIGNMENTS:
        rm = [r.ate[mode].rmse for r in reports]
        out[f"ate_{mode}_rmse_m_median"] = _median(rm)
        finite = [x for x in rm if np.isfinite(x)]
        out[f"ate_{mode}_rmse_m_max"] = max(finite) if finite else None
    out["rpe_trans_m_rmse_median"] = _median([r.rpe_trans_m.rmse for r in reports])
    out["rpe_rot_deg_rmse_median"] = _median([r.rpe_rot_deg.rmse for r in reports])
    out["update_ms_median"] = float(np.median(ms)) if ms.size else None
    out["update_ms_p95"] = float(np.percentile(ms, 95)) if ms.size else None
    return out


def write_tum_pair(folder: Path, track: OdometryTrack) -> None:
    """``folder/estimate.tum`` (tracked frames) and ``folder/groundtruth.tum`` (every frame), TUM lines at
    the frames' times, world = frame 0's camera."""
    idx = track.tracked
    write_tum(folder / "estimate.tum", list(track.timestamps_s[idx]), list(track.T_est[idx]))
    write_tum(folder / "groundtruth.tum", list(track.timestamps_s), list(track.T_gt))


def _mm(v: float | None) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{1e3 * v:.1f}"


def _num(v: float | None, fmt: str = ".2f") -> str:
    return "-" if v is None or not np.isfinite(v) else format(v, fmt)


def table_lines(reports: list[SequenceOdometry], overall: dict[str, Any]) -> list[str]:
    """The console table: one row per sequence and the overall row (mm, mm/s, deg/s, ms)."""
    w = max([len("sequence"), *(len(r.sequence) for r in reports), len("overall")])
    head = (f"{'sequence':<{w}} {'frames':>6} {'tracked':>8} {'ATE none':>9} {'(median)':>9} {'ATE SE3':>8} "
            f"{'ATE Sim3':>9} {'scale':>6} {'RPE t/s':>8} {'RPE r/s':>8} {'ms med':>7} {'ms p95':>7} {'path':>6}")
    units = (f"{'':<{w}} {'':>6} {'%':>8} {'mm':>9} {'mm':>9} {'mm':>8} {'mm':>9} {'':>6} {'mm':>8} "
             f"{'deg':>8} {'':>7} {'':>7} {'m':>6}")
    lines = [head, units]
    for r in reports:
        lines.append(
            f"{r.sequence:<{w}} {r.n_frames:>6d} {100 * r.tracked_fraction:>8.1f} {_mm(r.ate['none'].rmse):>9} "
            f"{_mm(r.ate['none'].median):>9} {_mm(r.ate['se3'].rmse):>8} {_mm(r.ate['sim3'].rmse):>9} "
            f"{_num(r.sim3_scale, '.3f'):>6} {_mm(r.rpe_trans_m.rmse):>8} {_num(r.rpe_rot_deg.rmse):>8} "
            f"{_num(r.update_ms_median, '.1f'):>7} {_num(r.update_ms_p95, '.1f'):>7} {r.path_length_m:>6.2f}"
        )
    o = overall
    tf = o["tracked_fraction"]
    lines.append(
        f"{'overall':<{w}} {o['n_frames']:>6d} {_num(None if tf is None else 100 * tf, '.1f'):>8} "
        f"{_mm(o['ate_none_rmse_m_median']):>9} {'':>9} {_mm(o['ate_se3_rmse_m_median']):>8} "
        f"{_mm(o['ate_sim3_rmse_m_median']):>9} {'':>6} {_mm(o['rpe_trans_m_rmse_median']):>8} "
        f"{_num(o['rpe_rot_deg_rmse_median']):>8} {_num(o['update_ms_median'], '.1f'):>7} "
        f"{_num(o['update_ms_p95'], '.1f'):>7}"
    )
    lines.append("ATE: RMSE over the tracked frames (overall: median over sequences); RPE: RMSE over pairs 1 s apart; "
                 "ms: the odometry's update per frame")
    return lines
