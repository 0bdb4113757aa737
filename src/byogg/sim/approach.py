"""A simulated user's reach: eye-in-hand camera trajectories towards a grasp region.

Frames and units: metres, radians, column vectors, ``T_a_b`` maps b to a
(:mod:`byogg.geometry.se3`). Camera frames are OpenCV (x right, y down, z forward). The
planner works in the MuJoCo world of a scene (z up); the sequence writer re-expresses the
poses in the camera frame of frame 0, so that pose 0 is the identity.

The reach (:func:`sample_trajectory`):

* **path**: a quadratic Bezier curve from the start position ``c0`` (0.35-0.7 m from the
  target, looking slightly down at it) to the end position ``c_end`` = contact point minus
  ``standoff`` along the approach direction ``a``; the curve's last tangent is ``a``, so the
  hand arrives along the approach axis;
* **timing**: a minimum-jerk profile ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` (slow start,
  slow end) under a random monotone time warp (variable speed), followed by a few
  nearly still *hold* frames at the end (the distance trigger gets frames to fire);
* **orientation**: the optical axis looks at the aim point (plus a small offset that fades
  out), so the target is centred at the start and the axis equals ``a`` at the end; the
  wrist rotates about the optical axis during the reach (a minimum-jerk roll);
* **disturbances**: a lateral drift that vanishes at both ends, and physiological tremor
  (6-11 Hz sinusoids, sub-millimetre, a fraction of a degree).

:func:`plan_approach` draws a reach and rejects (re-draws) it unless it looks like what a
user does (:attr:`ApproachPlan.params` ``["planning"]`` and :class:`PlanStats` count the
draws and the reasons of the rejections):

* the contact point lies on the target (the first surface along the approach ray) and the
  hand corridor in front of it is free (ray casts);
* **clearance**: every camera position keeps ``object_clearance_m`` (0.10 m) from every
  *other* object's oriented bounding box (object frame, ``dims_m``: a conservative bound
  on the distance to the surface), except in the final part of the reach, the positions
  within ``final_approach_m`` (0.12 m) of the contact point. The pipeline ends the approach
  on the grasp whose centre is nearest to the camera; a path that grazes another object
  would end on that object, which a real user reaching for the target never does;
* **the hand fits**: along some direction across the approach, the target's section just
  behind the contact point is at most ``max_closing_width_m`` wide and no other surface
  (object or table) is within a finger's reach of it (:func:`closing_width_m`);
* the whole path (every frame, tremor included) stays ``min_height_m`` above the table
  and ray casts between its samples hit no surface;
* **visibility**: the target is in line of sight at the start, and along the reach no more
  than ``max_target_occluded`` of its surface (area-uniform samples, ray casts from the
  camera) is hidden behind other objects at any of ``occlusion_check_frames`` frames.

The checks use no random numbers, so the same generator state gives the same plan.
Version note: :data:`PLANNER_VERSION` 2 added the clearance, table-margin and occlusion
checks (and changed ``min_height_m`` 0.015 -> 0.03 m, ``max_tries`` 60 -> 80). Wherever a draw
that version 1 kept is now rejected, the plan for the seed, and so every file of its synthetic
sequence, differs from version 1's (8 of the 20 sequences of ``--seed 100``); meta.json
differs always. Version 3 added the closing-width check (``max_closing_width_m``). The version is written into ``params["planner_version"]`` (meta.json ``approach``).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from byogg.errors import ConfigError, require_package
from byogg.geometry.se3 import make_T, so3_exp
from byogg.sim.analytic import minimum_jerk  # one definition of the profile
from byogg.sim.users import Tremor

__all__ = ["PLANNER_VERSION", "ApproachConfig", "ApproachPlan", "PlanStats", "closing_width_m", "minimum_jerk", "look_rotation", "sample_trajectory",
           "plan_approach", "box_distance_m", "object_boxes_mj", "path_clearance_m",
           "target_surface_samples", "target_occlusion"]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]
UP = np.array([0.0, 0.0, 1.0])

PLANNER_VERSION = 3  # bump when plans for a given seed change


@dataclass(frozen=True)
class ApproachConfig:
    """The simulated user.

    Attributes:
        fps: frame rate, frames per second.
        start_distance_m: range of the start distance from the camera to the aim point.
        start_elevation_deg: range of the downward look angle at the start (0 = horizontal).
        start_azimuth_jitter_deg: largest azimuth difference between the start direction and the approach.
        approach_azimuth_deg: range of the approach direction's azimuth (90 = straight away from the user, +y).
        side_elevation_deg: range of the approach's downward angle for aim points high above the table.
        top_elevation_deg: range of that angle for low aim points (lying objects, balls).
        low_aim_height_m: aim points lower than this above the table get ``top_elevation_deg``.
        standoff_m: range of the final distance from the camera centre to the contact point.
        mean_speed_mps: range of the mean hand speed over the reach.
        n_frames: range of the sequence length (hold frames included).
        hold_frames: range of the still frames at the end.
        curve_fraction: range of the Bezier control length as a fraction of the start-end distance.
        speed_warp: largest amplitude of the time warp (0 = pure minimum jerk, < 1 keeps time monotone).
        wrist_roll_deg: range of the wrist rotation about the optical axis during the reach (either sign).
        initial_roll_deg: largest roll of the camera at the start (either sign).
        drift_m: range of the lateral drift amplitude.
        tremor_pos_m: range of the tremor amplitude in position.
        tremor_rot_deg: range of the tremor amplitude in rotation.
        tremor_hz: range of the tremor frequencies.
        look_offset_m: largest offset of the initial look-at point from the aim point.
        min_height_m: least camera height above the table top, along the whole path (every frame).
        corridor_halfwidth_m: half-width of the hand corridor checked along the last part of the approach.
        corridor_length_m: length of that corridor in front of the contact point.
        object_clearance_m: least distance from the camera centre to any non-target object's oriented
            bounding box, outside the final part of the reach (0 = no check).
        final_approach_m: the final part of the reach: camera positions closer than this to the contact
            point, exempt from ``object_clearance_m`` (the hand closes in on the target there).
        max_target_occluded: largest fraction of the target's surface samples hidden behind other objects
            (or the table) at any checked frame (1 = no check).
        occlusion_check_frames: frames checked for occlusion, evenly spaced over the sequence.
        occlusion_samples: target surface samples (area-uniform, quasi-random) ray-cast per checked frame.
        max_closing_width_m: the hand must close across the target where it arrives: along some direction
            across the approach, the target's section at the contact (``closing_depths_m`` behind it) is at
            most this wide and nothing else (another object, the table) lies within ``closing_reach_m`` of
            the approach line there (0 = no check). A trained user approaches a part the hand fits
            around: not a 9.5 cm face of a mustard bottle with the grasp generator's 8 cm opening, not a ball pressed against a can.
        closing_depths_m: depths behind the contact point (along the approach) where the section is measured.
        closing_reach_m: half-length of the closing line checked on each side (an open finger's reach).
        closing_angles: closing directions tried, evenly spaced over a half turn about the approach.
        max_tries: approach draws tried before giving up.
    """

    fps: float = 30.0
    start_distance_m: tuple[float, float] = (0.35, 0.7)
    start_elevation_deg: tuple[float, float] = (15.0, 45.0)
    start_azimuth_jitter_deg: float = 25.0
    approach_azimuth_deg: tuple[float, float] = (40.0, 140.0)
    side_elevation_deg: tuple[float, float] = (0.0, 30.0)
    top_elevation_deg: tuple[float, float] = (35.0, 65.0)
    low_aim_height_m: float = 0.045
    standoff_m: tuple[float, float] = (0.01, 0.03)
    mean_speed_mps: tuple[float, float] = (0.15, 0.32)
    n_frames: tuple[int, int] = (45, 90)
    hold_frames: tuple[int, int] = (3, 8)
    curve_fraction: tuple[float, float] = (0.25, 0.5)
    speed_warp: float = 0.35
    wrist_roll_deg: tuple[float, float] = (15.0, 75.0)
    initial_roll_deg: float = 12.0
    drift_m: tuple[float, float] = (0.0, 0.025)
    tremor_pos_m: tuple[float, float] = (0.0002, 0.001)
    tremor_rot_deg: tuple[float, float] = (0.05, 0.3)
    tremor_hz: tuple[float, float] = (6.0, 11.0)
    look_offset_m: float = 0.03
    min_height_m: float = 0.03
    corridor_halfwidth_m: float = 0.02
    corridor_length_m: float = 0.15
    object_clearance_m: float = 0.10
    final_approach_m: float = 0.12
    max_target_occluded: float = 0.4
    occlusion_check_frames: int = 12
    occlusion_samples: int = 64
    max_closing_width_m: float = 0.08
    closing_depths_m: tuple[float, ...] = (0.005, 0.015, 0.03)
    closing_reach_m: float = 0.06
    closing_angles: int = 12
    max_tries: int = 80

    def __post_init__(self) -> None:
        if self.fps <= 0:
            raise ConfigError(f"fps: expected > 0, got {self.fps}")
        for name in ("start_distance_m", "start_elevation_deg", "approach_azimuth_deg", "side_elevation_deg",
                     "top_elevation_deg", "standoff_m", "mean_speed_mps", "n_frames", "hold_frames", "curve_fraction",
                     "wrist_roll_deg", "drift_m", "tremor_pos_m", "tremor_rot_deg", "tremor_hz"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ConfigError(f"{name}: expected lo <= hi, got {(lo, hi)}")
        if self.start_distance_m[0] <= 0 or self.standoff_m[0] <= 0 or self.mean_speed_mps[0] <= 0:
            raise ConfigError("start_distance_m, standoff_m, mean_speed_mps: expected positive ranges")
        if not 2 <= self.n_frames[0] or self.hold_frames[0] < 0 or self.hold_frames[1] >= self.n_frames[0]:
            raise ConfigError(f"n_frames/hold_frames: expected 2 <= n_min and 0 <= hold < n_min, got {self.n_frames}, "
                              f"{self.hold_frames}")
        if self.max_closing_width_m < 0 or self.closing_reach_m <= 0 or self.closing_angles < 1 or not self.closing_depths_m:
            raise ConfigError("max_closing_width_m >= 0, closing_reach_m > 0, closing_angles >= 1 and closing_depths_m "
                              "non-empty expected")
        if not 0 <= self.speed_warp < 1:
            raise ConfigError(f"speed_warp: expected in [0, 1), got {self.speed_warp}")
        if max(abs(self.start_elevation_deg[1]), abs(self.top_elevation_deg[1])) >= 85:
            raise ConfigError("start_elevation_deg / top_elevation_deg: expected below 85 deg (the camera's up is world z)")
        for name in ("min_height_m", "object_clearance_m", "final_approach_m"):
            if not 0 <= getattr(self, name) < 1:
                raise ConfigError(f"{name}: expected in [0, 1) m, got {getattr(self, name)}")
        if not 0 <= self.max_target_occluded <= 1:
            raise ConfigError(f"max_target_occluded: expected a fraction in [0, 1], got {self.max_target_occluded}")
        if self.occlusion_check_frames < 1 or self.occlusion_samples < 1:
            raise ConfigError(f"occlusion_check_frames/occlusion_samples: expected >= 1, got "
                              f"{self.occlusion_check_frames}, {self.occlusion_samples}")
        if self.max_tries < 1:
            raise ConfigError(f"max_tries: expected >= 1, got {self.max_tries}")


@dataclass
class PlanStats:
    """Counts of reach draws and rejections (mutable: :func:`plan_approach` adds to it).

    Attributes:
        draws: reaches drawn (accepted ones included).
        accepted: reaches returned.
        rejected: rejection reason -> count.
    """

    draws: int = 0
    accepted: int = 0
    rejected: dict[str, int] = field(default_factory=dict)

    def reject(self, reason: str, count: int = 1) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + count

    def add(self, other: PlanStats) -> None:
        """Add another tally to this one."""
        self.draws += other.draws
        self.accepted += other.accepted
        for k, v in other.rejected.items():
            self.reject(k, v)

    @property
    def n_rejected(self) -> int:
        return int(sum(self.rejected.values()))

    def as_dict(self) -> dict:
        """Plain data: draws, accepted, rejected (total), rejected_fraction, reasons (sorted by name)."""
        return {"draws": self.draws, "accepted": self.accepted, "rejected": self.n_rejected,
                "rejected_fraction": self.n_rejected / self.draws if self.draws else 0.0,
                "reasons": dict(sorted(self.rejected.items()))}


@dataclass(frozen=True)
class ApproachPlan:
    """A planned reach, MuJoCo world frame.

    Attributes:
        T_mj_cam: (N, 4, 4) OpenCV camera poses, camera-to-world.
        aim_mj: (3,) the aim point inside the target.
        contact_mj: (3,) the contact point on the target's surface the hand arrives at.
        approach_mj: (3,) unit approach direction (from the hand towards the object).
        standoff_m: final distance from the camera centre to the contact point.
        n_hold: still frames at the end.
        roll_rad: (N,) wrist roll about the optical axis.
        params: the drawn parameters, for meta files.
    """

    T_mj_cam: F64
    aim_mj: F64
    contact_mj: F64
    approach_mj: F64
    standoff_m: float
    n_hold: int
    roll_rad: F64
    params: dict = field(default_factory=dict)


def look_rotation(z_axis: F64, up: F64 = UP, roll_rad: float = 0.0) -> F64:
    """Rotation (3, 3) of an OpenCV camera whose optical axis is ``z_axis``, x level, rolled by ``roll_rad``.

    With no roll the camera's x axis is horizontal (perpendicular to ``up``) and its y axis points
    down. The roll turns the camera about its optical axis (positive = about +z by the right-hand rule).
    """
    z = np.asarray(z_axis, dtype=np.float64)
    z = z / np.linalg.norm(z)
    x = np.cross(z, up)
    n = np.linalg.norm(x)
    if n < 1e-9:
        x = np.cross(z, np.array([0.0, 1.0, 0.0]))
        n = np.linalg.norm(x)
    x /= n
    y = np.cross(z, x)
    R = np.stack([x, y, z], axis=1)
    c, s = np.cos(roll_rad), np.sin(roll_rad)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return R @ Rz


def _unit(v: F64) -> F64:
    return v / np.linalg.norm(v)


def _direction(azimuth: float, elevation_down: float) -> F64:
    return np.array([np.cos(elevation_down) * np.cos(azimuth), np.cos(elevation_down) * np.sin(azimuth),
                     -np.sin(elevation_down)])


def sample_trajectory(cfg: ApproachConfig, rng: np.random.Generator, *, start_mj: F64, aim_mj: F64, contact_mj: F64,
                      approach_mj: F64, standoff_m: float) -> tuple[F64, F64, F64, dict]:
    """Draw the timing, roll, drift and tremor of one reach.

    Args:
        cfg: the simulated user.
        rng: random generator.
        start_mj: (3,) start camera position.
        aim_mj: (3,) aim point (what the camera looks at).
        contact_mj: (3,) contact point on the target surface.
        approach_mj: (3,) unit approach direction.
        standoff_m: final camera-to-contact distance.

    Returns:
        ``(T_mj_cam (N, 4, 4), roll_rad (N,), nominal positions (N, 3) without tremor, params)``.
    """
    a = _unit(np.asarray(approach_mj, dtype=np.float64))
    c0 = np.asarray(start_mj, dtype=np.float64)
    c_end = np.asarray(contact_mj, dtype=np.float64) - standoff_m * a
    chord = np.linalg.norm(c_end - c0)
    p1 = c_end - a * rng.uniform(*cfg.curve_fraction) * chord
    # approximate the path length for the duration
    ss = np.linspace(0, 1, 64)
    curve = (1 - ss)[:, None] ** 2 * c0 + 2 * ((1 - ss) * ss)[:, None] * p1 + ss[:, None] ** 2 * c_end
    length = float(np.linalg.norm(np.diff(curve, axis=0), axis=1).sum())
    n_hold = int(rng.integers(cfg.hold_frames[0], cfg.hold_frames[1] + 1))
    speed = rng.uniform(*cfg.mean_speed_mps)
    n_move = int(round(length / speed * cfg.fps))
    n_move = int(np.clip(n_move, cfg.n_frames[0] - n_hold, cfg.n_frames[1] - n_hold))
    N = n_move + n_hold
    tau = np.concatenate([np.linspace(0.0, 1.0, n_move), np.ones(n_hold)])
    beta = rng.uniform(-cfg.speed_warp, cfg.speed_warp)
    tau_w = tau + beta * np.sin(2 * np.pi * tau) / (2 * np.pi)
    s = minimum_jerk(tau_w)
    pos = (1 - s)[:, None] ** 2 * c0 + 2 * ((1 - s) * s)[:, None] * p1 + s[:, None] ** 2 * c_end
    # lateral drift, zero at both ends
    e1 = np.cross(_unit(c_end - c0), UP)
    e1 = _unit(e1) if np.linalg.norm(e1) > 1e-6 else np.array([1.0, 0.0, 0.0])
    e2 = _unit(np.cross(e1, _unit(c_end - c0)))
    amp1, amp2 = rng.uniform(*cfg.drift_m) * rng.choice([-1, 1]), rng.uniform(*cfg.drift_m) * rng.choice([-1, 1]) * 0.5
    w = np.sin(np.pi * tau) ** 2
    drift = (amp1 * w)[:, None] * e1 + (amp2 * w * np.sin(np.pi * tau + rng.uniform(0, np.pi)))[:, None] * e2
    nominal = pos + drift
    # tremor
    t_s = np.arange(N) / cfg.fps
    amp_p = rng.uniform(*cfg.tremor_pos_m)
    amp_r = np.deg2rad(rng.uniform(*cfg.tremor_rot_deg))

    def tremor(amp: float) -> F64:
        # draws per sinusoid (frequencies, then phases): the order that fixes a seed's reach
        f, ph = np.empty((3, 3)), np.empty((3, 3))
        for k in range(3):
            f[k] = rng.uniform(*cfg.tremor_hz, size=3)
            ph[k] = rng.uniform(0, 2 * np.pi, size=3)
        return Tremor(amp, f, ph).terms(t_s).sum(axis=0)  # summed term by term, as the reaches always were

    trem_p = tremor(amp_p)
    trem_r = tremor(amp_r)
    # look-at point with a fading offset
    off = rng.normal(0, 1, 3)
    off -= off.dot(a) * a
    off = off / max(np.linalg.norm(off), 1e-9) * rng.uniform(0, cfg.look_offset_m)
    look = aim_mj[None, :] + (1 - s)[:, None] * off[None, :]
    # wrist roll
    roll0 = np.deg2rad(rng.uniform(-cfg.initial_roll_deg, cfg.initial_roll_deg))
    droll = np.deg2rad(rng.uniform(*cfg.wrist_roll_deg)) * rng.choice([-1.0, 1.0])
    t1 = rng.uniform(0.15, 0.45)
    t2 = min(0.95, t1 + rng.uniform(0.25, 0.45))
    roll = roll0 + droll * minimum_jerk((tau - t1) / (t2 - t1))
    T = np.empty((N, 4, 4))
    for k in range(N):
        R = look_rotation(look[k] - nominal[k], UP, roll[k])
        T[k] = make_T(R @ so3_exp(trem_r[k]), nominal[k] + trem_p[k])
    params = {
        "n_frames": N, "n_hold": n_hold, "path_length_m": length, "mean_speed_mps": float(speed),
        "time_warp": float(beta), "drift_m": [float(amp1), float(amp2)], "tremor_pos_m": float(amp_p),
        "tremor_rot_rad": float(amp_r), "roll_start_rad": float(roll0), "roll_change_rad": float(droll),
        "roll_window": [float(t1), float(t2)], "look_offset_m": off.tolist(),
    }
    return T, roll, nominal, params


def _segments_free(scene, pts: F64, *, skip_last: int = 0, margin_m: float = 0.004) -> bool:
    """True when no scene surface lies on the polyline ``pts`` (ray casts between consecutive points)."""
    n = len(pts) - 1 - skip_last
    for i in range(n):
        d = pts[i + 1] - pts[i]
        L = float(np.linalg.norm(d))
        if L < 1e-6:
            continue
        dist, _ = scene.ray(pts[i], d)
        if dist < L + margin_m:
            return False
    return True


def box_distance_m(points_m: F64, T_mj_box: F64, half_extents_m: F64) -> F64:
    """Euclidean distance from points to a solid oriented box (0 inside).

    Args:
        points_m: (N, 3) points, MuJoCo world, metres.
        T_mj_box: (4, 4) pose of the box centre (box-to-world).
        half_extents_m: (3,) half side lengths along the box axes, metres.

    Returns:
        (N,) distances, metres.

    Example:
        >>> float(box_distance_m(np.array([[0.0, 0.0, 2.0]]), np.eye(4), np.array([1.0, 1.0, 1.0]))[0])
        1.0
    """
    q = (np.asarray(points_m, dtype=np.float64) - T_mj_box[:3, 3]) @ T_mj_box[:3, :3]
    return np.linalg.norm(np.maximum(np.abs(q) - np.asarray(half_extents_m, dtype=np.float64), 0.0), axis=-1)


def object_boxes_mj(scene, *, exclude_target: bool = True) -> list[tuple[int, F64, F64]]:
    """The objects' oriented bounding boxes -> ``[(object id, T_mj_box (4, 4), half extents (3,) m)]``.

    The box is the object's bounding box in its own frame (``ObjectModel.dims_m``, centred on the object
    origin), posed at the settled ``T_mj_obj``: it contains every part of the object.
    """
    return [(o.id, np.asarray(o.T_mj_obj, dtype=np.float64), 0.5 * np.asarray(o.model.dims_m, dtype=np.float64))
            for o in scene.objects if not (exclude_target and o.id == scene.target.id)]


def path_clearance_m(positions_m: F64, boxes: list[tuple[int, F64, F64]], contact_mj: F64,
                     final_approach_m: float) -> tuple[float, int]:
    """Least distance from the camera positions to the boxes, outside the final part of the reach.

    Args:
        positions_m: (N, 3) camera centres, MuJoCo world, metres.
        boxes: from :func:`object_boxes_mj`.
        contact_mj: (3,) the contact point on the target.
        final_approach_m: positions closer than this to ``contact_mj`` are left out.

    Returns:
        ``(distance in metres or inf, id of the nearest object or -1)``.
    """
    pos = np.asarray(positions_m, dtype=np.float64)
    pos = pos[np.linalg.norm(pos - contact_mj, axis=1) >= final_approach_m]
    best, best_id = float("inf"), -1
    if len(pos) == 0:
        return best, best_id
    for oid, T, half in boxes:
        d = float(box_distance_m(pos, T, half).min())
        if d < best:
            best, best_id = d, oid
    return best, best_id


def closing_width_m(scene, contact_mj: F64, approach_mj: F64, cfg: ApproachConfig) -> float:
    """Narrowest width the hand must open to close across the target at a contact point.

    For each of ``cfg.closing_angles`` directions ``b`` across the approach ``a``, and each depth
    ``d`` of ``cfg.closing_depths_m``, two rays cast from ``p +- closing_reach_m b`` towards the
    approach line through ``p = contact + d a`` measure the target's section along ``b``; ``b``
    is blocked if a ray meets anything but the target first, or a side lies less than 1 cm above
    the table top. Returns the least over unblocked ``b`` of the widest section (inf when every
    direction is blocked), metres.
    """
    a = _unit(np.asarray(approach_mj, dtype=np.float64))
    e1 = _unit(np.cross(a, UP)) if abs(a[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    e2 = np.cross(a, e1)
    R = cfg.closing_reach_m
    top = scene.table_top_z_m
    tid = scene.target.id
    best = np.inf
    for k in range(cfg.closing_angles):
        th = np.pi * k / cfg.closing_angles
        b = np.cos(th) * e1 + np.sin(th) * e2
        widest, ok, seen = 0.0, True, False
        for d in cfg.closing_depths_m:
            p = contact_mj + d * a
            d1, g1 = scene.ray(p + R * b, -b)
            d2, g2 = scene.ray(p - R * b, b)
            lab1 = scene.geom_label[g1] if g1 >= 0 else -1
            lab2 = scene.geom_label[g2] if g2 >= 0 else -1
            if (np.isfinite(d1) and d1 < R and lab1 != tid) or (np.isfinite(d2) and d2 < R and lab2 != tid):
                ok = False
                break
            if not (np.isfinite(d1) and np.isfinite(d2) and d1 < R and d2 < R):
                continue  # the section ends before this depth (or is off the line)
            s1, s2 = p + (R - d1) * b, p - (R - d2) * b
            if min(s1[2], s2[2]) < top + 0.01:
                ok = False
                break
            widest = max(widest, 2 * R - d1 - d2)
            seen = True
        if ok and seen:
            best = min(best, widest)
    return float(best)


def _radical_inverse_2(n: int) -> F64:
    """Van der Corput sequence in base 2: n well-spread numbers in [0, 1)."""
    out = np.zeros(n)
    i = np.arange(n)
    f = 0.5
    while i.any():
        out += f * (i & 1)
        i >>= 1
        f *= 0.5
    return out


def target_surface_samples(obj, n: int, *, inset_m: float = 0.002) -> F64:
    """(n, 3) points just under an object's surface, area-uniform and deterministic, MuJoCo world.

    Face centroids picked at quasi-random (van der Corput) positions of the cumulative face area,
    moved ``inset_m`` inwards along the face normal.
    """
    tri = np.concatenate([part.mesh.vertices_m[part.mesh.faces] for part in obj.model.parts])  # (F, 3, 3), object frame
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(nrm, axis=1)
    cdf = np.cumsum(area)
    u = (_radical_inverse_2(n) + 0.5 / n) % 1.0
    idx = np.minimum(np.searchsorted(cdf, u * cdf[-1]), len(tri) - 1)
    idx = np.where(area[idx] > 0, idx, int(np.argmax(area)))
    pts = tri[idx].mean(axis=1) - inset_m * nrm[idx] / area[idx, None]
    R, t = obj.T_mj_obj[:3, :3], obj.T_mj_obj[:3, 3]
    return pts @ R.T + t


def target_occlusion(scene, origins_m: F64, samples_m: F64) -> F64:
    """Fraction of target surface samples hidden behind something else, seen from each origin.

    A sample is hidden when the ray from the origin towards it first hits a surface that is not the target
    (another object, the table, the room) before reaching it.

    Args:
        scene: the scene (``scene.target`` is the target).
        origins_m: (M, 3) camera centres, MuJoCo world.
        samples_m: (S, 3) points on (just under) the target's surface, from :func:`target_surface_samples`.

    Returns:
        (M,) fractions in [0, 1].
    """
    mj = require_package("mujoco", "sim")
    S = len(samples_m)
    gid = np.empty(S, np.int32)
    dist = np.empty(S, np.float64)
    out = np.zeros(len(origins_m))
    tid = scene.target.id
    for k, o in enumerate(np.asarray(origins_m, dtype=np.float64)):
        vec = samples_m - o
        L = np.linalg.norm(vec, axis=1)
        u = np.ascontiguousarray(vec / L[:, None])
        mj.mj_multiRay(scene.model, scene.data, o, u.ravel(), None, 1, -1, gid, dist, None, S, float(L.max()) + 0.01)
        hit = (gid >= 0) & (dist >= 0) & (dist < L - 0.001)
        other = hit & (scene.geom_label[np.maximum(gid, 0)] != tid)
        out[k] = float(other.mean())
    return out


def plan_approach(scene, cfg: ApproachConfig, rng: np.random.Generator, *, table_margin_m: float = 0.0,
                  stats: PlanStats | None = None) -> ApproachPlan:
    """Draw a feasible reach to the scene's target (``scene.objects[0]``).

    Draws are rejected and re-drawn for the reasons in the module docstring; the checks draw no random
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
    samples = None
    local = PlanStats()
    reason = ""

    def reject(why: str) -> None:
        nonlocal reason
        reason = why
        local.reject(why)

    for attempt in range(cfg.max_tries):
        local.draws += 1
        aim = aims[int(rng.integers(len(aims)))]
        h = aim[2] - top
        el_rng = cfg.top_elevation_deg if h < cfg.low_aim_height_m else cfg.side_elevation_deg
        if target.model.approach_elevation_deg is not None and target.rest_pose == "upright":
            el_rng = target.model.approach_elevation_deg
        az = np.deg2rad(rng.uniform(*cfg.approach_azimuth_deg))
        el = np.deg2rad(rng.uniform(*el_rng))
        a = _direction(az, el)
        # 1. the contact point: first surface along the approach ray must be the target
        origin = aim - 0.6 * a
        dist, gid = scene.ray(origin, a)
        if not np.isfinite(dist) or gid < 0 or scene.geom_label[gid] != target.id:
            reject("approach ray blocked")
            continue
        contact = origin + dist * a
        standoff = rng.uniform(*cfg.standoff_m)
        c_end = contact - standoff * a
        if c_end[2] < top + cfg.min_height_m + table_margin_m:
            reject("end too low")
            continue
        # 2. the hand corridor in front of the contact point
        e1 = _unit(np.cross(a, UP)) if abs(a[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
        e2 = np.cross(e1, a)
        L = cfg.corridor_length_m
        blocked = False
        for off in (cfg.corridor_halfwidth_m * e1, -cfg.corridor_halfwidth_m * e1, cfg.corridor_halfwidth_m * e2,
                    -cfg.corridor_halfwidth_m * e2, np.zeros(3)):
            o = contact - L * a + off
            d2, g2 = scene.ray(o, a)
            if np.isfinite(d2) and g2 >= 0 and scene.geom_label[g2] != target.id and d2 < L - 0.005:
                blocked = True
                break
        if blocked:
            reject("hand corridor blocked")
            continue
        # 2b. the hand closes around the target there
        if cfg.max_closing_width_m > 0 and closing_width_m(scene, contact, a, cfg) > cfg.max_closing_width_m:
            reject("no closing direction fits the hand")
            continue
        # 3. the start pose
        az0 = az + np.deg2rad(rng.uniform(-cfg.start_azimuth_jitter_deg, cfg.start_azimuth_jitter_deg))
        el0 = np.deg2rad(rng.uniform(*cfg.start_elevation_deg))
        D = rng.uniform(*cfg.start_distance_m)
        start = aim - D * _direction(az0, el0)
        if start[2] < top + 0.05:
            reject("start too low")
            continue
        T, roll, nominal, params = sample_trajectory(cfg, rng, start_mj=start, aim_mj=aim, contact_mj=contact,
                                                     approach_mj=a, standoff_m=standoff)
        pos = T[:, :3, 3]
        # 4. the path: above the table, away from other objects, free of every surface
        if (np.minimum(nominal[:, 2], pos[:, 2]) < top + cfg.min_height_m + table_margin_m).any():
            reject("path too low")
            continue
        clearance, near_id = path_clearance_m(pos, boxes, contact, cfg.final_approach_m)
        if clearance < cfg.object_clearance_m:
            reject("path too close to another object")
            continue
        sample = nominal[:: max(1, len(nominal) // 40)]
        sample = np.concatenate([sample, nominal[-1:]])
        if not _segments_free(scene, sample):
            reject("path hits an object")
            continue
        # 5. the target in view: in line of sight at the start, never heavily occluded on the way
        d3, g3 = scene.ray(start, aim - start)
        if not (np.isfinite(d3) and g3 >= 0 and scene.geom_label[g3] == target.id):
            reject("target hidden at the start")
            continue
        occluded = 0.0
        if cfg.max_target_occluded < 1.0:
            if samples is None:
                samples = target_surface_samples(target, cfg.occlusion_samples)
            frames = np.unique(np.linspace(0, len(T) - 1, cfg.occlusion_check_frames).round().astype(int))
            occluded = float(target_occlusion(scene, pos[frames], samples).max())
            if occluded > cfg.max_target_occluded:
                reject("target occluded along the path")
                continue
        local.accepted += 1
        if stats is not None:
            stats.add(local)
        params.update({"planner_version": PLANNER_VERSION, "attempt": attempt, "start_distance_m": float(D),
                       "start_elevation_rad": float(el0), "approach_azimuth_rad": float(az),
                       "approach_elevation_rad": float(el),
                       "clearance_m": float(clearance) if np.isfinite(clearance) else None,
                       "clearance_object_id": int(near_id), "min_height_above_table_m": float(pos[:, 2].min() - top),
                       "max_target_occluded": occluded, "planning": local.as_dict()})
        return ApproachPlan(T_mj_cam=T, aim_mj=aim, contact_mj=contact, approach_mj=a, standoff_m=float(standoff),
                            n_hold=int(params["n_hold"]), roll_rad=roll, params=params)
    if stats is not None:
        stats.add(local)
    raise ConfigError(f"approach: no feasible reach to {target.name} in {cfg.max_tries} draws (last: {reason})")
