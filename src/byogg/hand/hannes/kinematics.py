"""Kinematics of the Hannes 2R wrist with the palm camera (product of exponentials).

Conventions (:mod:`byogg.geometry.se3`): column vectors, ``T_a_b`` maps b-coordinates to a-coordinates,
twists ordered ``(v, omega)``, radians and metres inside. Joint vector ``q_rad = (q_ps, q_fe)``:

* base frame: y along the forearm; PS turns about base ``(0, 1, 0)`` through the origin;
* FE turns about ``(0, 0, -1)`` through ``(0, L1, 0)``;
* end effector (hand) at home: pure translation ``(0, L1 + L2, 0)``;
* so ``R_base_ee(q) = Ry(q_ps) Rz(-q_fe)``;
* camera on the hand: ``T_ee_cam`` = rotation ``Rz(90) Ry(90) Rx(-15)`` deg (intrinsic z-y-x Euler,
  the authors' ``active_matrix_from_intrinsic_euler_zyx``), offset ``(-0.02, 0, 0)`` m; its columns
  are the camera axes in the hand frame: x_c = (0, 0, -1), y_c = (-0.966, -0.259, 0),
  z_c (optical axis) = (-0.259, 0.966, 0).

Jacobians (6, 2), twist order ``(v, omega)``, named by the frame they are expressed in:
``jacobian_base`` (space Jacobian: ``[T_dot T^-1]`` in base coordinates, i.e. v is the velocity
of the body-fixed point at the base origin, not of the hand origin), ``jacobian_ee`` (body
Jacobian, hand frame, ``T^-1 T_dot``) and ``jacobian_cam`` (body twist of the camera frame,
``Ad(T_cam_ee) @ J_ee``).
"""

from __future__ import annotations

import logging
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from byogg.errors import ShapeError
from byogg.geometry.se3 import hat, rot_x, rot_y, rot_z
from byogg.hand.hannes.config import HannesConfig

__all__ = ["HannesKinematics", "adjoint", "rotation_from_intrinsic_euler_zyx_deg"]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]
_I3 = np.eye(3)
_I3.flags.writeable = False


def rotation_from_intrinsic_euler_zyx_deg(z_deg: float, y_deg: float, x_deg: float) -> F64:
    """Active rotation (3, 3) of intrinsic z-y-x Euler angles: ``Rz(z) @ Ry(y) @ Rx(x)``.

    Example:
        >>> np.round(rotation_from_intrinsic_euler_zyx_deg(90, 90, -15)[:, 2], 3)  # optical axis
        array([-0.259,  0.966,  0.   ])
    """
    return rot_z(math.radians(z_deg)) @ rot_y(math.radians(y_deg)) @ rot_x(math.radians(x_deg))


def adjoint(T: ArrayLike) -> F64:
    """Adjoint (6, 6) of a rigid transform for twists ordered ``(v, omega)``.

    ``xi_a = adjoint(T_a_b) @ xi_b`` re-expresses a twist given in frame b in frame a:
    ``[[R, hat(p) R], [0, R]]``.
    """
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise ShapeError(f"T: expected shape (4, 4), got {T.shape}", expected=(4, 4), actual=T.shape)
    R, p = T[:3, :3], T[:3, 3]
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = R
    Ad[:3, 3:] = hat(p) @ R
    Ad[3:, 3:] = R
    return Ad


class HannesKinematics:
    """Product-of-exponentials model of the Hannes 2R wrist with the palm camera.

    Joint vector ``q_rad = (q_ps, q_fe)`` (2,), radians. See the module docstring for axes,
    frames and Jacobian conventions.

    Attributes:
        q_limits_rad: (2, 2) read-only joint limits, radians: rows (PS, FE), columns (low, high).
        q_home_rad: (2,) read-only home configuration (``home_wps_deg``, ``home_wfe_deg``), radians.
        T_ee_cam, T_cam_ee: (4, 4) the camera on the hand and its inverse.
        R_ee_cam: (3, 3) rotation of ``T_ee_cam``.

    Example:
        >>> kin = HannesKinematics()
        >>> np.round(kin.fk(np.zeros(2))[:3, 3], 3)  # hand 80 mm along the forearm
        array([0.  , 0.08, 0.  ])
    """

    n_joints = 2

    def __init__(self, config: HannesConfig | None = None) -> None:
        cfg = config or HannesConfig()
        self.config = cfg
        self._omega = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])  # unit joint axes, base frame, home
        self._point = np.array([[0.0, 0.0, 0.0], [0.0, cfg.L1_m, 0.0]])  # a point on each axis
        self._W = [hat(w) for w in self._omega]
        self._WW = [W @ W for W in self._W]
        self.screws_base = np.array(
            [np.concatenate([-np.cross(w, p), w]) for w, p in zip(self._omega, self._point, strict=True)]
        )  # (2, 6) space screw axes (v, omega)
        self.M0_base_ee = np.eye(4)
        self.M0_base_ee[1, 3] = cfg.L1_m + cfg.L2_m
        self.T_ee_cam = np.eye(4)
        self.T_ee_cam[:3, :3] = rotation_from_intrinsic_euler_zyx_deg(*cfg.eul_e2c_deg)
        self.T_ee_cam[:3, 3] = cfg.t_e2c_m
        self.R_ee_cam = self.T_ee_cam[:3, :3].copy()
        self._R_M0_cam = self.M0_base_ee[:3, :3] @ self.R_ee_cam
        self.T_cam_ee = np.eye(4)
        self.T_cam_ee[:3, :3] = self.R_ee_cam.T
        self.T_cam_ee[:3, 3] = -self.R_ee_cam.T @ self.T_ee_cam[:3, 3]
        self.Ad_cam_ee = adjoint(self.T_cam_ee)
        self.q_limits_rad = np.radians(np.array([cfg.wps_limits_deg, cfg.wfe_limits_deg], dtype=np.float64))
        self.q_limits_rad.flags.writeable = False
        self.q_home_rad = np.radians(np.array([cfg.home_wps_deg, cfg.home_wfe_deg]))
        self.q_home_rad.flags.writeable = False

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _q(q_rad: ArrayLike) -> F64:
        q = np.asarray(q_rad, dtype=np.float64)
        if q.shape != (2,):
            raise ShapeError(f"q_rad: expected shape (2,), got {q.shape}", expected=(2,), actual=q.shape)
        return q

    def _rot(self, i: int, angle_rad: float) -> F64:
        return _I3 + math.sin(angle_rad) * self._W[i] + (1.0 - math.cos(angle_rad)) * self._WW[i]

    def _exp(self, i: int, angle_rad: float) -> F64:
        """exp([S_i] theta) of revolute joint i: rotation about the axis through ``_point[i]``."""
        T = np.eye(4)
        R = self._rot(i, angle_rad)
        T[:3, :3] = R
        T[:3, 3] = (np.eye(3) - R) @ self._point[i]
        return T

    def start_configuration(self, q_current_rad: ArrayLike | None) -> F64:
        """(2,) where a wrist plan starts: ``q_current_rad`` clipped into the limits, or home.

        Home when ``q_current_rad`` is None or not finite (the latter logged).

        Raises:
            ShapeError: ``q_current_rad`` is not (2,).
        """
        if q_current_rad is None:
            return np.array(self.q_home_rad)
        q = np.asarray(q_current_rad, dtype=np.float64)
        if q.shape != (2,):
            raise ShapeError(
                f"q_current_rad: expected shape (2,), got {q.shape}", expected=(2,), actual=q.shape
            )
        if not np.all(np.isfinite(q)):
            log.warning("hannes: non-finite q_current_rad %s; starting the IK from home", q)
            return np.array(self.q_home_rad)
        lim = self.q_limits_rad
        return np.clip(q, lim[:, 0], lim[:, 1])

    # --------------------------------------------------------------- kinematics
    def fk(self, q_rad: ArrayLike) -> F64:
        """Hand pose ``T_base_ee`` (4, 4) at ``q_rad`` (2,) = (q_ps, q_fe), radians."""
        q = self._q(q_rad)
        return self._exp(0, q[0]) @ self._exp(1, q[1]) @ self.M0_base_ee

    def T_base_cam(self, q_rad: ArrayLike) -> F64:
        """Camera pose ``T_base_cam = T_base_ee @ T_ee_cam`` (4, 4) at ``q_rad`` (2,)."""
        return self.fk(q_rad) @ self.T_ee_cam

    def rotation_base_cam(self, q_rad: F64) -> F64:
        """Camera rotation ``R_base_cam`` (3, 3) at ``q_rad`` (2,) (fast path of :meth:`T_base_cam`)."""
        return self._rot(0, q_rad[0]) @ self._rot(1, q_rad[1]) @ self._R_M0_cam

    def jacobian_base(self, q_rad: ArrayLike) -> F64:
        """Space Jacobian ``J_base`` (6, 2): twist ``(v, omega)`` of ``T_dot T^-1`` in base coordinates."""
        q = self._q(q_rad)
        J = np.empty((6, 2))
        J[:, 0] = self.screws_base[0]
        J[:, 1] = adjoint(self._exp(0, q[0])) @ self.screws_base[1]
        return J

    def jacobian_ee(self, q_rad: ArrayLike) -> F64:
        """Body Jacobian ``J_ee`` (6, 2): twist ``(v, omega)`` of ``T^-1 T_dot`` in the hand frame."""
        q = self._q(q_rad)
        T = self.fk(q)
        T_inv = np.eye(4)
        T_inv[:3, :3] = T[:3, :3].T
        T_inv[:3, 3] = -T[:3, :3].T @ T[:3, 3]
        return adjoint(T_inv) @ self.jacobian_base(q)

    def jacobian_cam(self, q_rad: ArrayLike) -> F64:
        """Camera-frame Jacobian ``J_cam = Ad(T_cam_ee) @ J_ee`` (6, 2): body twist of the camera frame."""
        return self.Ad_cam_ee @ self.jacobian_ee(q_rad)

    def jacobian_cam_angular(self, q_rad: F64) -> F64:
        """Angular rows (3, 2) of :meth:`jacobian_cam` (fast path): ``omega_cam = J @ qdot``."""
        # R_base_cam^T [w1, R1(q1) w2] = R_M0cam^T [R2(q2)^T w1, w2]: R1 fixes w1, and R2 fixes w2.
        J = np.empty((3, 2))
        J[:, 0] = self._rot(1, q_rad[1]).T @ self._omega[0]
        J[:, 1] = self._omega[1]
        return self._R_M0_cam.T @ J
