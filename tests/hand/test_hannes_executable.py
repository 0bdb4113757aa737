"""HannesHand.executable_mask / wps_unfolded_deg: the closed form against the full IK of map_grasp."""

from __future__ import annotations

import numpy as np
import pytest

from byogg.errors import ConfigError
from byogg.geometry.se3 import matrix_from_quat_xyzw, rot_y, rot_z
from byogg.hand.hannes import HannesConfig, HannesHand
from byogg.types import GraspSet

R_CORR = rot_z(np.radians(-90.0)) @ rot_y(np.radians(-45.0))


def grasps_for_targets(
    hand: HannesHand, q_targets_deg: list[tuple[float, float]], widths_m: list[float]
) -> GraspSet:
    """Grasps (world = camera at home, T_world_cam = I) whose desired camera = the camera at each q."""
    kin = hand.kinematics
    R0 = kin.rotation_base_cam(hand.q_home_rad)
    a, b = [], []
    for q in q_targets_deg:
        R_wg = R0.T @ kin.rotation_base_cam(np.radians(q)) @ R_CORR.T
        a.append(R_wg[:, 2])
        b.append(R_wg[:, 0])
    n = len(a)
    return GraspSet(
        contacts_m=np.zeros((n, 3)),
        approaches=np.array(a),
        baselines=np.array(b),
        widths_m=np.array(widths_m, dtype=np.float64),
        scores=np.full(n, 0.5),
    )


def random_grasps(rng: np.random.Generator, n: int) -> GraspSet:
    """Approaches within about 60 deg of the optical axis, random baselines, widths 3-8 cm."""
    a = rng.normal(size=(n, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    a = 0.6 * a + np.array([0.0, 0.0, 1.0])
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = rng.normal(size=(n, 3))
    b -= np.einsum("ij,ij->i", a, b)[:, None] * a
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    return GraspSet(
        contacts_m=np.zeros((n, 3)),
        approaches=a,
        baselines=b,
        widths_m=rng.uniform(0.03, 0.08, n),
        scores=np.full(n, 0.5),
    )


@pytest.mark.slow
@pytest.mark.parametrize("rule", ["xz_norm", "axis_x", "angle", "ik"])
def test_closed_form_ps_matches_the_ik_of_map_grasp(rule: str) -> None:
    """Over 300 random grasps and 3 camera poses: the converged IK's PS to 0.25 deg (measured <= 0.11 deg)."""
    rng = np.random.default_rng(7)
    hand = HannesHand(HannesConfig(alternative_rule=rule))
    gs = random_grasps(rng, 100)
    diffs, agree, n_conv = [], [], 0
    for _ in range(3):
        T = np.eye(4)
        T[:3, :3] = matrix_from_quat_xyzw(np.array([*(0.15 * rng.normal(size=3)), 1.0]))
        T[:3, 3] = rng.normal(size=3) * 0.1  # the translation does not matter
        ps = hand.wps_unfolded_deg(gs, T)
        mask = hand.executable_mask(gs, T)
        for i in range(len(gs)):
            m = hand.solve(gs[i], T)
            ik_ps = float(np.degrees(m.ik.q_rad[0]))
            agree.append(bool(mask[i]) == (not ik_ps > 15.0))
            # the commanded (folded) PS is -|IK PS|: non-executable grasps are exactly the mirrored ones
            assert m.command.wps_deg == pytest.approx(-abs(ik_ps), abs=1e-9)
            if m.ik.success:
                n_conv += 1
                diffs.append(abs(ps[i] - ik_ps))
    diffs = np.array(diffs)
    assert n_conv > 100  # most grasps are reachable (measured 134 (axis_x) .. 240 of 300)
    assert diffs.max() < 0.25, diffs.max()
    # unconverged ones included (targets beyond the limits): measured 0.997-1.0, and 0.93 for "ik",
    # whose choice between the two alternatives the closed form only approximates
    assert np.mean(agree) > (0.9 if rule == "ik" else 0.98), np.mean(agree)


def test_mask_rules_fold_narrow_and_tolerance() -> None:
    hand = HannesHand()
    qs = [(40.0, 5.0), (-40.0, 5.0), (10.0, 0.0), (20.0, -10.0), (40.0, 5.0)]
    gs = grasps_for_targets(hand, qs, [0.05, 0.05, 0.05, 0.05, 0.02])
    ps = hand.wps_unfolded_deg(gs, np.eye(4))
    np.testing.assert_allclose(ps, [q[0] for q in qs], atol=0.05)
    # +40 and +20 are mirrored by the fold; -40 and +10 (within 15 deg) are not; the narrow one is pinched
    mask = hand.executable_mask(gs, np.eye(4))
    assert mask.tolist() == [False, True, True, False, True]
    for i in range(4):  # the full mapping: the commanded PS is > 30 deg off the IK's exactly where not executable
        cmd = hand.map_grasp(gs[i], np.eye(4))
        assert (abs(cmd.wps_deg - np.degrees(cmd.ik.q_rad[0])) > 30.0) == (not mask[i])
    strict = HannesHand(HannesConfig(executable_wps_tol_deg=5.0))
    assert strict.executable_mask(gs, np.eye(4)).tolist() == [False, True, False, False, True]
    no_pinch = HannesHand(HannesConfig(narrow_grasp_zero_wps=False))
    assert no_pinch.executable_mask(gs, np.eye(4)).tolist() == [False, True, True, False, False]
    off = HannesHand(HannesConfig(right_hand_fold_wps=False))
    assert off.executable_mask(gs, np.eye(4)).all()


def test_mask_depends_on_the_camera_rotation() -> None:
    """The same world grasp seen after the camera rolled 60 deg about its optical axis needs another PS."""
    hand = HannesHand()
    gs = grasps_for_targets(hand, [(-30.0, 0.0)], [0.05])
    T = np.eye(4)
    T[:3, :3] = rot_z(np.radians(60.0))
    ps0 = hand.wps_unfolded_deg(gs, np.eye(4))[0]
    ps1 = hand.wps_unfolded_deg(gs, T)[0]
    assert ps0 == pytest.approx(-30.0, abs=0.05)
    assert abs(ps1 - ps0) > 20.0
    assert ps1 == pytest.approx(np.degrees(hand.solve(gs[0], T).ik.q_rad[0]), abs=0.25)


def test_mask_unusable_pose_empty_set_and_config() -> None:
    hand = HannesHand()
    gs = grasps_for_targets(hand, [(40.0, 5.0)], [0.05])
    bad = np.full((4, 4), np.nan)
    assert np.isnan(hand.wps_unfolded_deg(gs, bad)).all()
    assert hand.executable_mask(gs, bad).tolist() == [True]  # the mapping returns home: nothing mirrored
    empty = GraspSet.empty()
    assert hand.executable_mask(empty, np.eye(4)).shape == (0,)
    with pytest.raises(ConfigError, match="executable_wps_tol_deg"):
        HannesConfig(executable_wps_tol_deg=-1.0)


def test_within_limits_option_marks_grasps_beyond_the_fe_limits() -> None:
    """Off by default; on, a grasp needing FE 50 deg (limit 33) is not executable, and the IK stops at the limit."""
    hand = HannesHand()
    gs = grasps_for_targets(hand, [(-20.0, 50.0), (-20.0, 20.0)], [0.05, 0.05])
    assert hand.executable_mask(gs, np.eye(4)).tolist() == [True, True]
    strict = HannesHand(HannesConfig(executable_within_limits=True))
    assert strict.executable_mask(gs, np.eye(4)).tolist() == [False, True]
    m = strict.solve(gs[0], np.eye(4))
    assert not m.ik.success and m.command.wfe_deg == pytest.approx(33.0)
    assert strict.solve(gs[1], np.eye(4)).ik.success
    no_fold = HannesHand(HannesConfig(executable_within_limits=True, right_hand_fold_wps=False))
    assert no_fold.executable_mask(gs, np.eye(4)).tolist() == [False, True]
