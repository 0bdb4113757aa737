"""The timing, path, orientation and disturbances of one reach (no checks: see the planner).

A quadratic Bezier path under a minimum-jerk profile with a random time warp and hold frames,
the optical axis on the aim point (a fading offset), a minimum-jerk wrist roll, a lateral drift
and physiological tremor (:class:`byogg.sim.users.Tremor`). Frames: MuJoCo world (z up),
OpenCV camera frames; metres, radians.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from byogg.geometry.se3 import make_T, so3_exp
from byogg.sim.approach.config import ApproachConfig
from byogg.sim.profiles import minimum_jerk
from byogg.sim.users import Tremor

__all__ = ["UP", "look_rotation", "sample_trajectory", "unit", "direction"]

F64 = NDArray[np.float64]
UP = np.array([0.0, 0.0, 1.0])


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


def unit(v: F64) -> F64:
    """``v`` scaled to unit length."""
    return v / np.linalg.norm(v)


def direction(azimuth: float, elevation_down: float) -> F64:
    """Unit vector at ``azimuth`` about world z (0 = +x), pointing ``elevation_down`` below the horizon (radians)."""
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
    a = unit(np.asarray(approach_mj, dtype=np.float64))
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
    e1 = np.cross(unit(c_end - c0), UP)
    e1 = unit(e1) if np.linalg.norm(e1) > 1e-6 else np.array([1.0, 0.0, 0.0])
    e2 = unit(np.cross(e1, unit(c_end - c0)))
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
