"""Check byogg's Contact-GraspNet conventions on the original network's saved predictions.

    python scripts/cgn_real_conventions.py DIR [DIR ...]

DIR holds ``predictions_*.npz`` written by NVIDIA's ``contact_graspnet/inference.py`` (``pred_grasps_cam``,
``scores``, ``contact_pts``: per-segment dicts, pickled; read here because the files are the user's own
evaluation data). For every grasp it checks that

* the pose is a rotation and the contact sits ``0.1034 m`` along the approach (``z``) from the pose origin,
  on the origin's ``x-z`` plane, with the offset ``w = 2 (t - c + 0.1034 a) . b`` one of the width bins;
* :func:`byogg.grasp.formats.cgn.from_cgn` -> :class:`GraspSet` -> :func:`to_cgn` gives the poses, contacts
  and scores back, and ``GraspSet.poses()`` is the original pose;
* the ``file`` generator reads the same file to the same grasps.

Prints one line per file and the largest deviations; exits 1 when a check fails.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from byogg.grasp.contact_graspnet.config import OFFSET_BIN_EDGES_M
from byogg.grasp.contact_graspnet.net import bin_values
from byogg.grasp.formats.cgn import from_cgn, to_cgn
from byogg.grasp.formats.file_generator import FileGraspsConfig, read_grasps_file

TOL_POSE = 1e-6  # the files are float32


def _merged(d: np.lib.npyio.NpzFile, key: str) -> list[np.ndarray]:
    v = d[key].item()
    return [np.asarray(v[k]) for k in sorted(v)]


def check_file(path: Path) -> dict[str, float]:
    d = np.load(path, allow_pickle=True)
    poses = [g.reshape(-1, 4, 4) for g in _merged(d, "pred_grasps_cam")]
    scores = [s.reshape(-1) for s in _merged(d, "scores")]
    contacts = [c.reshape(-1, 3) for c in _merged(d, "contact_pts")]
    T, s, c = np.concatenate(poses).astype(np.float64), np.concatenate(scores).astype(np.float64), np.concatenate(contacts).astype(np.float64)
    R = T[:, :3, :3]
    rel = c - T[:, :3, 3]
    along = np.einsum("ij,ij->i", rel, T[:, :3, 2])
    side = np.einsum("ij,ij->i", rel, T[:, :3, 1])
    w = -2 * np.einsum("ij,ij->i", rel, T[:, :3, 0])
    bins = bin_values(OFFSET_BIN_EDGES_M, "max", 0.08, 0.005).astype(np.float64)
    gs = from_cgn(T, s, c)
    back = to_cgn(gs)
    via_file = read_grasps_file(path, FileGraspsConfig(allow_pickle=True))
    out = {
        "grasps": float(len(T)),
        "segments": float(len(poses)),
        "rotation_err": float(np.abs(np.einsum("nij,nik->njk", R, R) - np.eye(3)).max()),
        "det_min": float(np.linalg.det(R).min()),
        "contact_along_approach_median_m": float(np.median(along)),
        "contact_along_approach_maxdev_m": float(np.abs(along - 0.1034).max()),
        "contact_off_plane_max_m": float(np.abs(side).max()),
        "offset_not_a_bin_max_m": float(np.abs(w[:, None] - bins[None, :]).min(axis=1).max()),
        "round_trip_pose_err": float(np.abs(back["pred_grasps_cam"] - T).max()),
        "graspset_pose_err": float(np.abs(gs.poses() - T).max()),
        "round_trip_contact_err_m": float(np.abs(back["contact_pts"] - c).max()),
        "round_trip_score_err": float(np.abs(back["scores"] - s).max()),
        "file_generator_pose_err": float(np.abs(via_file.poses() - T).max()) if len(via_file) == len(T) else float("inf"),
        "score_min": float(s.min()),
        "opening_max_m": float(gs.widths_m.max()),
    }
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", type=Path)
    args = ap.parse_args()
    files = sorted(f for d in args.dirs for f in d.glob("predictions_*.npz"))
    if not files:
        print("error: no predictions_*.npz in " + ", ".join(map(str, args.dirs)), file=sys.stderr)
        return 2
    worst: dict[str, float] = {}
    for f in files:
        r = check_file(f)
        print(f"{f.name}: {int(r['grasps'])} grasps in {int(r['segments'])} segments, contact along the approach "
              f"{r['contact_along_approach_median_m']:.6f} m (max dev {r['contact_along_approach_maxdev_m']:.1e}), "
              f"round trip pose {r['round_trip_pose_err']:.1e}, contact {r['round_trip_contact_err_m']:.1e}, "
              f"scores >= {r['score_min']:.3f}, openings <= {r['opening_max_m']:.4f} m")
        for k, v in r.items():
            worst[k] = max(worst.get(k, -np.inf), v) if k != "det_min" else min(worst.get(k, np.inf), v)
    print("worst over all files: " + ", ".join(f"{k} {v:.3g}" for k, v in worst.items() if k not in ("grasps", "segments")))
    ok = (
        worst["rotation_err"] < 1e-5 and worst["det_min"] > 0.9999 and worst["contact_along_approach_maxdev_m"] < 1e-5
        and worst["contact_off_plane_max_m"] < 1e-5 and worst["offset_not_a_bin_max_m"] < 1e-5
        and max(worst["round_trip_pose_err"], worst["graspset_pose_err"], worst["file_generator_pose_err"]) < TOL_POSE
        and worst["round_trip_contact_err_m"] < TOL_POSE and worst["round_trip_score_err"] < 1e-6
    )
    print("conventions hold" if ok else "CHECK FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
