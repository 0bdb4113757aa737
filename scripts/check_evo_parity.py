"""Cross-check byogg's trajectory metrics (byogg.eval.trajectory) against evo's own results.

Takes the folder of evo's test trajectories (evo's ``test/data``: ``KITTI_00_{gt,ORB,SPTAM}.txt``,
the TUM ``freiburg1_xyz-*``/``fr2_desk_*`` files and ``res_files/*.zip``, evo's saved results) and
compares, value for value:

1. evo's published results in ``res_files/``: ``orb_ape``/``sptam_ape`` (APE, translation, SE(3)
   Umeyama alignment) and ``orb_rpe``/``sptam_rpe`` (RPE, translation, delta 10 m along the
   estimate's path, consecutive pairs, not aligned): every element of ``error_array`` and every
   statistic of ``stats.json``. The ``*_rpe-for-each`` files come from ``evo_rpe-for-each``, a tool
   evo removed in 2018 whose pair search is not in evo 1.38; they are listed, not compared.
2. when evo is installed (the dev install has it, or ``pip install evo``): evo's APE (none, SE(3), Sim(3)) and RPE
   (frames: delta 1 and 10, consecutive and all pairs; metres: 0.5 m; translation and rotation
   angle) on the TUM trajectories, associated by evo (``max_diff`` 0.01 s), against byogg on the same
   associated poses. evo 1.38 starts consecutive path pairs at pose 0, where its published results
   (and evo up to 1.36, and byogg) start at the first pose whose path reaches delta: that one pair
   of evo's is left out of the comparison, and the line says so.

Prints one line per comparison and the largest absolute difference; exits 1 when it exceeds
``--tol`` (default 1e-6). Nothing is written. Example::

    python scripts/check_evo_parity.py ../shared/real/evo_trajectories
"""

from __future__ import annotations

import argparse
import copy
import io
import json
import sys
import zipfile
from pathlib import Path

import numpy as np

from byogg.eval.trajectory import TrajectoryError, ape_errors, rpe_errors, rpe_pairs

STATS = ("rmse", "mean", "median", "std", "min", "max")


def read_kitti(path: Path) -> np.ndarray:
    """KITTI pose file (12 numbers a line, 3x4 row-major) -> (N, 4, 4)."""
    a = np.loadtxt(path).reshape(-1, 3, 4)
    T = np.tile(np.eye(4), (len(a), 1, 1))
    T[:, :3, :] = a
    return T


def read_res(path: Path) -> tuple[dict, np.ndarray]:
    """One evo result zip -> (stats.json, error_array)."""
    with zipfile.ZipFile(path) as z:
        stats = json.loads(z.read("stats.json"))
        arr = np.load(io.BytesIO(z.read("error_array.npz")))
    return stats, np.asarray(arr if isinstance(arr, np.ndarray) else arr[arr.files[0]], dtype=np.float64)


def compare(name: str, ours: np.ndarray, stats: dict, ref: np.ndarray) -> float:
    """Max abs difference of the error arrays and of the statistics; prints a line."""
    if ours.shape != ref.shape:
        print(f"{name:<70} size {ours.shape} against evo's {ref.shape}: MISMATCH")
        return float("inf")
    s = TrajectoryError.of(ours)
    d_arr = float(np.max(np.abs(ours - ref))) if ours.size else 0.0
    d_stats = max(abs(getattr(s, k) - float(stats[k])) for k in STATS if k in stats)
    if "sse" in stats:
        d_stats = max(d_stats, abs(float(np.sum(ours**2)) - float(stats["sse"])))
    print(f"{name:<70} n={ours.size:<5} rmse {s.rmse:.6f}  |d array| {d_arr:.1e}  |d stats| {d_stats:.1e}")
    return max(d_arr, d_stats)


def published(root: Path) -> float:
    """Part 1: evo's saved results on KITTI 00."""
    res = root / "res_files"
    gt = read_kitti(root / "KITTI_00_gt.txt")
    worst = 0.0
    for tag, est_file in (("orb", "KITTI_00_ORB.txt"), ("sptam", "KITTI_00_SPTAM.txt")):
        est = read_kitti(root / est_file)
        stats, ref = read_res(res / f"{tag}_ape.zip")
        worst = max(worst, compare(f"{tag}_ape: APE trans, SE(3) aligned", ape_errors(est, gt, "se3"), stats, ref))
        stats, ref = read_res(res / f"{tag}_rpe.zip")
        t, _ = rpe_errors(est, gt, rpe_pairs(est, 10.0, "m", all_pairs=False))
        worst = max(worst, compare(f"{tag}_rpe: RPE trans, 10 m consecutive", t, stats, ref))
        if (res / f"{tag}_rpe-for-each.zip").is_file():
            print(f"{tag}_rpe-for-each: not compared (evo_rpe-for-each, removed from evo in 2018)")
    return worst


def _evo_metrics(ref, est):  # noqa: ANN001, ANN202  (evo objects)
    """evo's figures on associated trajectories: name -> (evo error array, byogg error array)."""
    from evo.core import metrics

    Q, P = np.asarray(ref.poses_se3), np.asarray(est.poses_se3)
    out = {}
    for mode, (al, sc) in {"none": (False, False), "se3": (True, False), "sim3": (True, True)}.items():
        e = copy.deepcopy(est)  # evo aligns in place
        if al:
            e.align(ref, correct_scale=sc)
        ape = metrics.APE(metrics.PoseRelation.translation_part)
        ape.process_data((ref, e))
        out[f"APE trans, {mode}"] = (ape.error, ape_errors(P, Q, mode))
    rel = {"trans": metrics.PoseRelation.translation_part, "rot": metrics.PoseRelation.rotation_angle_rad}
    for delta, unit, all_pairs in ((1, "frames", False), (10, "frames", False), (10, "frames", True),
                                   (0.5, "m", False)):
        evo_unit = metrics.Unit.frames if unit == "frames" else metrics.Unit.meters
        pairs = rpe_pairs(P, delta, unit, all_pairs=all_pairs)
        t, r = rpe_errors(P, Q, pairs)
        for what, ours in (("trans", t), ("rot", r)):
            m = metrics.RPE(rel[what], delta=delta, delta_unit=evo_unit, all_pairs=all_pairs)
            m.process_data((ref, est))
            theirs = np.asarray(m.error)
            tag = "all" if all_pairs else "consecutive"
            if unit == "m" and not all_pairs and len(theirs) == len(ours) + 1:
                # evo 1.38 starts the consecutive path pairs at pose 0; its published results (and
                # evo up to 1.36) at the first pose where the path reaches delta: one pair more
                tag += ", evo's first pair (0, j) left out"
                theirs = theirs[1:]
            out[f"RPE {what}, {delta} {unit} {tag}"] = (theirs, ours)
    return out


def against_evo(root: Path) -> float:
    """Part 2: evo itself on the TUM trajectories (skipped without evo)."""
    try:
        from evo.core import sync
        from evo.tools import file_interface
    except ImportError:
        print("evo is not installed: part 2 skipped (pip install evo)")
        return 0.0
    worst = 0.0
    cases = (("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt"),
             ("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam_drift.txt"),
             ("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-ORB_kf_mono.txt"),
             ("fr2_desk_groundtruth.txt", "fr2_desk_ORB.txt"))
    for ref_name, est_name in cases:
        if not (root / est_name).is_file():
            continue
        ref = file_interface.read_tum_trajectory_file(str(root / ref_name))
        est = file_interface.read_tum_trajectory_file(str(root / est_name))
        ref, est = sync.associate_trajectories(ref, est, max_diff=0.01)
        for label, (theirs, ours) in _evo_metrics(ref, est).items():
            worst = max(worst, compare(f"{est_name.removesuffix('.txt')}: {label}", ours, _stats_dict(theirs), theirs))
    return worst


def _stats_dict(err: np.ndarray) -> dict:
    s = TrajectoryError.of(err)
    return {k: getattr(s, k) for k in STATS}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path, help="folder with evo's test trajectories and res_files/")
    ap.add_argument("--tol", type=float, default=1e-6, help="largest accepted absolute difference")
    args = ap.parse_args(argv)
    if not (args.root / "res_files").is_dir():
        print(f"{args.root}: expected evo's test data (KITTI_00_*.txt, res_files/)", file=sys.stderr)
        return 2
    worst = max(published(args.root), against_evo(args.root))
    print(f"largest absolute difference: {worst:.2e} (tolerance {args.tol:g})")
    return 0 if worst <= args.tol else 1


if __name__ == "__main__":
    sys.exit(main())
