"""Throughput of a simulated study with the local and the ray executor, 1 and 2 workers (:mod:`byogg.parallel`).

Each configuration runs the same study (B-SSC, ``--trials`` trials at 320x240 on two objects) with
:func:`byogg.sim.trials.run_study` in a fresh process: ``local`` with 1 or 2 spawned processes, ``ray``
with a local cluster of 1 or 2 CPUs started for the run (127.0.0.1, no dashboard, no usage statistics)
and one task per trial. The timer holds what a user waits for: ``run_study`` from the call to the rows,
the pool's spawn or the cluster's start and stop included (the interpreter and the imports are not).
``first_trial_s`` is the time to the first trial's part file (start-up and one trial); ``steady`` is the
rate between the first and the last part file (the trials alone, start-up and stop left out).
Rounds interleave the configurations; the median of the rounds is reported, with the load average
before and after each run. The rows (``wall_s`` aside) must be identical in every run; the script
checks it. Results: ``benchmarks/results/bench_cluster.json``.

Usage::

    python benchmarks/bench_cluster.py [--trials 20] [--rounds 2] [--size 320]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import write_result  # noqa: E402

CONFIGS = (("local", 1), ("local", 2), ("ray", 1), ("ray", 2))

_CHILD = r"""
import json, sys, time
from byogg.geometry.camera import HANNES_640x480
from byogg.parallel import ExecutorConfig
from byogg.sim.trials import StudyConfig, StudySettings, TrialConfig, run_study

kind, workers, trials, size, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
cfg = StudyConfig(
    study=StudySettings(method="b-ssc", objects=("baseball", "small_box"), subjects=trials // 2,
                        trials_per_object=1, seed=5, workers=workers),
    trial=TrialConfig(camera=HANNES_640x480.scaled(size, size * 3 // 4)),
)
if __name__ == "__main__":
    t0, w0 = time.perf_counter(), time.time()
    path, rows = run_study(cfg, out, progress=False, executor=ExecutorConfig(kind=kind, workers=workers))
    wall = time.perf_counter() - t0
    ends = sorted(p.stat().st_mtime for p in (path.parent / "parts").glob("trial_*.json"))
    print(json.dumps({"wall_s": wall, "n": len(rows), "csv": str(path), "first_trial_s": ends[0] - w0,
                      "steady_trials_per_s": (len(ends) - 1) / (ends[-1] - ends[0])}))
"""


def _load() -> float:
    return os.getloadavg()[0]


def _rows(path: str) -> list[dict]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r.pop("wall_s")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20, help="trials per study (even)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--size", type=int, default=320, help="camera width (px)")
    args = ap.parse_args()
    src = Path(__file__).resolve().parents[1] / "src"
    env = dict(os.environ, PYTHONPATH=f"{src}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
               MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), RAY_USAGE_STATS_ENABLED="0",
               RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER="0")
    runs: dict[str, list[dict]] = {f"{k}_{w}": [] for k, w in CONFIGS}
    reference = None
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "child.py"
        script.write_text(_CHILD)
        for r in range(args.rounds):
            for kind, workers in CONFIGS:
                out = Path(tmp) / f"{kind}{workers}_{r}"
                before = _load()
                res = subprocess.run([sys.executable, str(script), kind, str(workers), str(args.trials),
                                      str(args.size), str(out)], env=env, capture_output=True, text=True, check=False)
                if res.returncode:
                    sys.exit(f"{kind} x{workers} failed:\n{res.stderr[-3000:]}")
                got = json.loads(res.stdout.strip().splitlines()[-1])
                rows = _rows(got["csv"])
                reference = reference or rows
                if rows != reference:
                    sys.exit(f"{kind} x{workers}: rows differ from the first run's")
                runs[f"{kind}_{workers}"].append({"wall_s": got["wall_s"], "first_trial_s": got["first_trial_s"],
                                                  "steady_trials_per_s": got["steady_trials_per_s"],
                                                  "load_before": before, "load_after": _load()})
                print(f"round {r}: {kind} x{workers}: {got['wall_s']:.1f} s, {args.trials / got['wall_s']:.2f} trials/s, "
                      f"first trial at {got['first_trial_s']:.1f} s, steady {got['steady_trials_per_s']:.2f} trials/s "
                      f"(load {before:.1f} -> {_load():.1f})", flush=True)
    summary = {}
    for name, rs in runs.items():
        wall = float(np.median([x["wall_s"] for x in rs]))
        first = float(np.median([x["first_trial_s"] for x in rs]))
        steady = float(np.median([x["steady_trials_per_s"] for x in rs]))
        summary[name] = {"wall_s_median": wall, "trials_per_s": args.trials / wall, "first_trial_s_median": first,
                         "steady_trials_per_s_median": steady,
                         "load": [min(x["load_before"] for x in rs), max(x["load_after"] for x in rs)]}
        print(f"{name:8s} median {wall:6.1f} s  {args.trials / wall:5.2f} trials/s  first trial {first:5.1f} s  "
              f"steady {steady:5.2f} trials/s")
    path = write_result("bench_cluster", {"config": vars(args), "rows_identical": True, "summary": summary,
                                          "runs": runs})
    print(f"written: {path}")


if __name__ == "__main__":
    main()
