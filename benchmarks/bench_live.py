"""The live path without hardware (``byogg live --camera sim --emg sim --hand sim``): latency, drops, GSR, replay.

It runs ``byogg live --camera sim --emg sim --hand sim --trials N --record R --view rerun:R/view.rrd``
in a fresh process (the study's pipeline, trigger and controller, which ``--trials`` takes: sensor depth), in
real time at 30 fps (after timing the sim camera's read, the world's advance and render, at 320x240 and
640x480), then reads ``R/session.json`` (``loop_ms`` and ``capture_to_command_ms`` as p50/p99, frames
received / processed / dropped) and ``R/trials.csv`` (GSR); runs ``byogg sim trials`` on the same trials (the
default study's first N: its first subjects, the palm camera at the live session's 320x240) and compares the
GSR and each trial's outcome; and replays every recorded attempt with ``byogg run R --config
R/attempts/NNN/config.toml`` to check that it makes the same decisions (status, trigger, reference and grasp
frames, selected grasp). All three run one copy of ``src/`` taken at the start (the files not committed yet
are listed in the result). The machine's load average before and after each run is recorded with the figures.
Results go to ``benchmarks/results/bench_live.json``.

Usage::

    python benchmarks/bench_live.py [--trials 10] [--keep DIR] [--study-csv STUDY/trials.csv]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import write_result  # noqa: E402

from byogg.eval.trials import read_trials, summary_table  # noqa: E402
from byogg.io.trials_csv import read_csv_table  # noqa: E402
from byogg.live.sim import SimRig, SimWorldConfig, live_study, sim_components  # noqa: E402

_DECISIONS = ("status", "trigger_frame", "reference_frame", "grasp_frame")


def _byogg(*args: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "byogg.cli.main", *args], env=env, capture_output=True, text=True)


def _replays(rec: Path, env: dict[str, str], work: Path) -> dict:
    """Every recorded attempt replayed with ``byogg run``: how many make the same decisions; the errors."""
    same = n = 0
    errors = []
    for attempt in sorted((rec / "attempts").iterdir()):
        if not (attempt / "config.toml").is_file():
            continue
        out = work / f"replay_{attempt.name}"
        done = _byogg("run", str(rec), "--config", str(attempt / "config.toml"), "--out", str(out), env=env)
        n += 1
        if done.returncode != 0:
            errors.append(f"{attempt.name}: {(done.stderr.strip().splitlines() or ['?'])[-1]}")
            continue
        live, again = (json.loads((d / "result.json").read_text()) for d in (attempt, out))
        same += all(live.get(k) == again.get(k) for k in _DECISIONS) and (live["selected"] or {}).get(
            "index"
        ) == (again["selected"] or {}).get("index")
    return {"attempts": n, "same_decisions": same, "errors": errors}


def _study(n_trials: int, env: dict[str, str], work: Path) -> Path:
    """``byogg sim trials`` on the trials of ``byogg live --trials n_trials`` (the default study's first ones: its
    first subjects, every trial of theirs) with the palm camera the live world renders; its trials.csv."""
    study = live_study(SimWorldConfig())  # the live world's study: the camera scaled to the rendered size
    per_subject = study.study.trials_per_object * len(study.study.objects)
    cam = study.trial.camera
    sets = [f"trial.camera.{k}={getattr(cam, k)!r}" for k in ("fx", "fy", "cx", "cy", "width_px", "height_px")]
    out = work / "study"
    done = _byogg("sim", "trials", "--method", "byogg", "--subjects", str(-(-n_trials // per_subject)),
                  "--trials-per-object", str(study.study.trials_per_object), "--out", str(out), "--no-progress",
                  *[a for kv in sets for a in ("--set", kv)], env=env)
    if done.returncode != 0:
        raise SystemExit(f"byogg sim trials failed (exit {done.returncode}): {done.stderr.strip()[-500:]}")
    return out / "trials.csv"


def _render_cost(size_wh: tuple[int, int], n_reads: int = 150) -> dict[str, float]:
    """``camera.read`` of the sim camera (the world's advance and the render), on a clock moved 1/30 s per read
    (no wait for the frame slot), the first trial's first seconds; p50/p90 in ms over the reads after ten."""
    rig = SimRig(SimWorldConfig(trials=1, size_wh=size_wh))
    cam, emg, hand = sim_components(rig)
    t = [1000.0]
    clock = lambda: t[0]  # noqa: E731
    cam.open(clock)
    emg.open(clock)
    hand.connect()
    reads = []
    try:
        for _ in range(n_reads):
            t[0] += 1.0 / 30.0
            t0 = time.perf_counter()
            cam.read(0.5)
            reads.append(time.perf_counter() - t0)
            emg.read()
    finally:
        hand.close()
        emg.close()
        cam.close()
    p50, p90 = np.percentile(1e3 * np.asarray(reads[10:]), [50, 90])
    return {"p50_ms": float(p50), "p90_ms": float(p90)}


def _rows(path: Path, n_trials: int) -> dict[int, dict[str, str]]:
    header, data = read_csv_table(path)
    rows = {int(r["trial"]): r for r in (dict(zip(header, d, strict=True)) for d in data)}
    return {k: rows[k] for k in sorted(rows) if k <= n_trials}


def _gsr(path: Path, n_trials: int) -> dict:
    (row,) = summary_table([t for t in read_trials(path) if int(t.trial) <= n_trials])
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--keep", type=Path, default=None,
                    help="Keep the recording, the replays and the study in this (new) folder.")
    ap.add_argument("--study-csv", type=Path, default=None,
                    help="The trials.csv of a `byogg sim trials` run of the same trials (as _study runs it), "
                    "instead of running it here.")
    args = ap.parse_args()
    repo = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        # the live run, the study and the replays run one copy of the code (others may edit the tree meanwhile)
        shutil.copytree(repo / "src" / "byogg", work / "src" / "byogg", ignore=shutil.ignore_patterns("__pycache__"))
        uncommitted = subprocess.run(["git", "status", "--porcelain", "--", "src"], cwd=repo, capture_output=True,
                                     text=True).stdout.splitlines()
        env = dict(os.environ, PYTHONPATH=f"{work / 'src'}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
        env.setdefault("MUJOCO_GL", "egl")
        rec = work / "R"
        render = {"load_average_1min": os.getloadavg()[0],
                  **{f"{w}x{h}": _render_cost((w, h)) for w, h in ((320, 240), (640, 480))}}
        load_before = os.getloadavg()
        t0 = time.perf_counter()
        done = _byogg("live", "--camera", "sim", "--emg", "sim", "--hand", "sim", "--trials", str(args.trials),
                      "--record", str(rec), "--view", f"rerun:{rec}/view.rrd", "--no-status", env=env)
        wall_s = time.perf_counter() - t0
        load_after = os.getloadavg()
        if done.returncode != 0:
            raise SystemExit(f"byogg live failed (exit {done.returncode}): {done.stderr.strip()[-500:]}")
        session = json.loads((rec / "session.json").read_text())
        live_row = _gsr(rec / "trials.csv", args.trials)
        replay = _replays(rec, env, work)
        study_load_before = os.getloadavg()
        t1 = time.perf_counter()
        study_csv = args.study_csv or _study(args.trials, env, work)
        study_wall_s = time.perf_counter() - t1
        study_load_after = os.getloadavg()
        study_row = _gsr(study_csv, args.trials)
        live_rows, study_rows = _rows(rec / "trials.csv", args.trials), _rows(study_csv, args.trials)
        differ = [{"trial": k, "object": live_rows[k]["object"],
                   "live": [live_rows[k]["outcome"], live_rows[k]["failure_reason"]],
                   "study": [study_rows[k]["outcome"], study_rows[k]["failure_reason"]]}
                  for k in live_rows if live_rows[k]["outcome"] != study_rows.get(k, {}).get("outcome")]
        result = {
            "config": {"trials": args.trials, "depth": "sensor", "fps": 30, "size_wh": [320, 240],
                       "command": "byogg live --camera sim --emg sim --hand sim --trials N --record R "
                                  "--view rerun:R/view.rrd --no-status"},
            "load_average_1min": {"before": load_before[0], "after": load_after[0]},
            "wall_s": wall_s,
            "loop_ms": session["loop_ms"],
            "capture_to_command_ms": session["capture_to_command_ms"],
            "frames": session["frames"],
            "frames_skipped": session.get("frames_skipped"),
            "safe_states": [s["reason"] for s in session["safe_states"]],
            "gsr": live_row["gsr_overall"],  # successes / trials
            "trials": live_row,
            "study": {"gsr": study_row["gsr_overall"], "trials": study_row, "wall_s": study_wall_s,
                      "load_average_1min": {"before": study_load_before[0], "after": study_load_after[0]}},
            "gsr_difference": live_row["gsr_overall"] - study_row["gsr_overall"],
            "outcomes_that_differ": differ,
            "live_failures": {k: r["failure_reason"] for k, r in live_rows.items() if r["outcome"] != "success"},
            "replay": replay,
            "view_rrd_mb": (rec / "view.rrd").stat().st_size / 2**20,
            "sim_camera_read_ms": render,
            "source_uncommitted": uncommitted,  # files of src/ that differ from the commit (the copy run had them)
        }
        if args.keep is not None:
            shutil.copytree(work, args.keep)
    path = write_result("bench_live", result)
    print(json.dumps({k: result[k] for k in ("loop_ms", "capture_to_command_ms", "frames", "gsr", "study",
                                             "outcomes_that_differ", "replay")}))
    print(f"-> {path}")


if __name__ == "__main__":
    main()
