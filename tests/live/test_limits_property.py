"""A property over random source behaviour (frame gaps and stalls, EMG patterns and silences, sources, the
worker and the hand model misbehaving): no command outside the hand's limits ever reaches the driver, and
every session ends with the hand home and a final safe state."""

from __future__ import annotations

from fakes import FakeCamera, FakeEmg, TestClock, cocontraction_at, drive, fake_pipeline, make_loop
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from byogg.errors import InputError
from byogg.hw.simulated import SimulatedProsthesis, SimulatedProsthesisConfig
from byogg.live.config import LiveSettings
from byogg.live.events import CommandSent, SafeState, SessionEnded
from byogg.types import HandCommand

LIMITS = {"wps_cmd": (-100, 100), "wfe_cmd": (0, 100), "fingers_cmd": (0, 70)}  # the Hannes model's


def _windows(max_n: int):
    return st.lists(st.tuples(st.floats(0.0, 4.0), st.floats(0.05, 1.5)), max_size=max_n).map(
        lambda ws: tuple((a, a + d) for a, d in ws))


int_cmd = st.integers(-1000, 1000)
wild_commands = st.one_of(
    st.none(),  # the model's own (inside the limits)
    st.tuples(int_cmd, int_cmd, int_cmd).map(lambda v: HandCommand(
        wps_deg=0.0, wfe_deg=0.0, fingers=0.5, wps_cmd=v[0], wfe_cmd=v[1], fingers_cmd=v[2])),
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    stalls=_windows(3),
    silences=_windows(3),
    triggers=st.lists(st.floats(0.2, 5.0), min_size=1, max_size=4),
    camera_raise=st.one_of(st.none(), st.floats(0.5, 15.0)),  # past the 6 s session: no raise
    emg_raise=st.one_of(st.none(), st.floats(0.5, 15.0)),
    emg_lag=st.sampled_from([0.0, 0.03]),
    step_m=st.floats(0.005, 0.05),
    lost=st.sets(st.integers(0, 150), max_size=30),
    odometry_fail_at=st.one_of(st.none(), st.integers(5, 400)),
    depth_fails=st.integers(0, 3).map(lambda k: k == 0),
    command=wild_commands,
    fps=st.sampled_from([15.0, 30.0, 60.0]),
)
def test_no_command_outside_the_limits(stalls, silences, triggers, camera_raise, emg_raise, emg_lag, step_m, lost,
                                       odometry_fail_at, depth_fails, command, fps):
    clock = TestClock()
    t0 = clock()
    camera = FakeCamera(clock, fps=fps, stalls=tuple((t0 + a, t0 + b) for a, b in stalls),
                        raise_at_s=None if camera_raise is None else t0 + camera_raise)
    emg = FakeEmg(clock, cocontraction_at(*(t0 + t for t in triggers)), lag_s=emg_lag,
                  silences=tuple((t0 + a, t0 + b) for a, b in silences),
                  raise_at_s=None if emg_raise is None else t0 + emg_raise)
    # the driver refuses (raises on) anything outside the model's limits: a refusal would be a hand_error
    hand = SimulatedProsthesis(SimulatedProsthesisConfig(fingers_cmd_range=LIMITS["fingers_cmd"],
                                                         limit_policy="refuse"), clock=clock)
    pipe = fake_pipeline(step_m=step_m)
    pipe.odometry.lost = set(lost)
    pipe.odometry.fail_at = odometry_fail_at
    if depth_fails:
        pipe.depth.fail_with = InputError("depth: failed")
    if command is not None:
        pipe.hand.map_grasp = lambda grasp, T: command
    loop, rec = make_loop(clock, camera=camera, emg=emg, hand=hand, pipeline=pipe,
                          settings=LiveSettings(duration_s=6.0, worker_timeout_s=1.0))
    drive(loop, t0 + 20.0)
    loop.finish()

    for r in hand.records:
        assert not r.refused and not r.clamped, r
        if r.op in ("send", "close_fingers"):
            for name, value in r.requested.items():
                if name in LIMITS:
                    lo, hi = LIMITS[name]
                    assert isinstance(value, int) and lo <= value <= hi, (name, value)
    for c in rec.of(CommandSent):
        if c.command is not None:
            assert LIMITS["wps_cmd"][0] <= c.command.wps_cmd <= LIMITS["wps_cmd"][1]
            assert LIMITS["wfe_cmd"][0] <= c.command.wfe_cmd <= LIMITS["wfe_cmd"][1]
        if c.fingers_cmd is not None:
            assert LIMITS["fingers_cmd"][0] <= c.fingers_cmd <= LIMITS["fingers_cmd"][1]
    assert hand.is_home
    assert isinstance(rec.events[-1], SessionEnded) and isinstance(rec.events[-2], SafeState)
    assert loop.guard.fault is None  # the driver never had to refuse anything
