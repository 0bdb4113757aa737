"""DPVO's projective operations and its bundle adjustment (the reference's ``cuda_ba.forward``), in torch.

Unknowns: the poses ``T_i`` (``T_cam_world``, :mod:`~byogg.odometry.dpvo.lie` layout) of frames
``t0 <= i < t1`` (earlier ones are fixed) and the inverse depth ``d_k`` of every patch on an edge.
Edge ``e`` = patch ``k`` of frame ``i`` seen in frame ``j``: its centre ``(x, y)`` back-projects to
``X_i = ((x - cx) / fx, (y - cy) / fy, 1, d_k)``, moves by ``T_ij = T_j T_i^-1`` to
``(X, Y, Z, W)`` and projects to ``(fx X / Z + cx, fy Y / Z + cy)``. The residual against the
network's target ``t_e`` is ``r = t_e - pi(...)``, weighted by its confidence ``w_e`` (per axis);
an edge counts only with ``|r| < 128``, ``Z > 0.2`` and the projection inside the image grown by
64 px.

One Gauss-Newton step, with the Jacobians of a left perturbation ``T <- exp(xi) T``:
``J_j = d pi / d xi_j``, ``J_i = -J_j Ad(T_ij)``, ``J_z = d pi / d d_k``. Normal equations
``B`` (6N x 6N, poses), ``E`` (6N x K), ``C`` (K, diagonal), ``v``, ``u``; Schur complement
``S = B - E Q E^T``, ``y = v - E Q u`` with ``Q = 1 / (C + lambda)``, ``lambda = 1e-4``;
Levenberg damping ``S_ii += 1e-4 S_ii + 1``; ``dX = S^-1 y`` (Cholesky), ``dZ = Q (u - E^T dX)``;
``T <- exp(dX) T``, ``d <- d + dZ`` (reset to 1 above 20, floored at 1e-4).

The reference accumulates in float32 on the GPU; here the normal equations are float64 (small:
N <= window, K ~ 1k). Where the Cholesky factorisation fails the step is not applied and the call
reports it (the reference's unchecked factorisation would write NaN).
"""

from __future__ import annotations

import torch

from byogg.odometry.dpvo.lie import se3_act, se3_adjoint, se3_inv, se3_mul, se3_retract

__all__ = ["MIN_DEPTH", "backproject", "reproject", "flow_magnitude", "bundle_adjust", "normal_equations"]

MIN_DEPTH = 0.2


def backproject(patches: torch.Tensor, intr: torch.Tensor) -> torch.Tensor:
    """(E, 3, P, P) patches ``(x, y, d)`` with (E, 4) intrinsics ``(fx, fy, cx, cy)`` -> (E, P, P, 4) points."""
    fx, fy, cx, cy = (intr[:, i, None, None] for i in range(4))
    x, y, d = patches[:, 0], patches[:, 1], patches[:, 2]
    return torch.stack(((x - cx) / fx, (y - cy) / fy, torch.ones_like(d), d), dim=-1)


def reproject(poses: torch.Tensor, patches: torch.Tensor, intrinsics: torch.Tensor, ii: torch.Tensor,
              jj: torch.Tensor, kk: torch.Tensor, *, translation_only: bool = False,
              with_valid: bool = False) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
    """Patch ``kk`` of frame ``ii`` projected into frame ``jj`` (the reference's ``transform``).

    Args:
        poses: (N, 7) ``T_cam_world``; patches: (K, 3, P, P); intrinsics: (N, 4) at 1/4 resolution.
        translation_only: drop the relative rotation (the keyframe test's second flow).
        with_valid: also return (E, P, P) ``Z > 0.2``.

    Returns:
        (E, P, P, 2) pixel coordinates (depth clamped at 0.1 before dividing, as the reference).
    """
    X0 = backproject(patches[kk], intrinsics[ii])
    Gij = se3_mul(poses[jj], se3_inv(poses[ii]))
    if translation_only:
        Gij = torch.cat((Gij[:, :3], torch.zeros_like(Gij[:, 3:6]), torch.ones_like(Gij[:, 6:])), dim=1)
    X1 = se3_act(Gij[:, None, None, :].expand(*X0.shape[:-1], 7), X0)
    fx, fy, cx, cy = (intrinsics[jj][:, i, None, None] for i in range(4))
    inv_z = 1.0 / X1[..., 2].clamp(min=0.1)
    xy = torch.stack((fx * inv_z * X1[..., 0] + cx, fy * inv_z * X1[..., 1] + cy), dim=-1)
    if with_valid:
        return xy, X1[..., 2] > MIN_DEPTH
    return xy


def flow_magnitude(poses: torch.Tensor, patches: torch.Tensor, intrinsics: torch.Tensor, ii: torch.Tensor,
                   jj: torch.Tensor, kk: torch.Tensor, beta: float = 0.5) -> torch.Tensor:
    """(E, P, P) ``beta |flow| + (1 - beta) |translation-only flow|`` of the edges (the reference's ``flow_mag``)."""
    c0 = reproject(poses, patches, intrinsics, ii, ii, kk)
    c1 = reproject(poses, patches, intrinsics, ii, jj, kk)
    c2 = reproject(poses, patches, intrinsics, ii, jj, kk, translation_only=True)
    return beta * (c1 - c0).norm(dim=-1) + (1 - beta) * (c2 - c0).norm(dim=-1)


def _edge_jacobians(poses, patches, intr, target, weight, ii, jj, kk):
    """Residuals (E, 2), masked weights (E, 2), J_i, J_j (E, 2, 6) and J_z (E, 2) at the patch centres."""
    fx, fy, cx, cy = intr.unbind(-1)
    c = patches.shape[-1] // 2
    cen = patches[kk][:, :, c, c]
    Xi = torch.stack(((cen[:, 0] - cx) / fx, (cen[:, 1] - cy) / fy, torch.ones_like(cen[:, 0]), cen[:, 2]), dim=-1)
    Tij = se3_mul(poses[jj], se3_inv(poses[ii]))
    Xj = se3_act(Tij, Xi)
    X, Y, Z, W = Xj.unbind(-1)
    front = Z >= MIN_DEPTH
    d = torch.where(front, 1.0 / torch.where(front, Z, torch.ones_like(Z)), torch.zeros_like(Z))
    d2 = d * d
    x1 = fx * X * d + cx
    y1 = fy * Y * d + cy
    r = target - torch.stack((x1, y1), dim=-1)
    ok = (r.norm(dim=-1) < 128) & (Z > MIN_DEPTH) & (x1 > -64) & (y1 > -64) & (x1 < 2 * cx + 64) & (y1 < 2 * cy + 64)
    w = torch.where(ok[:, None], weight, torch.zeros_like(weight))
    r = torch.where(ok[:, None], r, torch.zeros_like(r))
    o = torch.zeros_like(X)
    Jx = torch.stack((fx * W * d, o, -fx * X * W * d2, -fx * X * Y * d2, fx * (1 + X * X * d2), -fx * Y * d), dim=-1)
    Jy = torch.stack((o, fy * W * d, -fy * Y * W * d2, fy * (-1 - Y * Y * d2), fy * X * Y * d2, fy * X * d), dim=-1)
    Jj = torch.stack((Jx, Jy), dim=1)
    Ji = -Jj @ se3_adjoint(Tij)
    t = Tij[:, :3]
    Jz = torch.stack((fx * (t[:, 0] * d - t[:, 2] * X * d2), fy * (t[:, 1] * d - t[:, 2] * Y * d2)), dim=-1)
    return r, w, Ji, Jj, Jz


def normal_equations(poses, patches, intr, target, weight, ii, jj, kk, t0, t1):
    """The Gauss-Newton blocks ``B (6N, 6N), E (6N, K), C (K,), v (6N,), u (K,)`` and the patch list (K,).

    Computed in float64; poses below ``t0`` are fixed (no rows). ``K`` = the distinct ``kk``.
    """
    f64 = torch.float64
    r, w, Ji, Jj, Jz = (x.to(f64) for x in _edge_jacobians(poses, patches, intr, target, weight, ii, jj, kk))
    kx, ku = torch.unique(kk, return_inverse=True)
    N, K = t1 - t0, kx.numel()
    pi, pj = ii - t0, jj - t0
    B = torch.zeros(N * N, 6, 6, dtype=f64, device=r.device)
    E = torch.zeros(N * K, 6, dtype=f64, device=r.device)
    v = torch.zeros(N, 6, dtype=f64, device=r.device)
    wJi, wJj = w[..., None] * Ji, w[..., None] * Jj
    for a, wJa in ((pi, wJi), (pj, wJj)):
        va = a >= 0
        for b, Jb in ((pi, Ji), (pj, Jj)):
            m = va & (b >= 0)
            B.index_add_(0, (a * N + b)[m], (wJa.transpose(1, 2) @ Jb)[m])
        E.index_add_(0, (a * K + ku)[va], (wJa * Jz[..., None]).sum(1)[va])
        v.index_add_(0, a[va], (wJa * r[..., None]).sum(1)[va])
    C = torch.zeros(K, dtype=f64, device=r.device).index_add_(0, ku, (w * Jz * Jz).sum(1))
    u = torch.zeros(K, dtype=f64, device=r.device).index_add_(0, ku, (w * Jz * r).sum(1))
    B = B.view(N, N, 6, 6).permute(0, 2, 1, 3).reshape(6 * N, 6 * N)
    E = E.view(N, K, 6).permute(0, 2, 1).reshape(6 * N, K)
    return B, E, C, v.reshape(-1), u, kx


def _set_depth(patches: torch.Tensor, kx: torch.Tensor, dZ: torch.Tensor) -> None:
    c = patches.shape[-1] // 2
    d = patches[kx, 2, c, c].to(dZ.dtype) + dZ
    d = torch.where(d > 20, torch.ones_like(d), d).clamp(min=1e-4)
    patches[kx, 2] = d.to(patches.dtype)[:, None, None]


def bundle_adjust(poses: torch.Tensor, patches: torch.Tensor, intrinsics: torch.Tensor, target: torch.Tensor,
                  weight: torch.Tensor, ii: torch.Tensor, jj: torch.Tensor, kk: torch.Tensor, t0: int, t1: int,
                  *, lmbda: float = 1e-4, iterations: int = 2) -> bool:
    """Gauss-Newton steps of DPVO's bundle adjustment, updating ``poses[t0:t1]`` and the patches' depths in place.

    Args:
        poses: (N, 7) ``T_cam_world``; patches: (K, 3, P, P) (their depth channel is changed);
        intrinsics: (4,) ``(fx, fy, cx, cy)`` at 1/4 resolution (one camera, as the reference).
        target: (E, 2) target pixels; weight: (E, 2) confidences; ii, jj, kk: (E,) edges.
        t0, t1: the poses ``t0 <= i < t1`` are optimised.

    Returns:
        False when a factorisation failed (that step and the later ones are not applied).
    """
    for _ in range(iterations):
        B, E, C, v, u, kx = normal_equations(poses, patches, intrinsics, target, weight, ii, jj, kk, t0, t1)
        Q = 1.0 / (C + lmbda)
        if t1 - t0 <= 0:
            _set_depth(patches, kx, Q * u)
            continue
        EQ = E * Q[None, :]
        S = B - EQ @ E.T
        y = v - EQ @ u
        S = S + torch.diag(1e-4 * torch.diagonal(S) + 1.0)
        L, info = torch.linalg.cholesky_ex(S)
        if int(info) != 0:
            return False
        dX = torch.cholesky_solve(y[:, None], L)[:, 0]
        dZ = Q * (u - E.T @ dX)
        if not (torch.isfinite(dX).all() and torch.isfinite(dZ).all()):
            return False
        poses[t0:t1] = se3_retract(dX.view(-1, 6).to(poses.dtype), poses[t0:t1])
        _set_depth(patches, kx, dZ)
    return True
