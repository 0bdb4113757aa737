"""Draw a pybullet tabletop, let pybullet's physics settle it, and build its render client.

Building a scene (:func:`build_world`):

1. draw the table (size, height), the room (floor, four walls), the objects (a target and up
   to ``n_objects_max - 1`` others from :mod:`~byogg.sim.pybullet_world.catalogue`), each
   dropped upright with a random yaw (``p_upright``) or tumbled in a random orientation,
   placed without overlap around the target, its lowest point 2 mm above the table;
2. settle: a physics client (Bullet, 240 Hz) drops the objects, each colliding as the convex
   hull of its mesh, on the table's box, until every object is still; a draw is rejected
   (and redrawn) when an object is still moving after ``settle_time_s``, fell off the table,
   or a contact penetrates deeper than ``max_penetration_m``;
3. build the render client: every body static, the objects at their settled poses with their
   visual mesh (own pybullet texture, or a procedural one through box-projected texture
   coordinates) and that same mesh as a static triangle mesh for ray casts; the table top, the
   floor and the walls as textured quads (repeating procedural textures: plain, wood-like,
   patterns, :mod:`~byogg.sim.pybullet_world.textures`); the light (pybullet's own options:
   direction, colour, ambient / diffuse / specular coefficients, shadows).

All randomness comes from the ``rng`` argument, drawn in a fixed order; Bullet's physics is
deterministic in a fresh client, so a seed gives the same scene.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import tempfile
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.errors import ConfigError, require_package
from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import make_T, matrix_from_quat_xyzw, quat_xyzw_from_matrix, rot_z
from byogg.sim.pybullet_world.catalogue import NAMED, BulletObjectModel, load_object, object_names
from byogg.sim.pybullet_world.config import WorldConfig
from byogg.sim.pybullet_world.scene import BulletScene, BulletSceneObject, LightParams
from byogg.sim.pybullet_world.textures import TEXTURE_KINDS, make_texture, random_rgb

__all__ = ["load_pybullet", "build_world", "choose_objects", "place_objects", "settle", "mesh_arrays"]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]

_DT_S = 1.0 / 240.0
_TABLE_THICK_M = 0.03
_MARGIN_M = 0.0002  # Bullet's collision margin (its default keeps resting objects about 1 mm above the table)
_OBJECT_KINDS = tuple(k for k in TEXTURE_KINDS if k != "plain")
_PYBULLET: dict = {}
_LIBC = ctypes.CDLL(None)


def load_pybullet():
    """The pybullet module (the ``render2`` extra), imported once with its C build banner kept off the terminal."""
    if "pb" not in _PYBULLET:
        with _quiet_c_output():
            _PYBULLET["pb"] = require_package("pybullet", "render2")
    return _PYBULLET["pb"]


@contextlib.contextmanager
def _quiet_c_output():
    """Send file descriptors 1 and 2 to /dev/null for the block (pybullet's C code prints a banner on import)."""
    saved = []
    try:
        saved = [(fd, os.dup(fd)) for fd in (1, 2)]
    except OSError:  # pragma: no cover - no such descriptor
        for _, dup in saved:
            os.close(dup)
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            for fd, _ in saved:
                os.dup2(null.fileno(), fd)
            yield
            _LIBC.fflush(None)  # C stdio buffers what it printed: flush it while the descriptors are /dev/null
    finally:
        for fd, dup in saved:
            os.dup2(dup, fd)
            os.close(dup)


def _connect(pb) -> int:
    return int(pb.connect(pb.DIRECT))


def _random_rotation(rng: np.random.Generator) -> F64:
    q = rng.normal(size=4)
    return matrix_from_quat_xyzw(q / np.linalg.norm(q))


def choose_objects(cfg: WorldConfig, rng: np.random.Generator, n_objects: int) -> list[str]:
    """Catalogue names: the target first, then ``n_objects - 1`` others (distinct from the target)."""
    if cfg.targets:
        target = str(rng.choice(cfg.targets))
    elif rng.random() < cfg.p_named_target:
        target = str(rng.choice(tuple(NAMED)))
    else:
        target = str(rng.choice(object_names("blobs")))
    names = [target]
    for _ in range(n_objects - 1):
        if cfg.objects:
            pool = [n for n in cfg.objects if n != target] or list(cfg.objects)
            names.append(str(rng.choice(pool)))
        else:
            pool = tuple(NAMED) if rng.random() < 0.5 else object_names("blobs")
            names.append(str(rng.choice([n for n in pool if n != target])))
    return names


def place_objects(models: list[BulletObjectModel], cfg: WorldConfig, rng: np.random.Generator,
                  table_xy: tuple[float, float], top_z: float) -> list[tuple[BulletObjectModel, str, F64, F64]]:
    """Non-overlapping drop poses -> ``[(model, "upright" | "tumbled", R_world_obj, p_world_obj)]``, target first.

    Objects that find no free spot in 60 tries are left out; the target always gets one.

    Raises:
        ConfigError: the target does not fit on the table.
    """
    sx, sy = table_xy
    margin = 0.06
    placed: list[tuple[BulletObjectModel, str, F64, F64]] = []
    circles: list[tuple[F64, float]] = []
    for i, m in enumerate(models):
        for _ in range(60):
            upright = rng.random() < cfg.p_upright
            R = rot_z(rng.uniform(-np.pi, np.pi)) if upright else _random_rotation(rng)
            v = m.vertices_m @ R.T
            cxy = 0.5 * (v[:, :2].max(0) + v[:, :2].min(0))
            rad = float(np.linalg.norm(v[:, :2] - cxy, axis=1).max())
            if i == 0:
                xy = np.array([rng.uniform(-0.15, 0.15) * sx, -sy / 2 + rng.uniform(*cfg.target_y_from_front_m)])
            else:
                ang, dist = rng.uniform(0, 2 * np.pi), rng.uniform(0.0, cfg.clutter_radius_m)
                xy = circles[0][0] + dist * np.array([np.cos(ang), np.sin(ang)])
            if abs(xy[0]) + rad > sx / 2 - margin or abs(xy[1]) + rad > sy / 2 - margin:
                continue
            if any(np.linalg.norm(xy - c) < rad + r + cfg.min_gap_m for c, r in circles):
                continue
            p = np.array([xy[0] - cxy[0], xy[1] - cxy[1], top_z + 0.002 - float(v[:, 2].min())])
            placed.append((m, "upright" if upright else "tumbled", R, p))
            circles.append((xy, rad))
            break
        else:
            if i == 0:
                raise ConfigError(f"scene: the target {m.name} does not fit on a {sx:.2f} x {sy:.2f} m table")
    return placed


def settle(pb, placements, cfg: WorldConfig, table_xy: tuple[float, float],
           top_z: float) -> tuple[list[F64], int, str | None]:
    """Drop the objects on the table in a physics client -> ``(settled T_world_obj list, steps, rejection or None)``."""
    sx, sy = table_xy
    c = _connect(pb)
    try:
        pb.setPhysicsEngineParameter(fixedTimeStep=_DT_S, deterministicOverlappingPairs=1, physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        table = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[sx / 2, sy / 2, _TABLE_THICK_M / 2],
                                        physicsClientId=c)
        tb = pb.createMultiBody(0, table, -1, [0, 0, top_z - _TABLE_THICK_M / 2], physicsClientId=c)
        pb.changeDynamics(tb, -1, collisionMargin=_MARGIN_M, physicsClientId=c)
        bodies = []
        for m, _, R, p in placements:
            hull = pb.createCollisionShape(pb.GEOM_MESH, vertices=m.vertices_m[np.unique(m.faces)].tolist(),
                                           physicsClientId=c)
            b = pb.createMultiBody(m.mass_kg, hull, -1, p.tolist(), quat_xyzw_from_matrix(R).tolist(),
                                   physicsClientId=c)
            pb.changeDynamics(b, -1, lateralFriction=0.8, rollingFriction=0.002, spinningFriction=0.002,
                              linearDamping=0.05, angularDamping=0.3, restitution=0.0, collisionMargin=_MARGIN_M,
                              physicsClientId=c)
            bodies.append(b)
        steps, still = int(cfg.settle_time_s / _DT_S), False
        i = 0
        for i in range(steps):
            pb.stepSimulation(physicsClientId=c)
            if i >= 72 and i % 12 == 0:  # at least 0.3 s of simulated time
                speeds = [np.linalg.norm(v) + 0.05 * np.linalg.norm(w)
                          for v, w in (pb.getBaseVelocity(b, physicsClientId=c) for b in bodies)]
                if max(speeds) < cfg.settle_speed_mps:
                    still = True
                    break
        poses = []
        for b in bodies:
            pos, quat = pb.getBasePositionAndOrientation(b, physicsClientId=c)
            poses.append(make_T(matrix_from_quat_xyzw(quat), pos))
        contacts = pb.getContactPoints(physicsClientId=c)
        pen = max([0.0] + [-float(cp[8]) for cp in contacts])
    finally:
        pb.disconnect(physicsClientId=c)
    if not still:
        return poses, i + 1, f"objects still moving after {cfg.settle_time_s} s"
    for (m, *_), T in zip(placements, poses, strict=True):
        v = m.vertices_m @ T[:3, :3].T + T[:3, 3]
        if v[:, 2].min() < top_z - 0.01 or np.abs(v[:, 0]).max() > sx / 2 + 0.02 or np.abs(v[:, 1]).max() > sy / 2 + 0.02:
            return poses, i + 1, f"{m.name} fell off the table"
    if pen > cfg.max_penetration_m:
        return poses, i + 1, f"contact penetration {pen * 1000:.1f} mm"
    return poses, i + 1, None


# ----------------------------------------------------------------------------------------------------------
# the render client
# ----------------------------------------------------------------------------------------------------------


class _Builder:
    """Adds textured static bodies to a render client; textures go to a temporary folder (removed by ``close``)."""

    def __init__(self, pb, client: int) -> None:
        self.pb, self.c = pb, client
        self._tmp = tempfile.TemporaryDirectory(prefix="byogg_pyb_")
        self._n = 0

    def texture(self, img_rgb: NDArray[np.uint8]) -> int:
        path = Path(self._tmp.name) / f"tex{self._n:03d}.png"
        self._n += 1
        if not cv2.imwrite(str(path), np.ascontiguousarray(img_rgb[..., ::-1])):
            raise OSError(f"{path}: could not write a texture")
        return int(self.pb.loadTexture(str(path), physicsClientId=self.c))

    def texture_file(self, path: str) -> int:
        return int(self.pb.loadTexture(path, physicsClientId=self.c))

    def quad(self, corners: F64, normal: F64, tile_m: float, offset_uv: F64, tex: int,
             collision_half: F64, collision_centre: F64) -> int:
        """A textured rectangle (corners counter-clockwise seen from ``normal``) colliding as a box."""
        pb, c = self.pb, self.c
        e1, e2 = corners[1] - corners[0], corners[3] - corners[0]
        uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float64)
        uv = uv * np.array([np.linalg.norm(e1), np.linalg.norm(e2)]) / tile_m + offset_uv
        # vertices in the body frame (the body sits at the collision box's centre)
        vis = pb.createVisualShape(pb.GEOM_MESH, vertices=(corners - collision_centre).tolist(),
                                   indices=[0, 1, 2, 0, 2, 3], uvs=uv.tolist(), normals=[list(normal)] * 4,
                                   physicsClientId=c)
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=list(collision_half), physicsClientId=c)
        b = pb.createMultiBody(0, col, vis, basePosition=list(collision_centre), physicsClientId=c)
        pb.changeVisualShape(b, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1], physicsClientId=c)
        return int(b)

    def box(self, half: F64, centre: F64, rgb: F64, tex: int | None = None) -> int:
        pb, c = self.pb, self.c
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=list(half), rgbaColor=[*map(float, rgb), 1.0],
                                   physicsClientId=c)
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=list(half), physicsClientId=c)
        b = pb.createMultiBody(0, col, vis, basePosition=list(centre), physicsClientId=c)
        if tex is not None:
            pb.changeVisualShape(b, -1, textureUniqueId=tex, physicsClientId=c)
        return int(b)

    def close(self) -> None:
        self._tmp.cleanup()

    def mesh(self, vertices: F64, indices: NDArray[np.int64], uvs: F64, normals: F64, T_world_body: F64,
             tex: int, specular: float, collision_vertices: F64, collision_faces: NDArray[np.int64]) -> int:
        """A static textured mesh body that collides as the static triangle mesh ``collision_*`` (body frame)."""
        pb, c = self.pb, self.c
        vis = pb.createVisualShape(pb.GEOM_MESH, vertices=vertices.tolist(), indices=indices.ravel().tolist(),
                                   uvs=uvs.tolist(), normals=normals.tolist(), physicsClientId=c)
        col = pb.createCollisionShape(pb.GEOM_MESH, vertices=collision_vertices.tolist(),
                                      indices=collision_faces.ravel().tolist(), flags=pb.GEOM_FORCE_CONCAVE_TRIMESH,
                                      physicsClientId=c)
        b = pb.createMultiBody(0, col, vis, basePosition=T_world_body[:3, 3].tolist(),
                               baseOrientation=quat_xyzw_from_matrix(T_world_body[:3, :3]).tolist(), physicsClientId=c)
        pb.changeVisualShape(b, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1], specularColor=[specular] * 3,
                             physicsClientId=c)
        return int(b)


def _quad_corners(centre: F64, u: F64, v: F64, half_u: float, half_v: float) -> F64:
    """(4, 3) corners of a rectangle, counter-clockwise about its normal ``u x v``."""
    c, u, v = (np.asarray(x, dtype=np.float64) for x in (centre, u, v))
    return np.array([c - half_u * u - half_v * v, c + half_u * u - half_v * v, c + half_u * u + half_v * v,
                     c - half_u * u + half_v * v])


def mesh_arrays(model: BulletObjectModel, own_uv: bool, tile_m: float) -> tuple[F64, NDArray[np.int64], F64, F64]:
    """Visual arrays of an object (object frame) -> ``(vertices (V, 3), indices (F, 3), uvs (V, 2), normals (V, 3))``.

    Smooth objects with their own texture keep the mesh's vertices, texture coordinates and area-weighted
    vertex normals. Otherwise every face gets its own three vertices with the face normal (flat
    shading) and either the mesh's texture coordinates (``own_uv``) or box-projected ones: each face
    takes the two object-frame coordinates across its dominant normal axis, divided by ``tile_m``.
    """
    v, f = model.vertices_m, model.faces
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    if own_uv and model.smooth and model.uv is not None:
        vn = np.zeros_like(v)
        for k in range(3):
            np.add.at(vn, f[:, k], fn)
        vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)
        return v, f, model.uv, vn
    tri = v[f].reshape(-1, 3)
    n = np.repeat(fn / np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-12), 3, axis=0)
    if own_uv and model.uv is not None:
        uv = model.uv[f].reshape(-1, 2)
    else:
        axis = np.repeat(np.argmax(np.abs(fn), axis=1), 3)
        pairs = np.array([[1, 2], [0, 2], [0, 1]])[axis]
        uv = np.take_along_axis(tri, pairs, axis=1) / tile_m
    return tri, np.arange(len(tri)).reshape(-1, 3), uv, n


def _light(cfg: WorldConfig, rng: np.random.Generator) -> LightParams:
    az = rng.uniform(-np.pi, np.pi)
    el = np.deg2rad(rng.uniform(*cfg.light_elevation_deg))
    t = rng.uniform(0, 1)  # warm (about 2700 K) to cool (about 7500 K)
    colour = (1 - t) * np.array([1.0, 0.86, 0.7]) + t * np.array([0.85, 0.92, 1.0])
    return LightParams(direction=(float(np.cos(el) * np.cos(az)), float(np.cos(el) * np.sin(az)), float(np.sin(el))),
                       colour=tuple(float(x) for x in colour), distance_m=2.5,
                       ambient=float(rng.uniform(*cfg.ambient)), diffuse=float(rng.uniform(*cfg.diffuse)),
                       specular=float(rng.uniform(*cfg.specular)), shadow=bool(rng.random() < cfg.p_shadow))


def _weighted(rng: np.random.Generator, pairs: tuple[tuple[str, float], ...]) -> str:
    w = np.array([x for _, x in pairs], dtype=np.float64)
    return pairs[int(rng.choice(len(pairs), p=w / w.sum()))][0]


def _add_structure(b: _Builder, cfg: WorldConfig, rng: np.random.Generator, sx: float, sy: float,
                   top: float) -> dict:
    """Table (textured top, slab, legs), floor and four walls -> what was drawn."""
    S = cfg.structure_texture_px
    th = _TABLE_THICK_M
    kinds = {"table": _weighted(rng, cfg.table_kinds),
             "floor": str(rng.choice(["wood", "checker", "plain", "speckle", "grid"])),
             "wall": str(rng.choice(["plain", "plain", "stripes", "brushed", "speckle", "dots"]))}
    tiles = {"table": rng.uniform(*cfg.table_tile_m), "floor": rng.uniform(0.3, 1.0), "wall": rng.uniform(0.3, 1.2)}
    imgs = {k: make_texture(kind, S, rng) for k, kind in kinds.items()}
    tex = {k: b.texture(img) for k, img in imgs.items()}
    X, Y, Z = np.eye(3)
    b.quad(_quad_corners([0, 0, top], X, Y, sx / 2, sy / 2), Z, tiles["table"], rng.uniform(0, 1, 2), tex["table"],
           np.array([sx / 2, sy / 2, th / 2]), np.array([0, 0, top - th / 2]))
    edge = imgs["table"].reshape(-1, 3).mean(0) / 255.0 * rng.uniform(0.6, 0.95)
    b.box(np.array([sx / 2, sy / 2, th / 2 - 0.001]), np.array([0, 0, top - th / 2 - 0.001]), edge)
    leg = 0.025
    for ix in (-1, 1):
        for iy in (-1, 1):
            b.box(np.array([leg, leg, (top - th) / 2]), np.array([ix * (sx / 2 - 0.06), iy * (sy / 2 - 0.06),
                                                                   (top - th) / 2]), edge * 0.7)
    back, front = sy / 2 + rng.uniform(0.2, 1.2), sy / 2 + rng.uniform(1.2, 2.2)
    side = sx / 2 + rng.uniform(0.3, 1.5)
    h = 2.6
    mid_y, half_y = (back - front) / 2, (back + front) / 2
    for centre, u, half_u, n in (([0, back, h / 2], X, side, -Y), ([0, -front, h / 2], -X, side, Y),
                                 ([-side, mid_y, h / 2], Y, half_y, X), ([side, mid_y, h / 2], -Y, half_y, -X)):
        centre = np.asarray(centre, dtype=np.float64)
        box_half = np.where(np.abs(n) > 0.5, 0.05, np.where(np.abs(u) > 0.5, half_u, h / 2))
        b.quad(_quad_corners(centre, u, Z, half_u, h / 2), n, tiles["wall"], rng.uniform(0, 1, 2), tex["wall"],
               box_half, centre - 0.05 * n)
    b.quad(_quad_corners([0, 0, 0], X, Y, 4.0, 4.0), Z, tiles["floor"], rng.uniform(0, 1, 2), tex["floor"],
           np.array([4.0, 4.0, 0.05]), np.array([0, 0, -0.05]))
    return {"textures": kinds, "texture_tiles_m": {k: float(v) for k, v in tiles.items()},
            "room": {"back_m": float(back), "front_m": float(front), "side_m": float(side)}}


def _add_objects(b: _Builder, cfg: WorldConfig, rng: np.random.Generator, placements,
                 poses: list[F64]) -> list[BulletSceneObject]:
    objs = []
    for k, ((m, rest, _, _), T) in enumerate(zip(placements, poses, strict=True)):
        own = m.texture_file is not None and rng.random() < cfg.p_own_texture
        if own:
            kind, tex = "own", b.texture_file(m.texture_file)
        else:
            kind = "plain" if rng.random() < cfg.p_plain_object else str(rng.choice(_OBJECT_KINDS))
            px = cfg.texture_px * (2 if k == 0 else 1)
            tex = b.texture(make_texture(kind, px, rng, base=random_rgb(rng)))
        tile = rng.uniform(0.03, 0.1)
        verts, idx, uvs, normals = mesh_arrays(m, own, tile)
        body = b.mesh(verts, idx, uvs, normals, T, tex, float(rng.uniform(0.0, 0.6)), m.vertices_m, m.faces)
        objs.append(BulletSceneObject(id=k + 1, model=m, body_id=body, rest_pose=rest, T_mj_obj=T, texture=kind))
    return objs


def build_world(cfg: WorldConfig, rng: np.random.Generator, K: Intrinsics, *, max_depth_m: float = 3.0) -> BulletScene:
    """Draw, settle and build a pybullet tabletop (close the returned scene, or use ``with``).

    Args:
        cfg: what to draw.
        rng: the only source of randomness.
        K: the camera's intrinsics (renders use exactly this K).
        max_depth_m: renders write depth beyond this as 0.

    Raises:
        ConfigError: no valid scene in ``cfg.max_tries`` draws.
        MissingDependencyError: pybullet or trimesh missing (the ``render2`` extra).
    """
    pb = load_pybullet()
    last = ""
    for attempt in range(cfg.max_tries):
        n = int(rng.integers(cfg.n_objects_min, cfg.n_objects_max + 1))
        models = [load_object(name) for name in choose_objects(cfg, rng, n)]
        sx, sy = rng.uniform(*cfg.table_size_x_m), rng.uniform(*cfg.table_size_y_m)
        top = rng.uniform(*cfg.table_height_m)
        try:
            placements = place_objects(models, cfg, rng, (sx, sy), top)
        except ConfigError as exc:
            last = str(exc)
            continue
        poses, steps, reason = settle(pb, placements, cfg, (sx, sy), top)
        if reason is not None:
            last = reason
            log.debug("pybullet scene draw %d rejected: %s", attempt, reason)
            continue
        c = _connect(pb)
        b = _Builder(pb, c)
        try:
            # bodies in front first: TinyRenderer depth-tests before shading, so what is drawn later behind
            # them costs little (the objects, then the table, the walls, the floor)
            objs = _add_objects(b, cfg, rng, placements, poses)
            info = _add_structure(b, cfg, rng, sx, sy, top)
            light = _light(cfg, rng)
        except BaseException:
            pb.disconnect(physicsClientId=c)
            raise
        finally:
            b.close()
        label = np.zeros(pb.getNumBodies(physicsClientId=c) + 1, np.int32)
        for o in objs:
            label[o.body_id] = o.id
        info.update({"table_size_m": [float(sx), float(sy)], "table_top_z_m": float(top), "settle_steps": steps,
                     "draws": attempt + 1, "object_textures": [o.texture for o in objs],
                     "rest_poses": [o.rest_pose for o in objs],
                     "light": {"direction": light.direction, "colour": light.colour, "ambient": light.ambient,
                               "diffuse": light.diffuse, "specular": light.specular, "shadow": light.shadow}})
        return BulletScene(pb=pb, client=c, objects=objs, table_top_z_m=float(top), table_size_m=(float(sx), float(sy)),
                           geom_label=label, light=light, K=K, near_m=cfg.near_m, far_m=cfg.far_m,
                           max_depth_m=max_depth_m, info=info)
    raise ConfigError(f"scene: no valid pybullet scene in {cfg.max_tries} draws (last: {last})")
