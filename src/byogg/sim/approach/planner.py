"""Plan a reach: draw one (:func:`~byogg.sim.approach.trajectory.sample_trajectory`) and re-draw until it passes.

:func:`plan_approach` rejects a draw for the reasons listed in :mod:`byogg.sim.approach`
(approach ray, hand corridor, closing width, heights, clearance, free path, target in view); the
checks draw no random numbers, so the plan is a function of the generator's state. Frames:
MuJoCo world (z up), OpenCV camera frames; metres, radians.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.errors import ConfigError
from byogg.sim.approach.checks import (
    closing_width_m,
    object_boxes_mj,
    path_clearance_m,
    segments_free,
    target_occlusion,
    target_surface_samples,
)
from byogg.sim.approach.config import PLANNER_VERSION, ApproachConfig, ApproachPlan, PlanStats
from byogg.sim.approach.trajectory import UP, direction, sample_trajectory, unit

__all__ = ["plan_approach"]

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class _Reach:
    """One drawn reach before the path checks (MuJoCo world)."""

    aim: F64
    approach: F64
    azimuth_rad: float
    elevation_rad: float
    contact: F64
    standoff_m: float
    start: F64
    start_distance_m: float
    start_elevation_rad: float
    T_mj_cam: F64
    roll_rad: F64
    nominal: F64
    params: dict


def plan_approach(scene, cfg: ApproachConfig, rng: np.random.Generator, *, table_margin_m: float = 0.0,
                  stats: PlanStats | None = None) -> ApproachPlan:
    """Draw a feasible reach to the scene's target (``scene.objects[0]``).

    Draws are rejected and re-drawn for the reasons in the package docstring; the checks draw no random
    numbers, so the result is a function of ``rng``'s state.

    Args:
        scene: a settled :class:`byogg.sim.scene.Scene`.
        cfg: the simulated user.
        rng: random generator.
        table_margin_m: extra clearance above the table for the path, on top of ``cfg.min_height_m``.
        stats: if given, the draws and rejections of this call are added to it.

    Returns:
        An :class:`ApproachPlan` in the MuJoCo world; its ``params["planning"]`` holds this call's draws,
        rejections and reasons, and ``params["clearance_m"]`` the path's clearance.

    Raises:
        ConfigError: no feasible reach in ``cfg.max_tries`` draws.
    """
    target = scene.target
    top = scene.table_top_z_m
    aims = target.aims_mj()
    boxes = object_boxes_mj(scene)
    samples: list[F64] = []  # the target's surface samples, made at the first occlusion check
    local = PlanStats()
    reason = ""
    for attempt in range(cfg.max_tries):
        local.draws += 1
        reason, reach = _draw_reach(scene, cfg, rng, aims, table_margin_m)
        if reach is None:
            local.reject(reason)
            continue
        pos = reach.T_mj_cam[:, :3, 3]
        reason, clearance, near_id = _check_path(scene, cfg, reach, boxes, table_margin_m)
        occluded = 0.0
        if not reason and cfg.max_target_occluded < 1.0:
            if not samples:
                samples.append(target_surface_samples(target, cfg.occlusion_samples))
            frames = np.unique(np.linspace(0, len(pos) - 1, cfg.occlusion_check_frames).round().astype(int))
            occluded = float(target_occlusion(scene, pos[frames], samples[0]).max())
            if occluded > cfg.max_target_occluded:
                reason = "target occluded along the path"
        if reason:
            local.reject(reason)
            continue
        local.accepted += 1
        if stats is not None:
            stats.add(local)
        params = reach.params
        params.update({"planner_version": PLANNER_VERSION, "attempt": attempt,
                       "start_distance_m": float(reach.start_distance_m),
                       "start_elevation_rad": float(reach.start_elevation_rad),
                       "approach_azimuth_rad": float(reach.azimuth_rad),
                       "approach_elevation_rad": float(reach.elevation_rad),
                       "clearance_m": float(clearance) if np.isfinite(clearance) else None,
                       "clearance_object_id": int(near_id), "min_height_above_table_m": float(pos[:, 2].min() - top),
                       "max_target_occluded": occluded, "planning": local.as_dict()})
        return ApproachPlan(T_mj_cam=reach.T_mj_cam, aim_mj=reach.aim, contact_mj=reach.contact,
                            approach_mj=reach.approach, standoff_m=float(reach.standoff_m),
                            n_hold=int(params["n_hold"]), roll_rad=reach.roll_rad, params=params)
    if stats is not None:
        stats.add(local)
    raise ConfigError(f"approach: no feasible reach to {target.name} in {cfg.max_tries} draws (last: {reason})")


def _draw_reach(scene, cfg: ApproachConfig, rng: np.random.Generator, aims: F64,
                table_margin_m: float) -> tuple[str, _Reach | None]:
    """Draw the approach, its contact point, the start pose and the trajectory -> ``(rejection reason, reach)``.

    The reach is None (and the reason non-empty) when the approach ray, the end height, the hand
    corridor, the closing width or the start height rules the draw out. The random draws are made
    in a fixed order, and a rejected draw stops drawing where it is rejected.
    """
    target = scene.target
    top = scene.table_top_z_m
    aim = aims[int(rng.integers(len(aims)))]
    h = aim[2] - top
    el_rng = cfg.top_elevation_deg if h < cfg.low_aim_height_m else cfg.side_elevation_deg
    if target.model.approach_elevation_deg is not None and target.rest_pose == "upright":
        el_rng = target.model.approach_elevation_deg
    az = np.deg2rad(rng.uniform(*cfg.approach_azimuth_deg))
    el = np.deg2rad(rng.uniform(*el_rng))
    a = direction(az, el)
    # 1. the contact point: first surface along the approach ray must be the target
    origin = aim - 0.6 * a
    dist, gid = scene.ray(origin, a)
    if not np.isfinite(dist) or gid < 0 or scene.geom_label[gid] != target.id:
        return "approach ray blocked", None
    contact = origin + dist * a
    standoff = rng.uniform(*cfg.standoff_m)
    c_end = contact - standoff * a
    if c_end[2] < top + cfg.min_height_m + table_margin_m:
        return "end too low", None
    # 2. the hand corridor in front of the contact point
    if _corridor_blocked(scene, cfg, contact, a):
        return "hand corridor blocked", None
    # 2b. the hand closes around the target there
    if cfg.max_closing_width_m > 0 and closing_width_m(scene, contact, a, cfg) > cfg.max_closing_width_m:
        return "no closing direction fits the hand", None
    # 3. the start pose
    az0 = az + np.deg2rad(rng.uniform(-cfg.start_azimuth_jitter_deg, cfg.start_azimuth_jitter_deg))
    el0 = np.deg2rad(rng.uniform(*cfg.start_elevation_deg))
    D = rng.uniform(*cfg.start_distance_m)
    start = aim - D * direction(az0, el0)
    if start[2] < top + 0.05:
        return "start too low", None
    T, roll, nominal, params = sample_trajectory(cfg, rng, start_mj=start, aim_mj=aim, contact_mj=contact,
                                                 approach_mj=a, standoff_m=standoff)
    return "", _Reach(aim=aim, approach=a, azimuth_rad=az, elevation_rad=el, contact=contact, standoff_m=standoff,
                      start=start, start_distance_m=D, start_elevation_rad=el0, T_mj_cam=T, roll_rad=roll,
                      nominal=nominal, params=params)


def _corridor_blocked(scene, cfg: ApproachConfig, contact: F64, a: F64) -> bool:
    """Whether another surface lies in the hand corridor (five rays along ``a``) in front of the contact point."""
    e1 = unit(np.cross(a, UP)) if abs(a[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    e2 = np.cross(e1, a)
    L = cfg.corridor_length_m
    w = cfg.corridor_halfwidth_m
    for off in (w * e1, -w * e1, w * e2, -w * e2, np.zeros(3)):
        o = contact - L * a + off
        d2, g2 = scene.ray(o, a)
        if np.isfinite(d2) and g2 >= 0 and scene.geom_label[g2] != scene.target.id and d2 < L - 0.005:
            return True
    return False


def _check_path(scene, cfg: ApproachConfig, reach: _Reach, boxes: list,
                table_margin_m: float) -> tuple[str, float, int]:
    """The path above the table, clear of other objects, free of every surface, the target seen at the start.

    Returns:
        ``(rejection reason or "", clearance in metres (inf when unchecked), id of the nearest object or -1)``.
    """
    top = scene.table_top_z_m
    nominal = reach.nominal
    pos = reach.T_mj_cam[:, :3, 3]
    # 4. the path: above the table, away from other objects, free of every surface
    if (np.minimum(nominal[:, 2], pos[:, 2]) < top + cfg.min_height_m + table_margin_m).any():
        return "path too low", float("inf"), -1
    clearance, near_id = path_clearance_m(pos, boxes, reach.contact, cfg.final_approach_m)
    if clearance < cfg.object_clearance_m:
        return "path too close to another object", clearance, near_id
    sample = nominal[:: max(1, len(nominal) // 40)]
    sample = np.concatenate([sample, nominal[-1:]])
    if not segments_free(scene, sample):
        return "path hits an object", clearance, near_id
    # 5. the target in view: in line of sight at the start (its occlusion along the way is checked after)
    d3, g3 = scene.ray(reach.start, reach.aim - reach.start)
    if not (np.isfinite(d3) and g3 >= 0 and scene.geom_label[g3] == scene.target.id):
        return "target hidden at the start", clearance, near_id
    return "", clearance, near_id
