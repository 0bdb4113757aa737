"""The controller's transition function: exhaustive table, timers, budgets, never-stuck property."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from byogg.control.state_machine import (
    HAND_ACTIONS,
    CloseFingers,
    ControllerConfig,
    ControllerSnapshot,
    Event,
    EventKind,
    GoHome,
    MoveWrist,
    Outcome,
    RequestGrasps,
    RunEnded,
    StartOdometry,
    StopOdometry,
    step,
)
from byogg.errors import ConfigError, InputError
from byogg.types import ControllerState, HandCommand

S = ControllerState
K = EventKind
CFG = ControllerConfig()
CMD = HandCommand(wps_deg=-30.0, wfe_deg=10.0, fingers=0.6, wps_cmd=-33, wfe_cmd=72, fingers_cmd=60)


def make_event(kind: EventKind, t_s: float) -> Event:
    """A representative event of each kind (payloads filled in)."""
    if kind is K.GRASPS_READY:
        return Event.grasps_ready(t_s, 7)
    if kind is K.DISTANCE_REACHED:
        return Event.distance_reached(t_s, CMD)
    if kind is K.TRIGGER:
        return Event.trigger(t_s, "cocontraction")
    return Event(kind=kind, t_s=t_s)


def run(snap: ControllerSnapshot, *events: Event, cfg: ControllerConfig = CFG):
    actions = []
    for ev in events:
        snap, acts = step(snap, ev, cfg)
        actions.extend(acts)
    return snap, actions


def _phases() -> dict[str, ControllerSnapshot]:
    """Reachable snapshots, one per state and sub-phase (built from real events)."""
    idle = ControllerSnapshot()
    wait, _ = run(idle, Event.trigger(0.0, "cocontraction"))
    ready, _ = run(wait, Event.grasps_ready(0.5, 7))
    g_open, _ = run(ready, Event.distance_reached(1.0, CMD))
    g_closed, _ = run(g_open, Event.tick(3.0))  # fingers close at 1.0 + 2.0
    release, _ = run(g_closed, Event.tick(8.0))  # home at 3.0 + 5.0
    return {
        "idle": idle,
        "approach_waiting": wait,
        "approach_ready": ready,
        "grasping_open": g_open,
        "grasping_closed": g_closed,
        "release": release,
    }


PHASES = _phases()

NOTHING: tuple = ()
FAIL_APPROACH = (StopOdometry, GoHome)
FAIL_GRASP = (GoHome,)

# expected (next state, action types, status after) for (phase, event kind); status None = "unchanged"
_APPROACH_COMMON = {
    K.TRIGGER: (S.APPROACH, NOTHING, None),
    K.GRASPS_READY: (S.APPROACH, NOTHING, None),
    K.NO_GRASPS: (S.RELEASE, FAIL_APPROACH, Outcome.NO_GRASPS),
    K.TRACKING_OK: (S.APPROACH, NOTHING, None),
    K.TRACKING_LOST: (S.APPROACH, NOTHING, None),
    K.TICK: (S.APPROACH, NOTHING, None),
    K.ABORT: (S.RELEASE, FAIL_APPROACH, Outcome.ABORTED),
    K.FRAME_BUDGET_EXCEEDED: (S.RELEASE, FAIL_APPROACH, Outcome.FRAME_BUDGET),
    K.TIMEOUT: (S.RELEASE, FAIL_APPROACH, Outcome.TIMEOUT),
}
_GRASPING = {k: (S.GRASPING, NOTHING, None) for k in K} | {
    K.ABORT: (S.RELEASE, FAIL_GRASP, Outcome.ABORTED),
    K.TIMEOUT: (S.RELEASE, FAIL_GRASP, Outcome.TIMEOUT),
}
TABLE: dict[str, dict[EventKind, tuple]] = {
    "idle": {k: (S.IDLE, NOTHING, None) for k in K}
    | {K.TRIGGER: (S.APPROACH, (RequestGrasps, StartOdometry), None), K.ABORT: (S.IDLE, (GoHome,), None)},
    "approach_waiting": _APPROACH_COMMON | {K.DISTANCE_REACHED: (S.APPROACH, NOTHING, None)},  # no grasps yet
    "approach_ready": _APPROACH_COMMON | {K.DISTANCE_REACHED: (S.GRASPING, (StopOdometry, MoveWrist), None)},
    "grasping_open": _GRASPING,
    "grasping_closed": _GRASPING,
    "release": {k: (S.RELEASE, NOTHING, None) for k in K},
}


def test_table_covers_every_state_and_event() -> None:
    assert {snap.state for snap in PHASES.values()} == set(ControllerState)
    assert set(TABLE) == set(PHASES)
    for phase, row in TABLE.items():
        assert set(row) == set(EventKind), phase


@pytest.mark.parametrize(("phase", "kind"), list(itertools.product(TABLE, EventKind)))
def test_transition_table(phase: str, kind: EventKind) -> None:
    snap = PHASES[phase]
    t = snap.t_s + 0.01 if snap.t_s is not None else 0.0  # before any timer expires
    new, actions = step(snap, make_event(kind, t))
    exp_state, exp_actions, exp_status = TABLE[phase][kind]
    assert new.state is exp_state
    assert tuple(type(a) for a in actions) == exp_actions
    assert new.status == (snap.status if exp_status is None else exp_status)
    assert new.t_s == t
    if exp_state is S.RELEASE and snap.state is not S.RELEASE:
        assert new.deadline_s == pytest.approx(t + CFG.release_s)
    if MoveWrist in exp_actions:
        assert actions[-1] == MoveWrist(CMD) and new.command == CMD
    if (
        not actions
        and new.state is snap.state
        and kind not in (K.GRASPS_READY, K.TRACKING_OK, K.TRACKING_LOST)
    ):
        assert new == snap.__class__(**{**_asdict(snap), "t_s": t})  # a true no-op


def _asdict(snap: ControllerSnapshot) -> dict:
    return {f: getattr(snap, f) for f in snap.__slots__}


def test_phase_details() -> None:
    assert PHASES["approach_waiting"].n_grasps is None and PHASES["approach_ready"].n_grasps == 7
    assert PHASES["approach_waiting"].trigger_source == "cocontraction"
    assert not PHASES["grasping_open"].fingers_closed and PHASES["grasping_closed"].fingers_closed
    assert PHASES["release"].status is Outcome.GRASPED
    assert all(p.status is None for name, p in PHASES.items() if name != "release")


# ---------------------------------------------------------------------------------- timers


def test_nominal_run_action_sequence() -> None:
    snap, actions = run(
        ControllerSnapshot(),
        Event.trigger(10.0, "cocontraction"),
        Event.grasps_ready(10.4, 3),
        *[Event.tracking(10.0 + 0.1 * i, True) for i in range(1, 20)],
        Event.distance_reached(12.0, CMD),
        Event.tick(30.0),
    )
    assert actions == [
        RequestGrasps(),
        StartOdometry(),
        StopOdometry(),
        MoveWrist(CMD),
        CloseFingers(60, "pinch"),
        GoHome(),
        RunEnded(Outcome.GRASPED),
    ]
    assert snap.state is S.IDLE and snap.status is Outcome.GRASPED and snap.runs == 1
    assert snap.entered_s == pytest.approx(12.0 + 2.0 + 5.0 + 1.0)  # phases advance at their deadlines


def test_fingers_close_exactly_after_t_grasp() -> None:
    g = PHASES["grasping_open"]  # wrist sent at t = 1.0
    s, a = step(g, Event.tick(2.999))
    assert a == () and not s.fingers_closed
    s, a = step(s, Event.tick(3.0))
    assert a == (CloseFingers(CMD.fingers_cmd, "pinch"),) and s.fingers_closed and s.entered_s == 3.0


def test_home_after_hold_then_idle_after_release() -> None:
    g = PHASES["grasping_closed"]  # fingers closed at t = 3.0
    s, a = step(g, Event.tick(7.999))
    assert a == () and s.state is S.GRASPING
    s, a = step(s, Event.tick(8.0))
    assert a == (GoHome(),) and s.state is S.RELEASE and s.status is Outcome.GRASPED
    s, a = step(s, Event.tick(8.999))
    assert a == () and s.state is S.RELEASE
    s, a = step(s, Event.tick(9.0))
    assert a == (RunEnded(Outcome.GRASPED),) and s.state is S.IDLE and s.deadline_s is None


def test_custom_timers() -> None:
    cfg = ControllerConfig(t_grasp_s=0.5, hold_s=1.0, release_s=0.0, thumb_preshape=None)
    s, _ = run(
        ControllerSnapshot(),
        Event.trigger(0.0),
        Event.grasps_ready(0.1, 1),
        Event.distance_reached(1.0, CMD),
        cfg=cfg,
    )
    s, a = step(s, Event.tick(1.5), cfg)
    assert a == (CloseFingers(60, None),)
    s, a = step(s, Event.tick(2.5), cfg)
    assert a == (GoHome(), RunEnded(Outcome.GRASPED)) and s.state is S.IDLE  # release_s = 0


def test_coarse_tick_fires_every_expired_timer_in_order() -> None:
    s, a = step(PHASES["grasping_open"], Event.tick(100.0))
    assert a == (CloseFingers(60, "pinch"), GoHome(), RunEnded(Outcome.GRASPED))
    assert s.state is S.IDLE


def test_timers_fire_before_the_event() -> None:
    # ABORT after the fingers' deadline: fingers close (timer), then the abort homes the hand
    s, a = step(PHASES["grasping_open"], Event.abort(3.5))
    assert a == (CloseFingers(60, "pinch"), GoHome()) and s.status is Outcome.ABORTED


def test_approach_timeout() -> None:
    s = PHASES["approach_ready"]
    s, a = step(s, Event.tick(14.99))
    assert s.state is S.APPROACH and a == ()
    s, a = step(s, Event.tick(15.0))
    assert s.state is S.RELEASE and s.status is Outcome.TIMEOUT and a == (StopOdometry(), GoHome())
    # a DISTANCE_REACHED that arrives after the deadline is too late
    s2, a2 = step(PHASES["approach_ready"], Event.distance_reached(15.5, CMD))
    assert s2.state is S.RELEASE and s2.status is Outcome.TIMEOUT and MoveWrist not in map(type, a2)


def test_old_events_are_handled_at_the_latest_time() -> None:
    s, _ = step(PHASES["grasping_open"], Event.tick(2.5))
    s, a = step(s, Event.tick(1.0))  # older than 2.5: no time travel
    assert s.t_s == 2.5 and a == ()


# ---------------------------------------------------------------------------------- budgets


def test_frame_budget() -> None:
    s = PHASES["approach_ready"]
    s, a = run(s, *[Event.tracking(0.5 + 0.01 * i, True) for i in range(1, CFG.frame_budget + 1)])
    assert s.state is S.APPROACH and s.frames == CFG.frame_budget and a == []
    s, a = step(s, Event.tracking(2.0, True))
    assert s.state is S.RELEASE and s.status is Outcome.FRAME_BUDGET and a == (StopOdometry(), GoHome())


FRAMES10 = ControllerConfig(max_lost_s=None, max_lost_frames=10)


def test_tracking_lost_for_more_than_n_frames() -> None:
    s = PHASES["approach_ready"]
    n = FRAMES10.max_lost_frames
    s, _ = run(s, *[Event.tracking(0.5 + 0.01 * i, False) for i in range(1, n + 1)], cfg=FRAMES10)
    assert s.state is S.APPROACH and s.lost_frames == n
    s, a = step(s, Event.tracking(1.0, False), FRAMES10)
    assert s.state is S.RELEASE and s.status is Outcome.TRACKING_LOST and a == (StopOdometry(), GoHome())


def test_tracking_ok_resets_the_lost_counter() -> None:
    n = FRAMES10.max_lost_frames
    lost = [Event.tracking(0.6, False)] * n
    s, _ = run(PHASES["approach_ready"], *lost, Event.tracking(0.7, True), *lost, cfg=FRAMES10)
    assert s.state is S.APPROACH and s.lost_frames == n and s.frames == 2 * n + 1


def test_zero_lost_frames_allowed() -> None:
    cfg = ControllerConfig(max_lost_frames=0)
    s, _ = run(ControllerSnapshot(), Event.trigger(0.0), Event.tracking(0.1, False), cfg=cfg)
    assert s.status is Outcome.TRACKING_LOST


def _lost_frames(t0: float, t1: float, fps: float = 30.0) -> list[Event]:
    return [Event.tracking(t0 + i / fps, False) for i in range(1, int(round((t1 - t0) * fps)) + 1)]


def test_tracking_lost_ends_the_approach_only_after_max_lost_s() -> None:
    """By default a loss ends the approach after CFG.max_lost_s of lost frames, however many frames that is."""
    assert CFG.max_lost_frames is None and CFG.max_lost_s == 1.0
    s, _ = run(PHASES["approach_ready"], Event.tracking(0.5, True), *_lost_frames(0.5, 1.5))
    assert s.state is S.APPROACH and s.lost_frames == 30 and s.tracked_s == 0.5  # exactly 1.0 s: not longer
    s, a = step(s, Event.tracking(1.52, False))
    assert s.state is S.RELEASE and s.status is Outcome.TRACKING_LOST and a == (StopOdometry(), GoHome())


def test_tracking_back_before_max_lost_s_continues_the_approach() -> None:
    s, _ = run(
        PHASES["approach_ready"],
        Event.tracking(0.5, True),
        *_lost_frames(0.5, 1.3),
        Event.tracking(1.35, True),
        *_lost_frames(1.35, 2.3),
    )
    assert s.state is S.APPROACH and s.tracked_s == 1.35 and s.lost_frames == 28


def test_lost_since_the_trigger_counts_from_the_trigger() -> None:
    s, _ = run(ControllerSnapshot(), Event.trigger(0.0), Event.grasps_ready(0.2, 5), *_lost_frames(0.0, 1.0))
    assert s.state is S.APPROACH and s.tracked_s == 0.0
    s, _ = step(s, Event.tracking(1.01, False))
    assert s.status is Outcome.TRACKING_LOST


def test_a_tick_while_lost_ends_the_approach_when_frames_stop() -> None:
    """No frame comes after a lost one: the time without tracking still runs out (on the next tick)."""
    s, _ = run(PHASES["approach_ready"], Event.tracking(0.5, True), Event.tracking(0.6, False))
    s, a = step(s, Event.tick(1.4))
    assert s.state is S.APPROACH and a == ()
    s, a = step(s, Event.tick(1.51))
    assert s.state is S.RELEASE and s.status is Outcome.TRACKING_LOST and a == (StopOdometry(), GoHome())
    # While tracking, ticks do nothing of the kind.
    s, _ = run(PHASES["approach_ready"], Event.tracking(0.5, True), Event.tick(3.0))
    assert s.state is S.APPROACH


def test_no_limit_on_lost_tracking() -> None:
    cfg = ControllerConfig(max_lost_s=None, max_lost_frames=None, frame_budget=1000)
    s, _ = run(PHASES["approach_ready"], *_lost_frames(0.5, 5.0), Event.tick(6.0), cfg=cfg)
    assert s.state is S.APPROACH  # the approach timeout still ends it
    s, _ = step(s, Event.tick(1000.0), cfg)
    assert s.state is S.IDLE and s.status is Outcome.TIMEOUT


# ---------------------------------------------------------------------------------- misc semantics


def test_trigger_while_busy_is_ignored_and_next_run_is_fresh() -> None:
    s, _ = run(PHASES["approach_ready"], Event.trigger(0.6), Event.tracking(0.7, False))
    assert s.runs == 1 and s.lost_frames == 1
    s, _ = run(s, Event.no_grasps(1.2), Event.tick(5.0))
    assert s.state is S.IDLE and s.status is Outcome.NO_GRASPS
    s, a = step(s, Event.trigger(6.0, "manual"))
    assert s.runs == 2 and s.frames == 0 and s.lost_frames == 0 and s.n_grasps is None and s.status is None
    assert s.trigger_source == "manual" and a == (RequestGrasps(), StartOdometry())


def test_abort_reason_is_the_status() -> None:
    s, _ = step(PHASES["grasping_closed"], Event.abort(3.5, Outcome.DRIVER_ERROR))
    assert s.status is Outcome.DRIVER_ERROR
    s, a = step(s, Event.tick(10.0))
    assert a == (RunEnded(Outcome.DRIVER_ERROR),)


def test_outcome_is_a_string() -> None:
    assert Outcome.TRACKING_LOST == "tracking_lost" and str(Outcome.GRASPED) == "grasped"


@pytest.mark.parametrize(
    "make",
    [
        lambda: Event.grasps_ready(0.0, 0),
        lambda: Event(kind=K.DISTANCE_REACHED, t_s=0.0),
        lambda: Event.tick(float("nan")),
        lambda: Event(kind="tick", t_s=0.0),
        lambda: Event.abort(0.0, "oops"),
    ],
)
def test_invalid_events(make) -> None:
    with pytest.raises(InputError):
        make()


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("t_grasp_s", -1.0),
        ("hold_s", math.inf),
        ("approach_timeout_s", 0.0),
        ("frame_budget", 0),
        ("max_lost_frames", -1),
        ("max_lost_s", -0.5),
        ("max_lost_s", math.nan),
        ("release_s", float("nan")),
        ("thumb_preshape", 3),
    ],
)
def test_config_validation(field: str, value) -> None:
    with pytest.raises(ConfigError, match=field):
        ControllerConfig(**{field: value})


# ---------------------------------------------------------------------------------- never stuck


def _event_strategy():
    kinds = st.sampled_from(list(EventKind))
    dt = st.one_of(st.just(0.0), st.floats(0.0, 3.0), st.floats(-1.0, 0.0))  # some out-of-order times
    return st.lists(st.tuples(kinds, dt), max_size=60)


_configs = st.builds(
    ControllerConfig,
    t_grasp_s=st.floats(0.0, 3.0),
    hold_s=st.floats(0.0, 6.0),
    release_s=st.floats(0.0, 2.0),
    approach_timeout_s=st.floats(0.1, 20.0),
    frame_budget=st.integers(1, 30),
    max_lost_frames=st.one_of(st.none(), st.integers(0, 5)),
    max_lost_s=st.one_of(st.none(), st.floats(0.0, 3.0)),
)


@settings(max_examples=300, deadline=None)
@given(start=st.sampled_from(sorted(PHASES)), seq=_event_strategy(), cfg=_configs)
def test_never_stuck(start: str, seq, cfg: ControllerConfig) -> None:
    """From any state, any event sequence then ticks up to ``max_run_s`` ends in IDLE, hand home."""
    snap = PHASES[start]
    t = snap.t_s or 0.0
    # every hand action from the initial IDLE on (the phase's own history included)
    history = {
        "idle": [],
        "approach_waiting": [],
        "approach_ready": [],
        "grasping_open": [MoveWrist],
        "grasping_closed": [MoveWrist, CloseFingers],
        "release": [MoveWrist, CloseFingers, GoHome],
    }
    hand = list(history[start])
    runs_ended = 0
    for kind, dt in seq:
        t = max(0.0, t + dt)
        snap, acts = step(snap, make_event(kind, t), cfg)
        hand.extend(type(a) for a in acts if isinstance(a, HAND_ACTIONS))
        runs_ended += sum(isinstance(a, RunEnded) for a in acts)
        # invariants along the way
        assert (snap.deadline_s is None) == (snap.state is S.IDLE)
        assert snap.state is not S.GRASPING or snap.command is not None
    # the start phase's deadline was set with the default config, later ones with ``cfg``
    t_end = max(t, snap.t_s or 0.0) + max(cfg.max_run_s, CFG.max_run_s) + 1e-6
    # ticks at a coarse 0.7 s period (what matters is that time passes)
    while t < t_end:
        t += 0.7
        snap, acts = step(snap, Event.tick(t), cfg)
        hand.extend(type(a) for a in acts if isinstance(a, HAND_ACTIONS))
        runs_ended += sum(isinstance(a, RunEnded) for a in acts)
    assert snap.state is S.IDLE
    assert snap.status is not None or snap.runs == 0
    if any(h in (MoveWrist, CloseFingers) for h in hand):
        assert hand[-1] is GoHome  # the hand ends at home
    # every run ended with exactly one RunEnded (incl. the one in flight in the start phase)
    in_flight = 1 if PHASES[start].state is not S.IDLE else 0
    assert runs_ended == snap.runs - PHASES[start].runs + in_flight


@settings(max_examples=200, deadline=None)
@given(seq=_event_strategy())
def test_step_is_pure(seq) -> None:
    """Same inputs, same outputs; the input snapshot is never modified."""
    snap = ControllerSnapshot()
    t = 0.0
    for kind, dt in seq:
        t = max(0.0, t + dt)
        ev = make_event(kind, t)
        before = _asdict(snap)
        a1 = step(snap, ev)
        a2 = step(snap, ev)
        assert a1 == a2 and _asdict(snap) == before
        snap = a1[0]


def test_numpy_scalars_are_accepted() -> None:
    import numpy as np

    s, _ = run(ControllerSnapshot(), Event.trigger(np.float32(0.5)), Event.grasps_ready(np.float64(0.6), np.int64(4)))
    assert s.state is S.APPROACH and s.n_grasps == 4 and type(s.n_grasps) is int and type(s.t_s) is float
