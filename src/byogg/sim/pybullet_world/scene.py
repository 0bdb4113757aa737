"""A built pybullet tabletop: its objects, ray casts for the reach planner, and TinyRenderer views.

:class:`BulletScene` offers what the reach planner (:func:`byogg.sim.approach.plan_approach`)
reads of a scene: ``target`` (``objects[0]``), ``objects`` (each with ``id``, ``name``, ``model``
(``dims_m``, ``approach_elevation_deg``), ``rest_pose``, ``T_mj_obj`` and ``aims_mj()``),
``table_top_z_m``, ``ray(origin, direction) -> (distance, geom id)`` and ``geom_label`` (geom id
-> object id). Here a "geom" is a pybullet body, and the planner's "mj" world is the pybullet
world (z up). Rays hit the same triangles the renderer draws: every body of the render client
collides as a static triangle mesh of its visual mesh (or as its box).

Renders (:meth:`BulletScene.render`) use pybullet's CPU TinyRenderer (no OpenGL), with the
camera's intrinsics mapped exactly onto its projection (:mod:`byogg.sim.pybullet_world.camera`).
Segmentation ids: 1..N in the order of ``objects`` (the target is 1), 0 for everything else.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from byogg.geometry.camera import Intrinsics
from byogg.sim.pybullet_world.camera import gl_list, projection_matrix, view_matrix, zbuffer_to_depth_m
from byogg.sim.pybullet_world.catalogue import BulletObjectModel
from byogg.sim.render import RenderOutput

__all__ = ["BulletSceneObject", "BulletScene", "LightParams", "RAY_LENGTH_M"]

F64 = NDArray[np.float64]

RAY_LENGTH_M = 20.0  # longer than any room of this world
_MAX_BATCH = 16384  # pybullet's largest ray batch


@dataclass
class BulletSceneObject:
    """An object resting in a scene.

    Attributes:
        id: segmentation id (1..N; the target is 1).
        model: the catalogue object.
        body_id: pybullet body id in the scene's client.
        rest_pose: how it was dropped before it settled: ``"upright"`` or ``"tumbled"``.
        T_mj_obj: (4, 4) settled pose, object frame to the scene's world (the planner's name for that world).
        texture: the texture it was drawn with (``"own"`` or a kind of :mod:`~byogg.sim.pybullet_world.textures`).
    """

    id: int
    model: BulletObjectModel
    body_id: int
    rest_pose: str
    T_mj_obj: F64
    texture: str = ""

    @property
    def name(self) -> str:
        return self.model.name

    def aims_mj(self) -> F64:
        """(K, 3) aim points of reaches, scene world."""
        return self.model.grasp_aims_obj @ self.T_mj_obj[:3, :3].T + self.T_mj_obj[:3, 3]

    def vertices_mj(self) -> F64:
        """(V, 3) mesh vertices, scene world."""
        return self.model.vertices_m @ self.T_mj_obj[:3, :3].T + self.T_mj_obj[:3, 3]


@dataclass(frozen=True)
class LightParams:
    """TinyRenderer's one directional light (``getCameraImage`` arguments).

    Attributes:
        direction: (3,) unit vector from the scene towards the light, world.
        colour: (3,) RGB in [0, 1].
        distance_m: light distance used for the shadow map.
        ambient: ambient coefficient.
        diffuse: diffuse coefficient.
        specular: specular coefficient.
        shadow: cast shadows.
    """

    direction: tuple[float, float, float]
    colour: tuple[float, float, float]
    distance_m: float
    ambient: float
    diffuse: float
    specular: float
    shadow: bool

    def kwargs(self, pb) -> dict:
        return {"lightDirection": list(self.direction), "lightColor": list(self.colour),
                "lightDistance": self.distance_m, "lightAmbientCoeff": self.ambient,
                "lightDiffuseCoeff": self.diffuse, "lightSpecularCoeff": self.specular,
                "shadow": int(self.shadow), "renderer": pb.ER_TINY_RENDERER}


@dataclass
class BulletScene:
    """A settled, textured tabletop in a pybullet DIRECT client (close it, or use ``with``).

    Attributes:
        pb: the pybullet module.
        client: the client id.
        objects: the objects, target first.
        table_top_z_m: height of the table top, world.
        table_size_m: (x, y) table-top size.
        geom_label: (max body id + 1,) int32 object id of each body (0 = not an object).
        light: the light of every render.
        K: the camera's intrinsics.
        near_m: near clipping plane.
        far_m: far clipping plane.
        max_depth_m: depth beyond this renders as 0.
        info: what was drawn (table, room, textures, light, settling), for meta files.
    """

    pb: object
    client: int
    objects: list[BulletSceneObject]
    table_top_z_m: float
    table_size_m: tuple[float, float]
    geom_label: NDArray[np.int32]
    light: LightParams
    K: Intrinsics
    near_m: float
    far_m: float
    max_depth_m: float = 3.0
    info: dict = field(default_factory=dict)

    @property
    def target(self) -> BulletSceneObject:
        return self.objects[0]

    # ---- rays ---------------------------------------------------------------------------------------------

    def ray(self, origin_m: F64, direction: F64, *, groups: tuple[int, ...] | None = None) -> tuple[float, int]:
        """Cast a ray (world) -> (distance in metres or inf, body id or -1). ``groups`` is not used."""
        d = np.asarray(direction, dtype=np.float64)
        d = d / np.linalg.norm(d)
        o = np.asarray(origin_m, dtype=np.float64)
        uid, _, frac, _, _ = self.pb.rayTest(o.tolist(), (o + RAY_LENGTH_M * d).tolist(), physicsClientId=self.client)[0]
        if uid < 0:
            return float("inf"), -1
        return float(frac) * RAY_LENGTH_M, int(uid)

    def rays_to(self, origins_m: F64, ends_m: F64) -> tuple[NDArray[np.int64], F64]:
        """Segments from origins to ends (both (N, 3), world) -> ``(body id or -1 (N,), hit fraction (N,))``."""
        o = np.asarray(origins_m, dtype=np.float64)
        e = np.asarray(ends_m, dtype=np.float64)
        uid = np.empty(len(o), np.int64)
        frac = np.empty(len(o))
        for s in range(0, len(o), _MAX_BATCH):
            hits = self.pb.rayTestBatch(o[s:s + _MAX_BATCH].tolist(), e[s:s + _MAX_BATCH].tolist(), numThreads=1,
                                        physicsClientId=self.client)
            uid[s:s + len(hits)] = [h[0] for h in hits]
            frac[s:s + len(hits)] = [h[2] for h in hits]
        return uid, frac

    def target_occlusion(self, origins_m: F64, samples_m: F64) -> F64:
        """Fraction of the target's surface samples hidden behind something else, seen from each origin ((M,)).

        A sample is hidden when the segment from the origin to it first meets a body that is not the
        target more than 1 mm before the sample (the rule of :func:`byogg.sim.approach.target_occlusion`).
        """
        S = len(samples_m)
        at = np.asarray(origins_m, dtype=np.float64)
        origins = np.repeat(at, S, axis=0)
        ends = np.tile(np.asarray(samples_m, dtype=np.float64), (len(at), 1))
        L = np.linalg.norm(ends - origins, axis=1)
        uid, frac = self.rays_to(origins, ends)
        tid = self.target.body_id
        hidden = (uid >= 0) & (uid != tid) & (frac * L < L - 0.001)
        return hidden.reshape(len(at), S).mean(axis=1)

    # ---- rendering ----------------------------------------------------------------------------------------

    def render(self, T_world_cam: F64) -> RenderOutput:
        """RGB (H, W, 3) uint8, z-depth (H, W) float32 metres (0: none or beyond ``max_depth_m``), labels (H, W) int32.

        Args:
            T_world_cam: (4, 4) OpenCV camera pose, camera-to-world.
        """
        pb = self.pb
        K = self.K
        W, H = K.width_px, K.height_px
        P = projection_matrix(K, self.near_m, self.far_m)
        V = view_matrix(T_world_cam)
        _, _, rgba, zbuf, seg = pb.getCameraImage(W, H, viewMatrix=gl_list(V), projectionMatrix=gl_list(P),
                                                  physicsClientId=self.client, **self.light.kwargs(pb))
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(H, W, 4)[..., :3].copy()
        depth = zbuffer_to_depth_m(np.asarray(zbuf, dtype=np.float32).reshape(H, W), self.near_m, self.far_m,
                                   max_depth_m=self.max_depth_m)
        seg = np.asarray(seg, dtype=np.int64).reshape(H, W)
        labels = np.where((seg >= 0) & (seg < len(self.geom_label)), self.geom_label[np.clip(seg, 0, len(self.geom_label) - 1)], 0)
        return RenderOutput(rgb=rgb, depth_m=depth, labels=labels.astype(np.int32))

    def render_rgb(self, T_world_cam: F64) -> NDArray[np.uint8]:
        """Only the RGB image (H, W, 3) uint8 of :meth:`render` (no segmentation pass, no depth conversion): the
        ``render(T_world_cam) -> rgb`` of :mod:`byogg.sim.camera_effects`, called at poses between frames."""
        pb = self.pb
        W, H = self.K.width_px, self.K.height_px
        _, _, rgba, _, _ = pb.getCameraImage(W, H, viewMatrix=gl_list(view_matrix(T_world_cam)),
                                             projectionMatrix=gl_list(projection_matrix(self.K, self.near_m, self.far_m)),
                                             flags=pb.ER_NO_SEGMENTATION_MASK, physicsClientId=self.client,
                                             **self.light.kwargs(pb))
        return np.asarray(rgba, dtype=np.uint8).reshape(H, W, 4)[..., :3].copy()

    def close(self) -> None:
        if self.client >= 0:
            self.pb.disconnect(physicsClientId=self.client)
            self.client = -1

    def __enter__(self) -> BulletScene:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()
