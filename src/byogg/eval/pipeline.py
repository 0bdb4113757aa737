"""Quality of ``byogg run`` outputs against a sequence's ground truth.

Per run (the run folder and sequence contracts of docs/design.md, plus the simulator's ``truth/``):

* ``ate_m``: RMSE of camera positions of ``trajectory.txt`` against ``poses.txt`` re-based on
  the trigger frame F0, with no alignment (both live in F0's camera frame);
* ``contact_to_target_m``: distance from the selected grasp's contact point to the nearest
  visible surface point of the target object in F0 (``truth/seg`` + the recorded depth); an
  upper bound of the distance to the whole surface;
* ``triggered``: the distance trigger fired (``grasp_frame`` not null);
* ``in_limits``: the hand command is inside the Hannes command limits.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy.spatial import cKDTree

from byogg.errors import InputError
from byogg.eval.trajectory import ate
from byogg.hand.hannes import HannesHand
from byogg.io.calibration import read_intrinsics
from byogg.io.images import read_depth_png
from byogg.io.trajectory import read_tum

__all__ = ["RunQuality", "evaluate_run", "summarise"]


@dataclass(frozen=True)
class RunQuality:
    sequence: str
    status: str
    triggered: bool
    ate_m: float
    contact_to_target_m: float
    in_limits: bool
    n_grasps: int
    grasps_on_target: int


def _seg_path(seq: Path, frame: int) -> Path:
    return seq / "truth" / "seg" / f"{frame:06d}.png"


def evaluate_run(seq: str | Path, out: str | Path) -> RunQuality:
    """Compare the run in ``out`` with the ground truth of ``seq``.

    Raises:
        InputError: missing ground truth (poses.txt) or run outputs.
    """
    seq, out = Path(seq), Path(out)
    if not (seq / "poses.txt").is_file():
        raise InputError(f"{seq}: evaluation needs ground-truth poses.txt")
    res = json.loads((out / "result.json").read_text())
    fps = float(json.loads((seq / "meta.json").read_text()).get("fps", 30)) if (seq / "meta.json").is_file() else 30.0
    _, gt = read_tum(seq / "poses.txt")
    ts, est = read_tum(out / "trajectory.txt")
    f0 = res["trigger_frame"]
    ate_m = float("nan")
    if f0 is not None and len(ts):
        idx = np.round(ts * fps).astype(int)
        G = np.einsum("ij,njk->nik", np.linalg.inv(gt[f0]), gt[idx])
        ate_m = ate(est, G).rmse
    contact = float("nan")
    on_target = 0
    grasps = json.loads((out / "grasps.json").read_text())["grasps"]
    seg_p = _seg_path(seq, f0) if f0 is not None else None
    if seg_p is not None and seg_p.is_file() and (seq / "depth").is_dir():
        objs = json.loads((seq / "truth" / "objects.json").read_text())
        tid = int(objs["target_id"])
        seg = cv2.imread(str(seg_p), cv2.IMREAD_UNCHANGED)
        depth = read_depth_png(seq / "depth" / f"{f0:06d}.png")
        K = read_intrinsics(seq / "intrinsics.txt", size_wh=(depth.shape[1], depth.shape[0]))
        v, u = np.nonzero((seg == tid) & (depth > 0))
        if len(u):
            tree = cKDTree(K.unproject(np.stack([u, v], 1).astype(float), depth[v, u]))
            if res["selected"] is not None:
                contact = float(tree.query(np.asarray(res["selected"]["contact_m"]))[0])
            if grasps:
                d, _ = tree.query(np.array([g["contact_m"] for g in grasps]))
                on_target = int((d < 0.015).sum())
    hand = res.get("hand")
    in_limits = True
    if hand is not None:
        lim = HannesHand().limits  # the model's own command ranges (one source of truth)
        ranges = {"wps_cmd": lim.wps_cmd, "wfe_cmd": lim.wfe_cmd, "fingers_cmd": lim.fingers_cmd}
        in_limits = all(isinstance(hand[k], int) and lo <= hand[k] <= hi for k, (lo, hi) in ranges.items())
    return RunQuality(
        sequence=str(seq),
        status=res["status"],
        triggered=res["grasp_frame"] is not None,
        ate_m=ate_m,
        contact_to_target_m=contact,
        in_limits=in_limits,
        n_grasps=len(grasps),
        grasps_on_target=on_target,
    )


def summarise(runs: list[RunQuality], *, contact_tol_m: float = 0.015) -> dict[str, Any]:
    """Aggregate figures of the issue's acceptance criteria."""
    n = len(runs)
    ates = np.array([r.ate_m for r in runs if np.isfinite(r.ate_m)])
    contacts = np.array([r.contact_to_target_m for r in runs])
    return {
        "n_sequences": n,
        "ate_median_m": float(np.median(ates)) if ates.size else None,
        "ate_max_m": float(ates.max()) if ates.size else None,
        "contact_within_tol_fraction": float(np.mean(np.nan_to_num(contacts, nan=np.inf) < contact_tol_m)) if n else None,
        "contact_tol_m": contact_tol_m,
        "trigger_fired_fraction": float(np.mean([r.triggered for r in runs])) if n else None,
        "all_commands_in_limits": all(r.in_limits for r in runs),
        "grasps_median": float(np.median([r.n_grasps for r in runs])) if n else None,
        "grasps_on_target_median": float(np.median([r.grasps_on_target for r in runs])) if n else None,
        "statuses": {s: sum(r.status == s for r in runs) for s in sorted({r.status for r in runs})},
        "runs": [asdict(r) for r in runs],
    }
