"""The analytic RGB-D renderer: one ray per pixel, nearest hit, Lambertian shading.

Pure numpy, no shadows, a fixed directional light: the appearance of a surface point does not
depend on the viewpoint (brightness constancy holds, up to texture filtering), so KLT-style
trackers see the scene as a real rigid scene.

Conventions: camera frame OpenCV (x right, y down, z forward), pixel ``(u, v) = (column, row)``
with the centre of the top-left pixel at ``(0, 0)``; ``T_world_cam`` maps camera points to the
world; depth is z-depth (along the optical axis) in metres, ``0`` where no surface was hit;
``seg`` holds the index of the primitive in ``scene.primitives``, ``-1`` for no hit.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from byogg.errors import ConfigError
from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import inverse
from byogg.sim.analytic.primitives import Box, Cylinder, Plane, Primitive, Scene, Sphere, check_T

__all__ = ["render", "render_sequence", "cast_ray", "surface_at"]

F64 = NDArray[np.float64]
_EPS_T = 1e-6  # smallest accepted ray parameter (metres of z-depth)
Rect = tuple[int, int, int, int]


@functools.lru_cache(maxsize=8)
def _pixel_rays(intrinsics: Intrinsics) -> NDArray[np.float64]:
    """(3, H, W) camera-frame ray directions with z = 1 (so the ray parameter is the z-depth)."""
    h, w = intrinsics.height_px, intrinsics.width_px
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    rays = np.stack(
        [(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, np.ones_like(u)]
    )
    rays.flags.writeable = False
    return rays


def _local_rays(T_world_obj: F64, R_wc: F64, C: F64, rx: F64, ry: F64) -> tuple[F64, tuple[F64, F64, F64]]:
    """Origin (3,) and directions (3 arrays) in the object frame of camera rays ``(rx, ry, 1)``."""
    R_wo = T_world_obj[:3, :3]
    o = R_wo.T @ (C - T_world_obj[:3, 3])
    M = R_wo.T @ R_wc
    dl = tuple(M[i, 0] * rx + M[i, 1] * ry + M[i, 2] for i in range(3))
    return o, dl  # type: ignore[return-value]


def _intersect(prim: Primitive, o: F64, d: tuple[F64, F64, F64]) -> F64:
    """Ray parameter of the first hit (inf where none) for rays ``o + t d`` in local coordinates."""
    dx, dy, dz = d
    inf = np.inf
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if isinstance(prim, Plane):
            t = -o[2] / dz
            ok = t > _EPS_T
            if prim.half_size_m is not None:
                x = o[0] + t * dx
                y = o[1] + t * dy
                ok &= (np.abs(x) <= prim.half_size_m[0]) & (np.abs(y) <= prim.half_size_m[1])
            return np.where(ok, t, inf)
        if isinstance(prim, Sphere):
            a = dx * dx + dy * dy + dz * dz
            b = o[0] * dx + o[1] * dy + o[2] * dz
            c = float(o @ o) - prim.radius_m**2
            disc = b * b - a * c
            sq = np.sqrt(np.maximum(disc, 0.0))
            t = (-b - sq) / a
            return np.where((disc >= 0) & (t > _EPS_T), t, inf)
        if isinstance(prim, Box):
            tmin = np.full(dx.shape, -inf)
            tmax = np.full(dx.shape, inf)
            for i, di in enumerate((dx, dy, dz)):
                h = prim.half_size_m[i]
                di_safe = np.where(di == 0.0, 1e-300, di)
                t1 = (-h - o[i]) / di_safe
                t2 = (h - o[i]) / di_safe
                tmin = np.maximum(tmin, np.minimum(t1, t2))
                tmax = np.minimum(tmax, np.maximum(t1, t2))
            return np.where((tmax >= tmin) & (tmin > _EPS_T), tmin, inf)
        if isinstance(prim, Cylinder):
            r, hh = prim.radius_m, prim.half_height_m
            a = dx * dx + dy * dy
            b = o[0] * dx + o[1] * dy
            c = o[0] ** 2 + o[1] ** 2 - r * r
            disc = b * b - a * c
            ts = (-b - np.sqrt(np.maximum(disc, 0.0))) / a
            zs = o[2] + ts * dz
            t_side = np.where((disc >= 0) & (ts > _EPS_T) & (np.abs(zs) <= hh), ts, inf)
            cap_z = -hh if o[2] < -hh else hh  # the cap facing the ray origin
            if abs(o[2]) <= hh:
                return t_side  # origin between the cap planes: caps are seen from inside only
            tc = (cap_z - o[2]) / dz
            xc = o[0] + tc * dx
            yc = o[1] + tc * dy
            t_cap = np.where((tc > _EPS_T) & (xc * xc + yc * yc <= r * r), tc, inf)
            return np.minimum(t_side, t_cap)
    raise TypeError(f"unknown primitive {type(prim).__name__}")


def surface_at(prim: Primitive, x: F64, y: F64, z: F64) -> tuple[F64, F64, F64, F64, F64]:
    """Outward local normal ``(nx, ny, nz)`` and texture coordinates ``(u_m, v_m)`` of local surface points."""
    if isinstance(prim, Plane):
        zero = np.zeros_like(x)
        return zero, zero, np.ones_like(x), x, y
    if isinstance(prim, Sphere):
        r = prim.radius_m
        u = r * np.arctan2(y, x)
        v = r * np.arccos(np.clip(z / r, -1.0, 1.0))
        return x / r, y / r, z / r, u, v
    if isinstance(prim, Box):
        hx, hy, hz = prim.half_size_m
        ax, ay, az = np.abs(x) / hx, np.abs(y) / hy, np.abs(z) / hz
        kx = (ax >= ay) & (ax >= az)
        ky = ~kx & (ay >= az)
        kz = ~kx & ~ky
        nx = np.where(kx, np.sign(x), 0.0)
        ny = np.where(ky, np.sign(y), 0.0)
        nz = np.where(kz, np.sign(z), 0.0)
        # In-plane coordinates of each face, shifted per face so that faces do not repeat each other.
        face = np.where(kx, 0, np.where(ky, 2, 4)) + ((nx + ny + nz) > 0)
        shift = 0.37 * prim.texture.period_m * face
        u = np.where(kx, y, x) + shift
        v = np.where(kz, y, z) + 0.5 * shift
        return nx, ny, nz, u, v
    if isinstance(prim, Cylinder):
        r, hh = prim.radius_m, prim.half_height_m
        rad = np.hypot(x, y)
        cap = (np.abs(z) >= hh * (1.0 - 1e-9)) & (rad < r * (1.0 - 1e-9))
        inv = 1.0 / np.maximum(rad, 1e-12)
        nx = np.where(cap, 0.0, x * inv)
        ny = np.where(cap, 0.0, y * inv)
        nz = np.where(cap, np.sign(z), 0.0)
        shift = 0.41 * prim.texture.period_m
        u = np.where(cap, x + shift * (1.0 + (z > 0)), r * np.arctan2(y, x))
        v = np.where(cap, y, z)
        return nx, ny, nz, u, v
    raise TypeError(f"unknown primitive {type(prim).__name__}")


def _screen_rect(
    prim: Primitive, R_cw: F64, t_cw: F64, intrinsics: Intrinsics
) -> Rect | None:
    """Conservative pixel rectangle (u0, u1, v0, v1), end-exclusive, covering the primitive; None if off screen."""
    w, h = intrinsics.width_px, intrinsics.height_px
    rad = prim.bounding_radius_m
    if not math.isfinite(rad):
        return (0, w, 0, h)
    c = R_cw @ prim.T_world_obj[:3, 3] + t_cw
    if c[2] + rad < _EPS_T:
        return None  # entirely behind the camera
    if c[2] - rad < 1e-3:
        return (0, w, 0, h)
    corners = c + rad * np.array(
        [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64
    )
    u = intrinsics.fx * corners[:, 0] / corners[:, 2] + intrinsics.cx
    v = intrinsics.fy * corners[:, 1] / corners[:, 2] + intrinsics.cy
    u0, u1 = max(0, int(math.floor(u.min()))), min(w, int(math.ceil(u.max())) + 1)
    v0, v1 = max(0, int(math.floor(v.min()))), min(h, int(math.ceil(v.max())) + 1)
    if u0 >= u1 or v0 >= v1:
        return None
    return (u0, u1, v0, v1)


def render(
    scene: Scene,
    intrinsics: Intrinsics,
    T_world_cam: ArrayLike,
    *,
    rng: np.random.Generator | None = None,
    noise_std_u8: float = 0.0,
) -> tuple[NDArray[np.uint8], NDArray[np.float32], NDArray[np.int32]]:
    """Ray-cast one RGB-D frame.

    Args:
        scene: the scene, in the world frame.
        intrinsics: pinhole camera (sets the image size).
        T_world_cam: (4, 4) camera pose (camera-to-world), OpenCV camera axes.
        rng: generator for the optional sensor noise (needed when ``noise_std_u8 > 0``).
        noise_std_u8: standard deviation of additive Gaussian pixel noise, grey levels.

    Returns:
        ``(rgb_u8 (H, W, 3) uint8, depth_m (H, W) float32 z-depth with 0 = no surface,
        seg (H, W) int32 primitive index with -1 = no surface)``.

    Raises:
        ShapeError: if ``T_world_cam`` is not (4, 4).
        ConfigError: if noise is asked for without an ``rng``.
    """
    T = check_T(T_world_cam, "T_world_cam")
    if noise_std_u8 > 0 and rng is None:
        raise ConfigError("render: noise_std_u8 > 0 needs an explicit rng")
    h, w = intrinsics.height_px, intrinsics.width_px
    rays = _pixel_rays(intrinsics)
    best_t, best_id, rects = _nearest_hits(scene, intrinsics, T, rays)
    rgb = _shade(scene, intrinsics, T, rays, best_t, best_id, rects).reshape(h, w, 3)
    if noise_std_u8 > 0:
        assert rng is not None
        rgb += rng.normal(0.0, noise_std_u8, size=rgb.shape).astype(np.float32)
    rgb_u8 = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
    depth = np.where(np.isfinite(best_t), best_t, 0.0).astype(np.float32)
    return rgb_u8, depth, best_id


def _nearest_hits(
    scene: Scene, intrinsics: Intrinsics, T: F64, rays: F64
) -> tuple[F64, NDArray[np.int32], list[Rect | None]]:
    """Nearest hit of every pixel ray: ``(t (H, W) with inf = none, primitive index (H, W), screen rects)``."""
    h, w = intrinsics.height_px, intrinsics.width_px
    R_wc, C = T[:3, :3], T[:3, 3]
    T_cw = inverse(T)
    best_t = np.full((h, w), np.inf)
    best_id = np.full((h, w), -1, dtype=np.int32)
    rects: list[Rect | None] = []
    for i, prim in enumerate(scene.primitives):
        rect = _screen_rect(prim, T_cw[:3, :3], T_cw[:3, 3], intrinsics)
        rects.append(rect)
        if rect is None:
            continue
        u0, u1, v0, v1 = rect
        o, dl = _local_rays(prim.T_world_obj, R_wc, C, rays[0, v0:v1, u0:u1], rays[1, v0:v1, u0:u1])
        t = _intersect(prim, o, dl)
        sub_t = best_t[v0:v1, u0:u1]
        closer = t < sub_t
        sub_t[closer] = t[closer]
        best_id[v0:v1, u0:u1][closer] = i
    return best_t, best_id, rects


def _shade(
    scene: Scene,
    intrinsics: Intrinsics,
    T: F64,
    rays: F64,
    best_t: F64,
    best_id: NDArray[np.int32],
    rects: list[Rect | None],
) -> NDArray[np.float32]:
    """(H * W, 3) float32 colours of the hits: texture at the pixel footprint, ambient + Lambertian light."""
    h, w = intrinsics.height_px, intrinsics.width_px
    R_wc, C = T[:3, :3], T[:3, 3]
    rgb = np.empty((h * w, 3), dtype=np.float32)
    rgb[:] = np.asarray(scene.background_u8, dtype=np.float32)
    light_w = np.asarray(scene.light_dir)
    f_mean = 0.5 * (intrinsics.fx + intrinsics.fy)
    flat_id = best_id.ravel()
    flat_t = best_t.ravel()
    rx_all, ry_all = rays[0].ravel(), rays[1].ravel()
    for i, prim in enumerate(scene.primitives):
        if rects[i] is None:
            continue
        idx = np.flatnonzero(flat_id == i)
        if idx.size == 0:
            continue
        t = flat_t[idx]
        rx, ry = rx_all[idx], ry_all[idx]
        o, (dx, dy, dz) = _local_rays(prim.T_world_obj, R_wc, C, rx, ry)
        nx, ny, nz, u_m, v_m = surface_at(prim, o[0] + t * dx, o[1] + t * dy, o[2] + t * dz)
        ray_len = np.sqrt(rx * rx + ry * ry + 1.0)
        n_dot_d = nx * dx + ny * dy + nz * dz
        facing = np.where(n_dot_d > 0, -1.0, 1.0)  # flip normals to face the viewer
        cos_view = np.abs(n_dot_d) / ray_len
        footprint = t * ray_len / f_mean / np.maximum(cos_view, 0.25)
        tex = prim.texture
        tv = tex.sample(u_m, v_m, footprint)
        l_l = prim.T_world_obj[:3, :3].T @ light_w
        diffuse = np.maximum(facing * (nx * l_l[0] + ny * l_l[1] + nz * l_l[2]), 0.0)
        shade = (scene.ambient + (1.0 - scene.ambient) * diffuse).astype(np.float32)
        ca = np.asarray(tex.color_a_u8, dtype=np.float32)
        cb = np.asarray(tex.color_b_u8, dtype=np.float32)
        for c in range(3):
            rgb[idx, c] = (ca[c] + tv * (cb[c] - ca[c])) * shade
    return rgb


def render_sequence(
    scene: Scene,
    intrinsics: Intrinsics,
    poses: Sequence[ArrayLike],
    *,
    rng: np.random.Generator | None = None,
    noise_std_u8: float = 0.0,
) -> list[tuple[NDArray[np.uint8], NDArray[np.float32], NDArray[np.int32]]]:
    """:func:`render` for each pose of ``poses`` (list of ``(rgb_u8, depth_m, seg)``)."""
    return [render(scene, intrinsics, T, rng=rng, noise_std_u8=noise_std_u8) for T in poses]


def cast_ray(scene: Scene, origin_m: ArrayLike, direction: ArrayLike) -> tuple[float, int]:
    """First hit of one ray.

    Args:
        scene: the scene, world frame.
        origin_m: (3,) ray origin, world frame.
        direction: (3,) ray direction (any length), world frame.

    Returns:
        ``(t, index)``: the hit point is ``origin + t * direction``; ``(inf, -1)`` when nothing is hit.
    """
    o_w = np.asarray(origin_m, dtype=np.float64)
    d_w = np.asarray(direction, dtype=np.float64)
    best, best_i = math.inf, -1
    for i, prim in enumerate(scene.primitives):
        R_wo = prim.T_world_obj[:3, :3]
        o = R_wo.T @ (o_w - prim.T_world_obj[:3, 3])
        dl = R_wo.T @ d_w
        t = float(_intersect(prim, o, (dl[0:1], dl[1:2], dl[2:3]))[0])
        if t < best:
            best, best_i = t, i
    return best, best_i
