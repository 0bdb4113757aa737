"""The Hannes mapping rules (byogg.hand.hannes.rules), pure functions, against answers computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from byogg.geometry.se3 import rot_x, rot_y, rot_z
from byogg.hand.hannes import HannesConfig
from byogg.hand.hannes.rules import (
    alternative_cost,
    alternative_costs,
    executable_camera_plan,
    executable_forearm_plan,
    flip_by_reach,
    forearm_plan_cost,
    ik_choice_key,
    ps_command_deg,
    wrist_command,
)
from byogg.hand.ik import OrientationIKResult

OFF = dict(narrow_grasp_zero_wps=False, right_hand_fold_wps=False)
WIDE = np.array(0.05)


def _ps(cfg: HannesConfig, ps: float, width: float = 0.05) -> float:
    return float(ps_command_deg(cfg, np.array(ps), np.array(width)))


def test_ps_command_clips_to_the_limits_only_when_the_rules_are_off() -> None:
    c = HannesConfig(**OFF)
    assert [_ps(c, v) for v in (40.0, -30.0, 120.0, -95.0)] == [40.0, -30.0, 90.0, -90.0]
    assert _ps(c, 40.0, width=0.01) == 40.0  # no pinch rule


def test_ps_command_always_pinch_zeroes_narrow_grasps_only() -> None:
    c = HannesConfig(narrow_grasp_zero_wps=True, right_hand_fold_wps=False, narrow_grasp_width_m=0.024)
    assert _ps(c, 40.0, width=0.0239) == 0.0
    assert _ps(c, 40.0, width=0.024) == 40.0  # strictly narrower
    assert _ps(c, -70.0, width=0.01) == 0.0


def test_ps_command_right_hand_fold_after_the_limits() -> None:
    c = HannesConfig(narrow_grasp_zero_wps=False, right_hand_fold_wps=True)
    assert [_ps(c, v) for v in (40.0, -30.0, 120.0, 0.0)] == [-40.0, -30.0, -90.0, 0.0]
    both = HannesConfig()  # pinch then fold: a narrow grasp gets 0 whatever its sign
    out = ps_command_deg(both, np.array([40.0, 40.0]), np.array([0.05, 0.01]))
    assert out.tolist() == [-40.0, 0.0]


def test_wrist_command_applies_the_rules_and_the_linear_maps() -> None:
    ik = OrientationIKResult(q_rad=np.radians([40.0, 0.0]), success=True, iterations=1, residual=0.0)
    cmd = wrist_command(HannesConfig(), 40.0, 0.0, 0.05, ik)
    # PS +40 folded to -40 deg: -40 / 90 * 100 = -44.4 -> -44; FE 0 on (-49, 33) -> (0, 100): 49 / 82 * 100
    # = 59.76 -> 60; fingers 95 - 875 * 0.05 = 51.25 -> 51 of 70
    assert (cmd.wps_deg, cmd.wfe_deg) == (-40.0, 0.0)
    assert (cmd.wps_cmd, cmd.wfe_cmd, cmd.fingers_cmd) == (-44, 60, 51)
    assert cmd.fingers == pytest.approx(51 / 70) and cmd.ik is ik
    narrow = wrist_command(HannesConfig(), 40.0, 0.0, 0.01, ik)
    assert narrow.wps_deg == 0.0 and math.copysign(1.0, narrow.wps_deg) == 1.0  # no negative zero
    assert narrow.fingers_cmd == 70  # 95 - 8.75 = 86.25, clamped to closed


@pytest.mark.parametrize(
    ("R", "expected"),
    [
        (rot_x(0.3), {"axis_x": 0.3, "xz_norm": 0.3, "angle": 0.3}),
        (rot_y(0.3), {"axis_x": 0.0, "xz_norm": 0.0, "angle": 0.3}),  # about the closing axis: free
        (rot_z(-0.4), {"axis_x": 0.0, "xz_norm": 0.4, "angle": 0.4}),
    ],
)
def test_alternative_costs_by_rule(R: np.ndarray, expected: dict) -> None:
    for rule, want in expected.items():
        assert alternative_cost(rule, R) == pytest.approx(want, abs=1e-12)
        assert alternative_costs(rule, R[None])[0] == pytest.approx(want, abs=1e-12)
    both = rot_x(0.3) @ rot_z(0.4)  # axis-angle of a product: compare batched with the one-at-a-time cost
    for rule in ("axis_x", "xz_norm", "angle"):
        assert alternative_costs(rule, both[None])[0] == pytest.approx(alternative_cost(rule, both), abs=1e-12)


def test_ik_choice_prefers_converged_then_residual_then_motion() -> None:
    q0 = np.zeros(2)

    def r(success: bool, residual: float, q: tuple[float, float]) -> OrientationIKResult:
        return OrientationIKResult(q_rad=np.array(q), success=success, iterations=1, residual=residual)

    assert ik_choice_key(r(True, 0.5, (1.0, 0.0)), q0) < ik_choice_key(r(False, 0.1, (0.0, 0.0)), q0)
    assert ik_choice_key(r(True, 0.1, (1.0, 0.0)), q0) < ik_choice_key(r(True, 0.2, (0.0, 0.0)), q0)
    assert ik_choice_key(r(True, 0.1, (0.3, 0.4)), q0) == (False, 0.1, 0.5)


def test_flip_by_reach_inside_the_limits_first_then_nearer() -> None:
    lim = np.array([[-1.0, 1.0], [-1.0, 1.0]])
    q0 = np.zeros(2)
    qa = np.array([[1.5, 0.0], [0.5, 0.0], [0.2, 0.0], [0.3, 0.0]])
    qb = np.array([[0.9, 0.0], [1.2, 0.0], [0.1, 0.0], [-0.3, 0.0]])
    # a outside, b inside -> b; a inside, b outside -> a; both inside: b nearer -> b; a tie keeps a
    assert flip_by_reach(qa, qb, lim, q0).tolist() == [True, False, True, False]


def test_executable_camera_plan_each_rule() -> None:
    ps = np.array([20.0, 15.0, -40.0, 20.0, np.nan])
    widths = np.array([0.05, 0.05, 0.05, 0.01, 0.05])
    inside = np.array([True, True, False, True, True])
    fold = HannesConfig(executable_wps_tol_deg=15.0)
    # above the tolerance: mirrored; at it: fine; a narrow grasp is pinched (PS 0); unknown PS: executable
    assert executable_camera_plan(fold, ps, inside, widths).tolist() == [False, True, True, True, True]
    no_pinch = HannesConfig(narrow_grasp_zero_wps=False)
    assert executable_camera_plan(no_pinch, ps, inside, widths).tolist() == [False, True, True, False, True]
    assert executable_camera_plan(HannesConfig(**OFF), ps, inside, widths).all()
    within = HannesConfig(**OFF, executable_within_limits=True)
    assert executable_camera_plan(within, ps, inside, widths).tolist() == inside.tolist()
    both = HannesConfig(executable_within_limits=True)
    assert executable_camera_plan(both, ps, inside, widths).tolist() == [False, True, False, True, True]


def test_executable_forearm_plan_roll_and_swing_bounds() -> None:
    c = HannesConfig(executable_wps_tol_deg=15.0, plan_max_swing_deg=45.0)
    roll = np.radians([30.0, 30.1, 0.0, 0.0])  # at most twice the PS tolerance
    swing = np.radians([10.0, 10.0, 45.0, 45.1])
    assert executable_forearm_plan(c, roll, swing).tolist() == [True, False, True, False]


def test_forearm_plan_cost_weights() -> None:
    c = HannesConfig(plan_roll_weight=3.0, plan_fe_weight=2.0)
    cost = forearm_plan_cost(c, np.array([0.1]), np.array([0.2]), np.array([0.5]), np.array([0.25]), 0.0)
    assert cost[0] == pytest.approx(0.1 + 3.0 * 0.2 + 2.0 * 0.25 + 1e-6 * 0.5, abs=1e-15)
