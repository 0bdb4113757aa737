"""``benchmarks/soak.py --short``: a 12 s live sim session and 5 simulated trials, each sampled from outside;
the script runs, reports every figure, and nothing leaks fds or threads over the run."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mujoco")

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "soak.py"


@pytest.mark.slow
def test_soak_short(tmp_path):
    out = tmp_path / "soak_short.json"
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    p = subprocess.run([sys.executable, str(SCRIPT), "--short", "--out", str(out)], env=env, capture_output=True,
                       text=True, timeout=240)
    assert p.returncode == 0, p.stderr[-3000:]
    res = json.loads(out.read_text())
    live, trials = res["live"], res["trials"]
    assert live["exit_code"] == 0 and live["end"]["reason"] == "stopped" and live["attempts"] >= 1
    mem = live["memory"]
    assert mem["samples"] >= 5 and mem["rss_after_warmup_mb"] > 50  # the session's process was sampled
    assert mem["fds_end"] <= mem["fds_after_warmup"] + 2 and mem["threads_end"] <= mem["threads_after_warmup"] + 2
    assert live["frame_processing_ms"]["n"] > 100 and "p99_drift_ms" in live["frame_processing_ms"]
    assert trials["exit_code"] == 0 and trials["trials_done"] == trials["trials"] == 5
    assert trials["processes"] and all("rss_growth_pct" in g for g in trials["processes"].values())
    assert res["ok"], res
