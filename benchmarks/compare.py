"""A/B speed comparison: the working tree against a git revision, interleaved on this machine.

Machines here are noisy (other work shares the cores, and its load changes within minutes), so a
figure measured today is not comparable with one recorded last week. What is evidence is a ratio
measured in one run: each benchmark runs ``--rounds`` times for each side, the sides alternating
(A B, B A, A B, ...) so that a change in the machine's load hits both, and every round gives one
ratio ``new / base`` per metric. The report is the geometric mean of the rounds' ratios with a 95 %
confidence interval (Student t on the log ratios); a ratio below 1 means the working tree is faster.

Both sides run the *working tree's* benchmark script (one measurement harness), with ``byogg``
imported from each side's ``src/`` (``PYTHONPATH``); the base side is a ``git worktree`` of REV
(made under ``--worktrees``, kept for the next run). A benchmark whose script does not run against
the base's API is reported as failed for that side, with its last error line.

The ``pipeline_sequences`` benchmark runs ``bench_pipeline.py`` on MuJoCo approaches (``--sequences-dir``;
by default ``--n-sequences`` of them made once with the working tree's ``byogg synth sequences --seed
--sequences-seed`` under ``--worktrees`` and reused), the same folders for both sides.

Usage::

    python benchmarks/compare.py --base REV [--bench pipeline --bench depth_tiny] [--rounds 5]
    python benchmarks/compare.py --base REV --bench pipeline_sequences [--sequences-dir DIR]

Writes ``benchmarks/results/compare.json`` (both commits, the machine, the load before and after,
every round's values and the ratios).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, metadata  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Bench:
    """One benchmark as the comparison runs it: its script, quick arguments and the metrics to compare."""

    script: str
    args: tuple[str, ...]
    metrics: tuple[str, ...]  # dotted paths into the script's result JSON (lower is better)


_PIPELINE_METRICS = ("approach_loop_odometry_plus_selection.median_ms", "approach_loop_odometry_plus_selection.p95_ms",
                     "approach_loop_cpu.median_ms", "approach_loop_cpu.p95_ms", "pointcloud.median_ms",
                     "grasps.median_ms", "trigger_to_grasps.median_ms", "trigger_to_grasps_cpu.median_ms")
SEQUENCES = "{sequences}"  # in a Bench's args: the folder of sequences (compare's --sequences-dir)

BENCHES: dict[str, Bench] = {
    "pipeline": Bench("bench_pipeline.py", ("--sequences", "3", "--frames", "40"), _PIPELINE_METRICS),
    "pipeline_sequences": Bench("bench_pipeline.py", ("--sequences-dir", SEQUENCES, "--sequences", "4",
                                                      "--frames", "40"), _PIPELINE_METRICS),
    "depth_tiny": Bench("bench_depth_tiny.py", ("--repeat", "30", "--warmup", "3"),
                        ("predict.median_ms", "network_only.median_ms")),
    "executable_mask": Bench("bench_executable_mask.py", ("--repeat", "100",),
                             ("camera.median_ms", "forearm_swing.median_ms")),
}


def _git(*args: str, cwd: Path = ROOT) -> str:
    out = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"compare: git {' '.join(args)}: {out.stderr.strip().splitlines()[-1] if out.stderr.strip() else 'failed'}")
    return out.stdout.strip()


def base_worktree(rev: str, root: Path) -> tuple[Path, str]:
    """A worktree of ``rev`` under ``root`` (made once per commit, reused). Returns (path, full sha)."""
    sha = _git("rev-parse", "--verify", f"{rev}^{{commit}}")
    path = root / f"byogg-{sha[:12]}"
    if not (path / "src" / "byogg").is_dir():
        root.mkdir(parents=True, exist_ok=True)
        _git("worktree", "add", "--detach", str(path), sha)
    return path, sha


def dig(data: dict[str, Any], dotted: str) -> float:
    """The number at a dotted path of a result JSON (KeyError naming the path when absent)."""
    x: Any = data
    for key in dotted.split("."):
        if not isinstance(x, dict) or key not in x:
            raise KeyError(dotted)
        x = x[key]
    return float(x)


def mujoco_sequences(root: Path, n: int, seed: int) -> Path:
    """``n`` MuJoCo approaches of ``byogg synth sequences --seed seed`` (the working tree's), made once under ``root``."""
    out = root / f"sequences-mujoco-{seed}-{n}"
    if not out.is_dir():
        part = out.with_name(out.name + ".partial")
        shutil.rmtree(part, ignore_errors=True)
        root.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
        proc = subprocess.run([sys.executable, "-m", "byogg.cli.main", "synth", "sequences", "--n", str(n),
                               "--seed", str(seed), "--out", str(part), "--no-progress"],
                              env=env, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            lines = (proc.stderr or proc.stdout).strip().splitlines()
            raise SystemExit(f"compare: byogg synth sequences: {lines[-1] if lines else proc.returncode}")
        part.rename(out)
    return out


def run_once(bench: Bench, src: Path, tmp: Path, sequences: Path | None = None) -> dict[str, float] | str:
    """Run one benchmark with ``byogg`` from ``src``; its metrics, or the error's last line."""
    out = tmp / f"{bench.script}.{time.monotonic_ns()}.json"
    env = dict(os.environ, PYTHONPATH=str(src), BYOGG_BENCH_RESULT=str(out))
    args = [str(sequences) if a == SEQUENCES else a for a in bench.args]
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / bench.script), *args],
                          cwd=tmp, env=env, capture_output=True, text=True, check=False)
    if proc.returncode != 0 or not out.is_file():
        lines = (proc.stderr or proc.stdout).strip().splitlines()
        return lines[-1] if lines else f"exit {proc.returncode}"
    data = json.loads(out.read_text())
    try:
        return {m: dig(data, m) for m in bench.metrics}
    except KeyError as e:
        return f"metric {e.args[0]} missing from the result"


def ratio_ci(new: list[float], base: list[float]) -> dict[str, float]:
    """Geometric mean of per-round ratios new/base with a 95 % t interval on the log ratios."""
    logs = np.log(np.asarray(new, dtype=float) / np.asarray(base, dtype=float))
    mean = float(logs.mean())
    if logs.size < 2:
        return {"ratio": math.exp(mean), "ci95": [math.nan, math.nan], "rounds": int(logs.size)}
    half = float(stats.t.ppf(0.975, logs.size - 1) * logs.std(ddof=1) / math.sqrt(logs.size))
    return {"ratio": math.exp(mean), "ci95": [math.exp(mean - half), math.exp(mean + half)], "rounds": int(logs.size)}


def compare(names: list[str], base_src: Path, rounds: int, sequences: Path | None = None) -> dict[str, Any]:
    """Interleaved rounds for each benchmark; per metric the two sides' values and the ratio."""
    sides = {"new": ROOT / "src", "base": base_src}
    report: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="byogg-compare-") as tmp_s:
        tmp = Path(tmp_s)
        for name in names:
            bench = BENCHES[name]
            values: dict[str, list[dict[str, float]]] = {"new": [], "base": []}
            errors: dict[str, str] = {}
            for r in range(rounds):
                order = ("new", "base") if r % 2 == 0 else ("base", "new")
                for side in order:
                    got = run_once(bench, sides[side], tmp, sequences)
                    if isinstance(got, str):
                        errors[side] = got
                    else:
                        values[side].append(got)
                print(f"  {name}: round {r + 1}/{rounds} done", file=sys.stderr)
            entry: dict[str, Any] = {"errors": errors, "values": values}
            n = min(len(values["new"]), len(values["base"]))
            if n:
                entry["metrics"] = {
                    m: {"new_median": float(np.median([v[m] for v in values["new"]])),
                        "base_median": float(np.median([v[m] for v in values["base"]])),
                        **ratio_ci([v[m] for v in values["new"][:n]], [v[m] for v in values["base"][:n]])}
                    for m in bench.metrics}
            report[name] = entry
    return report


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="git revision to compare against (a commit, tag or branch)")
    ap.add_argument("--bench", action="append", choices=sorted(BENCHES), help="benchmark to run (repeatable; default: all)")
    ap.add_argument("--rounds", type=int, default=5, help="rounds per side (>= 2 for an interval)")
    ap.add_argument("--worktrees", type=Path, default=Path(tempfile.gettempdir()) / "byogg-worktrees")
    ap.add_argument("--out", type=Path, default=RESULTS / "compare.json")
    ap.add_argument("--sequences-dir", type=Path, default=None,
                    help="sequence folders for pipeline_sequences (default: MuJoCo approaches made once)")
    ap.add_argument("--n-sequences", type=int, default=4, help="MuJoCo approaches to make (no --sequences-dir)")
    ap.add_argument("--sequences-seed", type=int, default=9301, help="their synth seed")
    args = ap.parse_args(argv)
    if args.rounds < 1:
        ap.error(f"--rounds: expected >= 1, got {args.rounds}")
    if args.sequences_dir is not None and not args.sequences_dir.is_dir():
        ap.error(f"--sequences-dir: {args.sequences_dir} is not a folder")
    names = args.bench or sorted(BENCHES)
    sequences = args.sequences_dir
    if sequences is None and any(SEQUENCES in BENCHES[n].args for n in names):
        sequences = mujoco_sequences(args.worktrees, args.n_sequences, args.sequences_seed)
    base_path, base_sha = base_worktree(args.base, args.worktrees)
    head = _git("rev-parse", "HEAD")
    dirty = bool(_git("status", "--porcelain", "--untracked-files=no"))
    load_before = _load()
    report = compare(names, base_path / "src", args.rounds, sequences)
    result = {**metadata(), "new": {"commit": head, "dirty": dirty}, "base": {"rev": args.base, "commit": base_sha},
              "sequences": None if sequences is None else str(sequences),
              "load_before": load_before, "load_after": _load(), "rounds": args.rounds, "benchmarks": report}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"new {head[:9]}{' (dirty)' if dirty else ''} vs base {base_sha[:9]}; load {load_before} -> {result['load_after']}")
    for name, entry in report.items():
        for side, err in entry["errors"].items():
            print(f"{name}: {side} failed: {err}")
        for m, s in entry.get("metrics", {}).items():
            lo, hi = s["ci95"]
            print(f"{name}.{m}: base {s['base_median']:.2f}, new {s['new_median']:.2f}, "
                  f"ratio {s['ratio']:.3f} (95% CI {lo:.3f}-{hi:.3f}, {s['rounds']} rounds)")
    print(f"written: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
