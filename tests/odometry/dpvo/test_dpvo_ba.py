"""DPVO's bundle adjustment against a dense Gauss-Newton step on the same problem (autograd Jacobians, 4x4 matrices)."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from byogg.geometry import se3 as G  # noqa: E402
from byogg.odometry.dpvo import lie  # noqa: E402
from byogg.odometry.dpvo.ba import bundle_adjust, normal_equations, reproject  # noqa: E402

INTR = torch.tensor([50.0, 52.0, 32.0, 24.0], dtype=torch.float64)  # 1/4 resolution of a 256x192 image
N, PER = 4, 4  # frames, patches per frame


def _hat6(xi):
    v, w = xi[:3], xi[3:]
    o = torch.zeros((), dtype=xi.dtype)
    return torch.stack([torch.stack([o, -w[2], w[1], v[0]]), torch.stack([w[2], o, -w[0], v[1]]),
                        torch.stack([-w[1], w[0], o, v[2]]), torch.stack([o, o, o, o])])


def _problem(noise_px):
    rng = np.random.default_rng(11)
    true = [np.eye(4)] + [G.se3_exp(np.r_[rng.normal(0, 0.05, 3), rng.normal(0, 0.03, 3)]) for _ in range(N - 1)]
    guess = [true[0]] + [G.se3_exp(np.r_[rng.normal(0, 0.01, 3), rng.normal(0, 0.01, 3)]) @ T for T in true[1:]]
    K = N * PER
    xy = np.c_[rng.uniform(8, 56, K), rng.uniform(6, 42, K)]
    d_true = rng.uniform(0.3, 1.0, K)
    d0 = d_true * rng.uniform(0.9, 1.1, K)
    kk = torch.tensor([k for k in range(K) for j in range(N) if j != k // PER])
    jj = torch.tensor([j for k in range(K) for j in range(N) if j != k // PER])
    ii = kk // PER
    patches = torch.zeros(K, 3, 3, 3, dtype=torch.float64)
    patches[:, 0] = torch.from_numpy(xy[:, 0])[:, None, None] + torch.tensor([-1.0, 0, 1])[None, None, :]
    patches[:, 1] = torch.from_numpy(xy[:, 1])[:, None, None] + torch.tensor([-1.0, 0, 1])[None, :, None]
    patches[:, 2] = torch.from_numpy(d_true)[:, None, None]
    Tt = torch.from_numpy(np.stack([_to7(T) for T in true]))
    intr = INTR.expand(N, 4)
    target = reproject(Tt, patches, intr, ii, jj, kk)[:, 1, 1] + torch.from_numpy(rng.normal(0, noise_px, (len(kk), 2)))
    patches[:, 2] = torch.from_numpy(d0)[:, None, None]
    weight = torch.from_numpy(rng.uniform(0.2, 1.0, (len(kk), 2)))
    poses = torch.from_numpy(np.stack([_to7(T) for T in guess]))
    return poses, patches, target, weight, ii, jj, kk


def _to7(T):
    return np.r_[T[:3, 3], G.quat_xyzw_from_matrix(T[:3, :3])]


def _dense_step(poses, patches, target, weight, ii, jj, kk, t0, lmbda=1e-4):
    """The step from one dense solve of the damped normal equations over (twists of poses t0.., all depths)."""
    M0 = lie.se3_matrix(poses)
    K = patches.shape[0]
    fx, fy, cx, cy = INTR
    cen = patches[:, :2, 1, 1]
    n_pose = (N - t0) * 6

    def proj(theta):
        Ms = [M0[i] if i < t0 else torch.linalg.matrix_exp(_hat6(theta[(i - t0) * 6:(i - t0) * 6 + 6])) @ M0[i]
              for i in range(N)]
        d = patches[:, 2, 1, 1] + theta[n_pose:]
        out = []
        for e in range(len(kk)):
            k, i, j = int(kk[e]), int(ii[e]), int(jj[e])
            X = torch.stack([(cen[k, 0] - cx) / fx, (cen[k, 1] - cy) / fy, torch.ones((), dtype=d.dtype), d[k]])
            Y = Ms[j] @ torch.linalg.inv(Ms[i]) @ X
            out.append(torch.stack([fx * Y[0] / Y[2] + cx, fy * Y[1] / Y[2] + cy]))
        return torch.stack(out).reshape(-1)

    theta0 = torch.zeros(n_pose + K, dtype=torch.float64)
    J = torch.autograd.functional.jacobian(proj, theta0)
    r = target.reshape(-1) - proj(theta0)
    w = weight.reshape(-1)
    H = J.T @ (w[:, None] * J)
    g = J.T @ (w * r)
    B, E, C = H[:n_pose, :n_pose], H[:n_pose, n_pose:], torch.diagonal(H[n_pose:, n_pose:])
    S = B - E @ torch.diag(1.0 / (C + lmbda)) @ E.T
    Hd = H.clone()
    Hd[:n_pose, :n_pose] += torch.diag(1e-4 * torch.diagonal(S) + 1.0)
    Hd[n_pose:, n_pose:] += lmbda * torch.eye(K, dtype=H.dtype)
    step = torch.linalg.solve(Hd, g)
    new_M = [M0[i] if i < t0 else torch.linalg.matrix_exp(_hat6(step[(i - t0) * 6:(i - t0) * 6 + 6])) @ M0[i]
             for i in range(N)]
    return torch.stack(new_M), patches[:, 2, 1, 1] + step[n_pose:], H


@pytest.fixture(scope="module")
def dense():
    """The noisy problem and its dense step, computed once (autograd through every edge takes seconds)."""
    problem = _problem(noise_px=0.5)
    return problem, _dense_step(*problem, t0=1)


def test_one_step_equals_the_dense_gauss_newton_step(dense):
    (poses, patches, target, weight, ii, jj, kk), (want_M, want_d, _) = dense
    poses, patches = poses.clone(), patches.clone()
    ok = bundle_adjust(poses, patches, INTR, target, weight, ii, jj, kk, 1, N, iterations=1)
    assert ok
    torch.testing.assert_close(lie.se3_matrix(poses), want_M, atol=1e-9, rtol=0)
    torch.testing.assert_close(patches[:, 2, 1, 1], want_d, atol=1e-9, rtol=0)
    assert (patches[:, 2] == patches[:, 2, 1:2, 1:2]).all()  # the whole 3x3 patch takes the new depth


def test_normal_equations_are_the_dense_hessian_blocks(dense):
    (poses, patches, target, weight, ii, jj, kk), (_, _, H) = dense
    B, E, C, _, _, _ = normal_equations(poses, patches, INTR, target, weight, ii, jj, kk, 1, N)
    n = B.shape[0]
    torch.testing.assert_close(B, H[:n, :n], atol=1e-8, rtol=1e-8)
    torch.testing.assert_close(E, H[:n, n:], atol=1e-8, rtol=1e-8)
    torch.testing.assert_close(C, torch.diagonal(H[n:, n:]), atol=1e-8, rtol=1e-8)


def test_iterations_reduce_the_weighted_error_and_the_first_pose_stays():
    poses, patches, target, weight, ii, jj, kk = _problem(noise_px=0.0)
    first = poses[0].clone()

    def err():
        return float((weight * (target - reproject(poses, patches, INTR.expand(N, 4), ii, jj, kk)[:, 1, 1]) ** 2).sum())

    e0 = err()
    assert bundle_adjust(poses, patches, INTR, target, weight, ii, jj, kk, 1, N, iterations=10)
    assert err() < 1e-3 * e0
    assert torch.equal(poses[0], first)
