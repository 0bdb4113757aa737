"""Camera trajectories for the analytic scenes: a look-at pose and a reach-to-grasp approach.

Conventions: OpenCV camera frames (x right, y down, z forward); poses are ``T_world_cam``
(camera-to-world), metres, radians. The approach is timed by the minimum-jerk profile of
:mod:`byogg.sim.profiles`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from byogg.errors import ConfigError, ShapeError
from byogg.geometry.se3 import make_T, rot_z, so3_exp, so3_log
from byogg.sim.profiles import minimum_jerk
from byogg.validate import check_int, check_range

__all__ = ["look_at", "approach_trajectory"]

F64 = NDArray[np.float64]


def look_at(eye_m: ArrayLike, target_m: ArrayLike, down: ArrayLike = (0.0, 1.0, 0.0)) -> F64:
    """Camera pose ``T_world_cam`` at ``eye_m`` with its optical axis (+z) toward ``target_m``.

    Args:
        eye_m: (3,) camera centre, world frame.
        target_m: (3,) point to look at, world frame.
        down: (3,) world direction that should appear downward in the image (+y), roughly.

    Returns:
        (4, 4) camera-to-world pose, OpenCV camera axes.

    Raises:
        ShapeError: if eye and target coincide or the view direction is parallel to ``down``.
    """
    eye = np.asarray(eye_m, dtype=np.float64)
    z = np.asarray(target_m, dtype=np.float64) - eye
    nz = np.linalg.norm(z)
    if nz < 1e-12:
        raise ShapeError("look_at: eye and target coincide", expected="eye != target", actual=eye.tolist())
    z /= nz
    x = np.cross(np.asarray(down, dtype=np.float64), z)
    nx = np.linalg.norm(x)
    if nx < 1e-9:
        raise ShapeError(
            "look_at: view direction parallel to 'down'", expected="non-parallel", actual=z.tolist()
        )
    x /= nx
    y = np.cross(z, x)
    return make_T(np.stack([x, y, z], axis=1), eye)



def _smooth_noise(rng: np.random.Generator, tau: F64, dims: int, n_terms: int = 3) -> F64:
    """(len(tau), dims) smooth zero-mean signal of unit-ish amplitude: a few random sinusoids."""
    out = np.zeros((tau.size, dims))
    for _ in range(n_terms):
        freq = rng.uniform(1.5, 6.0, size=dims)
        phase = rng.uniform(0, 2 * np.pi, size=dims)
        out += np.sin(2 * np.pi * freq[None, :] * tau[:, None] + phase[None, :])
    return out / np.sqrt(n_terms / 2.0)


def _slerp_identity(R: F64, s: float) -> F64:
    """Rotation ``R^(1-s)``: ``R`` at s = 0, the identity at s = 1."""
    return so3_exp((1.0 - s) * so3_log(R))


def approach_trajectory(
    grasp_point_m: ArrayLike,
    *,
    n_frames: int = 45,
    standoff_m: float = 0.03,
    approach_dir: ArrayLike | None = None,
    roll_rad: float = 0.4,
    lateral_m: float = 0.02,
    tremor_m: float = 0.0005,
    tremor_rad: float = 0.003,
    rng: np.random.Generator | None = None,
) -> list[F64]:
    """Camera poses of a reach-to-grasp approach, starting at the identity.

    World = camera frame of frame 0 (pose 0 is exactly the identity). The camera centre
    follows a minimum-jerk path from the origin to ``grasp_point_m - standoff_m * approach_dir``
    with a sideways bump of ``lateral_m`` (zero at both ends); the camera keeps looking at the
    grasp point (the offset of frame 0's optical axis fades out along the path), turns by
    ``roll_rad`` about its optical axis (minimum-jerk), and shakes by a small smooth tremor
    (zero at frame 0).

    Args:
        grasp_point_m: (3,) the point to reach, world (= frame-0 camera) frame, with z > 0.
        n_frames: number of poses (>= 2).
        standoff_m: distance from the final camera centre to the grasp point.
        approach_dir: (3,) direction of the final approach (from camera to grasp point);
            default: from the origin to the grasp point.
        roll_rad: total rotation about the optical axis.
        lateral_m: amplitude of the sideways deviation from the straight line.
        tremor_m: position tremor amplitude (about one standard deviation per axis).
        tremor_rad: orientation tremor amplitude.
        rng: generator for the tremor; required when a tremor amplitude is non-zero.

    Returns:
        ``n_frames`` (4, 4) float64 poses ``T_world_cam``.

    Raises:
        ConfigError: on bad sizes or a tremor without ``rng``.
    """
    g = np.asarray(grasp_point_m, dtype=np.float64)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise ShapeError(f"grasp_point_m: expected a finite (3,) vector, got {g!r}")
    check_int("approach_trajectory.n_frames", n_frames, min_value=2)
    check_range("approach_trajectory.standoff_m", standoff_m, 0.0, float(np.linalg.norm(g)), hi_open=True,
                unit="m (below |grasp_point|)")
    if (tremor_m > 0 or tremor_rad > 0) and rng is None:
        raise ConfigError("approach_trajectory: a tremor needs an explicit rng")
    a = g / np.linalg.norm(g) if approach_dir is None else np.asarray(approach_dir, dtype=np.float64)
    a = a / np.linalg.norm(a)
    p_end = g - standoff_m * a
    tau = np.linspace(0.0, 1.0, n_frames)
    s = minimum_jerk(tau)
    # Sideways direction: world x made orthogonal to the path.
    path = p_end / np.linalg.norm(p_end)
    side = np.array([1.0, 0.0, 0.0]) - path[0] * path
    side /= np.linalg.norm(side)
    pos = s[:, None] * p_end[None, :] + lateral_m * np.sin(np.pi * s)[:, None] * side[None, :]
    envelope = 1.0 - np.exp(-tau / 0.08)
    if tremor_m > 0:
        assert rng is not None
        pos += tremor_m * envelope[:, None] * _smooth_noise(rng, tau, 3)
    rot_noise = np.zeros((n_frames, 3))
    if tremor_rad > 0:
        assert rng is not None
        rot_noise = tremor_rad * envelope[:, None] * _smooth_noise(rng, tau, 3)
    pos[0] = 0.0
    R0_la = look_at(np.zeros(3), g)[:3, :3]
    delta0 = R0_la.T  # frame 0's orientation expressed in its look-at frame
    poses: list[F64] = []
    for k in range(n_frames):
        target = g if np.linalg.norm(g - pos[k]) > 1e-6 else g + a
        R_la = look_at(pos[k], target)[:3, :3]
        R = R_la @ rot_z(roll_rad * s[k]) @ _slerp_identity(delta0, s[k]) @ so3_exp(rot_noise[k])
        poses.append(make_T(R, pos[k]))
    poses[0] = np.eye(4)
    return poses

