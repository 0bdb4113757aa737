"""SE(3) on torch tensors in DPVO's layout: ``(..., 7) = (tx, ty, tz, qx, qy, qz, qw)``.

The conventions are byogg's (:mod:`byogg.geometry.se3`): column vectors, quaternions ``xyzw``,
twists ``(v, omega)``; a pose ``T`` here maps b-coordinates to a-coordinates. DPVO stores each
frame's pose as ``T_cam_world`` (world = camera of the first frame). Points are homogeneous
``(X, Y, Z, W)``: ``T * p = (R (X, Y, Z) + t W, W)``, which moves inverse-depth points
``(x, y, 1, rho)`` without dividing by ``rho``.

Written here (about 100 lines) rather than taken from lietorch, whose operations are compiled
extensions, or pypose, a large dependency for the six operations DPVO needs; the test checks each
against :mod:`byogg.geometry.se3`.
"""

from __future__ import annotations

import torch

__all__ = [
    "quat_mul",
    "quat_rotate",
    "se3_identity",
    "se3_mul",
    "se3_inv",
    "se3_act",
    "se3_exp",
    "se3_log",
    "se3_matrix",
    "se3_adjoint",
    "se3_retract",
]

Tensor = torch.Tensor


def quat_mul(a: Tensor, b: Tensor) -> Tensor:
    """Hamilton product ``a b`` of (..., 4) ``xyzw`` quaternions."""
    ax, ay, az, aw = a.unbind(-1)
    bx, by, bz, bw = b.unbind(-1)
    return torch.stack(
        (
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ),
        dim=-1,
    )


def quat_rotate(q: Tensor, v: Tensor) -> Tensor:
    """Rotate (..., 3) vectors by unit (..., 4) ``xyzw`` quaternions: ``v + 2w (u x v) + 2 u x (u x v)``."""
    u, w = q[..., :3], q[..., 3:]
    uv = 2.0 * torch.cross(u, v, dim=-1)
    return v + w * uv + torch.cross(u, uv, dim=-1)


def se3_identity(*shape: int, device: torch.device | str | None = None, dtype: torch.dtype = torch.float32) -> Tensor:
    """Identity poses of the given batch shape, (..., 7)."""
    out = torch.zeros(*shape, 7, device=device, dtype=dtype)
    out[..., 6] = 1.0
    return out


def se3_mul(a: Tensor, b: Tensor) -> Tensor:
    """Composition ``a b`` of (..., 7) poses (apply ``b`` first)."""
    t = a[..., :3] + quat_rotate(a[..., 3:], b[..., :3])
    return torch.cat((t, quat_mul(a[..., 3:], b[..., 3:])), dim=-1)


def se3_inv(a: Tensor) -> Tensor:
    """Inverse of (..., 7) poses."""
    qi = torch.cat((-a[..., 3:6], a[..., 6:]), dim=-1)
    return torch.cat((-quat_rotate(qi, a[..., :3]), qi), dim=-1)


def se3_act(a: Tensor, p: Tensor) -> Tensor:
    """Apply (..., 7) poses to (..., 4) homogeneous points ``(X, Y, Z, W)``."""
    xyz = quat_rotate(a[..., 3:], p[..., :3]) + a[..., :3] * p[..., 3:]
    return torch.cat((xyz, p[..., 3:]), dim=-1)


def _hat(w: Tensor) -> Tensor:
    o = torch.zeros_like(w[..., 0])
    wx, wy, wz = w.unbind(-1)
    return torch.stack((o, -wz, wy, wz, o, -wx, -wy, wx, o), dim=-1).reshape(*w.shape[:-1], 3, 3)


def _so3_coeffs(theta2: Tensor) -> tuple[Tensor, Tensor]:
    """``(1 - cos t) / t^2`` and ``(t - sin t) / t^3``, with their series near 0."""
    small = theta2 < 1e-8
    t2 = torch.where(small, torch.ones_like(theta2), theta2)
    t = t2.sqrt()
    a = torch.where(small, 0.5 - theta2 / 24.0, (1.0 - torch.cos(t)) / t2)
    b = torch.where(small, 1.0 / 6.0 - theta2 / 120.0, (t - torch.sin(t)) / (t2 * t))
    return a, b


def se3_exp(xi: Tensor) -> Tensor:
    """Exponential of (..., 6) twists ``(v, omega)`` -> (..., 7) poses."""
    v, w = xi[..., :3], xi[..., 3:]
    theta2 = (w * w).sum(-1)
    small = theta2 < 1e-8
    t = torch.where(small, torch.ones_like(theta2), theta2).sqrt()
    imag = torch.where(small, 0.5 - theta2 / 48.0 + theta2 * theta2 / 3840.0, torch.sin(0.5 * t) / t)
    real = torch.where(small, 1.0 - theta2 / 8.0 + theta2 * theta2 / 384.0, torch.cos(0.5 * t))
    q = torch.cat((imag[..., None] * w, real[..., None]), dim=-1)
    a, b = _so3_coeffs(theta2)
    wv = torch.cross(w, v, dim=-1)
    trans = v + a[..., None] * wv + b[..., None] * torch.cross(w, wv, dim=-1)
    return torch.cat((trans, q), dim=-1)


def se3_log(a: Tensor) -> Tensor:
    """Logarithm of (..., 7) poses -> (..., 6) twists ``(v, omega)`` (rotation angle in [0, pi])."""
    q = a[..., 3:]
    q = torch.where(q[..., 3:] < 0, -q, q)
    n = q[..., :3].norm(dim=-1)
    angle = 2.0 * torch.atan2(n, q[..., 3])
    small = n < 1e-8
    scale = torch.where(small, 2.0 / q[..., 3].clamp(min=1e-12), angle / torch.where(small, torch.ones_like(n), n))
    w = scale[..., None] * q[..., :3]
    theta2 = (w * w).sum(-1)
    a_, b_ = _so3_coeffs(theta2)
    W = _hat(w)
    eye = torch.eye(3, dtype=a.dtype, device=a.device).expand(W.shape)
    V = eye + a_[..., None, None] * W + b_[..., None, None] * (W @ W)
    v = torch.linalg.solve(V, a[..., :3, None])[..., 0]
    return torch.cat((v, w), dim=-1)


def se3_matrix(a: Tensor) -> Tensor:
    """(..., 7) poses -> (..., 4, 4) homogeneous matrices."""
    eye = torch.eye(3, dtype=a.dtype, device=a.device).expand(*a.shape[:-1], 3, 3)
    R = quat_rotate(a[..., None, 3:], eye.transpose(-1, -2)).transpose(-1, -2)
    top = torch.cat((R, a[..., :3, None]), dim=-1)
    bottom = torch.zeros(*a.shape[:-1], 1, 4, dtype=a.dtype, device=a.device)
    bottom[..., 0, 3] = 1.0
    return torch.cat((top, bottom), dim=-2)


def se3_adjoint(a: Tensor) -> Tensor:
    """(..., 6, 6) adjoint ``[[R, [t]x R], [0, R]]`` for twists ``(v, omega)``: ``a exp(x) = exp(Ad x) a``."""
    M = se3_matrix(a)
    R, t = M[..., :3, :3], M[..., :3, 3]
    top = torch.cat((R, _hat(t) @ R), dim=-1)
    bottom = torch.cat((torch.zeros_like(R), R), dim=-1)
    return torch.cat((top, bottom), dim=-2)


def se3_retract(xi: Tensor, a: Tensor) -> Tensor:
    """Left retraction ``exp(xi) a`` (DPVO's pose update)."""
    return se3_mul(se3_exp(xi), a)
