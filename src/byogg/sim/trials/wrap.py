"""The user's wrap: the hand brought around the target so that the grasp centre lands on the grasp (both methods).

The user backs off, waits for the wrist, turns the forearm (swing across its axis, little roll) so that the
hand's approach and closing axis match the grasp, brings the grasp centre in front of the grasp point and
onto it along the hand's approach, at the subject's wrap speed; they stop pushing when the hand meets
resistance. Frames: MuJoCo world; the hand frame H has the closing axis x and the approach z.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from byogg.geometry.se3 import make_T, so3_exp, so3_log
from byogg.sim.hannes_mjcf import grasp_frame_in_ee
from byogg.sim.judge import move_forearm, move_forearm_along
from byogg.sim.trials.world import World

__all__ = ["WrapOutcome", "forearm_turn", "move_grasp_centre", "wrap"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class WrapOutcome:
    """What a wrap did.

    Attributes:
        stopped: ``"turn"`` or ``"in"`` (the move the hand met resistance in), ``""`` (it did not).
        wrap_s: its duration.
        forearm_turn_deg, forearm_twist_deg: the forearm's swing and roll.
        G_error_m: the grasp centre's distance from the goal at the end.
        closing_axis_error_deg, approach_error_deg: the hand's axes against the grasp's at the end.
    """

    stopped: str
    wrap_s: float
    forearm_turn_deg: float
    forearm_twist_deg: float
    G_error_m: float
    closing_axis_error_deg: float
    approach_error_deg: float


def forearm_turn(
    R_F: np.ndarray,
    R_H_F: np.ndarray,
    R_H_des: np.ndarray,
    max_swing_rad: float,
    max_twist_rad: float,
    approach_weight: float = 4.0,
) -> tuple[np.ndarray, float, float]:
    """The forearm rotation a user makes to put the hand onto a desired orientation.

    The forearm can *swing* about any axis perpendicular to its long axis (base y; elbow and shoulder point
    it anywhere) but barely *twist* about that axis (a socket or a bypass stops forearm pronation-supination;
    shoulder rotation and trunk lean roll it a little). The turn ``R = exp(swing) exp(twist)`` (forearm frame,
    each part clamped to its limit) is chosen to put the hand's approach (z) on the desired one first and its
    closing axis (x) on the desired one (either sign) second: cost ``w (1 - z.z_des) + (1 - |x.x_des|)``.

    Args:
        R_F: (3, 3) forearm orientation now, world.
        R_H_F: (3, 3) hand (grasp frame) orientation in the forearm frame (the wrist's target).
        R_H_des: (3, 3) desired hand orientation, world (columns: closing axis, -, approach).
        max_swing_rad, max_twist_rad: the limits.
        approach_weight: weight of the approach error against the closing-axis error.

    Returns:
        ``(R_turn, swing_rad, twist_rad)``: ``R_turn @ R_F`` is the forearm orientation reached (world).
    """
    z_des, x_des = R_H_des[:, 2], R_H_des[:, 0]

    def turn(p: np.ndarray) -> np.ndarray:
        sw = np.array([p[0], 0.0, p[1]])
        n = float(np.linalg.norm(sw))
        if n > max_swing_rad:
            sw *= max_swing_rad / n
        tw = float(np.clip(p[2], -max_twist_rad, max_twist_rad))
        return so3_exp(sw) @ so3_exp(np.array([0.0, tw, 0.0]))

    def cost(p: np.ndarray) -> float:
        R_H = R_F @ turn(p) @ R_H_F
        return approach_weight * (1.0 - float(R_H[:, 2] @ z_des)) + (1.0 - abs(float(R_H[:, 0] @ x_des)))

    best = None
    for p0 in (np.zeros(3), np.array([0.5, 0.0, 0.0]), np.array([0.0, 0.5, 0.0]), np.array([-0.5, 0.0, 0.0])):
        r = minimize(cost, p0, method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-7, "maxiter": 600})
        if best is None or r.fun < best.fun:
            best = r
    assert best is not None
    p = best.x
    D = turn(p)
    sw = min(float(np.hypot(p[0], p[1])), max_swing_rad)
    tw = float(np.clip(p[2], -max_twist_rad, max_twist_rad))
    return R_F @ D @ R_F.T, sw, tw


def move_grasp_centre(
    w: World,
    G0: np.ndarray,
    G1: np.ndarray,
    R0: np.ndarray,
    R1: np.ndarray,
    T_bH: np.ndarray,
    duration_s: float,
    *,
    stop_force_n: float | None = None,
    target_body: int | None = None,
    target_stop_force_n: float | None = None,
    on_step=None,
) -> tuple[str, float]:
    """Move the forearm so that the grasp centre goes along the segment ``G0 -> G1`` (minimum jerk) while the
    forearm turns from ``R0`` to ``R1`` (geodesic), the hand at ``T_bH`` in the forearm: the user's move
    :func:`byogg.sim.judge.move_forearm_along` (tremor added, resistance checked every 2 steps); returns why
    it stopped (``"other"``: the table or another object, ``"target"``, ``""``: not stopped) and the time
    taken."""
    rv = so3_log(R0.T @ R1)
    p = T_bH[:3, 3]

    def pose_at(s: float) -> np.ndarray:
        R = R0 @ so3_exp(s * rv)
        return make_T(R, (1 - s) * G0 + s * G1 - R @ p)

    return move_forearm_along(
        w.sim,
        pose_at,
        duration_s,
        tremor=w.tremor,
        stop_force_n=stop_force_n,
        target_body=target_body,
        target_stop_force_n=target_stop_force_n,
        check_every=2,
        on_step=on_step,
    )


@dataclass(frozen=True)
class _WrapPlan:
    """Where a wrap goes: the hand in the forearm, the forearm's turn, the waypoints of the grasp centre."""

    T_bH: np.ndarray  # (4, 4) the grasp frame in the forearm, wrist at its target
    R_des: np.ndarray  # (3, 3) the hand orientation wanted (closing axis sign matched)
    R_F2: np.ndarray  # (3, 3) the forearm orientation after the turn
    turn_rad: float
    twist_rad: float
    back: np.ndarray  # (3,) the grasp centre after backing off
    pre: np.ndarray  # (3,) in front of the grasp
    end: np.ndarray  # (3,) the final point (the grasp, plus the push)
    goal: np.ndarray  # (3,) the grasp centre's goal


def _plan_wrap(
    w: World,
    T_F: np.ndarray,
    q_final_rad: np.ndarray,
    G_mj: np.ndarray,
    R_H_des: np.ndarray,
    approach_mj: np.ndarray,
    clearance: float,
) -> _WrapPlan:
    u_cfg = w.cfg.trial.user
    # the forearm's limits (swing, and above all twist) count from where it was before the first wrap: a
    # second attempt cannot roll the forearm another max_forearm_twist_deg
    if w.R_F_wrap0 is None:
        w.R_F_wrap0 = T_F[:3, :3].copy()
    R_F0 = w.R_F_wrap0
    T_bH = w.hand.kinematics.fk(q_final_rad) @ grasp_frame_in_ee(w.hand.config, w.cfg.trial.hand)
    R_H = R_F0 @ T_bH[:3, :3]
    R_des = np.asarray(R_H_des, dtype=np.float64)
    if float(R_des[:, 0] @ R_H[:, 0]) < 0:  # the symmetric grasp: closing axis reversed
        R_des = R_des @ np.diag([-1.0, -1.0, 1.0])
    R_turn, turn, twist = forearm_turn(
        R_F0,
        T_bH[:3, :3],
        R_des,
        math.radians(u_cfg.max_forearm_turn_deg),
        math.radians(u_cfg.max_forearm_twist_deg),
    )
    R_F2 = R_turn @ R_F0
    R_H2 = R_F2 @ T_bH[:3, :3]
    G_now = T_F[:3, 3] + T_F[:3, :3] @ T_bH[:3, 3]
    a = R_H2[:, 2]
    G_goal = np.asarray(G_mj, dtype=np.float64)
    u = np.asarray(approach_mj, dtype=np.float64)
    return _WrapPlan(
        T_bH=T_bH,
        R_des=R_des,
        R_F2=R_F2,
        turn_rad=turn,
        twist_rad=twist,
        back=G_now - clearance * u_cfg.wrap_backoff_m * u / max(np.linalg.norm(u), 1e-9),
        pre=G_goal - clearance * u_cfg.wrap_depth_m * a,
        end=G_goal + u_cfg.wrap_push_m * a,
        goal=G_goal,
    )


def wrap(
    w: World,
    q_final_rad: np.ndarray,
    G_mj: np.ndarray,
    R_H_des: np.ndarray,
    approach_mj: np.ndarray,
    speed_mps: float,
    *,
    tick: Callable[[float], object] | None = None,
    clearance: float = 1.0,
) -> WrapOutcome:
    """Wrap the hand around the target: the grasp centre G onto ``G_mj`` along the hand's approach axis.

    The path is planned for the wrist at ``q_final_rad`` (the user sees where the wrist goes). The hand's
    orientation is the wrist's times the forearm's; the user can point the forearm anywhere (elbow and
    shoulder) but cannot roll it about its own long axis (pronation-supination is the prosthesis' PS joint):
    of the forearm rotation that would put the hand frame onto ``R_H_des`` (closing axis x, approach z;
    the closing axis may be reversed, a grasp is symmetric) the user makes only the *swing* part, the
    rotation about axes perpendicular to the forearm, at most ``max_forearm_turn_deg``; the *twist* about
    the forearm axis is left (it is the wrist's job). With the authors' mapping the camera axis is 45 deg
    from the grasp approach about the closing axis, which only the arm can turn ("wrapping the hand
    around the object").

    The user backs the hand off along their own approach ``approach_mj`` (``wrap_backoff_m``), waits for the
    wrist to reach its target (they see the hand), turns the forearm about G and goes to ``wrap_depth_m``
    in front of ``G_mj``, and moves in along the hand's approach; they stop when the hand meets
    resistance (``stop_force_n`` from anything else, ``target_stop_force_n`` from the target). ``clearance``
    scales the back-off and the distance in front (a further attempt leaves more room). ``tick(t)`` is called
    every 5 physics steps (the controller's timers). From the end of the wrap the table guard is on (the hand
    closes next).
    """
    T_F = w.sim.forearm()
    p = _plan_wrap(w, T_F, q_final_rad, G_mj, R_H_des, approach_mj, clearance)
    t_start = w.t
    on_step = lambda k: (w.record(), tick(w.t) if tick and k % 5 == 0 else None)  # noqa: E731
    G_back = _back_off(w, p, T_F, q_final_rad, clearance, speed_mps, tick, on_step)
    stopped = _go_onto(w, p, T_F, G_back, speed_mps, on_step)
    out = _outcome(w, p, stopped, t_start)
    w.table_guard = True  # from here on the hand closes
    return out


def _back_off(
    w: World,
    p: _WrapPlan,
    T_F: np.ndarray,
    q_final_rad: np.ndarray,
    clearance: float,
    speed_mps: float,
    tick: Callable[[float], object] | None,
    on_step: Callable[[int], object],
) -> np.ndarray:
    """Steps 1 and 2 of the wrap: the user backs off (the open hand may touch the target at the end of the reach:
    no stop here) and waits, hand clear of the object, until the wrist has (nearly) reached its target; returns
    the grasp centre (3,) then."""
    move_forearm(
        w.sim,
        make_T(T_F[:3, :3], p.back - T_F[:3, :3] @ p.T_bH[:3, 3]),
        max(0.25, clearance * w.cfg.trial.user.wrap_backoff_m / speed_mps),
        tremor=w.tremor,
        on_step=on_step,
    )
    t_wait = 0.0
    while t_wait < 1.5 and float(np.max(np.abs(w.sim.wrist_q() - q_final_rad))) > math.radians(3.0):
        w.step_time(0.02)
        t_wait += 0.02
        if tick:
            tick(w.t)
    return w.sim.T_mj_grasp()[:3, 3]


def _go_onto(
    w: World,
    p: _WrapPlan,
    T_F: np.ndarray,
    G_back: np.ndarray,
    speed_mps: float,
    on_step: Callable[[int], object],
) -> str:
    """Steps 3 and 4 of the wrap: the user turns the hand about G and goes in front of the grasp (G on a straight
    line), then in along the hand's approach onto the grasp; returns the move the hand met resistance in
    (``"turn"``, ``"in"``) or ``""``."""
    u_cfg = w.cfg.trial.user
    stopped = ""
    dur = max(0.4, float(np.linalg.norm(p.pre - G_back)) / speed_mps, abs(p.turn_rad) / math.radians(120.0))
    stop, _ = move_grasp_centre(
        w,
        G_back,
        p.pre,
        T_F[:3, :3],
        p.R_F2,
        p.T_bH,
        dur,
        stop_force_n=3 * u_cfg.stop_force_n,
        on_step=on_step,
    )
    if stop:
        stopped = "turn"
    G_from = w.sim.T_mj_grasp()[:3, 3]
    log.debug(
        "wrap: pre %s reached %s (back %s)", np.round(p.pre, 3), np.round(G_from, 3), np.round(G_back, 3)
    )
    R_from = w.sim.forearm()[:3, :3]
    L = float(np.linalg.norm(p.end - G_from))
    stop, _ = move_grasp_centre(
        w,
        G_from,
        p.end,
        R_from,
        p.R_F2,
        p.T_bH,
        max(0.3, L / speed_mps),
        stop_force_n=u_cfg.stop_force_n,
        target_body=w.target.body_id,
        target_stop_force_n=u_cfg.target_stop_force_n,
        on_step=on_step,
    )
    if stop:
        stopped = stopped or "in"
    return stopped


def _outcome(w: World, p: _WrapPlan, stopped: str, t_start: float) -> WrapOutcome:
    TH = w.sim.T_mj_grasp()
    out = WrapOutcome(
        stopped=stopped,
        wrap_s=round(w.t - t_start, 3),
        forearm_turn_deg=round(math.degrees(p.turn_rad), 1),
        forearm_twist_deg=round(math.degrees(p.twist_rad), 1),
        G_error_m=round(float(np.linalg.norm(TH[:3, 3] - p.goal)), 4),
        closing_axis_error_deg=round(
            math.degrees(math.acos(min(1.0, abs(float(TH[:3, 0] @ p.R_des[:, 0]))))), 1
        ),
        approach_error_deg=round(
            math.degrees(math.acos(np.clip(float(TH[:3, 2] @ p.R_des[:, 2]), -1, 1))), 1
        ),
    )
    log.debug("wrap %s: G - goal %s", out, np.round(TH[:3, 3] - p.goal, 3))
    return out
