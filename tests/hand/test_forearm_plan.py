"""The forearm-swing wrist plan (byogg.hand.hannes.plans, HannesConfig.wrist_plan = "forearm_swing")."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from byogg.errors import ConfigError, ShapeError
from byogg.geometry.se3 import rot_y, rot_z, so3_exp, so3_log
from byogg.hand.hannes import HannesConfig, HannesHand, forearm_plans
from byogg.types import Grasp, GraspSet

FLIP = np.diag([-1.0, -1.0, 1.0])


def hand(**kw) -> HannesHand:
    return HannesHand(HannesConfig(wrist_plan="forearm_swing", **kw))


def R_be(q_deg) -> np.ndarray:
    """Hand in the wrist base frame: Ry(ps) Rz(-fe)."""
    ps, fe = np.radians(q_deg)
    return rot_y(ps) @ rot_z(-fe)


def swing_about(R_wf: np.ndarray, rng: np.random.Generator, max_deg: float) -> np.ndarray:
    """A random world rotation whose axis is across the forearm (R_wf's y axis)."""
    u = rng.normal(size=3)
    u -= (u @ R_wf[:, 1]) * R_wf[:, 1]
    u /= np.linalg.norm(u)
    return so3_exp(u * math.radians(rng.uniform(0.0, max_deg)))


def test_plan_recovers_a_known_wrist_and_swing():
    """Target = swing * forearm * wrist(q) * grasp frame: at q's FE the family returns q's PS and that swing."""
    rng = np.random.default_rng(0)
    h = hand()
    R_eg = h.R_ee_grasp
    for i in range(40):
        R_wf = Rotation.random(random_state=i).as_matrix()
        q = (rng.uniform(-85, 85), float(rng.choice(np.arange(-48.0, 33.0, 1.0))))
        S = swing_about(R_wf, rng, 80.0)
        R_wg = S @ R_wf @ R_be(q) @ R_eg
        plans = forearm_plans(R_wg[None], R_wf, R_eg, np.radians([q[1]]))
        assert math.degrees(plans.ps_rad[0, 0, 0]) == pytest.approx(q[0], abs=1e-6)
        assert plans.swing_rad[0, 0, 0] == pytest.approx(np.linalg.norm(so3_log(S)), abs=1e-6)


def test_every_plan_is_a_pure_swing_onto_the_grasp():
    """For each (variant, FE) of the family, the forearm rotation left is about an axis across the forearm,
    of the reported angle, and it puts the hand's grasp frame exactly on the (symmetric) grasp."""
    h = hand()
    R_eg = h.R_ee_grasp
    fe = np.radians(np.linspace(-49, 33, 9))
    R_wg = Rotation.random(6, random_state=2).as_matrix()
    R_wf = Rotation.random(random_state=3).as_matrix()
    plans = forearm_plans(R_wg, R_wf, R_eg, fe)
    assert plans.ps_rad.shape == plans.swing_rad.shape == (6, 2, 9)
    for n in range(6):
        for v, R_t in enumerate((R_wg[n], R_wg[n] @ FLIP)):
            for j in range(len(fe)):
                q = (math.degrees(plans.ps_rad[n, v, j]), math.degrees(fe[j]))
                D = R_t @ (R_wf @ R_be(q) @ R_eg).T  # world rotation the forearm still has to make
                w = so3_log(D)
                assert abs(float(w @ R_wf[:, 1])) < 1e-7  # no roll about the forearm
                assert np.linalg.norm(w) == pytest.approx(plans.swing_rad[n, v, j], abs=1e-7)


def test_solve_finds_the_no_swing_plan_when_the_wrist_alone_reaches_the_grasp():
    """A grasp the wrist reaches from the forearm as it is (PS <= 0, no fold): swing ~0, q ~ that wrist."""
    h = hand()
    kin = h.kinematics
    R_wc = Rotation.random(random_state=7).as_matrix()
    T = np.eye(4)
    T[:3, :3] = R_wc
    R_wf = R_wc @ kin.rotation_base_cam(h.q_home_rad).T
    for q in [(-40.0, 10.0), (-5.0, -30.0), (-70.0, 25.0)]:
        R_wg = R_wf @ R_be(q) @ h.R_ee_grasp
        g = Grasp(contact_m=np.zeros(3), approach=R_wg[:, 2], baseline=R_wg[:, 0], width_m=0.06, score=1.0)
        m = h.solve(g, T)
        assert m.valid_input and m.ik is not None and m.ik.success
        assert math.degrees(m.forearm_swing_rad) < 0.5  # within the FE grid step
        assert m.command.wps_deg == pytest.approx(q[0], abs=1.0)
        assert m.command.wfe_deg == pytest.approx(q[1], abs=0.5)
        assert h.limits.contains(m.command)


def test_solve_prefers_a_plan_the_right_hand_rule_does_not_mirror():
    """With the rule on, a grasp reached by the wrist at PS +40 is planned with a swing and PS <= 0 (the camera
    plan would command -40: the fingers across a mirrored axis, 80 deg of roll left); with the rule off the +40
    wrist is kept. The price is a large swing (measured 103 deg here: a right hand does not like this grasp)."""
    kin = hand().kinematics
    R_wf = np.eye(3)
    T = np.eye(4)
    T[:3, :3] = R_wf @ kin.rotation_base_cam(hand().q_home_rad)
    h_on, h_off = hand(), hand(right_hand_fold_wps=False)
    R_wg = R_wf @ R_be((40.0, 0.0)) @ h_on.R_ee_grasp
    g = Grasp(contact_m=np.zeros(3), approach=R_wg[:, 2], baseline=R_wg[:, 0], width_m=0.06, score=1.0)
    off = h_off.solve(g, T)
    assert off.command.wps_deg == pytest.approx(40.0, abs=1.0) and off.forearm_swing_rad < math.radians(0.5)
    on = h_on.solve(g, T)
    assert on.command.wps_deg <= 0.0
    assert (
        on.ik is not None and on.ik.residual < 1e-9
    )  # the rule leaves no roll: the plan is executed as made
    assert 0.0 < on.forearm_swing_rad < h_on.config.plan_roll_weight * math.radians(80.0)
    one = GraspSet(
        contacts_m=np.zeros((1, 3)),
        approaches=g.approach[None],
        baselines=g.baseline[None],
        widths_m=np.array([0.06]),
        scores=np.array([1.0]),
    )
    assert not h_on.executable_mask(one, T)[0]  # too much swing: not executable


def test_mask_agrees_with_solve_and_rejects_big_swings():
    rng = np.random.default_rng(4)
    h = hand()
    n = 60
    R = Rotation.random(n, random_state=5).as_matrix()
    gs = GraspSet(
        contacts_m=np.zeros((n, 3)),
        approaches=R[:, :, 2],
        baselines=R[:, :, 0],
        widths_m=rng.uniform(0.01, 0.08, n),
        scores=np.full(n, 0.5),
    )
    T = np.eye(4)
    mask = h.executable_mask(gs, T)
    assert mask.dtype == bool and mask.shape == (n,)
    assert 0 < mask.sum() < n
    c = h.config
    for i in range(n):
        m = h.solve(gs[i], T)
        assert m.ik is not None
        ok = m.ik.residual <= math.radians(
            2 * c.executable_wps_tol_deg
        ) + 1e-9 and m.forearm_swing_rad <= math.radians(c.plan_max_swing_deg)
        assert mask[i] == ok
        assert h.limits.contains(m.command)


def test_commands_stay_inside_the_limits_for_any_grasp():
    h = hand()
    rng = np.random.default_rng(9)
    for i in range(50):
        T = np.eye(4)
        T[:3, :3] = Rotation.random(random_state=100 + i).as_matrix()
        a, b = rng.normal(size=3), rng.normal(size=3)
        cmd = h.map_grasp(
            Grasp(contact_m=np.zeros(3), approach=a, baseline=b, width_m=rng.uniform(0, 0.2), score=1.0), T
        )
        assert h.limits.contains(cmd)


def test_bad_plan_settings_and_shapes_are_one_line_errors():
    with pytest.raises(ConfigError, match="wrist_plan"):
        HannesConfig(wrist_plan="elbow")
    with pytest.raises(ConfigError, match="plan_fe_step_deg"):
        HannesConfig(plan_fe_step_deg=0.0)
    with pytest.raises(ConfigError, match="plan_max_swing_deg"):
        HannesConfig(plan_max_swing_deg=0.0)
    with pytest.raises(ShapeError, match="R_world_grasp"):
        forearm_plans(np.eye(3), np.eye(3), np.eye(3), np.zeros(3))
