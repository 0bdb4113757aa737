"""Orientation-only inverse kinematics: the paper's resolved-rate loop as a template function.

The loop (paper, Methods "Mapping grasp candidates to the Hannes hand"; authors'
``src/utils/hannes.py`` l.216-258) drives selected components of the rotation error,
expressed in the *current* camera frame, to zero::

    repeat
        E   = R_base_cam(q)^T R_base_target        # target re-expressed in the current camera frame
        e   = (theta r)[controlled_axes]           # axis-angle, default axes (x, z)
        q  += gains * dt * pinv(J_cam[omega, controlled_axes](q)) e
        q   = clip(q, joint limits)                # every step: the result is always inside the limits
    until |e| < tol (stop_rule "tol") or max_steps (stop_rule "fixed_steps", the authors' default)

The authors re-express the target incrementally (``R_des <- (T_b2c(q_new)^-1 T_b2c(q_old))_rot R_des``);
recomputing ``R_base_cam(q)^T R_base_target`` each step is the same quantity without accumulated round-off.

With two joints a 3-DoF rotation is not reachable in general: the rotation about the
uncontrolled camera axis (y, the fingers' closing direction's own axis) is left as it
comes. ``residual`` therefore counts only the controlled components; the full rotation
error angle is reported in :attr:`OrientationIKResult.rotation_error_rad`.

Non-convergence is a result (``success=False`` with a ``reason``), never an exception.
Frames and twists follow :mod:`byogg.geometry.se3` (column vectors, ``T_a_b``, twists ``(v, omega)``).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from byogg.errors import ShapeError
from byogg.geometry.se3 import so3_log
from byogg.types import IKResult
from byogg.validate import check_int, check_one_of, check_positive, fail

__all__ = [
    "STOP_RULES",
    "OrientationIKConfig",
    "OrientationIKResult",
    "OrientationKinematics",
    "StepRule",
    "pinv_step",
    "orientation_error_cam",
    "solve_orientation",
]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]
STOP_RULES = ("tol", "fixed_steps")


@dataclass(frozen=True, slots=True, kw_only=True)
class OrientationIKConfig:
    """Parameters of the orientation loop (defaults: the authors' operating point).

    Attributes:
        gains_per_s: (n,) per-joint gain lambda, 1/s (authors: ``ps.lmbda`` = ``fe.lmbda`` = 40).
        dt_s: integration step, seconds (authors: 1/1000; the loop is a pure computation,
            so ``gains * dt`` = 0.04 is the effective step fraction).
        max_steps: the most steps taken (authors: 200).
        tol_rad: convergence threshold on ``|e|`` (norm of the controlled components), radians
            (authors: 0.001).
        stop_rule: ``"tol"`` stops as soon as ``|e| < tol_rad``; ``"fixed_steps"`` always runs
            ``max_steps`` steps (constant time; the authors' default ``max-steps``). Both stop
            early when the joint limits block every further step (the remaining steps would not
            change ``q``).
        controlled_axes: camera-frame rotation axes driven to zero (0 = x, 1 = y, 2 = z);
            the authors use x and z.
    """

    gains_per_s: tuple[float, ...] = (40.0, 40.0)
    dt_s: float = 1e-3
    max_steps: int = 200
    tol_rad: float = 1e-3
    stop_rule: str = "fixed_steps"
    controlled_axes: tuple[int, ...] = (0, 2)

    def __post_init__(self) -> None:
        gains = tuple(float(g) for g in self.gains_per_s)
        object.__setattr__(self, "gains_per_s", gains)
        object.__setattr__(self, "controlled_axes", tuple(int(a) for a in self.controlled_axes))
        if not gains:
            fail("ik.gains_per_s", "at least one value", self.gains_per_s)
        for i, g in enumerate(gains):
            check_positive(f"ik.gains_per_s[{i}]", g)
        check_positive("ik.dt_s", self.dt_s)
        steps = self.max_steps
        if isinstance(steps, float) and steps.is_integer():  # 200.0 from JSON or a command line
            steps = int(steps)
        check_int("ik.max_steps", steps, min_value=1)
        object.__setattr__(self, "max_steps", int(steps))
        check_positive("ik.tol_rad", self.tol_rad)
        check_one_of("ik.stop_rule", self.stop_rule, STOP_RULES)
        axes = self.controlled_axes
        if not axes or len(set(axes)) != len(axes):
            fail("ik.controlled_axes", "distinct values in {0, 1, 2}", axes)
        for i, a in enumerate(axes):
            check_int(f"ik.controlled_axes[{i}]", a, min_value=0, max_value=2)


@dataclass(frozen=True, slots=True, kw_only=True)
class OrientationIKResult(IKResult):
    """:class:`byogg.types.IKResult` plus the full rotation error.

    Attributes:
        rotation_error_rad: angle of the whole remaining rotation ``R_base_cam(q)^T R_base_target``
            (includes the uncontrolled axis), radians in [0, pi].
        error_cam_rad: (3,) axis-angle of that remaining rotation, current camera frame.
    """

    rotation_error_rad: float = 0.0
    error_cam_rad: F64 | None = None

    def __post_init__(self) -> None:
        IKResult.__post_init__(self)  # zero-argument super() does not work in slotted dataclasses
        if self.error_cam_rad is not None:
            w = np.array(self.error_cam_rad, dtype=np.float64).reshape(-1)
            if w.shape != (3,):
                raise ShapeError(
                    f"error_cam_rad: expected shape (3,), got {w.shape}", expected=(3,), actual=w.shape
                )
            w.flags.writeable = False
            object.__setattr__(self, "error_cam_rad", w)


@runtime_checkable
class OrientationKinematics(Protocol):
    """What :func:`solve_orientation` needs from a kinematic model.

    Attributes:
        q_limits_rad: (n, 2) lower and upper joint limits, radians.
    """

    q_limits_rad: F64

    def rotation_base_cam(self, q_rad: F64) -> F64:
        """(3, 3) rotation of the camera frame in the base frame at ``q_rad`` (n,)."""
        ...

    def jacobian_cam_angular(self, q_rad: F64) -> F64:
        """(3, n) angular rows of the camera-frame (body) Jacobian: omega_cam = J @ qdot."""
        ...


StepRule = Callable[[F64, F64], F64]
"""``(J_sel (k, n), e (k,)) -> dq direction (n,)``; the loop scales it by ``gains * dt``."""


def _so3_log(R: F64) -> F64:
    """Fast :func:`byogg.geometry.se3.so3_log` on scalars; falls back to it near pi (the loop's hot spot)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    c = 0.5 * (r00 + r11 + r22 - 1.0)
    if c > -0.99:
        vx, vy, vz = r21 - r12, r02 - r20, r10 - r01
        nv = math.sqrt(vx * vx + vy * vy + vz * vz)  # = 2 sin(theta)
        if nv < 2e-6:
            return np.array([0.5 * vx, 0.5 * vy, 0.5 * vz])
        k = math.atan2(0.5 * nv, c) / nv
        return np.array([k * vx, k * vy, k * vz])
    return so3_log(R)


def pinv_step(J_sel: F64, e: F64) -> F64:
    """Moore-Penrose pseudo-inverse step ``pinv(J_sel) @ e`` (the authors' plain, undamped rule).

    Args:
        J_sel: (k, n) selected rows of the camera-frame angular Jacobian, rad/s per rad/s.
        e: (k,) selected error components, radians.

    Returns:
        (n,) joint-space direction, radians.

    Example:
        >>> pinv_step(np.array([[0.0, 1.0], [2.0, 0.0]]), np.array([1.0, 1.0]))
        array([0.5, 1. ])
    """
    if J_sel.shape == (2, 2):
        a, b, c, d = J_sel[0, 0], J_sel[0, 1], J_sel[1, 0], J_sel[1, 1]
        det = a * d - b * c
        scale = max(abs(a), abs(b), abs(c), abs(d))
        if scale > 0 and abs(det) > 1e-9 * scale * scale:
            return np.array([d * e[0] - b * e[1], -c * e[0] + a * e[1]]) / det
    return np.linalg.pinv(J_sel) @ e


def orientation_error_cam(R_base_cam: F64, R_base_target: F64) -> F64:
    """Axis-angle ``theta r`` (3,) of the target rotation expressed in the current camera frame.

    Args:
        R_base_cam: (3, 3) current camera rotation, base frame.
        R_base_target: (3, 3) desired camera rotation, base frame.

    Returns:
        (3,) ``so3_log(R_base_cam^T R_base_target)``, radians, camera frame; a body angular
        velocity along it moves the camera toward the target.
    """
    return so3_log(R_base_cam.T @ R_base_target)


def _checked_inputs(
    n: int, q0_rad: F64, R_base_target: F64, cfg: OrientationIKConfig
) -> tuple[F64, F64, F64]:
    """``(q0 (n,), R_base_target (3, 3), gains (n,))`` as float arrays, checked (see :func:`solve_orientation`)."""
    q = np.asarray(q0_rad, dtype=np.float64).reshape(-1)
    R_t = np.asarray(R_base_target, dtype=np.float64)
    if q.shape != (n,) or not np.all(np.isfinite(q)):
        raise ShapeError(
            f"q0_rad: expected ({n},) finite values, got {np.shape(q0_rad)}", expected=(n,), actual=q.shape
        )
    if R_t.shape != (3, 3) or not np.all(np.isfinite(R_t)):
        raise ShapeError(
            f"R_base_target: expected (3, 3) finite values, got {R_t.shape}",
            expected=(3, 3),
            actual=R_t.shape,
        )
    gains = np.asarray(cfg.gains_per_s, dtype=np.float64)
    if gains.size == 1:
        gains = np.full(n, gains[0])
    if gains.shape != (n,):
        raise ShapeError(
            f"config.gains_per_s: expected {n} values, got {gains.size}", expected=(n,), actual=gains.shape
        )
    return q, R_t, gains


def solve_orientation(
    kinematics: OrientationKinematics,
    R_base_target: F64,
    q0_rad: F64,
    config: OrientationIKConfig | None = None,
    step: StepRule = pinv_step,
) -> OrientationIKResult:
    """Resolved-rate orientation IK from ``q0_rad`` toward the camera rotation ``R_base_target``.

    Args:
        kinematics: model giving the camera rotation, the camera-frame angular Jacobian and limits.
        R_base_target: (3, 3) desired camera rotation in the base frame (a rotation matrix).
        q0_rad: (n,) start configuration, radians (clipped into the limits first).
        config: loop parameters; defaults to :class:`OrientationIKConfig`.
        step: strategy mapping the selected Jacobian rows and error to a joint direction.

    Returns:
        The result; ``q_rad`` is always inside ``kinematics.q_limits_rad``. ``residual`` is the norm
        of the controlled error components (radians); ``success`` is ``residual < tol_rad``;
        ``reason`` is ``"converged"`` (stopped by the tolerance), ``"fixed_steps"`` (ran the fixed
        number of steps), ``"max_steps"`` (tolerance not reached), ``"joint_limit"`` (the limits
        block every further step) or ``"numerical"`` (a non-finite step).

    Raises:
        ShapeError: ``R_base_target`` is not (3, 3), ``q0_rad`` does not match the limits, or either
            holds non-finite values.

    Example:
        >>> from byogg.hand.hannes import HannesKinematics
        >>> kin = HannesKinematics()
        >>> q_true = np.array([0.3, -0.2])
        >>> res = solve_orientation(kin, kin.rotation_base_cam(q_true), np.zeros(2))
        >>> bool(res.success), bool(np.allclose(res.q_rad, q_true, atol=1e-3))
        (True, True)
    """
    cfg = config or OrientationIKConfig()
    limits = np.asarray(kinematics.q_limits_rad, dtype=np.float64)
    q, R_t, gains = _checked_inputs(limits.shape[0], q0_rad, R_base_target, cfg)
    k_step = gains * cfg.dt_s
    lo, hi = limits[:, 0], limits[:, 1]
    axes = list(cfg.controlled_axes)
    use_tol = cfg.stop_rule == "tol"

    q = np.clip(q, lo, hi)
    reason = ""
    iterations = 0
    for _ in range(cfg.max_steps):
        w = _so3_log(kinematics.rotation_base_cam(q).T @ R_t)
        e = w[axes]
        if use_tol and float(np.linalg.norm(e)) < cfg.tol_rad:
            reason = "converged"
            break
        J_sel = np.asarray(kinematics.jacobian_cam_angular(q), dtype=np.float64)[axes, :]
        dq = k_step * step(J_sel, e)
        if not math.isfinite(float(dq.sum())):
            reason = "numerical"
            break
        q_new = np.minimum(np.maximum(q + dq, lo), hi)
        iterations += 1
        if np.array_equal(q_new, q):
            # Blocked by the limits (or a zero step): every later step would be identical.
            reason = "joint_limit"
            break
        q = q_new

    w = _so3_log(kinematics.rotation_base_cam(q).T @ R_t)
    residual = float(np.linalg.norm(w[axes]))
    success = residual < cfg.tol_rad
    if not reason:
        if cfg.stop_rule == "fixed_steps":
            reason = "fixed_steps"
        else:
            reason = "converged" if success else "max_steps"
    elif reason == "joint_limit" and success:
        reason = "converged"
    rot_err = float(np.linalg.norm(w))
    log.debug(
        "orientation IK: %s after %d steps, residual %.3g rad, rotation error %.3g rad",
        reason,
        iterations,
        residual,
        rot_err,
    )
    return OrientationIKResult(
        q_rad=q.copy(),
        success=bool(success),
        iterations=iterations,
        residual=residual,
        reason=reason,
        rotation_error_rad=rot_err,
        error_cam_rad=w,
    )
