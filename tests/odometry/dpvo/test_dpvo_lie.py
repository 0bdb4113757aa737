"""SE(3) in DPVO's (t, q_xyzw) layout against byogg.geometry.se3 (float64, seeded)."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from byogg.geometry import se3 as G  # noqa: E402
from byogg.odometry.dpvo import lie  # noqa: E402


@pytest.fixture
def twists():
    rng = np.random.default_rng(7)
    xi = rng.normal(size=(6, 6))
    xi[0, 3:] = 1e-10  # near-zero rotation (series branch)
    xi[1, 3:] = [0.0, 0.0, 3.1]  # near pi
    return xi


def _pose(xi):
    return lie.se3_exp(torch.from_numpy(xi))


def test_exp_and_matrix_match_geometry(twists):
    T = lie.se3_matrix(_pose(twists)).numpy()
    for k, xi in enumerate(twists):
        np.testing.assert_allclose(T[k], G.se3_exp(xi), atol=1e-12)


def test_log_inverts_exp(twists):
    np.testing.assert_allclose(lie.se3_log(_pose(twists)).numpy(), [G.se3_log(G.se3_exp(x)) for x in twists], atol=1e-9)


def test_mul_inv_act(twists):
    A, B = _pose(twists[2]), _pose(twists[3])
    MA, MB = G.se3_exp(twists[2]), G.se3_exp(twists[3])
    np.testing.assert_allclose(lie.se3_matrix(lie.se3_mul(A, B)).numpy(), MA @ MB, atol=1e-12)
    np.testing.assert_allclose(lie.se3_matrix(lie.se3_inv(A)).numpy(), G.inverse(MA), atol=1e-12)
    p = np.array([0.3, -0.2, 1.5, 0.7])  # homogeneous (X, Y, Z, W)
    np.testing.assert_allclose(lie.se3_act(A, torch.from_numpy(p)).numpy(), MA @ p, atol=1e-12)


def test_adjoint_moves_a_right_perturbation_to_the_left(twists):
    A = _pose(twists[4])
    x = torch.from_numpy(0.1 * twists[5])
    right = G.se3_exp(twists[4]) @ G.se3_exp(x.numpy())
    left = G.se3_exp((lie.se3_adjoint(A) @ x).numpy()) @ G.se3_exp(twists[4])
    np.testing.assert_allclose(left, right, atol=1e-12)
    np.testing.assert_allclose(lie.se3_matrix(lie.se3_retract(x, A)).numpy(), G.se3_exp(x.numpy()) @ G.se3_exp(twists[4]),
                               atol=1e-12)
