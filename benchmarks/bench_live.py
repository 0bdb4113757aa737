"""The live path without hardware (``byogg live --camera sim --emg sim --hand sim``): latency, drops, GSR, replay.

It runs ``byogg live --camera sim --emg sim --hand sim --trials N --record R --view rerun:R/view.rrd``
in a fresh process (sensor depth, the defaults otherwise), in real time at 30 fps, then reads
``R/session.json`` (``loop_ms`` and ``capture_to_command_ms`` as p50/p99, frames received / processed /
dropped) and ``R/trials.csv`` (GSR), and replays every recorded attempt with
``byogg run R --config R/attempts/NNN/config.toml`` to check that it makes the same decisions (status,
trigger, reference and grasp frames, selected grasp). The machine's load average before and after is
recorded with the figures. Results go to ``benchmarks/results/bench_live.json``.

Usage::

    python benchmarks/bench_live.py [--trials 10] [--keep DIR]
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

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import write_result  # noqa: E402

from byogg.eval.trials import read_trials, summary_table  # noqa: E402

_DECISIONS = ("status", "trigger_frame", "reference_frame", "grasp_frame")


def _byogg(*args: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "byogg.cli.main", *args], env=env, capture_output=True, text=True)


def _replays(rec: Path, env: dict[str, str], work: Path) -> dict[str, int]:
    same = n = 0
    for attempt in sorted((rec / "attempts").iterdir()):
        if not (attempt / "config.toml").is_file():
            continue
        out = work / f"replay_{attempt.name}"
        done = _byogg("run", str(rec), "--config", str(attempt / "config.toml"), "--out", str(out), env=env)
        if done.returncode != 0:
            raise RuntimeError(f"replay of {attempt}: {done.stderr.strip().splitlines()[-1:]}")
        live, again = (json.loads((d / "result.json").read_text()) for d in (attempt, out))
        n += 1
        same += all(live.get(k) == again.get(k) for k in _DECISIONS) and (live["selected"] or {}).get(
            "index"
        ) == (again["selected"] or {}).get("index")
    return {"attempts": n, "same_decisions": same}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--keep", type=Path, default=None, help="Keep the recording in this (new) folder.")
    args = ap.parse_args()
    src = Path(__file__).resolve().parents[1] / "src"
    env = dict(os.environ, PYTHONPATH=f"{src}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    env.setdefault("MUJOCO_GL", "egl")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        rec = work / "R"
        load_before = os.getloadavg()
        t0 = time.perf_counter()
        done = _byogg("live", "--camera", "sim", "--emg", "sim", "--hand", "sim", "--trials", str(args.trials),
                      "--record", str(rec), "--view", f"rerun:{rec}/view.rrd", "--no-status", env=env)
        wall_s = time.perf_counter() - t0
        load_after = os.getloadavg()
        if done.returncode != 0:
            raise SystemExit(f"byogg live failed (exit {done.returncode}): {done.stderr.strip()[-500:]}")
        session = json.loads((rec / "session.json").read_text())
        (row,) = summary_table(read_trials(rec / "trials.csv"))
        replay = _replays(rec, env, work)
        result = {
            "config": {"trials": args.trials, "depth": "sensor", "fps": 30, "size_wh": [320, 240]},
            "load_average_1min": {"before": load_before[0], "after": load_after[0]},
            "wall_s": wall_s,
            "loop_ms": session["loop_ms"],
            "capture_to_command_ms": session["capture_to_command_ms"],
            "frames": session["frames"],
            "gsr": row["gsr_overall"],  # successes / trials
            "trials": row,
            "replay": replay,
            "view_rrd_mb": (rec / "view.rrd").stat().st_size / 2**20,
        }
        if args.keep is not None:
            shutil.copytree(rec, args.keep)
    path = write_result("bench_live", result)
    print(json.dumps({k: result[k] for k in ("loop_ms", "capture_to_command_ms", "frames", "gsr", "replay")}))
    print(f"-> {path}")


if __name__ == "__main__":
    main()
