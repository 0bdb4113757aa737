"""Motion profiles of the simulated user: the minimum-jerk phase and poses along a straight move.

A human point-to-point reach follows a minimum-jerk profile (slow start, slow end). The reach
planner (:mod:`byogg.sim.approach`), the analytic demo trajectories (:mod:`byogg.sim.analytic`)
and the forearm moves of the trials (:mod:`byogg.sim.judge`) all time their moves with
:func:`minimum_jerk`; :func:`minimum_jerk_pose` is the pose at a phase of a straight move.

Units: metres, radians; poses are (4, 4) ``T_a_b`` (:mod:`byogg.geometry.se3`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from byogg.geometry.se3 import make_T, so3_exp, so3_log

__all__ = ["minimum_jerk", "minimum_jerk_pose"]

F64 = NDArray[np.float64]


def minimum_jerk(tau: ArrayLike) -> F64:
    """Minimum-jerk profile ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` on [0, 1] (clipped).

    Example:
        >>> minimum_jerk([0.0, 0.5, 1.0, 2.0]).tolist()
        [0.0, 0.5, 1.0, 1.0]
    """
    t = np.clip(np.asarray(tau, dtype=np.float64), 0.0, 1.0)
    return t**3 * (10.0 - 15.0 * t + 6.0 * t * t)


def minimum_jerk_pose(T0: np.ndarray, T1: np.ndarray, s: float) -> np.ndarray:
    """Pose at phase ``s`` in [0, 1] between ``T0`` and ``T1`` (position linear in s, rotation along the geodesic)."""
    w = so3_log(T0[:3, :3].T @ T1[:3, :3])
    return make_T(T0[:3, :3] @ so3_exp(s * w), (1 - s) * T0[:3, 3] + s * T1[:3, 3])
