"""Candidate sampling: seeds on the objects and the gripper orientations tried at each seed.

A frame is an approach ``a`` (gripper base -> object) and a baseline ``b`` (closing direction,
``a . b = 0``), with ``y = a x b``; camera frame, unit vectors.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from byogg.grasp.antipodal.config import AntipodalConfig
from byogg.grasp.surface import SupportPlane, farthest_point_indices

__all__ = ["Frames", "candidate_frames", "major_axes", "perp_basis", "seed_indices", "unit"]

# (A, B, Y, ok): (S, O, 3) approaches, baselines and a x b per seed and orientation, (S, O) usable
Frames = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]


def unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rows of ``v`` scaled to unit length (zero rows stay zero)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def perp_basis(a: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Two unit vectors orthogonal to each (unit) row of ``a`` and to each other."""
    ref = np.where(np.abs(a[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    u = unit(np.cross(a, ref))
    v = np.cross(a, u)
    return u, v


def major_axes(
    pts: NDArray[np.float64], labels: NDArray[np.int64], plane: SupportPlane
) -> NDArray[np.float64]:
    """(N, 3) unit horizontal major axis (in the support plane) of the cluster of each point (x if unlabelled)."""
    n = plane.normal
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    out = np.tile(u, (pts.shape[0], 1))
    ok = labels >= 0
    if not ok.any():
        return out
    lab = labels[ok]
    q = np.stack([pts[ok] @ u, pts[ok] @ v], axis=1)
    k = int(lab.max()) + 1
    c = np.maximum(np.bincount(lab, minlength=k), 1)
    mu = np.stack([np.bincount(lab, weights=q[:, i], minlength=k) for i in range(2)], axis=1) / c[:, None]
    d = q - mu[lab]
    sxx = np.bincount(lab, weights=d[:, 0] ** 2, minlength=k)
    syy = np.bincount(lab, weights=d[:, 1] ** 2, minlength=k)
    sxy = np.bincount(lab, weights=d[:, 0] * d[:, 1], minlength=k)
    theta = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # principal direction of the 2x2 covariance
    axis = np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * v
    out[ok] = axis[lab]
    return out


def seed_indices(
    pts: NDArray[np.float64], labels: NDArray[np.int64], cfg: AntipodalConfig, rng: np.random.Generator
) -> NDArray[np.int64]:
    """Seed indices: farthest-point samples of each cluster, ~ sqrt(cluster size) of ``n_seeds`` each.

    Each cluster (label >= 0) gets at least ``min_seeds_per_object``; the farthest-point sampling
    starts at a random point of the cluster. Returns sorted indices into ``pts``.
    """
    ids = np.unique(labels[labels >= 0])
    if ids.size == 0:
        return np.zeros(0, dtype=np.int64)
    members = [np.flatnonzero(labels == i) for i in ids]
    w = np.sqrt([m.size for m in members])
    quota = np.maximum(np.round(cfg.n_seeds * w / w.sum()).astype(np.int64), cfg.min_seeds_per_object)
    out = []
    for m, k in zip(members, quota, strict=True):
        pick = farthest_point_indices(pts[m], int(k), start=int(rng.integers(m.size)))
        out.append(m[pick])
    return np.sort(np.concatenate(out))


def _approach_directions(
    sp: NDArray[np.float64],
    ns: NDArray[np.float64],
    top: NDArray[np.float64] | None,
    major: NDArray[np.float64] | None,
    cfg: AntipodalConfig,
) -> tuple[list[NDArray[np.float64]], list[int]]:
    """The approaches of ``cfg.approaches`` that apply, each (S, 3); and which of them are side approaches."""
    ray = unit(sp)
    appr, fan = [], []  # approaches; whether their baselines fan out around the minor axis
    for kind in cfg.approaches:
        if kind == "ray":
            appr.append(ray)
        elif kind == "normal":
            appr.append(-ns)
        elif kind == "top" and top is not None:
            appr.append(top)
        elif kind == "between":
            appr.append(unit(ray + top) if top is not None else unit(ray - ns))
        elif kind in ("side", "side_tilted") and top is not None and major is not None:
            e1 = major * np.where(np.einsum("si,si->s", major, ray) < 0, -1.0, 1.0)[:, None]
            t = 0.0 if kind == "side" else cfg.side_tilt_rad
            appr.append(unit(math.cos(t) * e1 + math.sin(t) * top))
            fan.append(len(appr) - 1)
    return appr, fan


def candidate_frames(
    sp: NDArray[np.float64],
    ns: NDArray[np.float64],
    plane: SupportPlane | None,
    cfg: AntipodalConfig,
    rng: np.random.Generator,
    major: NDArray[np.float64] | None = None,
) -> Frames | None:
    """The orientations tried at each seed (None: no approach applies, e.g. only ``"top"`` without a plane).

    Per approach, ``n_baseline_angles`` baselines evenly spaced over 180 deg with a random phase
    per seed (around the object's minor axis in steps of ``side_fan_step_rad`` for the side
    approaches), plus one along the seed's normal projected orthogonal to ``a`` (usable where
    that projection is long enough). Orientations come in blocks of ``n_baseline_angles + 1``
    sharing one approach; an approach is usable within ``max_approach_angle_rad`` of the ray.

    Args:
        sp: (S, 3) seed points.
        ns: (S, 3) their normals.
        plane: the support plane (top-down and side approaches), or None.
        cfg: the configuration.
        rng: random generator (the baseline phases).
        major: (S, 3) horizontal major axis of each seed's object (the side approaches).

    Returns:
        ``(A, B, Y, ok)``: (S, O, 3) x3 and (S, O), ``Y = A x B``.
    """
    n_seeds = sp.shape[0]
    ray = unit(sp)
    top = None if plane is None else np.broadcast_to(-plane.normal, sp.shape)
    nb = cfg.n_baseline_angles
    appr, fan = _approach_directions(sp, ns, top, major, cfg)
    if not appr:
        return None
    A = np.stack(appr, axis=1)  # (S, nA, 3)
    a_ok = np.einsum("sai,si->sa", A, ray) >= math.cos(cfg.max_approach_angle_rad)
    n_a = A.shape[1]
    u, v = perp_basis(A)
    phase = rng.uniform(0.0, math.pi / nb, size=(n_seeds, 1, 1))
    ang = np.broadcast_to(phase + np.arange(nb)[None, None, :] * (math.pi / nb), (n_seeds, n_a, nb)).copy()
    if fan:
        # "side" approaches: baselines around the object's minor axis (the one closed across),
        # at 0, +-s, +-2s, ... with s = side_fan_step_rad; u = the minor axis itself
        e2 = unit(np.cross(A[:, fan, :], top[:, None, :] if top is not None else A[:, fan, :]))
        u[:, fan, :] = e2
        v[:, fan, :] = np.cross(A[:, fan, :], e2)
        k = np.arange(nb)
        steps = np.where(k % 2 == 1, (k + 1) // 2, -(k // 2)) * cfg.side_fan_step_rad
        ang[:, fan, :] = steps[None, None, :]
    B = np.cos(ang)[..., None] * u[:, :, None, :] + np.sin(ang)[..., None] * v[:, :, None, :]  # (S, nA, nb, 3)
    bn = ns[:, None, :] - np.einsum("si,sai->sa", ns, A)[..., None] * A  # normal projected orthogonal to a
    bn_norm = np.linalg.norm(bn, axis=-1)
    B = np.concatenate([B, unit(bn)[:, :, None, :]], axis=2)  # (S, nA, nb + 1, 3)
    b_ok = np.concatenate([np.ones((n_seeds, n_a, nb), bool), (bn_norm > 0.3)[:, :, None]], axis=2)
    A_full = np.broadcast_to(A[:, :, None, :], B.shape)
    Y = np.cross(A_full, B)
    n_o = n_a * (nb + 1)
    ok = (a_ok[:, :, None] & b_ok).reshape(n_seeds, n_o)
    return (
        np.ascontiguousarray(A_full.reshape(n_seeds, n_o, 3)),
        B.reshape(n_seeds, n_o, 3),
        Y.reshape(n_seeds, n_o, 3),
        ok,
    )
