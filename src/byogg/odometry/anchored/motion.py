"""Constant-velocity motion prior of the ``anchored`` odometer, in time (not in frames).

The velocity is the body-frame twist between the last two accepted poses divided by the time
between their frames; the prediction for a frame at time ``t`` extrapolates it from the last
accepted pose over ``t - t_last``. Timing by the frames' capture times makes a dropped frame (a
live camera's newest-frame policy) a longer step of the same motion instead of a jump the
tracker was not told about. The velocity is forgotten when the two poses are too far apart in
time (``max_gap_s``): a prediction over a long loss is further from the truth than the last pose.

Frames: poses are ``T_world_cam``; the twist is ``se3_log(T_prev^-1 T_last)`` per second, in the
camera frame of the previous pose (see :mod:`byogg.geometry.se3`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.geometry.se3 import inverse, se3_exp, se3_log

__all__ = ["ConstantVelocity"]

F64 = NDArray[np.float64]


@dataclass
class ConstantVelocity:
    """Velocity from the last two accepted poses; a prediction at any later time.

    Attributes:
        max_gap_s: largest time between the two poses for a velocity, and largest extrapolation.
        T_last: (4, 4) last accepted pose (None before the first).
        t_last_s: its frame time.
        twist_per_s: (6,) body twist per second (None: unknown).
    """

    max_gap_s: float
    T_last: F64 | None = None
    t_last_s: float = 0.0
    twist_per_s: F64 | None = None

    def reset(self, T: F64 | None = None, t_s: float = 0.0) -> None:
        """Forget the velocity; ``T`` at ``t_s`` becomes the last pose (None: no pose)."""
        self.T_last = None if T is None else np.array(T, dtype=np.float64)
        self.t_last_s = float(t_s)
        self.twist_per_s = None

    def accept(self, T: F64, t_s: float) -> None:
        """A new accepted pose ``T`` at time ``t_s``: the velocity becomes the step from the last one."""
        dt = float(t_s) - self.t_last_s
        if self.T_last is not None and 0.0 < dt <= self.max_gap_s:
            self.twist_per_s = se3_log(inverse(self.T_last) @ T) / dt
        else:
            self.twist_per_s = None
        self.T_last = np.array(T, dtype=np.float64)
        self.t_last_s = float(t_s)

    def predict(self, t_s: float) -> F64 | None:
        """The pose predicted at ``t_s`` (None: no velocity, or ``t_s`` too far from the last pose)."""
        if self.T_last is None or self.twist_per_s is None:
            return None
        dt = float(t_s) - self.t_last_s
        if not 0.0 < dt <= self.max_gap_s:
            return None
        return self.T_last @ se3_exp(self.twist_per_s * dt)
