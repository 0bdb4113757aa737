"""Hannes wrist kinematics: frames, FK closed form, Jacobians against numerical derivatives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from byogg.errors import ShapeError
from byogg.geometry.se3 import inverse, rot_x, rot_y, rot_z, se3_log
from byogg.hand.hannes import HannesConfig, HannesKinematics, adjoint, rotation_from_intrinsic_euler_zyx_deg


@pytest.fixture
def kin() -> HannesKinematics:
    return HannesKinematics()


def _random_q(rng: np.random.Generator, kin: HannesKinematics, n: int) -> np.ndarray:
    lim = kin.q_limits_rad
    return rng.uniform(lim[:, 0], lim[:, 1], size=(n, 2))


def test_smoke_defaults(kin: HannesKinematics) -> None:
    assert kin.n_joints == 2
    np.testing.assert_allclose(np.degrees(kin.q_limits_rad), [[-90, 90], [-49, 33]])
    np.testing.assert_allclose(
        kin.fk(np.zeros(2)), [[1, 0, 0, 0], [0, 1, 0, 0.08], [0, 0, 1, 0], [0, 0, 0, 1]]
    )


def test_R_e2c_matches_reference_columns(kin: HannesKinematics) -> None:
    # the camera axes x_c, y_c, z_c in the hand frame (byogg.hand.hannes.kinematics docstring).
    R = kin.R_ee_cam
    np.testing.assert_allclose(R[:, 0], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(R[:, 1], [-0.966, -0.259, 0], atol=1e-3)
    np.testing.assert_allclose(R[:, 2], [-0.259, 0.966, 0], atol=1e-3)
    c, s = math.cos(math.radians(15)), math.sin(math.radians(15))
    np.testing.assert_allclose(R, np.array([[0, -c, -s], [0, -s, c], [-1, 0, 0]]), atol=1e-12)
    np.testing.assert_allclose(kin.T_ee_cam[:3, 3], [-0.02, 0, 0])


def test_intrinsic_euler_zyx_is_Rz_Ry_Rx() -> None:
    z, y, x = 0.3, -1.1, 2.0
    np.testing.assert_allclose(
        rotation_from_intrinsic_euler_zyx_deg(*np.degrees([z, y, x])),
        rot_z(z) @ rot_y(y) @ rot_x(x),
        atol=1e-12,
    )


def test_fk_closed_form(kin: HannesKinematics) -> None:
    rng = np.random.default_rng(0)
    for q in _random_q(rng, kin, 20):
        T = kin.fk(q)
        np.testing.assert_allclose(T[:3, :3], rot_y(q[0]) @ rot_z(-q[1]), atol=1e-12)
        # L1 = 0: both axes through the origin, hand 80 mm along the rotated forearm axis.
        np.testing.assert_allclose(T[:3, 3], T[:3, :3] @ [0, 0.08, 0], atol=1e-12)
        np.testing.assert_allclose(kin.T_base_cam(q), T @ kin.T_ee_cam, atol=1e-12)
        np.testing.assert_allclose(kin.rotation_base_cam(q), kin.T_base_cam(q)[:3, :3], atol=1e-12)


def test_fk_with_L1_offset() -> None:
    kin = HannesKinematics(HannesConfig(L1_m=0.03, L2_m=0.05))
    q = np.array([0.0, math.pi / 2])  # FE 90 deg about (0,0,-1) through (0, 0.03, 0)
    T = kin.fk(q)
    # The hand point (0, 0.08, 0) turns about -z around (0, 0.03, 0): 0.05 m arm now points along +x.
    np.testing.assert_allclose(T[:3, 3], [0.05, 0.03, 0.0], atol=1e-12)


@pytest.mark.parametrize(
    "cfg", [HannesConfig(), HannesConfig(L1_m=0.02, L2_m=0.07, t_e2c_m=(0.01, -0.03, 0.02))]
)
def test_jacobians_match_numerical_derivatives(cfg: HannesConfig) -> None:
    kin = HannesKinematics(cfg)
    rng = np.random.default_rng(1)
    h = 1e-6
    for q in _random_q(rng, kin, 10):
        Jb = np.zeros((6, 2))
        Je = np.zeros((6, 2))
        Jc = np.zeros((6, 2))
        for i in range(2):
            dq = np.zeros(2)
            dq[i] = h
            Tp, Tm = kin.fk(q + dq), kin.fk(q - dq)
            Jb[:, i] = (se3_log(Tp @ inverse(kin.fk(q))) - se3_log(Tm @ inverse(kin.fk(q)))) / (2 * h)
            Je[:, i] = (se3_log(inverse(kin.fk(q)) @ Tp) - se3_log(inverse(kin.fk(q)) @ Tm)) / (2 * h)
            Cp, Cm, C = kin.T_base_cam(q + dq), kin.T_base_cam(q - dq), kin.T_base_cam(q)
            Jc[:, i] = (se3_log(inverse(C) @ Cp) - se3_log(inverse(C) @ Cm)) / (2 * h)
        np.testing.assert_allclose(kin.jacobian_base(q), Jb, atol=1e-8)
        np.testing.assert_allclose(kin.jacobian_ee(q), Je, atol=1e-8)
        np.testing.assert_allclose(kin.jacobian_cam(q), Jc, atol=1e-8)
        np.testing.assert_allclose(kin.jacobian_cam_angular(q), kin.jacobian_cam(q)[3:], atol=1e-12)


def test_jacobian_frames_related_by_adjoint(kin: HannesKinematics) -> None:
    q = np.array([0.4, -0.3])
    np.testing.assert_allclose(adjoint(kin.fk(q)) @ kin.jacobian_ee(q), kin.jacobian_base(q), atol=1e-12)
    np.testing.assert_allclose(adjoint(kin.T_cam_ee) @ kin.jacobian_ee(q), kin.jacobian_cam(q), atol=1e-12)


def test_camera_angular_jacobian_hand_computed(kin: HannesKinematics) -> None:
    # omega_cam(PS) = (0, sin(fe - 15 deg), cos(fe - 15 deg)), omega_cam(FE) = (1, 0, 0):
    # the (x, z) block stays invertible over the whole FE range [-49, 33] deg.
    for fe_deg in (-49.0, 0.0, 15.0, 33.0):
        J = kin.jacobian_cam_angular(np.array([0.7, math.radians(fe_deg)]))
        a = math.radians(fe_deg - 15.0)
        np.testing.assert_allclose(J, [[0, 1], [math.sin(a), 0], [math.cos(a), 0]], atol=1e-12)


def test_adjoint_maps_twists() -> None:
    rng = np.random.default_rng(2)
    from byogg.geometry.se3 import se3_exp

    T = se3_exp(rng.normal(size=6))
    xi = rng.normal(size=6)
    # T exp(xi) T^-1 = exp(Ad_T xi)
    np.testing.assert_allclose(T @ se3_exp(xi) @ inverse(T), se3_exp(adjoint(T) @ xi), atol=1e-10)


def test_exception_shapes(kin: HannesKinematics) -> None:
    with pytest.raises(ShapeError, match="q_rad"):
        kin.fk(np.zeros(3))
    with pytest.raises(ShapeError, match=r"\(4, 4\)"):
        adjoint(np.eye(3))
