"""Synthetic single-view tabletop scenes for the grasp tests (exact ray casting, numpy only).

The camera is at the origin looking along +z (OpenCV frame), pitched down by ``PITCH`` over a
table whose surface crosses the optical axis at ``TABLE_AXIS_DISTANCE_M``. Objects stand on the
table; each has an exact signed distance function, so tests can measure how far a contact is
from the true surface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from byogg.geometry.camera import HANNES_640x480, Intrinsics
from byogg.pointcloud import CloudConfig, depth_to_cloud
from byogg.types import DepthMap, PointCloud

PITCH = math.radians(50.0)
TABLE_AXIS_DISTANCE_M = 0.55
UP = np.array([0.0, -math.cos(PITCH), -math.sin(PITCH)])  # world "up" in camera coordinates
RIGHT = np.array([1.0, 0.0, 0.0])  # along the table, to the right
FORWARD = np.cross(RIGHT, UP)  # along the table, away from the camera
FORWARD = -FORWARD if FORWARD[2] < 0 else FORWARD
TABLE_HEIGHT_M = TABLE_AXIS_DISTANCE_M * math.sin(PITCH)  # camera height above the table
TABLE_CENTRE = np.array([0.0, 0.0, TABLE_AXIS_DISTANCE_M])


def on_table(right_m: float, forward_m: float) -> np.ndarray:
    """Point of the table surface at the given offsets from where the optical axis hits it."""
    return TABLE_CENTRE + right_m * RIGHT + forward_m * FORWARD


def _yaw_axes(yaw_rad: float) -> np.ndarray:
    """(3, 3) columns: the object's x, y (horizontal) and z (up) axes in camera coordinates."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    ex = c * RIGHT + s * FORWARD
    ey = -s * RIGHT + c * FORWARD
    return np.stack([ex, ey, UP], axis=1)


@dataclass
class Sphere:
    centre: np.ndarray
    radius_m: float
    name: str = "sphere"

    def intersect(self, d: np.ndarray) -> np.ndarray:
        a = np.einsum("ij,ij->i", d, d)
        bq = d @ self.centre
        c = self.centre @ self.centre - self.radius_m**2
        disc = bq * bq - a * c
        t = (bq - np.sqrt(np.maximum(disc, 0.0))) / a
        return np.where((disc >= 0) & (t > 0), t, np.inf)

    def sdf(self, p: np.ndarray) -> np.ndarray:
        return np.linalg.norm(p - self.centre, axis=-1) - self.radius_m


@dataclass
class Cylinder:
    base: np.ndarray  # centre of the bottom disc
    radius_m: float
    height_m: float
    name: str = "cylinder"

    @property
    def axis(self) -> np.ndarray:
        return UP

    def intersect(self, d: np.ndarray) -> np.ndarray:
        w = UP
        dw = d @ w
        d_perp = d - dw[:, None] * w
        b_perp = self.base - (self.base @ w) * w
        a = np.einsum("ij,ij->i", d_perp, d_perp)
        bq = d_perp @ b_perp
        c = b_perp @ b_perp - self.radius_m**2
        disc = bq * bq - a * c
        t_side = (bq - np.sqrt(np.maximum(disc, 0.0))) / np.maximum(a, 1e-12)
        ax = t_side * dw - self.base @ w
        t_side = np.where((disc >= 0) & (t_side > 0) & (ax >= 0) & (ax <= self.height_m), t_side, np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_top = (self.height_m + self.base @ w) / dw
        q = t_top[:, None] * d - self.base
        rad = np.linalg.norm(q - (q @ w)[:, None] * w, axis=1)
        t_top = np.where((t_top > 0) & (rad <= self.radius_m), t_top, np.inf)
        return np.minimum(t_side, t_top)

    def sdf(self, p: np.ndarray) -> np.ndarray:
        q = p - self.base
        z = q @ UP
        rho = np.linalg.norm(q - z[..., None] * UP, axis=-1)
        dx = rho - self.radius_m
        dz = np.abs(z - self.height_m / 2) - self.height_m / 2
        outside = np.hypot(np.maximum(dx, 0), np.maximum(dz, 0))
        return outside + np.minimum(np.maximum(dx, dz), 0)


@dataclass
class Box:
    centre: np.ndarray
    axes: np.ndarray  # (3, 3) columns = box axes in camera coordinates
    half_m: np.ndarray  # (3,) half extents along the axes
    name: str = "box"

    def intersect(self, d: np.ndarray) -> np.ndarray:
        o = -self.axes.T @ self.centre
        dl = d @ self.axes
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-self.half_m - o) / dl
            t2 = (self.half_m - o) / dl
        tmin = np.nanmax(np.minimum(t1, t2), axis=1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=1)
        return np.where((tmin <= tmax) & (tmin > 0), tmin, np.inf)

    def sdf(self, p: np.ndarray) -> np.ndarray:
        q = np.abs((p - self.centre) @ self.axes) - self.half_m
        outside = np.linalg.norm(np.maximum(q, 0), axis=-1)
        return outside + np.minimum(q.max(axis=-1), 0)


def make_cylinder(
    right_m: float = 0.0, forward_m: float = 0.0, radius_m: float = 0.035, height_m: float = 0.10
) -> Cylinder:
    return Cylinder(base=on_table(right_m, forward_m), radius_m=radius_m, height_m=height_m)


def make_sphere(right_m: float = 0.0, forward_m: float = 0.0, radius_m: float = 0.037) -> Sphere:
    return Sphere(centre=on_table(right_m, forward_m) + radius_m * UP, radius_m=radius_m)


def make_box(
    right_m: float = 0.0, forward_m: float = 0.0, size_m=(0.05, 0.05, 0.05), yaw_rad: float = 0.0
) -> Box:
    half = np.asarray(size_m, dtype=np.float64) / 2
    return Box(centre=on_table(right_m, forward_m) + half[2] * UP, axes=_yaw_axes(yaw_rad), half_m=half)


@dataclass
class Scene:
    objects: list
    intrinsics: Intrinsics = HANNES_640x480
    table: bool = True
    wall_forward_m: float | None = None  # a vertical wall this far behind the table centre
    depth_m: np.ndarray = field(default=None, repr=False)
    seg: np.ndarray = field(default=None, repr=False)  # -1 table, -2 nothing, -3 wall, i = objects[i]
    cloud: PointCloud = field(default=None, repr=False)

    def object_sdf(self, p: np.ndarray) -> np.ndarray:
        """(N, n_objects) signed distances of points to each object."""
        return np.stack([o.sdf(p) for o in self.objects], axis=1)

    def table_distance(self, p: np.ndarray) -> np.ndarray:
        return p @ UP + TABLE_HEIGHT_M


def render(scene: Scene, *, noise_m: float, rng: np.random.Generator) -> None:
    """Ray-cast z-depth (and object ids) for every pixel; adds Gaussian depth noise."""
    K = scene.intrinsics
    v, u = np.mgrid[0 : K.height_px, 0 : K.width_px]
    d = np.stack([(u.ravel() - K.cx) / K.fx, (v.ravel() - K.cy) / K.fy, np.ones(u.size)], axis=1)
    dn = d @ UP
    with np.errstate(divide="ignore"):
        t_table = np.where((dn < 0) & scene.table, -TABLE_HEIGHT_M / dn, np.inf)
    walls = []
    if scene.wall_forward_m is not None:  # plane through on_table(0, f) with normal -FORWARD
        p0 = on_table(0.0, scene.wall_forward_m)
        dw = d @ FORWARD
        with np.errstate(divide="ignore", invalid="ignore"):
            t_wall = np.where(dw > 0, (p0 @ FORWARD) / dw, np.inf)
        walls.append(np.where((d * t_wall[:, None]) @ UP >= -TABLE_HEIGHT_M, t_wall, np.inf))
    ts = np.stack([t_table] + [o.intersect(d) for o in scene.objects] + walls, axis=1)
    hit = np.argmin(ts, axis=1)
    t = ts[np.arange(ts.shape[0]), hit]
    seg = np.where(np.isfinite(t), hit - 1, -2)
    seg = np.where(seg == len(scene.objects), -3, seg)  # -3: the wall
    depth = np.where(np.isfinite(t), t + rng.normal(0.0, noise_m, t.shape), 0.0)
    scene.depth_m = depth.reshape(K.height_px, K.width_px).astype(np.float32)
    scene.seg = seg.reshape(K.height_px, K.width_px)


def build_scene(
    objects: list,
    *,
    seed: int = 0,
    noise_m: float = 0.001,
    n_points: int = 20_000,
    table: bool = True,
    wall_forward_m: float | None = None,
) -> Scene:
    """Render the scene (640x480, Hannes intrinsics) and sample its 20 000-point cloud."""
    rng = np.random.default_rng(seed)
    scene = Scene(objects=objects, table=table, wall_forward_m=wall_forward_m)
    render(scene, noise_m=noise_m, rng=rng)
    depth = DepthMap.from_raw(scene.depth_m, scene.intrinsics)
    scene.cloud = depth_to_cloud(depth, cfg=CloudConfig(n_points=n_points), rng=rng)
    return scene


