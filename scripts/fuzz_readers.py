"""The reader fuzz measurement: at least ``--cases`` fuzz cases per reader (default 10 000).

    nice -n 10 python scripts/fuzz_readers.py [--cases 10000] [--cli-cases 500] [--only sequence,video] [--json F]

Runs the tests of ``tests/fuzz`` (and the message fuzz of ``tests/net/test_fuzz.py``) with
``BYOGG_FUZZ_EXAMPLES`` set, file by file, in a subprocess each, until every reader of a file has had
``--cases`` cases (a file that fuzzes several readers draws one of them per case, so it runs until the
least drawn reaches the count). Every case is checked by ``tests/fuzz/fuzz_harness.py``: the reader
returns (its skips counted) or raises a project error in one line naming the file; anything else (a
traceback), a case past its time bound (a hang) or, for the command line, an output folder or a
temporary sibling left by a failed run (a partial output) fails the file's run, which is reported with
hypothesis' shrunk case. The command-line cases (``byogg run``, ``byogg analyze pupil``) are whole runs
(about 0.1 to 1 s each) and have their own count, ``--cli-cases``.

Prints one line per reader (cases, outcomes, time) and the totals; ``--json`` writes them.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FILES = {  # test file -> the readers it fuzzes (the names fuzz_harness tallies)
    "tests/fuzz/test_fuzz_sequence.py": ["sequence"],
    "tests/fuzz/test_fuzz_video.py": ["video"],
    "tests/fuzz/test_fuzz_config.py": ["run_config", "study_config"],
    "tests/fuzz/test_fuzz_weights.py": ["weights_onnx", "weights_safetensors", "weights_torch"],
    "tests/fuzz/test_fuzz_gaze.py": ["gaze_g3", "gaze_tsv", "gaze_csv"],
    "tests/fuzz/test_fuzz_tables.py": ["trials_csv", "trial_table", "trial_logger_csv"],
    "tests/fuzz/test_fuzz_cli.py": ["cli_run", "cli_analyze_pupil"],
    "tests/net/test_fuzz.py": ["messages"],
}


def _run(path: str, n: int, report: Path) -> tuple[int, str, float]:
    env = {**os.environ, "BYOGG_FUZZ_EXAMPLES": str(n), "BYOGG_FUZZ_REPORT": str(report),
           "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""),
           "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-x", "-W", "ignore::DeprecationWarning",
           "--hypothesis-show-statistics", path]
    if path.endswith("test_fuzz_cli.py"):  # its examples are scaled down in the test; ask for the cases wanted
        env["BYOGG_FUZZ_EXAMPLES"] = str(n * 15)
    t0 = time.monotonic()
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    noise = ("W:onnxruntime", "EP Error", "Falling back to", "*****", "libpng ", "[ WARN:", "[ERROR:")
    text = "\n".join(ln for ln in (p.stdout + p.stderr).splitlines() if not any(n in ln for n in noise))
    return p.returncode, text, time.monotonic() - t0


def _tally(report: Path) -> dict[str, collections.Counter]:
    out: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    if report.is_file():
        for line in report.read_text().splitlines():
            d = json.loads(line)
            reader = d.pop("reader")
            d.pop("pid", None)
            out[reader].update(d)
    return out


def _failure_kind(text: str) -> str:
    if "Hang" in text or "Timeout (" in text:
        return "hang"
    if "wrote its output folder" in text or "temporary output left behind" in text:
        return "partial_output"
    return "traceback"


def _messages_cases(text: str) -> int:
    """Passing examples of the message fuzz tests (from hypothesis' statistics)."""
    return sum(int(m) for m in re.findall(r"(\d+) passing, \d+ failing", text))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=10_000, help="cases per reader")
    ap.add_argument("--cli-cases", type=int, default=500, help="cases of each command (whole runs)")
    ap.add_argument("--only", default="", help="comma-separated readers (default: all)")
    ap.add_argument("--json", type=Path, default=None, help="write the figures here")
    args = ap.parse_args()
    only = set(filter(None, args.only.split(",")))
    totals: dict[str, dict] = {}
    failures = []
    for path, readers in FILES.items():
        if only and not only & set(readers):
            continue
        want = args.cli_cases if readers[0].startswith("cli_") else args.cases
        report = Path(tempfile.mkstemp(prefix="byogg-fuzz-", suffix=".jsonl")[1])
        done: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
        seconds, runs = 0.0, 0
        while True:
            least = min(done[r]["cases"] for r in readers)
            if least >= want:
                break
            n = int((want - least) * len(readers) * 1.15) + 10
            if readers == ["messages"]:  # four tests, each a different side of the link: their cases add up
                n = n // 4 + 10
            report.write_text("")
            rc, text, dt = _run(path, n, report)
            seconds += dt
            runs += 1
            for r, c in _tally(report).items():
                done[r].update(c)
            if readers == ["messages"]:
                done["messages"]["cases"] += _messages_cases(text)
                done["messages"]["ok"] += _messages_cases(text)
            if rc != 0:
                kind = _failure_kind(text)
                failures.append({"file": path, "kind": kind, "output": text[-12000:]})
                for r in readers:
                    done[r][kind + "s"] += 1
                print(text[-12000:], file=sys.stderr)
                break
            if runs > 20:
                break
        for r in readers:
            c = dict(done[r])
            c.setdefault("cases", 0)
            for k in ("tracebacks", "hangs", "partial_outputs"):
                c.setdefault(k, 0)
            c["wall_s_of_file"] = round(seconds, 1)
            totals[r] = c
            print(f"{r:20s} " + " ".join(f"{k}={v}" for k, v in sorted(c.items())), flush=True)
        report.unlink(missing_ok=True)
    summary = {"readers": totals, "failures": failures,
               "cases_total": sum(c["cases"] for c in totals.values()),
               "load": os.getloadavg(), "argv": sys.argv[1:]}
    if args.json:
        args.json.write_text(json.dumps(summary, indent=1) + "\n")
    print(f"total cases {summary['cases_total']}, failures {len(failures)}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
