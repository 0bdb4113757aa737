"""SIGINT and SIGTERM to a ``byogg live --camera sim`` process during an approach: the hand goes home in the tick
that sees the signal, the session ends with 130 / 143, and the recording is complete (session.json says why)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("mujoco")


def _approach_started(log_path) -> bool:  # noqa: ANN001
    try:
        lines = log_path.read_text().splitlines()
    except FileNotFoundError:
        return False
    for line in lines:
        try:
            rec = json.loads(line)
        except ValueError:  # the line being written
            continue
        if rec.get("kind") == "reference":  # the approach has its grasps: mid-approach
            return True
    return False


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_mid_approach_sends_the_hand_home_and_ends_with_its_code(tmp_path, signum, code):
    rec = tmp_path / "rec"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    p = subprocess.Popen([sys.executable, "-m", "byogg.cli.main", "live", "--camera", "sim", "--emg", "sim",
                          "--hand", "sim", "--trials", "2", "--no-status", "--record", str(rec)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.monotonic() + 120.0
        while not _approach_started(rec / "log.jsonl"):
            assert p.poll() is None, f"byogg live ended early: {p.stderr.read()[-2000:]}"
            assert time.monotonic() < deadline, "no approach within 120 s"
            time.sleep(0.02)
        t_sig = time.monotonic()
        p.send_signal(signum)
        _, err = p.communicate(timeout=60.0)
        assert p.returncode == code, err[-2000:]
        print(f"{signal.Signals(signum).name} to exit: {time.monotonic() - t_sig:.2f} s")
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(10.0)
    session = json.loads((rec / "session.json").read_text())
    safe = [s for s in session["safe_states"] if s["reason"] == "signal"]
    assert safe and safe[0]["detail"] == signal.Signals(signum).name, session["safe_states"]
    # the rest of the tick that saw it: a camera wait (<= 0.1 s) and a sim render, slower on a loaded machine
    print(f"signal to the hand home: {safe[0]['reaction_ms']:.0f} ms")
    assert safe[0]["reaction_ms"] <= 300.0
    log = [json.loads(x) for x in (rec / "log.jsonl").read_text().splitlines()]
    t_safe = next(r["t_s"] for r in log if r["kind"] == "safe_state" and r["reason"] == "signal")
    after = [r["op"] for r in log if r["kind"] == "command" and r["t_s"] >= t_safe - 0.2]
    assert after and after[-1] == "go_home", after  # home at the safe state, nothing moved after it
    ended = [r for r in log if r["kind"] == "attempt"]
    assert ended and ended[-1]["status"] == "aborted"
    assert session["end"]["exit_code"] == code
