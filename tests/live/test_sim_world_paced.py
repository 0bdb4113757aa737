"""The simulated user's coroutine (byogg.live.sim.paced.Script): it runs only inside resume, never past the
target time, hands requests to its caller, raises its errors in the caller and stops when told."""

from __future__ import annotations

import threading

import pytest

from byogg.live.sim.paced import Script


class Counter:
    """A script that advances a time in 1 ms steps and pauses once the next step would pass the target."""

    def __init__(self, ask_at: float | None = None, fail_at: float | None = None) -> None:
        self.t, self.ask_at, self.fail_at = 0.0, ask_at, fail_at
        self.replies: list[object] = []
        self.unwound = False
        self.threads: set[int] = set()
        self.script = Script(self.body, name="test-script")

    def body(self) -> None:
        try:
            while True:
                self.threads.add(threading.get_ident())
                while self.t + 0.001 > self.script.target_s + 1e-12:
                    self.script.pause()
                self.t += 0.001
                if self.ask_at is not None and abs(self.t - self.ask_at) < 1e-9:
                    self.replies.append(self.script.ask("build"))
                if self.fail_at is not None and self.t >= self.fail_at:
                    raise RuntimeError("a bug in the world")
        finally:
            self.unwound = True


def test_the_script_runs_only_inside_resume_and_never_past_the_target():
    c = Counter()
    try:
        assert c.t == 0.0
        assert c.script.resume(0.0105) is None
        assert c.t == pytest.approx(0.010)
        t = c.t
        threading.Event().wait(0.05)  # nothing runs between two calls
        assert c.t == t
        c.script.resume(0.5)
        assert c.t == pytest.approx(0.5) and c.t <= 0.5 + 1e-12
        c.script.resume(0.2)  # an earlier target does not take the script back
        assert c.t == pytest.approx(0.5)
        assert threading.get_ident() not in c.threads
    finally:
        c.script.stop()


def test_a_request_waits_for_a_caller_that_serves_it():
    c = Counter(ask_at=0.005)
    try:
        assert c.script.resume(0.02) == "build"  # the script waits at 5 ms for its reply
        assert c.t == pytest.approx(0.005)
        assert c.script.resume(0.02) == "build"  # a caller that does not serve it leaves it waiting
        assert c.t == pytest.approx(0.005)
        c.script.answer("world")
        assert c.script.resume(0.02) is None
        assert c.t == pytest.approx(0.02) and c.replies == ["world"]
    finally:
        c.script.stop()


def test_an_error_in_the_script_is_raised_in_the_caller():
    c = Counter(fail_at=0.003)
    with pytest.raises(RuntimeError, match="a bug in the world"):
        c.script.resume(1.0)
    with pytest.raises(RuntimeError, match="a bug in the world"):
        c.script.resume(2.0)
    assert c.script.finished and c.unwound


def test_stop_unwinds_a_paused_script_and_ends_its_thread():
    c = Counter()
    c.script.resume(0.1)
    c.script.stop(timeout_s=2.0)
    assert c.unwound and c.script.finished and not c.script._thread.is_alive()
    assert c.script.resume(0.5) is None and c.t == pytest.approx(0.1)  # a stopped script does not run


def test_a_script_stopped_before_it_ran_never_runs():
    c = Counter()
    c.script.stop(timeout_s=2.0)
    assert c.script.finished and not c.unwound and c.t == 0.0
