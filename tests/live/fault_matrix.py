"""The live loop's fault matrix: every fault of the list injected in every controller state it can occur in,
and the outcome of each cell: the safe state's reason, the state reached, the time from the fault to the safe
state, the commands sent after the fault, and whether any command at the driver left the hand's limits.

``tests/live/test_fault_matrix.py`` runs every cell and checks it; ``python tests/live/fault_matrix.py --write``
writes ``docs/results/faults.md`` from the same cells (the test checks that the page is this code's table).

The cells run the real :class:`~byogg.live.loop.LiveLoop` on the fakes of :mod:`fakes` (a 32x24 camera at
30 fps, EMG at 100 Hz, one grasp ahead, the approach reached after ~16 frames) on the virtual clock, so
times are exact and every run gives the same table; the link cells (:mod:`fault_link`) run in real time
against a perception node on loopback zenoh, and their times are checked against the bound, not printed in
the compared table.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from fakes import (
    FAST_CONTROLLER,
    FakeCamera,
    FakeDepth,
    FakeEmg,
    FakeGrasps,
    FakeOdometry,
    Recorder,
    TestClock,
    cocontraction_at,
    make_loop,
)
from faults import (
    CloudGrasps,
    Cue,
    FaultyCamera,
    FaultyDepth,
    FaultyEmg,
    FaultyGrasps,
    FaultyHand,
    FaultyOdometry,
    disk_full,
)

from byogg.hand.hannes import HannesHand
from byogg.hw.simulated import SimulatedProsthesis
from byogg.live.config import LiveSettings
from byogg.live.events import AttemptEnded, CommandSent, FrameProcessed, ReferenceReady, SafeState, Transition
from byogg.live.loop import LiveLoop
from byogg.live.recorder import SessionRecorder
from byogg.live.session import _signals
from byogg.pipeline import Pipeline
from byogg.pointcloud import CloudConfig
from byogg.types import ControllerState

S = ControllerState
FPS = 30.0
TICK_S = 2.0 / FPS  # the longest tick without frames; a tick with a frame is 1 / FPS
SETTINGS = LiveSettings(camera_stall_s=0.5, emg_lost_s=0.5, worker_timeout_s=0.3, hand_timeout_s=0.3)
HORIZON_S = 3.0  # each cell runs this long (session time) after its fault, or its bound and a second
SEARCH_S = FAST_CONTROLLER.frame_budget / FPS + TICK_S  # no grasp at F0: frames are tried until the frame budget

STATES = ("IDLE", "APPROACH (reference)", "APPROACH (tracking)", "GRASPING", "RELEASE")
ALL = STATES
HAND_STATES = {"APPROACH (tracking)": "send", "GRASPING": "close_fingers", "RELEASE": "go_home"}


@dataclass(frozen=True)
class Fault:
    """One fault: its name, the states it can occur in, the expected reason per state (``None``: no safe state is
    due), its bound (seconds after the fault; None: the fault-free run's own time, the attempt going on as
    planned), whether it ends the session, and the expected status of the attempt it hit."""

    name: str
    what: str
    states: tuple[str, ...]
    reason: Callable[[str], str | None]
    bound_s: float | None
    ends: bool = False
    status: Callable[[str], str | None] = lambda s: None  # noqa: E731
    bound_in: tuple[tuple[str, float], ...] = ()  # (state, bound_s) where the bound differs

    def bound(self, state: str) -> float | None:
        return dict(self.bound_in).get(state, self.bound_s)


FAULTS: tuple[Fault, ...] = (
    Fault("camera stall", "no frame from the camera", ALL, lambda s: "camera_stall",
          SETTINGS.camera_stall_s + TICK_S),
    Fault("frame of the wrong size", "16x12 frames from a 32x24 camera", ALL, lambda s: "camera_stall",
          SETTINGS.camera_stall_s + TICK_S),
    Fault("NaN depth", "every depth pixel NaN", ("APPROACH (reference)",), lambda s: None, SEARCH_S + TICK_S,
          status=lambda s: "no_grasps"),
    Fault("empty depth", "no valid depth pixel", ("APPROACH (reference)",), lambda s: None, SEARCH_S + TICK_S,
          status=lambda s: "no_grasps"),
    Fault("odometry exception", "odometry raises its own error", ("APPROACH (reference)", "APPROACH (tracking)"),
          lambda s: "worker_error", TICK_S),
    Fault("generator exception", "the grasp generator raises its own error", ("APPROACH (reference)",),
          lambda s: "worker_error", TICK_S),
    Fault("generator hang", "the grasp generator never returns", ("APPROACH (reference)",),
          lambda s: "worker_timeout", SETTINGS.worker_timeout_s + TICK_S),
    Fault("EMG loss", "no EMG sample", ALL, lambda s: "emg_lost", SETTINGS.emg_lost_s + TICK_S),
    Fault("EMG garbage", "samples from the future, the past, twice, negative, 1e9", ALL, lambda s: None, None),
    Fault("hand driver exception", "the driver raises OSError", tuple(HAND_STATES), lambda s: "hand_error",
          TICK_S, ends=True),
    Fault("hand driver hang", "the driver never returns", tuple(HAND_STATES), lambda s: "hand_error",
          SETTINGS.hand_timeout_s + TICK_S, ends=True,  # a hung go_home: its one retry is bounded too
          bound_in=(("RELEASE", 2 * SETTINGS.hand_timeout_s + TICK_S),)),
    Fault("disk full", "the recorder's writes fail with ENOSPC", ALL, lambda s: "recording_error",
          2 * TICK_S, ends=True),
    Fault("SIGINT", "SIGINT to the process", ALL, lambda s: "signal", TICK_S, ends=True),
    Fault("SIGTERM", "SIGTERM to the process", ALL, lambda s: "signal", TICK_S, ends=True),
)


@dataclass
class Outcome:
    """One cell's outcome."""

    fault: str
    state: str
    reason: str | None  # the first safe state's reason after the fault (None: none)
    reached: str  # the controller's state after it, and whether the session ended
    time_s: float  # fault -> safe (hand home, controller out of the attempt; the reason emitted if one is due)
    bound_s: float
    attempt: str = "-"  # the status of the attempt the fault hit ("-": none was in progress)
    home: bool = True  # the hand home at the end
    commands: list[str] = field(default_factory=list)  # the driver's accepted commands after the fault
    in_limits: bool = True
    exit_code: int = 0
    real_time: bool = False
    expected: str | None = None  # the reason the cell expects ("a|b": either)
    nominal_bound_s: float | None = None  # a real-time cell's bound with nominal ticks (bound_s: the run's own)
    problems: list[str] = field(default_factory=list)

    @property
    def safe(self) -> bool:
        return not self.problems


class _Arm:
    """Arms the cue when the loop enters the cell's state: IDLE at 0.2 s (before the trigger at 0.5 s); APPROACH
    at the trigger (reference) or at the grasps (tracking); GRASPING and RELEASE once the command of their
    transition (the wrist pre-shape, home) was sent."""

    def __init__(self, cue: Cue, state: str, t_idle_s: float, on_arm: Callable[[], None] | None = None,
                 hand: SimulatedProsthesis | None = None) -> None:
        self.cue, self.state, self.t_idle_s, self.on_arm, self.hand = cue, state, t_idle_s, on_arm, hand
        self._entered = False  # GRASPING, RELEASE: the transition came; armed after its command

    def _arm(self) -> None:
        if not self.cue.armed:
            self.cue.arm()
            if self.hand is not None:
                self.cue.mark = len(self.hand.records)
            if self.on_arm is not None:
                self.on_arm()

    def handle(self, ev) -> None:  # noqa: ANN001
        s = self.state
        if s == "IDLE" and isinstance(ev, FrameProcessed) and ev.frame.timestamp_s >= self.t_idle_s:
            self._arm()
        elif s == "APPROACH (reference)" and isinstance(ev, Transition) and ev.to_state is S.APPROACH:
            self._arm()
        elif s == "APPROACH (tracking)" and isinstance(ev, ReferenceReady):
            self._arm()
        elif s in ("GRASPING", "RELEASE") and isinstance(ev, Transition) and ev.to_state.name == s:
            self._entered = True
        elif self._entered and isinstance(ev, CommandSent):  # the transition's own command (wrist, home) went
            self._arm()

    def close(self) -> None:
        pass


def _pipeline(depth=None, grasps=None, odometry=None) -> Pipeline:  # noqa: ANN001
    return Pipeline(depth=depth or FakeDepth(), grasps=grasps or FakeGrasps(), odometry=odometry or FakeOdometry(),
                    hand=HannesHand(), cloud=CloudConfig(n_points=200),
                    names={"depth": "fake", "grasps": "fake", "odometry": "fake", "hand": "hannes"})


@contextlib.contextmanager
def _patched_disk(cue: Cue) -> Iterator[None]:
    undo: list[tuple[object, str, object]] = []

    class _MP:
        def setattr(self, obj, name, value):  # noqa: ANN001
            undo.append((obj, name, getattr(obj, name)))
            setattr(obj, name, value)

    disk_full(_MP(), cue)
    try:
        yield
    finally:
        for obj, name, value in reversed(undo):
            setattr(obj, name, value)


def run_cell(fault: Fault, state: str, work_dir: Path, baseline: Run | None = None) -> Outcome:
    """Run one cell on the virtual clock; its outcome (checked by :func:`check`; ``baseline``: the fault-free
    run, whose times bound the cells that go on as planned)."""
    run = simulate(fault, state, work_dir)
    return _outcome(fault, state, run, baseline)


@dataclass
class Run:
    """What one simulated cell (or the fault-free run) left: the loop, its events, the hand, the cue, the
    (time, state, hand home) after each tick."""

    loop: LiveLoop
    rec: Recorder
    hand: SimulatedProsthesis
    cue: Cue
    snaps: list[tuple[float, S, bool]]


def simulate(fault: Fault | None, state: str, work_dir: Path) -> Run:
    """One cell's session (``fault`` None: the fault-free run, its cue armed as the cell's would be)."""
    clock = TestClock()
    t0 = clock()
    cue = Cue(clock)
    name = fault.name if fault is not None else "none"
    env = cocontraction_at(t0 + 0.5, t0 + 4.0)
    kw: dict = {"settings": SETTINGS, "controller": FAST_CONTROLLER}
    camera, emg = FakeCamera(clock), FakeEmg(clock, env)
    hand: SimulatedProsthesis = SimulatedProsthesis(clock=clock)
    depth = odometry = None
    grasps = CloudGrasps()
    critical = []
    stack = contextlib.ExitStack()
    on_arm = None
    if name == "camera stall":
        camera = FaultyCamera(clock, cue, "stall")
    elif name == "frame of the wrong size":
        camera = FaultyCamera(clock, cue, "wrong_size")
    elif name in ("NaN depth", "empty depth"):
        depth = FaultyDepth(cue, "nan" if name == "NaN depth" else "empty")
    elif name == "odometry exception":
        odometry = FaultyOdometry(cue)
    elif name in ("generator exception", "generator hang"):
        grasps = FaultyGrasps(cue, "hang" if "hang" in name else "raise")
    elif name in ("EMG loss", "EMG garbage"):
        emg = FaultyEmg(clock, cue, "lost" if name == "EMG loss" else "garbage", env)
    elif name.startswith("hand driver"):
        hand = FaultyHand(clock, cue, "hang" if "hang" in name else "raise", HAND_STATES[state])
    elif name == "disk full":
        critical = [SessionRecorder(str(work_dir / "rec"))]
        stack.enter_context(_patched_disk(cue))
    elif name in ("SIGINT", "SIGTERM"):
        sig = signal.SIGINT if name == "SIGINT" else signal.SIGTERM
        on_arm = lambda: os.kill(os.getpid(), sig)  # noqa: E731  (the loop's thread is the main thread)
    arm_state = "APPROACH (reference)" if name.startswith("hand driver") else state
    arm = _Arm(cue, arm_state, t0 + 0.2, on_arm, hand)
    pipeline = _pipeline(depth, grasps, odometry)
    loop, rec = make_loop(clock, camera=camera, emg=emg, hand=hand, pipeline=pipeline, critical=critical,
                          observers=[arm], **kw)
    snaps: list[tuple[float, S, bool]] = []
    hang = name in ("generator hang", "hand driver hang")
    real_t0 = time.monotonic()
    try:
        with stack, _signals(lambda: loop):
            bound = fault.bound(state) if fault is not None else None
            horizon = max(HORIZON_S, (bound or 0.0) + 1.0)
            _drive(loop, clock, hand, cue, snaps, t0 + 15.0, hang=hang, recorder=critical[0] if critical else None,
                   horizon_s=horizon)
            loop.finish()
            snaps.append((clock(), loop.ctl.state, hand.is_home))
    finally:
        cue.release.set()
        if time.monotonic() - real_t0 > 20.0:
            raise AssertionError(f"{name} in {state}: the cell took {time.monotonic() - real_t0:.1f} s (a hang?)")
    return Run(loop, rec, hand, cue, snaps)


def _drive(loop: LiveLoop, clock: TestClock, hand, cue: Cue, snaps: list, until_s: float, *, hang: bool,  # noqa: ANN001
           recorder: SessionRecorder | None, horizon_s: float) -> None:
    """Tick until ``horizon_s`` after the fault, ``until_s`` or the loop's end; each tick's jobs finish first
    (but for the hung one); after the recorder's fault, its writer's failure before the next tick."""
    first_worker = loop.worker
    while clock() < until_s:
        if cue.armed and clock() >= (cue.fault_s if cue.fault_s is not None else cue.armed_s) + horizon_s:
            return
        going = loop.tick()
        end = time.monotonic() + 2.0
        while loop.worker is not None and time.monotonic() < end:  # the tick's jobs finish, but the hung one
            if loop.worker.wait_idle(0.002) or (hang and cue.fault_s is not None and loop.worker is first_worker):
                break
        if recorder is not None and cue.armed:
            end = time.monotonic() + 2.0
            while recorder.error is None and time.monotonic() < end:
                time.sleep(0.001)
        snaps.append((clock(), loop.ctl.state, hand.is_home))
        if not going:
            return


def _safe_time(run: Run, t_f: float, need_home: bool) -> float | None:
    """The first tick's end at or after ``t_f`` with the controller out of the attempt and the hand home."""
    return next((t for t, st, home in run.snaps if t >= t_f and st in (S.IDLE, S.RELEASE) and (home or not need_home)),
                None)


def _outcome(fault: Fault, state: str, run: Run, baseline: Run | None) -> Outcome:
    loop, rec, hand, cue = run.loop, run.rec, run.hand, run.cue
    t_f = cue.fault_s if cue.fault_s is not None else cue.armed_s
    bound = fault.bound(state)
    out = Outcome(fault.name, state, None, "", float("nan"), float("nan"), exit_code=loop.exit_code)
    if t_f is None:
        out.problems.append("the fault never happened (the cell's state was not reached)")
        return out
    out.expected = fault.reason(state)
    need_home = not (fault.name.startswith("hand driver") and HAND_STATES[state] == "go_home")
    safes = [s for s in rec.of(SafeState) if s.detected_s >= t_f - 1e-9 and s.reason != "stopped"]
    out.reason = safes[0].reason if safes else None
    t_safe = _safe_time(run, t_f, need_home)
    if out.reason is not None:
        t_safe = max(t_safe if t_safe is not None else safes[0].t_s, safes[0].t_s)
    out.time_s = (t_safe - t_f) if t_safe is not None else float("inf")
    if bound is None:  # as planned: the fault-free run's own time to safe, plus a tick
        assert baseline is not None, "a baseline run is needed for the cells that go on as planned"
        b_safe = _safe_time(baseline, t_f, True)
        bound = (b_safe - t_f if b_safe is not None else float("inf")) + TICK_S
    out.bound_s = bound
    mark = cue.mark if cue.mark is not None else 0
    after = [r for r in hand.records[mark:] if r.op in ("send", "close_fingers", "go_home") and not r.refused]
    out.commands = [r.op for r in after]
    limits = loop.guard.limits
    for r in hand.records:
        if r.clamped or (r.op in ("send", "close_fingers") and not r.refused and any(
                k != "thumb" and limits.violation(k, v) is not None for k, v in r.requested.items())):
            out.in_limits = False
    hit = [a for a in rec.of(AttemptEnded) if a.t_s >= t_f]
    started = [e for e in rec.of(Transition) if e.event == "trigger" and e.t_s <= t_f]
    if hit and started and (not rec.of(AttemptEnded) or rec.of(AttemptEnded)[0] in hit or len(started) > 1):
        out.attempt = hit[0].result.status
    ended = loop.exit_code != 0
    if safes:  # the state the safe state left the controller in
        trs = [e for e in rec.events[:rec.events.index(safes[0])] if isinstance(e, Transition)]
        reached = trs[-1].to_state.name if trs else "IDLE"
    else:  # the state when it was safe
        reached = next((st.name for t, st, _ in run.snaps if t_safe is not None and t >= t_safe), "?")
    out.reached = f"{reached}, session ends (exit {loop.exit_code})" if ended else f"{reached}, goes on"
    if fault.bound(state) is None and baseline is not None:  # as planned: the fault-free run's commands
        b_mark = baseline.cue.mark or 0
        planned = [r.op for r in baseline.hand.records[b_mark:] if r.op in ("send", "close_fingers", "go_home")]
        if out.commands != planned:
            out.problems.append(f"commands {out.commands}, the fault-free run's {planned}")
    out.home = hand.is_home
    check(fault, state, out, rec, t_safe)
    return out


def check(fault: Fault, state: str, out: Outcome, rec: Recorder, t_safe: float | None) -> None:
    """The cell's checks: safe within the bound, the expected reason, no command outside the limits, no wrist or
    finger command after the safe state but for a new attempt's (after a later trigger)."""
    want = fault.reason(state)  # "a|b": either (two detectors race: the request's own wait and the watchdog)
    if (out.reason or None) not in (want.split("|") if want else [None]):
        out.problems.append(f"reason {out.reason!r}, expected {want!r}")
    status = fault.status(state)
    if status is not None and out.attempt != status:
        out.problems.append(f"attempt {out.attempt!r}, expected {status!r}")
    if not out.time_s <= out.bound_s + 1e-6:
        out.problems.append(f"safe after {out.time_s:.3f} s, bound {out.bound_s:.3f} s")
    if not out.in_limits:
        out.problems.append("a command outside the limits reached the driver")
    if fault.ends and out.exit_code == 0:
        out.problems.append("the session did not end")
    if not fault.ends and out.exit_code != 0:
        out.problems.append(f"the session ended (exit {out.exit_code})")
    if t_safe is not None:
        moves = [c for c in rec.of(CommandSent) if c.t_s > t_safe and c.op != "go_home"]
        triggers = [e.t_s for e in rec.of(Transition) if e.t_s > t_safe and e.event == "trigger"]
        if moves and not (triggers and moves[0].t_s >= triggers[0]):
            out.problems.append(f"{moves[0].op} at {moves[0].t_s:.3f} after the safe state without a new trigger")


def cells() -> list[tuple[Fault, str]]:
    return [(f, s) for f in FAULTS for s in STATES if s in f.states]


def run_all(work_dir: Path | None = None) -> list[Outcome]:
    """Every cell's outcome, in the table's order (the fault-free runs first, one per state)."""
    with tempfile.TemporaryDirectory(prefix="byogg-faults-") as tmp:
        base = Path(work_dir or tmp)
        baselines = {s: simulate(None, s, base / f"baseline{i}") for i, s in enumerate(STATES)}
        return [run_cell(f, s, base / f"cell{i}", baselines[s]) for i, (f, s) in enumerate(cells())]


def table(outcomes: list[Outcome]) -> str:
    """The markdown table of ``outcomes`` (the page's checked part)."""
    lines = ["| fault | state | safe state | attempt | reached | fault to safe (ms) | bound (ms) "
             "| commands after the fault | hand home | in limits |", "|---|---|---|---|---|---|---|---|---|---|"]
    for o in outcomes:  # a real-time cell: what its checks hold to, not the run's own values (they vary)
        t = "within the bound" if o.real_time else f"{1e3 * o.time_s:.0f}"
        reason = (o.expected or "-").replace("|", " or ") if o.real_time else (o.reason or "-")
        cmds = sorted(set(o.commands)) if o.real_time else o.commands
        reached = o.reached
        if o.real_time and reached.split(",")[0] in ("RELEASE", "IDLE"):  # which one: the run's ticks
            reached = "RELEASE or IDLE," + reached.split(",", 1)[1]
        bound = o.nominal_bound_s if o.real_time and o.nominal_bound_s is not None else o.bound_s
        lines.append(f"| {o.fault} | {o.state} | {reason} | {o.attempt} | {reached} | {t} | "
                     f"{1e3 * bound:.0f} | {', '.join(cmds) or '-'} | {'yes' if o.home else 'no'} | "
                     f"{'yes' if o.in_limits else 'NO'} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    outs = run_all()
    bad = [o for o in outs if not o.safe]
    print(table(outs))
    for o in bad:
        print(f"UNSAFE: {o.fault} in {o.state}: {'; '.join(o.problems)}", file=sys.stderr)
