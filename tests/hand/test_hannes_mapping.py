"""HannesHand: grasp -> pre-shape mapping, rules, command limits, config, registry."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from byogg.errors import ConfigError, ShapeError
from byogg.geometry.se3 import make_T, matrix_from_axis_angle, rot_x, rot_y, rot_z, so3_exp, so3_log
from byogg.hand import HAND, HandModel
from byogg.hand.hannes import HannesConfig, HannesHand, HannesMapping
from byogg.types import Grasp, HandCommand

R_CORR = rot_z(-math.pi / 2) @ rot_y(-math.pi / 4)
RZ_PI = rot_z(math.pi)


def grasp_from_R(R_world_grasp: np.ndarray, width_m: float = 0.05) -> Grasp:
    """Grasp whose rotation [b, a x b, a] is ``R_world_grasp``."""
    return Grasp(
        contact_m=np.array([0.0, 0.0, 0.3]),
        approach=R_world_grasp[:, 2].copy(),
        baseline=R_world_grasp[:, 0].copy(),
        width_m=width_m,
        score=0.9,
    )


def grasp_for_camera_target(hand: HannesHand, q_target_rad: np.ndarray, width_m: float = 0.05) -> Grasp:
    """Grasp (world = current camera at home, T_world_cam = I) whose desired camera = camera at q_target."""
    kin = hand.kinematics
    R_cam_des = kin.rotation_base_cam(hand.q_home_rad).T @ kin.rotation_base_cam(q_target_rad)
    return grasp_from_R(R_cam_des @ R_CORR.T, width_m)


@pytest.fixture
def hand() -> HannesHand:
    return HannesHand()


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    from byogg.geometry.se3 import matrix_from_quat_xyzw

    return matrix_from_quat_xyzw(q)


# --------------------------------------------------------------------------- smoke / registry
def test_registry_and_protocol() -> None:
    assert "hannes" in HAND.names()
    hand = HAND.create("hannes")
    assert isinstance(hand, HannesHand)
    assert isinstance(hand, HandModel)
    assert HAND.get_config_cls("hannes") is HannesConfig
    hand2 = HAND.create("hannes", alternative_rule="axis_x", right_hand_fold_wps=False)
    assert hand2.config.alternative_rule == "axis_x" and not hand2.config.right_hand_fold_wps
    with pytest.raises(ConfigError, match="unknown parameter"):
        HAND.create("hannes", not_a_field=1)


def test_config_defaults_are_the_authors(hand: HannesHand) -> None:
    c = hand.config
    assert (c.L1_m, c.L2_m, c.eul_e2c_deg, c.t_e2c_m) == (0.0, 0.08, (90.0, 90.0, -15.0), (-0.02, 0.0, 0.0))
    assert (c.wps_limits_deg, c.wps_cmd_limits, c.wfe_limits_deg, c.wfe_cmd_limits) == (
        (-90.0, 90.0),
        (-100, 100),
        (-49.0, 33.0),
        (0, 100),
    )
    assert c.fingers_cmd_limits == (0, 70) and c.fingers_map_cmd == (95.0, 25.0)
    assert (c.narrow_grasp_zero_wps, c.narrow_grasp_width_m, c.right_hand_fold_wps) == (True, 0.024, True)
    assert (c.grasp_correction_rz_deg, c.grasp_correction_ry_deg) == (-90.0, -45.0)
    assert (c.ik_gains_per_s, c.ik_dt_s, c.ik_max_steps, c.ik_tol_rad, c.ik_stop_rule) == (
        (40.0, 40.0),
        1e-3,
        200,
        1e-3,
        "fixed_steps",
    )
    assert (c.home_wps_cmd, c.home_wfe_cmd, c.home_fingers_cmd, c.home_wps_deg, c.home_wfe_deg) == (
        0,
        50,
        0,
        1.0,
        6.35,
    )


def test_home(hand: HannesHand) -> None:
    h = hand.home()
    assert isinstance(h, HandCommand)
    assert (h.wps_cmd, h.wfe_cmd, h.fingers_cmd, h.fingers) == (0, 50, 0, 0.0)
    assert (h.wps_deg, h.wfe_deg) == (1.0, 6.35)
    assert hand.limits.contains(h)


def test_config_lists_become_tuples() -> None:
    cfg = HAND.make_config(
        "hannes", {"wps_limits_deg": [-80, 80], "eul_e2c_deg": [90, 90, -10], "ik_gains_per_s": [20, 30]}
    )
    assert cfg.wps_limits_deg == (-80.0, 80.0) and cfg.eul_e2c_deg == (90.0, 90.0, -10.0)
    assert cfg.ik_gains_per_s == (20.0, 30.0)
    hash(cfg)  # frozen and hashable


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"wps_limits_deg": (90.0, -90.0)}, "wps_limits_deg"),
        ({"wfe_cmd_limits": (0.5, 100)}, "wfe_cmd_limits"),
        ({"fingers_cmd_limits": (70, 0)}, "fingers_cmd_limits"),
        ({"fingers_map_cmd": (25.0, 95.0)}, "fingers_map_cmd"),
        ({"fingers_map_width_m": (0.08, 0.0)}, "fingers_map_width_m"),
        ({"narrow_grasp_width_m": -0.1}, "narrow_grasp_width_m"),
        ({"alternative_rule": "coin"}, "alternative_rule"),
        ({"ik_stop_rule": "never"}, "ik_stop_rule"),
        ({"ik_max_steps": 0}, "ik_max_steps"),
        ({"ik_gains_per_s": (40.0, -1.0)}, "ik_gains_per_s"),
        ({"home_wfe_cmd": 101}, "home_wfe_cmd"),
        ({"home_wfe_deg": 40.0}, "home_wfe_deg"),
        ({"L2_m": float("nan")}, "L2_m"),
        ({"eul_e2c_deg": (90.0, 90.0)}, "eul_e2c_deg"),
        ({"command_rounding": "up"}, "command_rounding"),
        ({"right_hand_fold_wps": "yes"}, "right_hand_fold_wps"),
        ({"pose_rotation_tol": 0.0}, "pose_rotation_tol"),
    ],
)
def test_config_validation(kwargs: dict, field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        HannesConfig(**kwargs)


# ------------------------------------------------------------------------ hand-computed cases
def test_grasp_matching_home_camera_maps_to_home_angles(hand: HannesHand) -> None:
    # R_grasp Rz(-90) Ry(-45) = I with T_world_cam = I: the desired camera is the current (home) one.
    m = hand.solve(grasp_from_R(R_CORR.T, width_m=0.05), np.eye(4))
    assert m.valid_input and not m.flipped
    assert m.ik is not None and m.ik.success and m.ik.reason == "converged"
    np.testing.assert_allclose(np.degrees(m.ik.q_rad), [1.0, 6.35], atol=1e-9)
    c = m.command
    # PS 1 deg folded to -1 deg by the right-hand rule; FE 6.35 deg -> (6.35 + 49) / 82 * 100 = 67.5 -> 68.
    assert (c.wps_deg, c.wfe_deg) == (pytest.approx(-1.0), pytest.approx(6.35))
    assert (c.wps_cmd, c.wfe_cmd) == (-1, 68)
    # width 5 cm: 95 - 875 * 0.05 = 51.25 -> 51.
    assert c.fingers_cmd == 51 and c.fingers == pytest.approx(51 / 70)
    no_fold = HannesHand(HannesConfig(right_hand_fold_wps=False)).map_grasp(grasp_from_R(R_CORR.T), np.eye(4))
    assert (no_fold.wps_cmd, no_fold.wps_deg) == (1, pytest.approx(1.0))


def test_reachable_grasp_maps_to_its_wrist_angles(hand: HannesHand) -> None:
    q_star = np.radians([-30.0, 10.0])
    c = hand.map_grasp(grasp_for_camera_target(hand, q_star), np.eye(4))
    assert c.ik is not None and c.ik.success
    assert c.wps_deg == pytest.approx(-30.0, abs=0.05) and c.wfe_deg == pytest.approx(10.0, abs=0.05)
    # -30 deg -> -33.3 -> -33; 10 deg -> 59 / 82 * 100 = 71.95 -> 72.
    assert (c.wps_cmd, c.wfe_cmd) == (-33, 72)


def test_camera_already_at_desired_orientation_keeps_current_wrist(hand: HannesHand) -> None:
    rng = np.random.default_rng(5)
    R_wg = random_rotation(rng)
    T_world_cam = make_T(R_wg @ R_CORR, [0.1, -0.2, 0.3])  # current camera = desired camera
    q_now = np.radians([-20.0, 0.0])
    m = hand.solve(grasp_from_R(R_wg), T_world_cam, q_current_rad=q_now)
    np.testing.assert_allclose(m.R_cam_target, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(m.ik.q_rad, q_now, atol=1e-12)
    assert m.command.wps_deg == pytest.approx(-20.0) and m.command.wfe_deg == pytest.approx(0.0, abs=1e-9)


def test_uses_R_wc_not_R_cw(hand: HannesHand) -> None:
    """The grasp is re-expressed in the current camera frame with R_wc^T (the authors' no-encoder path uses R_cw)."""
    rng = np.random.default_rng(6)
    for _ in range(5):
        R_wc = random_rotation(rng)
        R_wg = R_wc @ R_CORR.T @ so3_exp(rng.normal(scale=0.3, size=3))  # near the current camera
        g_world = grasp_from_R(R_wg)
        g_cam = grasp_from_R(R_wc.T @ R_wg)
        got = hand.map_grasp(g_world, make_T(R_wc, rng.normal(size=3)))
        want = hand.map_grasp(g_cam, np.eye(4))
        assert got.as_dict() == pytest.approx(want.as_dict(), abs=1e-9)
        # The authors' no-encoder path (R_cw) gives another answer: the test can tell them apart.
        wrong = hand.map_grasp(g_world, make_T(R_wc.T, np.zeros(3)))
        assert wrong.as_dict() != pytest.approx(want.as_dict(), abs=1e-3)


def test_q_current_is_the_ik_start(hand: HannesHand) -> None:
    q_star = np.radians([-45.0, -20.0])
    kin = hand.kinematics
    q_now = np.radians([-40.0, -15.0])
    # desired camera expressed in the current camera (at q_now)
    R_cam_des = kin.rotation_base_cam(q_now).T @ kin.rotation_base_cam(q_star)
    m = hand.solve(grasp_from_R(R_cam_des @ R_CORR.T), np.eye(4), q_current_rad=q_now)
    np.testing.assert_allclose(m.q_start_rad, q_now)
    np.testing.assert_allclose(m.ik.q_rad, q_star, atol=1e-4)
    # NaN wrist reading -> start from home; out-of-range reading -> clipped
    assert np.allclose(
        hand.solve(grasp_from_R(R_CORR.T), np.eye(4), [np.nan, 0.0]).q_start_rad, hand.q_home_rad
    )
    np.testing.assert_allclose(
        hand.solve(grasp_from_R(R_CORR.T), np.eye(4), [9.0, -9.0]).q_start_rad,
        hand.kinematics.q_limits_rad[:, [1, 0]].diagonal(),
    )
    with pytest.raises(ShapeError, match="q_current_rad"):
        hand.map_grasp(grasp_from_R(R_CORR.T), np.eye(4), q_current_rad=np.zeros(3))


# ------------------------------------------------------------------------------------ rules
def test_narrow_grasp_rule(hand: HannesHand) -> None:
    q_star = np.radians([-30.0, 10.0])
    narrow = hand.map_grasp(grasp_for_camera_target(hand, q_star, width_m=0.02), np.eye(4))
    wide = hand.map_grasp(grasp_for_camera_target(hand, q_star, width_m=0.03), np.eye(4))
    at_threshold = hand.map_grasp(grasp_for_camera_target(hand, q_star, width_m=0.024), np.eye(4))
    assert narrow.wps_cmd == 0 and narrow.wps_deg == 0.0
    assert wide.wps_cmd == -33 and at_threshold.wps_cmd == -33  # strictly below the threshold only
    assert narrow.wfe_cmd == wide.wfe_cmd == 72  # FE untouched
    off = HannesHand(HannesConfig(narrow_grasp_zero_wps=False))
    assert off.map_grasp(grasp_for_camera_target(off, q_star, width_m=0.02), np.eye(4)).wps_cmd == -33
    thr = HannesHand(HannesConfig(narrow_grasp_width_m=0.04))
    assert thr.map_grasp(grasp_for_camera_target(thr, q_star, width_m=0.03), np.eye(4)).wps_cmd == 0


def test_right_hand_fold_rule() -> None:
    q_star = np.radians([30.0, 0.0])
    on = HannesHand()
    off = HannesHand(HannesConfig(right_hand_fold_wps=False))
    c_on = on.map_grasp(grasp_for_camera_target(on, q_star), np.eye(4))
    c_off = off.map_grasp(grasp_for_camera_target(off, q_star), np.eye(4))
    assert c_off.wps_deg == pytest.approx(30.0, abs=0.05) and c_off.wps_cmd == 33
    assert c_on.wps_deg == pytest.approx(-30.0, abs=0.05) and c_on.wps_cmd == -33
    np.testing.assert_allclose(c_on.ik.q_rad, c_off.ik.q_rad)  # the IK result itself is not folded
    assert c_on.ik.q_rad[0] > 0


def test_finger_map_monotone_clamped_and_authors_discrepancy(hand: HannesHand) -> None:
    widths = np.concatenate([[-1.0, -1e-3], np.linspace(0.0, 0.1, 201), [1.0, 1e6]])
    cmds = np.array([hand.fingers_cmd_from_width(w) for w in widths])
    assert np.all(np.diff(cmds) <= 1e-12)  # wider grasp -> more open hand (smaller command)
    assert cmds.min() >= 0 and cmds.max() <= 70
    # authors: 95 - 875 w; clamped at 70 below w = 25/875 = 0.02857 m.
    assert hand.fingers_cmd_from_width(0.0) == 70.0
    assert hand.fingers_cmd_from_width(25 / 875) == pytest.approx(70.0)
    assert hand.fingers_cmd_from_width(0.04) == pytest.approx(95 - 875 * 0.04)
    assert hand.fingers_cmd_from_width(0.08) == pytest.approx(25.0)
    assert hand.fingers_cmd_from_width(float("nan")) == 0.0  # unusable -> open
    # configurable map, still clamped
    custom = HannesHand(HannesConfig(fingers_map_width_m=(0.01, 0.09), fingers_map_cmd=(200.0, -50.0)))
    assert custom.fingers_cmd_from_width(0.0) == 70.0 and custom.fingers_cmd_from_width(0.09) == 0.0
    # through map_grasp
    fc = [
        hand.map_grasp(grasp_from_R(R_CORR.T, width_m=w), np.eye(4)).fingers_cmd
        for w in (0.01, 0.03, 0.05, 0.08)
    ]
    assert fc == sorted(fc, reverse=True) and fc[0] == 70 and fc[-1] == 25


@pytest.mark.parametrize("rule", ["xz_norm", "angle", "ik"])
def test_flipped_alternative_chosen_when_it_needs_less_rotation(rule: str) -> None:
    hand = HannesHand(HannesConfig(alternative_rule=rule))
    q_star = np.radians([-25.0, -10.0])
    kin = hand.kinematics
    R_near = kin.rotation_base_cam(hand.q_home_rad).T @ kin.rotation_base_cam(q_star)  # small, reachable
    # desired camera = R_near Rz(180): the flipped alternative (R_near) needs far less rotation
    m = hand.solve(grasp_from_R(R_near @ RZ_PI @ R_CORR.T), np.eye(4))
    assert m.flipped
    np.testing.assert_allclose(m.R_cam_target, R_near, atol=1e-12)
    np.testing.assert_allclose(m.ik.q_rad, q_star, atol=1e-3)
    # and the original when it is the small one
    m2 = hand.solve(grasp_from_R(R_near @ R_CORR.T), np.eye(4))
    assert not m2.flipped
    np.testing.assert_allclose(m2.ik.q_rad, q_star, atol=1e-3)
    # a parallel-jaw grasp is symmetric: b -> -b gives the same wrist command
    assert m.command.as_dict() == pytest.approx(m2.command.as_dict(), abs=1e-6)


def test_authors_axis_x_rule_ignores_the_z_part() -> None:
    """The authors' rule (smaller |theta r_x|) keeps a near-180-degree turn about the optical axis.

    That turn has almost no x component, so the rule prefers it over the small flipped variant; the
    IK then runs PS into a limit. This is why the default is ``xz_norm``.
    """
    hand = HannesHand(HannesConfig(alternative_rule="axis_x"))
    kin = hand.kinematics
    q_star = np.radians([-25.0, -10.0])
    R_near = kin.rotation_base_cam(hand.q_home_rad).T @ kin.rotation_base_cam(q_star)
    m = hand.solve(grasp_from_R(R_near @ RZ_PI @ R_CORR.T), np.eye(4))
    assert not m.flipped and m.alternative_costs[0] < m.alternative_costs[1]
    assert m.ik is not None and not m.ik.success
    assert hand.limits.contains(m.command)
    # with the flip it would have been reachable
    assert HannesHand().solve(grasp_from_R(R_near @ RZ_PI @ R_CORR.T), np.eye(4)).ik.success


@pytest.mark.parametrize("rule", ["axis_x", "xz_norm", "angle"])
def test_alternative_rule_is_argmin_of_its_cost(rule: str) -> None:
    hand = HannesHand(HannesConfig(alternative_rule=rule))
    rng = np.random.default_rng(7)
    for _ in range(40):
        m = hand.solve(grasp_from_R(random_rotation(rng)), np.eye(4))
        w0 = so3_log(m.R_cam_target if not m.flipped else m.R_cam_target @ RZ_PI)
        w1 = so3_log((m.R_cam_target if not m.flipped else m.R_cam_target @ RZ_PI) @ RZ_PI)
        cost = {
            "axis_x": lambda w: abs(w[0]),
            "xz_norm": lambda w: math.hypot(w[0], w[2]),
            "angle": lambda w: float(np.linalg.norm(w)),
        }[rule]
        assert m.alternative_costs == pytest.approx((cost(w0), cost(w1)), abs=1e-9)
        assert m.flipped == (cost(w1) < cost(w0))


def test_no_alternative_when_disabled() -> None:
    hand = HannesHand(HannesConfig(try_flipped_alternative=False))
    q_star = np.radians([-25.0, -10.0])
    kin = hand.kinematics
    R_near = kin.rotation_base_cam(hand.q_home_rad).T @ kin.rotation_base_cam(q_star)
    m = hand.solve(grasp_from_R(R_near @ RZ_PI @ R_CORR.T), np.eye(4))
    assert not m.flipped and m.alternative_costs[1] == math.inf


# ------------------------------------------------------------------------- invalid input -> home
def _assert_home(hand: HannesHand, m: HannesMapping) -> None:
    home = hand.home()
    assert not m.valid_input and m.reason
    c = m.command
    assert (c.wps_cmd, c.wfe_cmd, c.fingers_cmd) == (home.wps_cmd, home.wfe_cmd, home.fingers_cmd)
    assert c.ik is not None and not c.ik.success and c.ik.reason.startswith("invalid_input")
    assert hand.limits.contains(c)


@pytest.mark.parametrize(
    "approach, baseline, width",
    [
        ([np.nan, 0, 1], [1, 0, 0], 0.05),
        ([0, 0, 1], [np.inf, 0, 0], 0.05),
        ([0, 0, 0], [1, 0, 0], 0.05),
        ([0, 0, 1], [0, 0, 2], 0.05),  # baseline parallel to approach
        ([0, 0, 1], [1, 0, 0], float("nan")),
        ([0, 0, 1], [1, 0, 0], float("inf")),
    ],
)
def test_invalid_grasp_gives_home(hand: HannesHand, approach: list, baseline: list, width: float) -> None:
    g = Grasp(
        contact_m=np.zeros(3),
        approach=np.array(approach, float),
        baseline=np.array(baseline, float),
        width_m=width,
        score=0.5,
    )
    _assert_home(hand, hand.solve(g, np.eye(4)))


@pytest.mark.parametrize(
    "T",
    [
        np.full((4, 4), np.nan),
        make_T(np.eye(3), [np.inf, 0, 0]),
        make_T(2.0 * np.eye(3)),  # scaled, not a rotation
        make_T(np.diag([1.0, 1.0, -1.0])),  # reflection
        np.zeros((4, 4)),
    ],
)
def test_invalid_pose_gives_home(hand: HannesHand, T: np.ndarray) -> None:
    _assert_home(hand, hand.solve(grasp_from_R(R_CORR.T), T))


def test_pose_shape_error(hand: HannesHand) -> None:
    with pytest.raises(ShapeError, match="T_world_cam"):
        hand.map_grasp(grasp_from_R(R_CORR.T), np.eye(3))


def test_unnormalised_grasp_vectors_are_normalised(hand: HannesHand) -> None:
    rng = np.random.default_rng(8)
    R = random_rotation(rng)
    g = grasp_from_R(R)
    a = g.approach * 1e300
    b = (g.baseline + 0.3 * g.approach) * 1e-300  # not orthogonal, tiny
    g2 = dataclasses.replace(g, approach=a, baseline=b)
    assert hand.map_grasp(g2, np.eye(4)).as_dict() == pytest.approx(
        hand.map_grasp(g, np.eye(4)).as_dict(), abs=1e-9
    )


def test_slightly_non_orthonormal_pose_is_projected(hand: HannesHand) -> None:
    R = matrix_from_axis_angle([0.2, 1.0, -0.3], 0.7)
    T = make_T(R * (1 + 1e-5))
    g = grasp_from_R(R @ R_CORR.T)
    m = hand.solve(g, T)
    assert m.valid_input
    np.testing.assert_allclose(m.R_cam_target, np.eye(3), atol=1e-9)


# -------------------------------------------------------------------------- command functions
def test_clamp_command(hand: HannesHand) -> None:
    c = hand.clamp_command(1e9, -1e9, float("nan"))
    assert (c.wps_cmd, c.wfe_cmd, c.fingers_cmd) == (100, 0, 0)
    assert (c.wps_deg, c.wfe_deg) == (90.0, -49.0)
    c = hand.clamp_command(float("nan"), "x", float("inf"))  # type: ignore[arg-type]
    assert (c.wps_cmd, c.wfe_cmd, c.fingers_cmd) == (0, 50, 0)  # home values of each channel
    c = hand.clamp_command(-33.6, 71.5, 69.5, wps_deg=-500.0, wfe_deg=float("nan"))
    assert (c.wps_cmd, c.wfe_cmd, c.fingers_cmd) == (-34, 72, 70)
    assert c.wps_deg == -90.0 and c.wfe_deg == pytest.approx(-49 + 0.72 * 82)
    for cmd in (c, hand.clamp_command(0, 0, 0)):
        assert hand.limits.contains(cmd)
        assert all(type(v) is int for v in (cmd.wps_cmd, cmd.wfe_cmd, cmd.fingers_cmd))
    trunc = HannesHand(HannesConfig(command_rounding="truncate"))
    c = trunc.clamp_command(-33.6, 71.9, 69.9)
    assert (c.wps_cmd, c.wfe_cmd, c.fingers_cmd) == (-33, 71, 69)


def test_command_from_angles(hand: HannesHand) -> None:
    c = hand.command_from_angles(90.0, -49.0, 1.0)
    assert (c.wps_cmd, c.wfe_cmd, c.fingers_cmd, c.fingers) == (100, 0, 70, 1.0)
    c = hand.command_from_angles(-200.0, 1e9, -3.0)
    assert (c.wps_cmd, c.wfe_cmd, c.fingers_cmd) == (-100, 100, 0)
    assert (c.wps_deg, c.wfe_deg) == (-90.0, 33.0)
    c = hand.command_from_angles(float("nan"), float("-inf"), float("nan"))
    assert (c.wps_cmd, c.wfe_cmd, c.fingers_cmd) == (0, 50, 0)
    assert hand.limits.contains(c)
    c = hand.command_from_angles(0.0, -8.0, 0.5)
    assert (c.wps_cmd, c.wfe_cmd, c.fingers_cmd) == (0, 50, 35)
    assert hand.angles_from_command(0, 50) == pytest.approx((0.0, -8.0))


def test_limits_contains_rejects_outside(hand: HannesHand) -> None:
    ok = hand.home()
    assert hand.limits.contains(ok)
    for change in (
        {"wps_cmd": 101},
        {"wfe_cmd": -1},
        {"fingers_cmd": 71},
        {"wps_deg": float("nan")},
        {"fingers": 1.5},
        {"wfe_deg": 40.0},
        {"wps_cmd": 1.0},
    ):
        assert not hand.limits.contains(dataclasses.replace(ok, **change))


def test_rotated_camera_pose_is_rotation_only(hand: HannesHand) -> None:
    # Only the rotation of T_world_cam matters (the wrist mapping is orientation-only).
    R = rot_x(0.3) @ rot_z(-0.4)
    g = grasp_from_R(R @ R_CORR.T @ rot_y(0.2))
    a = hand.map_grasp(g, make_T(R, [0, 0, 0]))
    b = hand.map_grasp(g, make_T(R, [5.0, -3.0, 100.0]))
    assert a.as_dict() == b.as_dict()
