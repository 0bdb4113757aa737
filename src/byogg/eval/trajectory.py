"""Trajectory metrics (metres, radians) with evo's definitions (MichaelGrupp/evo 1.38, ``evo/core/metrics.py``).

Poses are ``T_world_cam`` (N, 4, 4), column vectors, ``p_world = T_world_cam @ p_cam``
(:mod:`byogg.geometry.se3`); the estimate and the ground truth are given for the same N frames.

* **ATE** (evo's APE, translation part): the per-pose distance between estimated and true camera
  positions after an alignment of the estimate onto the ground truth: ``"none"`` (a run's world is
  F0's camera, shared with the ground truth), ``"se3"`` or ``"sim3"`` (Umeyama on the positions, as
  ``evo_ape -a`` / ``-as``).
* **RPE**: for a pose pair (i, j), ``E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`` (Q truth, P estimate);
  translation ``|t(E)|`` in metres, rotation the angle of ``R(E)`` in radians. The pairs
  (:func:`rpe_pairs`) are chosen as evo chooses them, plus a time delta evo does not have:

  - ``unit="frames"`` (``evo_rpe --delta_unit f``): ``(0, d), (d, 2d), ...`` (evo's default,
    consecutive pairs) or every ``(i, i + d)`` (``--all_pairs``). The index counts the poses in the
    lists given, so with frames missing from the estimate (lost, or not associated) ``d`` poses are
    not ``d`` frames of the recording.
  - ``unit="m"`` (``--delta_unit m``): path length along the *estimate* (evo's default,
    ``pairs_from_reference=False``): the poses where the path since the previous one reaches ``d``,
    as consecutive pairs; or, with all pairs, each pose with the later one whose path distance from
    it is nearest to ``d`` within ``rel_tol * d``.
  - ``unit="s"``: every pose ``i`` with the pose whose time is nearest to ``t_i + d``, kept when
    that time is within ``rel_tol * d`` and half the median time between poses of it (so the last
    second's poses do not pair with the last pose). This is the TUM RGB-D benchmark's RPE "per second"
    (``evaluate_rpe.py --fixed_delta --delta 1 --delta_unit s``); ``evo_rpe`` has no time unit
    (its ``--delta_unit`` takes f, m, d, r). With every frame present at a constant rate it equals
    ``evo_rpe --delta <fps> --delta_unit f --all_pairs``.

Written here in numpy instead of depending on evo, whose install pulls pandas, seaborn and rosbags
for ~150 lines of arithmetic; ``scripts/check_evo_parity.py`` checks these functions against evo's
own published results (and against evo itself when it is installed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from byogg.errors import InputError, ShapeError

__all__ = [
    "ALIGNMENTS",
    "TrajectoryError",
    "align",
    "ape_errors",
    "ate",
    "rpe",
    "rpe_errors",
    "rpe_pairs",
    "umeyama",
]

ALIGNMENTS = ("none", "se3", "sim3")
_UNITS = ("frames", "m", "s")


@dataclass(frozen=True, slots=True)
class TrajectoryError:
    """Summary statistics of per-pose errors (evo's ``stats.json``; metres or radians)."""

    rmse: float
    mean: float
    median: float
    max: float
    n: int
    std: float = float("nan")
    min: float = float("nan")

    @classmethod
    def of(cls, err: NDArray[np.float64]) -> TrajectoryError:
        """Statistics of (M,) errors; NaN and ``n = 0`` when there are none."""
        err = np.asarray(err, dtype=np.float64).ravel()
        if err.size == 0:
            nan = float("nan")
            return cls(nan, nan, nan, nan, 0, nan, nan)
        return cls(
            rmse=float(np.sqrt(np.mean(err**2))),
            mean=float(err.mean()),
            median=float(np.median(err)),
            max=float(err.max()),
            n=int(err.size),
            std=float(err.std()),
            min=float(err.min()),
        )


def _stats(err: NDArray[np.float64]) -> TrajectoryError:
    return TrajectoryError.of(err)


def _poses(T: NDArray[np.float64], name: str) -> NDArray[np.float64]:
    T = np.asarray(T, dtype=np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise ShapeError(f"{name}: expected (N, 4, 4) poses, got {T.shape}")
    return T


def _pair(T_est: NDArray[np.float64], T_gt: NDArray[np.float64], what: str) -> tuple[NDArray, NDArray]:
    T_est, T_gt = _poses(T_est, f"{what}: T_est"), _poses(T_gt, f"{what}: T_gt")
    if T_est.shape != T_gt.shape:
        raise ShapeError(f"{what}: expected two (N, 4, 4) arrays, got {T_est.shape} and {T_gt.shape}")
    return T_est, T_gt


def umeyama(src: NDArray[np.float64], dst: NDArray[np.float64], with_scale: bool = False) -> tuple[NDArray[np.float64], float]:
    """Least-squares similarity ``dst ~ s R src + t`` (Umeyama 1991, as evo's ``umeyama_alignment``).

    Args:
        src, dst: (N, 3) corresponding points.
        with_scale: estimate s (Sim(3)); otherwise s = 1 (SE(3)).

    Returns:
        ``(T (4, 4) with R and t, s)``.
    """
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 3:
        raise ShapeError(f"umeyama: expected two (N, 3) arrays, got {src.shape} and {dst.shape}")
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    C = xd.T @ xs / len(src)
    U, S, Vt = np.linalg.svd(C)
    D = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        D[2, 2] = -1
    R = U @ D @ Vt
    var_s = (xs**2).sum() / len(src)
    s = float(np.trace(np.diag(S) @ D) / var_s) if with_scale and var_s > 0 else 1.0
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = mu_d - s * R @ mu_s
    return T, s


def align(T_est: NDArray[np.float64], T_gt: NDArray[np.float64], mode: str = "none") -> tuple[NDArray[np.float64], float]:
    """The estimate aligned onto the ground truth (positions and orientations), as ``evo``'s ``align``.

    Args:
        T_est, T_gt: (N, 4, 4) ``T_world_cam`` of the same frames.
        mode: ``"none"``, ``"se3"`` or ``"sim3"`` (Umeyama on the positions; N >= 3).

    Returns:
        ``(aligned (N, 4, 4), scale s)``: each pose ``T`` becomes ``S T`` with the similarity
        ``S = [s R, t]`` applied to its position and ``R`` to its orientation.

    Raises:
        InputError: an unknown ``mode``, or an alignment with fewer than 3 poses.
    """
    T_est, T_gt = _pair(T_est, T_gt, "align")
    if mode not in ALIGNMENTS:
        raise InputError(f"align: expected one of {', '.join(ALIGNMENTS)}, got {mode!r}")
    if mode == "none":
        return T_est.copy(), 1.0
    if len(T_est) < 3:
        raise InputError(f"align: a {mode} alignment needs at least 3 poses, got {len(T_est)}")
    A, s = umeyama(T_est[:, :3, 3], T_gt[:, :3, 3], with_scale=(mode == "sim3"))
    out = T_est.copy()
    out[:, :3, :3] = A[:3, :3] @ T_est[:, :3, :3]
    out[:, :3, 3] = s * T_est[:, :3, 3] @ A[:3, :3].T + A[:3, 3]
    return out, s


def ape_errors(T_est: NDArray[np.float64], T_gt: NDArray[np.float64], align_mode: str = "none") -> NDArray[np.float64]:
    """(N,) position errors in metres after the alignment ``align_mode`` (evo's APE ``error_array``)."""
    aligned, _ = align(T_est, T_gt, align_mode)
    return np.linalg.norm(aligned[:, :3, 3] - np.asarray(T_gt, dtype=np.float64)[:, :3, 3], axis=1)


def ate(T_est: NDArray[np.float64], T_gt: NDArray[np.float64], align: str = "none") -> TrajectoryError:
    """Absolute trajectory error of positions (metres).

    Args:
        T_est: (N, 4, 4) estimated ``T_world_cam``.
        T_gt: (N, 4, 4) ground truth ``T_world_cam`` for the same frames.
        align: ``"none"`` (default), ``"se3"`` or ``"sim3"``; with fewer than 3 poses an alignment
            is undefined and the statistics are NaN (``n = 0``).
    """
    T_est, T_gt = _pair(T_est, T_gt, "ate")
    if align != "none" and align in ALIGNMENTS and len(T_est) < 3:
        return _stats(np.empty(0))
    return _stats(ape_errors(T_est, T_gt, align))


def _pairs_by_index(n: int, delta: int, all_pairs: bool) -> list[tuple[int, int]]:
    if all_pairs:
        return [(i, i + delta) for i in range(n - delta)]
    ids = list(range(0, n, delta))
    return list(zip(ids, ids[1:], strict=False))


def _pairs_by_path(p: NDArray[np.float64], delta: float, tol: float, all_pairs: bool) -> list[tuple[int, int]]:
    steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
    if all_pairs:
        dist = np.concatenate([[0.0], np.cumsum(steps)])
        out = []
        for i in range(len(p) - 1):
            rest = dist[i + 1 :] - dist[i]
            k = int(np.argmin(np.abs(rest - delta)))
            if abs(rest[k] - delta) <= tol:
                out.append((i, i + 1 + k))
        return out
    ids, acc = [], 0.0
    for i, step in enumerate(np.concatenate([[0.0], steps])):  # evo: the path since the last id reaches delta
        acc += float(step)
        if acc >= delta:
            ids.append(i)
            acc = 0.0
    return list(zip(ids, ids[1:], strict=False))


def _pairs_by_time(t: NDArray[np.float64], delta: float, tol: float) -> list[tuple[int, int]]:
    t = np.asarray(t, dtype=np.float64)
    if len(t) < 2:  # one pose (a sequence tracked on F0 only) has no pair
        return []
    target = t + delta
    j = np.clip(np.searchsorted(t, target), 1, max(len(t) - 1, 1))
    j = np.where(np.abs(t[j - 1] - target) <= np.abs(t[j] - target), j - 1, j)  # nearest in time
    keep = (np.abs(t[j] - target) <= tol) & (j > np.arange(len(t)))
    return [(int(i), int(j[i])) for i in np.flatnonzero(keep)]


def rpe_pairs(
    T_est: NDArray[np.float64],
    delta: float,
    unit: str = "frames",
    *,
    all_pairs: bool = True,
    timestamps_s: NDArray[np.float64] | None = None,
    rel_tol: float = 0.1,
) -> list[tuple[int, int]]:
    """Index pairs (i, j), i < j, over which the RPE is taken (see the module docstring).

    Args:
        T_est: (N, 4, 4) estimated poses (the path of ``unit="m"`` is measured on them).
        delta: the pair distance: poses (an integer), metres or seconds.
        unit: ``"frames"``, ``"m"`` or ``"s"``.
        all_pairs: every start pose (True) or evo's consecutive pairs (False; ``unit="s"`` always
            uses every start pose).
        timestamps_s: (N,) increasing times, required for ``unit="s"``.
        rel_tol: accepted relative deviation from ``delta`` (``"m"`` with all pairs, and ``"s"``, where
            half the median time between poses also bounds it).

    Raises:
        InputError: a bad unit or delta, or ``unit="s"`` without (or with mismatched) timestamps.
    """
    T_est = _poses(T_est, "rpe: T_est")
    if unit not in _UNITS:
        raise InputError(f"rpe: delta unit expected one of {', '.join(_UNITS)}, got {unit!r}")
    if not np.isfinite(delta) or delta <= 0:
        raise InputError(f"rpe: delta expected > 0, got {delta}")
    if unit == "frames":
        if float(delta) != int(delta):
            raise InputError(f"rpe: a delta in frames must be an integer, got {delta}")
        return _pairs_by_index(len(T_est), int(delta), all_pairs)
    if unit == "m":
        return _pairs_by_path(T_est[:, :3, 3], float(delta), rel_tol * float(delta), all_pairs)
    if timestamps_s is None or len(timestamps_s) != len(T_est):
        raise InputError("rpe: a delta in seconds needs one timestamp per pose")
    t = np.asarray(timestamps_s, dtype=np.float64)
    half_step = 0.5 * float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return _pairs_by_time(t, float(delta), min(rel_tol * float(delta), half_step))


def rpe_errors(
    T_est: NDArray[np.float64], T_gt: NDArray[np.float64], pairs: list[tuple[int, int]]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(M,) translation errors (metres) and (M,) rotation angles (radians) of the relative-pose errors of ``pairs``."""
    T_est, T_gt = _pair(T_est, T_gt, "rpe")
    if not pairs:
        return np.empty(0), np.empty(0)
    i, j = np.asarray(pairs, dtype=int).T
    inv_est, inv_gt = _inverse_all(T_est), _inverse_all(T_gt)
    d_est = inv_est[i] @ T_est[j]
    d_gt = inv_gt[i] @ T_gt[j]
    E = _inverse_all(d_gt) @ d_est
    trans = np.linalg.norm(E[:, :3, 3], axis=1)
    rot = Rotation.from_matrix(E[:, :3, :3]).magnitude()  # evo: |rotvec| of scipy's rotation of the matrix
    return trans, np.asarray(rot, dtype=np.float64)


def _inverse_all(T: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inverse of each rigid transform in (N, 4, 4) (rotation transposed, translation ``-R^T t``)."""
    R = np.swapaxes(T[:, :3, :3], 1, 2)
    out = np.zeros_like(T)
    out[:, :3, :3] = R
    out[:, :3, 3] = -np.einsum("nij,nj->ni", R, T[:, :3, 3])
    out[:, 3, 3] = 1.0
    return out


def rpe(
    T_est: NDArray[np.float64],
    T_gt: NDArray[np.float64],
    delta: float = 1,
    *,
    unit: str = "frames",
    all_pairs: bool = True,
    timestamps_s: NDArray[np.float64] | None = None,
    rel_tol: float = 0.1,
) -> tuple[TrajectoryError, TrajectoryError]:
    """Relative pose error over ``delta`` -> (translation metres, rotation radians).

    The pairs are :func:`rpe_pairs` of the estimate with these arguments; no pair gives NaN statistics.
    """
    T_est, T_gt = _pair(T_est, T_gt, "rpe")
    pairs = rpe_pairs(T_est, delta, unit, all_pairs=all_pairs, timestamps_s=timestamps_s, rel_tol=rel_tol)
    et, er = rpe_errors(T_est, T_gt, pairs)
    return _stats(et), _stats(er)

