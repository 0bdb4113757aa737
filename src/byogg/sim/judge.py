"""The physical success judge of a trial, the same for every method.

After the fingers have closed, the simulated user lifts the forearm by ``lift_m`` along the
world vertical (a minimum-jerk move of ``lift_s``) and holds it still for ``hold_s``. The trial
succeeds only when, sampled every ``sample_s`` over the whole hold,

* the object's centre of mass is at least ``min_lift_m`` above where it rested before the grasp
  (it was lifted by the hand, not pushed or dropped), and
* the object touches the hand's finger or thumb geoms (and, at the end of the hold, the
  object is still in contact with the hand, not lying on the table).

Nothing here is geometric: the object is held by contact forces of the physics engine, or it is
not held at all. :func:`lift_and_hold` returns the reason of a failure (``not_lifted``,
``slipped``, ``no_contact``) and the time the hold began, which ends the trial's grasp time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from byogg.sim.hannes_mjcf import SimHannes
from byogg.sim.profiles import minimum_jerk, minimum_jerk_pose
from byogg.validate import check_positive, check_range

__all__ = [
    "JudgeConfig",
    "JudgeResult",
    "lift_and_hold",
    "move_forearm",
    "move_forearm_along",
]


@dataclass(frozen=True)
class JudgeConfig:
    """How success is judged.

    Attributes:
        lift_m: how far the forearm is lifted, metres.
        lift_s: duration of the lift (minimum jerk), seconds.
        min_lift_m: least height gain of the object during the whole hold (the paper's protocol: lifted).
        hold_s: how long the object must stay in the hand, seconds (issue: 2 s).
        sample_s: sampling period of the checks during the hold, seconds.
    """

    lift_m: float = 0.10
    lift_s: float = 0.8
    min_lift_m: float = 0.05
    hold_s: float = 2.0
    sample_s: float = 0.05

    def __post_init__(self) -> None:
        for name in ("lift_m", "lift_s", "min_lift_m", "hold_s", "sample_s"):
            check_positive(f"judge.{name}", getattr(self, name))
        check_range("judge.min_lift_m", self.min_lift_m, 0.0, self.lift_m)  # at most lift_m


@dataclass
class JudgeResult:
    """Outcome of the lift-and-hold test.

    Attributes:
        success: the object stayed in the hand, lifted, for the whole hold.
        reason: ``""`` on success, else ``not_lifted`` | ``slipped`` | ``no_contact``.
        lift_m: object height gain at the end of the hold (metres, relative to its rest height).
        min_lift_m: smallest height gain seen during the hold.
        t_lifted_s: when the forearm finished lifting (the hold began), trial clock.
        t_end_s: when the hold ended.
        contacts: names of the hand geoms touching the object at the end.
    """

    success: bool
    reason: str
    lift_m: float
    min_lift_m: float
    t_lifted_s: float
    t_end_s: float
    contacts: list[str] = field(default_factory=list)


def move_forearm_along(
    sim: SimHannes,
    pose_at: Callable[[float], np.ndarray],
    duration_s: float,
    *,
    tremor=None,
    stop_force_n: float | None = None,
    target_body: int | None = None,
    target_stop_force_n: float | None = None,
    check_every: int = 5,
    on_step=None,
) -> tuple[str, float]:
    """Move the forearm through ``pose_at(s)`` (``s``: minimum-jerk phase over ``duration_s``), stepping physics.

    The core of the user's hand moves (:func:`move_forearm`, the trial's wrap): one physics step per
    sample, the tremor added to the position, and the user stops when the hand meets resistance.

    Args:
        sim: the hand.
        pose_at: ``s -> (4, 4)`` forearm pose (MuJoCo world) at phase ``s`` in (0, 1]; a new array each call.
        duration_s: move duration, seconds (> 0).
        tremor: optional callable ``t_s -> (3,) offset`` added to the position (metres).
        stop_force_n: stop early when the hand pushes on anything with more than this normal force
            (the user feels the resistance and stops).
        target_body: the object the hand closes in on; with ``target_stop_force_n`` its contacts count
            against that (higher) limit and only the others against ``stop_force_n``.
        target_stop_force_n: resistance from ``target_body`` that stops the move.
        check_every: the resistance is checked every this many physics steps.
        on_step: optional callable ``(physics step index)`` called after each step.

    Returns:
        ``(stopped_by, elapsed_s)``: ``stopped_by`` is ``"other"`` (the table or anything but the target),
        ``"target"`` or ``""`` (not stopped).
    """
    dt = float(sim.model.opt.timestep)
    n = max(1, int(round(duration_s / dt)))
    for k in range(1, n + 1):
        s = float(minimum_jerk(np.array([k / n]))[0])
        T = pose_at(s)
        if tremor is not None:
            T[:3, 3] += tremor(float(sim.data.time))
        sim.set_forearm(T)
        sim.step(1)
        if on_step is not None:
            on_step(k)
        if stop_force_n is not None and k % check_every == 0:
            if target_body is not None and target_stop_force_n is not None:
                if sim.contact_force_other(exclude_body=target_body) > stop_force_n:
                    return "other", k * dt
                if sim.contacts_with(target_body).normal_force_n > target_stop_force_n:
                    return "target", k * dt
            elif sim.contact_force_other() > stop_force_n:
                return "other", k * dt
    return "", n * dt


def move_forearm(
    sim: SimHannes,
    T_to: np.ndarray,
    duration_s: float,
    *,
    tremor=None,
    stop_force_n: float | None = None,
    target_body: int | None = None,
    target_stop_force_n: float | None = None,
    on_step=None,
) -> tuple[bool, float]:
    """Move the forearm from its current pose to ``T_to`` along a minimum-jerk profile, stepping physics.

    The straight move (:func:`minimum_jerk_pose`) of :func:`move_forearm_along`, resistance checked every
    5 steps.

    Args:
        sim: the hand.
        T_to: (4, 4) final forearm pose, MuJoCo world.
        duration_s: move duration, seconds (> 0).
        tremor, stop_force_n, target_body, target_stop_force_n, on_step: as :func:`move_forearm_along`.

    Returns:
        ``(stopped_early, elapsed_s)``.
    """
    T0 = sim.forearm()
    stopped, elapsed = move_forearm_along(
        sim,
        lambda s: minimum_jerk_pose(T0, T_to, s),
        duration_s,
        tremor=tremor,
        stop_force_n=stop_force_n,
        target_body=target_body,
        target_stop_force_n=target_stop_force_n,
        on_step=on_step,
    )
    return bool(stopped), elapsed


def _com_z(sim: SimHannes, body_id: int) -> float:
    return float(sim.data.xipos[body_id][2])


def lift_and_hold(
    sim: SimHannes,
    body_id: int,
    rest_com_z_m: float,
    cfg: JudgeConfig,
    *,
    t0_s: float,
    tremor=None,
    on_step=None,
) -> JudgeResult:
    """Lift the forearm by ``cfg.lift_m``, hold ``cfg.hold_s`` and judge whether the object stayed in the hand.

    Args:
        sim: the hand (fingers already closed on the object).
        body_id: MuJoCo body id of the target object.
        rest_com_z_m: the object's centre-of-mass height at rest, before the grasp.
        cfg: the judge.
        t0_s: trial clock at the call (the physics clock may differ by an offset).
        tremor: optional ``t_s -> (3,)`` position offset (the user's tremor while holding).
        on_step: optional callable per physics step (videos).

    Returns:
        The :class:`JudgeResult`.
    """
    data = sim.data
    base_t = float(data.time)
    T0 = sim.forearm()
    T1 = T0.copy()
    T1[2, 3] += cfg.lift_m
    move_forearm(sim, T1, cfg.lift_s, tremor=tremor, on_step=on_step)
    t_lifted = t0_s + float(data.time) - base_t
    dt = float(sim.model.opt.timestep)
    per = max(1, int(round(cfg.sample_s / dt)))
    n = max(1, int(round(cfg.hold_s / dt)))
    worst = math.inf
    lost_contact = False
    for k in range(1, n + 1):
        if tremor is not None:
            T = T1.copy()
            T[:3, 3] += tremor(float(data.time))
            sim.set_forearm(T)
        sim.step(1)
        if on_step is not None:
            on_step(k)
        if k % per == 0 or k == n:
            gain = _com_z(sim, body_id) - rest_com_z_m
            worst = min(worst, gain)
            c = sim.contacts_with(body_id)
            if not c.finger_or_thumb:
                lost_contact = True
    gain = _com_z(sim, body_id) - rest_com_z_m
    c = sim.contacts_with(body_id)
    t_end = t0_s + float(data.time) - base_t
    if gain < cfg.min_lift_m and worst < cfg.min_lift_m and gain < 0.5 * cfg.min_lift_m:
        reason = "not_lifted"
    elif worst < cfg.min_lift_m:
        reason = "slipped"
    elif lost_contact or not c.finger_or_thumb:
        reason = "no_contact"
    else:
        reason = ""
    return JudgeResult(
        success=reason == "",
        reason=reason,
        lift_m=gain,
        min_lift_m=worst,
        t_lifted_s=t_lifted,
        t_end_s=t_end,
        contacts=sorted(c.geoms),
    )
