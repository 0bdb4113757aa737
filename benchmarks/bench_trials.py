"""Wall time of closed-loop simulated user trials (``byogg sim trials``, :mod:`byogg.sim.trials`), start-up included.

For each method (byogg with ``--depth sensor``, CC-SSC, B-SSC) it runs ``byogg sim trials`` with
2 subjects x 2 trials on the paper's five objects (20 trials per method) on ``--workers`` processes
(default 2) in a fresh process (interpreter start, imports, worker spawn, GL contexts inside the timer),
and reports the wall time, seconds per trial and the GSR / AGT of that small run. Results go to
``benchmarks/results/bench_trials.json`` with machine, commit and versions.

Usage::

    python benchmarks/bench_trials.py [--workers 2] [--subjects 2] [--trials-per-object 2] [--methods byogg,cc-ssc,b-ssc]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import write_result  # noqa: E402

from byogg.eval.trials import read_trials, summary_table  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--subjects", type=int, default=2)
    ap.add_argument("--trials-per-object", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--methods", default="byogg,cc-ssc,b-ssc")
    args = ap.parse_args()
    src = Path(__file__).resolve().parents[1] / "src"
    env = dict(os.environ, PYTHONPATH=f"{src}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    out: dict = {"config": vars(args), "methods": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for m in args.methods.split(","):
            d = Path(tmp) / m
            cmd = [
                sys.executable,
                "-m",
                "byogg.cli.main",
                "sim",
                "trials",
                "--method",
                m,
                "--subjects",
                str(args.subjects),
                "--trials-per-object",
                str(args.trials_per_object),
                "--seed",
                str(args.seed),
                "--out",
                str(d),
                "--workers",
                str(args.workers),
                "--no-progress",
            ]
            if m == "byogg":
                cmd += ["--depth", "sensor"]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, env=env)
            wall = time.perf_counter() - t0
            trials = read_trials(d / "trials.csv")
            s = summary_table(trials)[0]
            out["methods"][m] = {
                "wall_s": wall,
                "n_trials": len(trials),
                "s_per_trial": wall / len(trials),
                "gsr": s["gsr_overall"],
                "agt_mean_s": s["agt_mean_s"],
            }
            print(
                f"{m}: {len(trials)} trials in {wall:.1f} s ({wall / len(trials):.2f} s/trial), GSR {s['gsr_overall']:.2f}, "
                f"AGT {s['agt_mean_s']:.2f} s",
                flush=True,
            )
    p = write_result("bench_trials", out)
    print(f"results: {p}")


if __name__ == "__main__":
    main()
