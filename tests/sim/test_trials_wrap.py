"""The simulated user's final reach: the forearm turn a user can make (swing, little twist), the wrap that
brings the grasp centre onto the grasp, and byogg trials that hold a mustard bottle and a baseball with the
pipeline's own selected grasp."""

from __future__ import annotations

import math

import numpy as np
import pytest

from byogg.geometry.se3 import so3_exp, so3_log
from byogg.sim.trials.wrap import forearm_turn


def _angle_deg(u: np.ndarray, v: np.ndarray) -> float:
    return math.degrees(math.acos(float(np.clip(u @ v, -1.0, 1.0))))


def test_forearm_swing_is_made_in_full():
    R_F = so3_exp(np.array([0.2, -0.4, 0.1]))
    R_HF = so3_exp(np.array([0.0, 0.3, -0.8]))
    S = R_F @ so3_exp(np.array([0.5, 0.0, -0.4])) @ R_F.T  # a swing (axis across the forearm), 37 deg
    R_des = S @ R_F @ R_HF
    R_turn, swing, twist = forearm_turn(R_F, R_HF, R_des, math.radians(75), math.radians(30))
    R_H = R_turn @ R_F @ R_HF
    assert _angle_deg(R_H[:, 2], R_des[:, 2]) < 0.5
    assert _angle_deg(R_H[:, 0], R_des[:, 0]) < 0.5
    assert math.degrees(swing) == pytest.approx(36.7, abs=0.5) and abs(math.degrees(twist)) < 0.5


def test_forearm_twist_is_limited():
    """The forearm barely rolls about its own axis: a 25 deg roll is made, of an 80 deg roll only 30 deg (the
    rest of the hand's misalignment stays; swinging cannot replace a roll)."""
    R_F, R_HF = np.eye(3), so3_exp(np.array([0.0, 0.0, -math.pi / 4]))
    for want_deg, max_err_deg in ((25.0, 0.5), (80.0, None)):
        R_des = so3_exp(np.array([0.0, math.radians(want_deg), 0.0])) @ R_HF
        R_turn, _, twist = forearm_turn(R_F, R_HF, R_des, math.radians(75), math.radians(30))
        R_H = R_turn @ R_HF
        assert abs(math.degrees(twist)) <= 30.0 + 1e-6
        err = _angle_deg(R_H[:, 2], R_des[:, 2])
        if max_err_deg is not None:
            assert err < max_err_deg
        else:
            assert err > 20.0  # 50 deg of roll could not be made up


mujoco = pytest.importorskip("mujoco")

from byogg.geometry.camera import HANNES_640x480  # noqa: E402
from byogg.sim.trials import (  # noqa: E402
    ByoggConfig,
    RetryConfig,
    StudyConfig,
    StudySettings,
    TrialConfig,
    TrialSpec,
    plan_trials,
    run_trial,
)
from byogg.sim.trials.attempts import rewrap_attempts  # noqa: E402
from byogg.sim.trials.ssc_trial import ssc_target_q, ssc_target_rotation  # noqa: E402
from byogg.sim.trials.world import World  # noqa: E402
from byogg.sim.trials.wrap import wrap  # noqa: E402

K_SMALL = HANNES_640x480.scaled(320, 240)


def _study(method: str, objects: tuple[str, ...] = StudySettings().objects, **trial) -> StudyConfig:
    return StudyConfig(
        study=StudySettings(method=method, objects=objects), trial=TrialConfig(camera=K_SMALL, **trial)
    )


@pytest.mark.slow
def test_wrap_puts_the_grasp_centre_on_the_grasp_and_holds_the_bottle():
    """The SSC user's ideal grasp of the mustard bottle (the reach's approach, closing axis horizontal, at the
    target's aim point) with the wrist set by the Hannes IK: after the wrap the grasp centre is within 2 cm
    of the aim point and the hand's axes within 5 deg; closing and lifting hold the bottle."""
    cfg = _study("cc-ssc", ("mustard_bottle",))
    w = World(
        TrialSpec(trial=1, subject=0, session_index=0, object="mustard_bottle", seed=3), cfg, record=False
    )
    try:
        w.follow_path(w.forearm_path[: int(0.7 * len(w.forearm_path))], 30.0)
        q = ssc_target_q(w)
        w.sim.set_wrist_rad(q)
        w.step_time(1.2)
        info = wrap(w, w.sim.wrist_q(), w.plan.aim_mj, ssc_target_rotation(w), w.plan.approach_mj, 0.15)
        assert info.G_error_m < 0.02, info
        assert info.approach_error_deg < 5.0 and info.closing_axis_error_deg < 5.0, info
        w.sim.close_fingers(int(round(w.hand.fingers_cmd_from_width(0.058))), thumb="pinch")
        w.wait_fingers()
        j = w.judge()
        assert j.success, j
    finally:
        w.close()


@pytest.mark.slow
@pytest.mark.parametrize("index", [9, 10])  # plan_trials(2, 2, PAPER_OBJECTS, 0): mustard bottle, baseball
def test_byogg_trial_holds_with_the_selected_grasp(index):
    spec = plan_trials(2, 2, StudySettings().objects, 0)[index]
    r = run_trial(spec, _study("byogg"))
    assert spec.object == ("mustard_bottle" if index == 9 else "baseball")
    assert r.outcome == "success", r
    assert r.grasp_error_m < 0.03 and r.lift_m > 0.07


@pytest.mark.slow
def test_user_keeps_the_closing_hand_off_the_table():
    """Pressed into the table, the hand is raised by the user (table guard) until it no longer pushes on it
    with more than stop_force_n; without the guard it keeps pushing."""
    cfg = _study("cc-ssc", ("baseball",))
    forces = {}
    for guard in (False, True):
        w = World(
            TrialSpec(trial=1, subject=0, session_index=0, object="baseball", seed=5), cfg, record=False
        )
        try:
            T = w.sim.forearm()
            lowest = min(
                float(w.scene.data.geom_xpos[g][2]) - float(w.scene.model.geom_rbound[g])
                for g in w.sim.geom_ids
            )
            T[2, 3] -= lowest - (w.scene.table_top_z_m - 0.02)  # bounding spheres 2 cm below the top
            T[:2, 3] += 0.3  # away from the ball
            w.sim.place_forearm(T)
            mujoco.mj_forward(w.scene.model, w.scene.data)
            w.table_guard = guard
            w.step_time(0.6)
            forces[guard] = (w.sim.contact_force_other(exclude_body=w.target.body_id), w.raised_m)
        finally:
            w.close()
    u = cfg.trial.user
    assert forces[False][0] > 2 * u.stop_force_n and forces[False][1] == 0.0, forces
    assert forces[True][0] < u.stop_force_n and 0.0 < forces[True][1] <= u.close_raise_max_m, forces


@pytest.mark.slow
def test_second_attempt_after_a_failed_lift_holds_and_takes_time():
    """The hand closed in the air (far from the bottle) lifts nothing; the user's second attempt (open, wrap,
    close) holds the bottle, and the time it takes is on the trial clock. With max_attempts=1 there is none."""
    cfg = _study("cc-ssc", ("mustard_bottle",))
    w = World(
        TrialSpec(trial=1, subject=0, session_index=0, object="mustard_bottle", seed=3), cfg, record=False
    )
    try:
        w.follow_path(w.forearm_path[: int(0.7 * len(w.forearm_path))], 30.0)
        w.sim.set_wrist_rad(ssc_target_q(w))
        w.step_time(1.2)
        cmd = int(round(w.hand.fingers_cmd_from_width(0.058)))
        w.sim.close_fingers(cmd, thumb="pinch")
        w.wait_fingers()
        first = w.judge()
        assert not first.success and first.reason == "not_lifted", first
        assert rewrap_attempts(w, first, lambda n: None, max_attempts=1) == (first, 1)
        q = w.sim.wrist_q()
        calls = []

        def again(n: int) -> None:
            calls.append(n)
            w.open_hand()
            assert w.sim.finger_q() < math.radians(-50.0)  # open again
            G, R = w.follow_target(w.plan.aim_mj, ssc_target_rotation(w))
            wrap(w, q, G, R, w.plan.approach_mj, 0.15)
            w.sim.close_fingers(cmd, thumb="pinch")
            w.wait_fingers()

        t0 = w.t
        j, n = rewrap_attempts(w, first, again, max_attempts=3)
        assert j.success and n == 2 and calls == [2], (j, n)
        assert j.t_lifted_s - t0 > 3.0  # open, wrap, close and lift again: seconds that count in the AGT
    finally:
        w.close()


@pytest.mark.slow
def test_second_wrap_cannot_roll_the_forearm_further():
    """The forearm's roll limit counts from before the first wrap: asking twice for an 80 deg roll about the
    approach leaves the forearm rolled by at most max_forearm_twist_deg from where it started."""
    cfg = _study("cc-ssc", ("baseball",))
    w = World(TrialSpec(trial=1, subject=0, session_index=0, object="baseball", seed=5), cfg, record=False)
    try:
        w.follow_path(w.forearm_path[: int(0.5 * len(w.forearm_path))], 30.0)
        R_F0 = w.sim.forearm()[:3, :3].copy()
        TH = w.sim.T_mj_grasp()
        axis_F = R_F0[:, 1]  # the forearm's long axis (base y)
        R_des = so3_exp(math.radians(80.0) * axis_F) @ TH[:3, :3]
        G = TH[:3, 3] + np.array([0.0, 0.0, 0.10])  # up in the air: nothing in the way
        for k in range(2):
            wrap(w, w.sim.wrist_q(), G, R_des, w.plan.approach_mj, 0.2)
            R_rel = R_F0.T @ w.sim.forearm()[:3, :3]
            y = R_rel @ np.array([0.0, 1.0, 0.0])  # undo the swing, what is left is the roll about y
            swing = np.cross([0.0, 1.0, 0.0], y)
            s = float(np.linalg.norm(swing))
            S = so3_exp(swing / s * math.asin(min(1.0, s))) if s > 1e-9 else np.eye(3)
            roll = so3_log(S.T @ R_rel)
            max_twist = cfg.trial.user.max_forearm_twist_deg
            assert abs(math.degrees(roll[1])) <= max_twist + 3.0, (k, np.degrees(roll))
            if k == 0:
                assert abs(math.degrees(roll[1])) >= max_twist - 5.0, np.degrees(roll)
    finally:
        w.close()


@pytest.mark.slow
def test_user_edges_closer_when_the_hand_does_not_respond():
    """Trial 34 of the seed-0 study (spray bottle): the reach ends just outside the trigger distance; a user who
    holds still gets no distance trigger, one who edges the hand up to 3 cm closer does."""
    spec = plan_trials(5, 6, StudySettings().objects, 0)[33]
    assert spec.trial == 34 and spec.object == "spray_bottle"
    once = RetryConfig(max_attempts=1)
    full = StudyConfig(trial=TrialConfig(retry=once, byogg=ByoggConfig(creep_m=0.0)))
    still = run_trial(spec, full)
    assert still.failure_reason == "approach: no distance trigger", still
    edged = run_trial(spec, StudyConfig(trial=TrialConfig(retry=once)))
    assert not edged.failure_reason.startswith("approach") and math.isfinite(edged.wps_deg), edged
