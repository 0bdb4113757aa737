"""The approach figures of a set of runs against their sequences' ground truth: ATE, the distance trigger, the contact.

For every sequence ``SEQS/<name>`` that has a run folder ``RUNS/<name>`` (``byogg run SEQS/<name> --out
RUNS/<name>``; the run contract of docs/design.md), with the sequence's ``poses.txt`` and
``truth/objects.json`` (``byogg synth sequences`` writes them, either renderer):

* **ATE**: RMSE of the run's camera positions (``trajectory.txt``) against ``poses.txt`` re-based on the
  trigger frame F0, no alignment (both in F0's camera frame), metres (:func:`byogg.eval.pipeline.evaluate_run`);
* **trigger**: the distance trigger fired (the run's ``grasp_frame`` is not null);
* **on target**: distance from the selected grasp's contact point (``result.json`` ``selected.contact_m``, F0's
  camera frame) to the nearest visible surface point of the target in F0 (``truth/seg`` and the depth,
  :func:`~byogg.eval.pipeline.evaluate_run`'s ``contact_to_target_m``); within ``--tol`` (1.5 cm) counts;
* **intended contact**: distance from that contact point to the target's intended contact point, where the
  simulated user's approach axis meets the target (``truth/objects.json`` ``grasp.contact_point_m``, moved from
  the sequence's world, frame 0's camera, into F0's); within ``--tol`` counts. The grasp's contact point is a
  fingertip's (the grasp convention of :class:`byogg.types.GraspSet`), so on an object wider than the
  tolerance it lies beside the approach axis even when the grasp is the intended one.

A run without a selected grasp counts as off target (distances NaN in the table).

Prints a per-sequence table and the summary (median ATE over the runs that have one, the fractions that
triggered and that selected a contact within the tolerance, over all runs); ``--json`` writes both.

    python scripts/eval_approaches.py data/pyb4242 runs/pyb4242
    python scripts/eval_approaches.py data/pyb4242 runs/pyb4242 --tol 0.015 --json runs/pyb4242/approaches.json
"""

import argparse
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from byogg.eval.pipeline import evaluate_run
from byogg.io.trajectory import read_tum


@dataclass(frozen=True)
class Approach:
    """One run's figures (metres; NaN where the run has none)."""

    sequence: str
    target: str
    status: str
    trigger_frame: int | None
    grasp_frame: int | None
    n_frames: int
    tracked_fraction: float
    ate_m: float
    triggered: bool
    contact_to_target_m: float
    on_target: bool
    contact_error_m: float
    on_intended: bool


def intended_contact_in_f0(seq: Path, f0: int) -> np.ndarray:
    """The target's intended contact point in F0's camera frame (3,), metres."""
    objs = json.loads((seq / "truth" / "objects.json").read_text())
    _, gt = read_tum(seq / "poses.txt")
    p_world = np.r_[np.asarray(objs["grasp"]["contact_point_m"], dtype=np.float64), 1.0]
    return (np.linalg.inv(gt[f0]) @ p_world)[:3]


def evaluate(seq: Path, run: Path, tol_m: float) -> Approach:
    res = json.loads((run / "result.json").read_text())
    meta = json.loads((seq / "meta.json").read_text()) if (seq / "meta.json").is_file() else {}
    q = evaluate_run(seq, run)
    f0 = res["trigger_frame"]
    err = float("nan")
    if f0 is not None and res["selected"] is not None:
        err = float(np.linalg.norm(np.asarray(res["selected"]["contact_m"]) - intended_contact_in_f0(seq, f0)))
    n_proc = int(res.get("n_processed", 0))
    lost = len(res.get("tracking_lost_frames", []))
    return Approach(sequence=seq.name, target=str(meta.get("target", "")), status=res["status"], trigger_frame=f0,
                    grasp_frame=res["grasp_frame"], n_frames=int(res["n_frames"]),
                    tracked_fraction=(n_proc - lost) / n_proc if n_proc else float("nan"), ate_m=q.ate_m,
                    triggered=q.triggered, contact_to_target_m=q.contact_to_target_m,
                    on_target=bool(np.isfinite(q.contact_to_target_m) and q.contact_to_target_m < tol_m),
                    contact_error_m=err, on_intended=bool(np.isfinite(err) and err < tol_m))


def summarise(rows: list[Approach], tol_m: float) -> dict:
    ates = np.array([r.ate_m for r in rows if np.isfinite(r.ate_m)])
    n = len(rows)
    return {
        "n_runs": n,
        "ate_median_m": float(np.median(ates)) if ates.size else None,
        "ate_max_m": float(ates.max()) if ates.size else None,
        "n_with_ate": int(ates.size),
        "trigger_fraction": float(np.mean([r.triggered for r in rows])) if n else None,
        "on_target_fraction": float(np.mean([r.on_target for r in rows])) if n else None,
        "on_intended_contact_fraction": float(np.mean([r.on_intended for r in rows])) if n else None,
        "contact_tol_m": tol_m,
        "contact_to_target_median_m": _nanmedian([r.contact_to_target_m for r in rows]),
        "contact_error_median_m": _nanmedian([r.contact_error_m for r in rows]),
    }


def _nanmedian(x: list[float]) -> float | None:
    a = np.asarray(x, dtype=np.float64)
    return float(np.median(a[np.isfinite(a)])) if np.isfinite(a).any() else None


def _cm(x: float) -> str:
    return f"{100 * x:7.2f}" if np.isfinite(x) else "      -"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("seqs", type=Path, help="folder of sequence folders")
    ap.add_argument("runs", type=Path, help="folder of run folders, one per sequence, named as the sequence")
    ap.add_argument("--tol", type=float, default=0.015, help="contact tolerance, metres (default 0.015)")
    ap.add_argument("--json", type=Path, default=None, help="write the table and the summary here")
    args = ap.parse_args(argv)
    if not args.seqs.is_dir() or not args.runs.is_dir():
        print(f"eval_approaches: error: {args.seqs if not args.seqs.is_dir() else args.runs}: not a folder",
              file=sys.stderr)
        return 2
    pairs = [(s, args.runs / s.name) for s in sorted(p for p in args.seqs.iterdir() if (p / "poses.txt").is_file())]
    missing = [s.name for s, r in pairs if not (r / "result.json").is_file()]
    pairs = [(s, r) for s, r in pairs if (r / "result.json").is_file()]
    if not pairs:
        print(f"eval_approaches: error: no run in {args.runs} for a sequence of {args.seqs}", file=sys.stderr)
        return 2
    rows = [evaluate(s, r, args.tol) for s, r in pairs]
    print(f"{'sequence':<14} {'target':<16} {'status':<14} {'F0':>3} {'end':>4} {'track':>6} {'ATE cm':>7} "
          f"{'trig':>4} {'surf cm':>7} {'intended cm':>11}")
    for r in rows:
        f0 = r.trigger_frame if r.trigger_frame is not None else "-"
        end = r.grasp_frame if r.grasp_frame is not None else "-"
        print(f"{r.sequence:<14} {r.target[:16]:<16} {r.status[:14]:<14} {f0:>3} {end:>4} {r.tracked_fraction:6.2f} "
              f"{_cm(r.ate_m)} {'yes' if r.triggered else 'no':>4} {_cm(r.contact_to_target_m)} "
              f"{_cm(r.contact_error_m):>11}")
    s = summarise(rows, args.tol)
    med = f"{100 * s['ate_median_m']:.2f} cm" if s["ate_median_m"] is not None else "-"
    print(f"\n{s['n_runs']} runs: median ATE {med} ({s['n_with_ate']} with a trajectory); distance trigger fired in "
          f"{sum(r.triggered for r in rows)}/{s['n_runs']}; selected contact within {100 * args.tol:.1f} cm of the "
          f"target's surface in {sum(r.on_target for r in rows)}/{s['n_runs']}, of the intended contact in "
          f"{sum(r.on_intended for r in rows)}/{s['n_runs']}")
    if missing:
        print(f"({len(missing)} sequences without a run: {', '.join(missing)})")
    if args.json is not None:
        args.json.write_text(json.dumps({"summary": s, "runs": [asdict(r) for r in rows], "missing_runs": missing},
                                        indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
