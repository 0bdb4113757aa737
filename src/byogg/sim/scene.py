"""Procedural tabletop scenes in MuJoCo: a room, a table, lights and settled objects.

Frames and units: metres, radians. The MuJoCo world ("mj") has z up, the floor at z = 0
and the table centred on the z axis; the user stands on the -y side of the table and
reaches towards +y. Files never see this frame: sequence writers express everything in
the camera frame of frame 0 (docs/design.md, frames).

Building a scene (:func:`build_scene`):

1. draw the room (floor, four walls), the table (top + legs) and their procedural textures;
2. draw the objects (a target and distractors from the catalogue), each in one of its
   stable rest poses with a random yaw, placed without overlap around the target, their
   lowest point 1 mm above the table top;
3. compile, let physics settle them (at least 0.3 s of simulated time, until every object is
   still), then check every object is still on the table and no contact penetrates by more
   than ``max_penetration_m``; retry with fresh draws otherwise. Clutter comes from objects
   standing close together (``min_gap_m`` apart) and hiding each other from the camera;

4. freeze: the settled ``qpos`` is kept and physics is not stepped again.

SynV2 randomisation (the paper's depth dataset): the number of objects, the lights'
direction and intensity (:func:`randomise_lights`), the materials (:func:`randomise_materials`)
and the textures (new ones per scene) are random; the camera's optical-axis direction is
drawn by the dataset generator.

Segmentation ids: the object ids used by renderers and ground-truth files are 1..N in the
order of :attr:`Scene.objects` (the target is id 1); 0 is everything else (table, walls,
floor, nothing).
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from byogg.errors import ConfigError
from byogg.geometry.camera import HANNES_640x480
from byogg.geometry.se3 import make_T
from byogg.sim import textures as tx
from byogg.sim.hand_in_view import HandInView
from byogg.sim.mjspec import add_material, add_texture, load_mujoco, quat_wxyz
from byogg.sim.objects import CATALOGUE, ObjectModel, make_object, object_names
from byogg.sim.render import camera_intrinsic_attributes
from byogg.sim.surfaces import MaterialValues, Surfacer
from byogg.validate import check_int, check_one_of, check_pair, check_positive, check_unit_interval

os.environ.setdefault("MUJOCO_GL", "egl")

__all__ = ["SceneConfig", "SceneObject", "Scene", "build_scene",
           "GROUP_STRUCTURE", "GROUP_OBJECT", "GROUP_TARGET", "CLASS_NONE", "CLASS_TABLE", "CLASS_ROOM", "CLASS_OBJECT",
           # the building steps of build_scene, shared with the trial scene (byogg.sim.trial_scene)
           "add_lights", "light_params", "add_objects", "add_structure", "choose_objects", "label_objects", "lights_info", "new_spec",
           "place_objects", "settle_objects"]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]

GROUP_STRUCTURE = 0  # geom groups: room and table
GROUP_OBJECT = 1  # distractor objects
GROUP_TARGET = 2  # the target object
CLASS_NONE, CLASS_TABLE, CLASS_ROOM, CLASS_OBJECT = 0, 1, 2, 3


@dataclass(frozen=True)
class SceneConfig:
    """How scenes are drawn.

    Attributes:
        n_objects_min: fewest objects on the table (target included).
        n_objects_max: most objects on the table (target included).
        objects: catalogue names the objects are drawn from; empty = the whole ``split``.
        targets: catalogue names the target is drawn from; empty = same as ``objects``.
        split: ``"known"``, ``"unknown"``, ``"paper"`` or ``"all"``, used when ``objects`` is empty.
        table_size_x_m: range of the table width (along x).
        table_size_y_m: range of the table depth (along y, away from the user).
        table_height_m: range of the table-top height above the floor.
        clutter_radius_m: distractors are placed within this distance of the target.
        min_gap_m: least gap between the bounding circles of two placed objects.
        target_y_from_front_m: range of the target's distance from the table's front edge.
        texture_px: side of object textures (the target gets twice this).
        structure_texture_px: side of table / wall / floor textures.
        p_random_colour: probability that an object role gets a random colour instead of its real one.
        settle_time_s: most simulated time to let objects settle.
        settle_speed_mps: objects count as settled when every speed is below this.
        max_penetration_m: largest contact penetration accepted after settling.
        max_tries: scene draws tried before giving up.
        target_upright: put the target in its "upright" rest pose when it has one (as in the user trials).
        shadow_px: shadow-map size.
        msaa_samples: multisampling of the RGB render (0 = off, the default: depth and labels then come from
            exactly the same pixel samples as the colour).
    """

    n_objects_min: int = 1
    n_objects_max: int = 6
    objects: tuple[str, ...] = ()
    targets: tuple[str, ...] = ()
    split: str = "all"
    table_size_x_m: tuple[float, float] = (0.9, 1.6)
    table_size_y_m: tuple[float, float] = (0.6, 1.0)
    table_height_m: tuple[float, float] = (0.70, 0.80)
    clutter_radius_m: float = 0.28
    min_gap_m: float = 0.008
    target_y_from_front_m: tuple[float, float] = (0.18, 0.32)
    texture_px: int = 256
    structure_texture_px: int = 512
    p_random_colour: float = 0.35
    settle_time_s: float = 1.5
    settle_speed_mps: float = 0.004
    max_penetration_m: float = 0.003
    max_tries: int = 8
    target_upright: bool = False
    shadow_px: int = 1024
    msaa_samples: int = 0

    def __post_init__(self) -> None:
        check_int("n_objects_min", self.n_objects_min, min_value=1, max_value=30)
        check_int("n_objects_max", self.n_objects_max, min_value=self.n_objects_min, max_value=30)
        for n in self.objects + self.targets:
            check_one_of("objects", n, CATALOGUE)
        object_names(self.split)  # validates
        for name in ("table_size_x_m", "table_size_y_m", "table_height_m", "target_y_from_front_m"):
            pair = getattr(self, name)
            check_pair(name, pair, lo=0.0)
            check_positive(f"{name}[0]", pair[0])
        check_positive("clutter_radius_m", self.clutter_radius_m)
        check_positive("min_gap_m", self.min_gap_m, allow_zero=True)
        check_int("texture_px", self.texture_px, min_value=16)
        check_int("structure_texture_px", self.structure_texture_px, min_value=16)
        check_unit_interval("p_random_colour", self.p_random_colour)
        for name in ("settle_time_s", "settle_speed_mps", "max_penetration_m"):
            check_positive(name, getattr(self, name))
        check_int("max_tries", self.max_tries, min_value=1)
        check_one_of("msaa_samples", self.msaa_samples, (0, 2, 4, 8))

    def object_pool(self) -> tuple[str, ...]:
        return self.objects or object_names(self.split)

    def target_pool(self) -> tuple[str, ...]:
        return self.targets or self.object_pool()


@dataclass
class SceneObject:
    """An object placed in a scene.

    Attributes:
        id: segmentation id (1..N; the target is 1).
        model: the catalogue object.
        body_id: MuJoCo body id.
        geom_ids: MuJoCo geom ids of its parts.
        rest_pose: name of the rest pose it was dropped in.
        T_mj_obj: (4, 4) pose after settling, MuJoCo world frame.
    """

    id: int
    model: ObjectModel
    body_id: int
    geom_ids: list[int]
    rest_pose: str
    T_mj_obj: F64 = field(default_factory=lambda: np.eye(4))

    @property
    def name(self) -> str:
        return self.model.name

    def aims_mj(self) -> F64:
        """(K, 3) the object's grasp aim points in the MuJoCo world."""
        a = self.model.grasp_aims_obj
        return a @ self.T_mj_obj[:3, :3].T + self.T_mj_obj[:3, 3]

    def vertices_mj(self) -> F64:
        v = self.model.vertices_m
        return v @ self.T_mj_obj[:3, :3].T + self.T_mj_obj[:3, 3]


@dataclass
class Scene:
    """A compiled, settled scene.

    Attributes:
        model: the MuJoCo model (``MjModel``).
        data: its ``MjData`` with the settled state (forward kinematics done).
        objects: placed objects, target first.
        table_top_z_m: height of the table top, MuJoCo world.
        table_size_m: (x, y) table-top size.
        camera_id: id of the eye camera used by renderers.
        geom_label: (ngeom,) int32 object id of every geom (0 = not an object).
        geom_class: (ngeom,) int32 one of CLASS_NONE / CLASS_TABLE / CLASS_ROOM / CLASS_OBJECT.
        info: what was drawn (room, lights, textures), for meta files.
    """

    model: object
    data: object
    objects: list[SceneObject]
    table_top_z_m: float
    table_size_m: tuple[float, float]
    camera_id: int
    geom_label: NDArray[np.int32]
    geom_class: NDArray[np.int32]
    info: dict

    @property
    def target(self) -> SceneObject:
        return self.objects[0]

    def ray(self, origin_m: F64, direction: F64, *, groups: tuple[int, ...] | None = None) -> tuple[float, int]:
        """Cast a ray (MuJoCo world) -> (distance in metres or inf, geom id or -1)."""
        mj = load_mujoco()
        d = np.asarray(direction, dtype=np.float64)
        d = d / np.linalg.norm(d)
        gid = np.array([-1], dtype=np.int32)
        gg = None
        if groups is not None:
            gg = np.zeros(6, np.uint8)
            gg[list(groups)] = 1
        dist = mj.mj_ray(self.model, self.data, np.asarray(origin_m, dtype=np.float64), d, gg, 1, -1, gid)
        return (float(dist) if dist >= 0 else float("inf")), int(gid[0])

    def max_penetration_m(self) -> float:
        """Deepest contact penetration in the settled state (0 when there is none), metres."""
        mj = load_mujoco()
        mj.mj_forward(self.model, self.data)
        n = self.data.ncon
        if n == 0:
            return 0.0
        return float(max(0.0, -min(self.data.contact[i].dist for i in range(n))))


# ----------------------------------------------------------------------------------------------------------
# drawing
# ----------------------------------------------------------------------------------------------------------


def _yaw(angle: float) -> F64:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def choose_objects(cfg: SceneConfig, rng: np.random.Generator, n_objects: int, target: str | None) -> list[str]:
    pool = cfg.object_pool()
    tpool = cfg.target_pool()
    t = target if target is not None else str(rng.choice(tpool))
    others = [n for n in pool if n != t] or list(pool)
    k = n_objects - 1
    picks = list(rng.choice(others, size=k, replace=k > len(others))) if k > 0 else []
    return [t] + [str(p) for p in picks]


def place_objects(models: list[ObjectModel], cfg: SceneConfig, rng: np.random.Generator, table_xy: tuple[float, float],
           top_z: float) -> list[tuple[ObjectModel, str, F64, F64]]:
    """Non-overlapping placements -> [(model, rest pose name, R_mj_obj, p_mj_obj)], target first.

    Objects that find no free spot after a number of tries are left out.
    """
    sx, sy = table_xy
    margin = 0.06
    placed: list[tuple[ObjectModel, str, F64, F64]] = []
    circles: list[tuple[F64, float]] = []
    for i, m in enumerate(models):
        w = np.array([r.weight for r in m.rest_poses], dtype=np.float64)
        if i == 0 and cfg.target_upright and any(r.name == "upright" for r in m.rest_poses):
            w = np.array([1.0 if r.name == "upright" else 0.0 for r in m.rest_poses])
        for _ in range(60):
            rest = m.rest_poses[int(rng.choice(len(w), p=w / w.sum()))]
            R = _yaw(rng.uniform(-np.pi, np.pi)) @ rest.R_table_obj
            v = m.vertices_m @ R.T
            cxy = 0.5 * (v[:, :2].max(0) + v[:, :2].min(0))
            rad = float(np.linalg.norm(v[:, :2] - cxy, axis=1).max())
            if i == 0:
                xy = np.array([rng.uniform(-0.15, 0.15) * sx, -sy / 2 + rng.uniform(*cfg.target_y_from_front_m)])
            else:
                ang = rng.uniform(0, 2 * np.pi)
                dist = rng.uniform(0.0, cfg.clutter_radius_m)
                xy = circles[0][0] + dist * np.array([np.cos(ang), np.sin(ang)])
            if abs(xy[0]) + rad > sx / 2 - margin or abs(xy[1]) + rad > sy / 2 - margin:
                continue
            if any(np.linalg.norm(xy - c) < rad + r + cfg.min_gap_m for c, r in circles):
                continue
            z = top_z + 0.001 - float(v[:, 2].min())
            placed.append((m, rest.name, R, np.array([xy[0] - cxy[0], xy[1] - cxy[1], z])))
            circles.append((xy, rad))
            break
        else:
            if i == 0:
                raise ConfigError(f"scene: the target {m.name} does not fit on a {sx:.2f} x {sy:.2f} m table")
    return placed


def _part_volume(mesh) -> float:
    """Volume enclosed by a closed part mesh (m^3), for splitting an object's mass over its parts."""
    v, f = mesh.vertices_m, mesh.faces
    vol = abs(float(np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum()) / 6.0)
    return max(vol, 1e-8)


def _colour_for(hint, rng: np.random.Generator, p_random: float) -> NDArray[np.float32]:
    if hint.hue is not None and rng.random() >= p_random:
        return tx.random_colour(rng, hue=hint.hue, sat=hint.sat, val=hint.val)
    if hint.hue is None and rng.random() >= p_random:
        return tx.random_colour(rng, sat=hint.sat, val=hint.val)
    return tx.random_colour(rng)


def _tint(rng: np.random.Generator) -> NDArray[np.float64]:
    """A light colour from warm (about 2700 K) to cool (about 7500 K)."""
    t = rng.uniform(0, 1)
    warm, cool = np.array([1.0, 0.82, 0.64]), np.array([0.82, 0.9, 1.0])
    return (1 - t) * warm + t * cool


def light_params(rng: np.random.Generator, centre: F64, n_lights: int) -> list[dict]:
    """Random lights: a shadow-casting key spot light, fills without shadows."""
    out = []
    for k in range(n_lights):
        el = np.deg2rad(rng.uniform(35, 85) if k == 0 else rng.uniform(20, 80))
        az = rng.uniform(-np.pi, np.pi)
        r = rng.uniform(1.0, 2.0)
        pos = centre + r * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        aim = centre + np.array([rng.normal(0, 0.15), rng.normal(0, 0.15), 0.0])
        d = aim - pos
        d /= np.linalg.norm(d)
        inten = rng.uniform(0.6, 1.2) if k == 0 else rng.uniform(0.1, 0.4)
        out.append({
            "pos": pos, "dir": d, "diffuse": inten * _tint(rng), "specular": rng.uniform(0.1, 0.5) * np.ones(3),
            "castshadow": k == 0, "cutoff_deg": rng.uniform(45, 80), "exponent": rng.uniform(1, 12),
        })
    return out


def new_spec(cfg: SceneConfig, rng: np.random.Generator, size_wh: tuple[int, int]) -> tuple:
    """An empty MjSpec with the physics and visual settings of every scene."""
    mj = load_mujoco()
    spec = mj.MjSpec()
    spec.modelname = "byogg_tabletop"
    spec.option.timestep = 0.002
    spec.option.integrator = mj.mjtIntegrator.mjINT_IMPLICITFAST
    spec.stat.extent = 1.0  # near/far planes and shadows scale with this
    spec.visual.global_.offwidth = max(int(size_wh[0]), 64)
    spec.visual.global_.offheight = max(int(size_wh[1]), 64)
    spec.visual.quality.shadowsize = cfg.shadow_px
    spec.visual.quality.offsamples = cfg.msaa_samples
    spec.visual.map.znear = 0.002  # 2 mm: the camera ends 1-3 cm from the target
    spec.visual.map.zfar = 8.0
    spec.visual.map.haze = 0.0
    spec.visual.headlight.active = 1
    amb = rng.uniform(0.2, 0.4)
    spec.visual.headlight.ambient = [amb] * 3
    spec.visual.headlight.diffuse = [0.0] * 3  # no light moving with the camera (brightness constancy)
    spec.visual.headlight.specular = [0.0] * 3
    return spec, {"ambient": amb}


def add_structure(spec, cfg: SceneConfig, rng: np.random.Generator, sx: float, sy: float, top_z: float,
                  surfaces: Surfacer | None = None) -> tuple:
    """Floor, four walls and a table (restyled by ``surfaces``) -> (geom names with classes, room, texture kinds)."""
    mj = load_mujoco()
    S = cfg.structure_texture_px
    kinds = {
        "floor": str(rng.choice(["tiles", "wood", "marble", "fabric"])),
        "wall": str(rng.choice(["plaster", "plaster", "tiles", "wood", "fabric", "marble"])),
        "table": str(rng.choice(["wood", "wood", "marble", "fabric", "plaster", "tiles"])),
    }
    tile_m = {"floor": (0.4, 1.2), "wall": (0.3, 1.0), "table": (0.25, 0.6)}
    shine = {"floor": ((0.05, 0.4), (0.1, 0.5)), "wall": ((0.0, 0.2), (0.0, 0.3)), "table": ((0.05, 0.5), (0.1, 0.6))}
    for part, kind in kinds.items():
        img = tx.random_texture(kind, S, rng)
        rep = 1 / rng.uniform(*tile_m[part])
        mat = MaterialValues(img, (rep, rep), rng.uniform(*shine[part][0]), rng.uniform(*shine[part][1]))
        if surfaces is not None and part == "table":
            mat = surfaces.table(mat, S)
        add_texture(spec, f"tex_{part}", mat.image)
        add_material(spec, f"mat_{part}", f"tex_{part}", repeat=mat.repeat, uniform=True, specular=mat.specular,
                     shininess=mat.shininess, reflectance=mat.reflectance)
    wb = spec.worldbody
    geoms: list[tuple[str, int]] = []

    def geom(name: str, cls: int, **kw):
        g = wb.add_geom(name=name, **kw)
        g.group = GROUP_STRUCTURE
        geoms.append((name, cls))
        return g

    geom("floor", CLASS_ROOM, type=mj.mjtGeom.mjGEOM_PLANE, size=[4, 4, 0.1], material="mat_floor")
    back = sy / 2 + rng.uniform(0.15, 1.2)
    side = sx / 2 + rng.uniform(0.3, 1.5)
    front = sy / 2 + rng.uniform(1.2, 2.2)
    wall_h = 1.4
    for nm, pos, size in [
        ("wall_back", [0, back + 0.05, wall_h], [side + 0.1, 0.05, wall_h]),
        ("wall_front", [0, -front - 0.05, wall_h], [side + 0.1, 0.05, wall_h]),
        ("wall_left", [-side - 0.05, (back - front) / 2, wall_h], [0.05, (back + front) / 2 + 0.1, wall_h]),
        ("wall_right", [side + 0.05, (back - front) / 2, wall_h], [0.05, (back + front) / 2 + 0.1, wall_h]),
    ]:
        geom(nm, CLASS_ROOM, type=mj.mjtGeom.mjGEOM_BOX, pos=pos, size=size, material="mat_wall")
    th = 0.015
    geom("table_top", CLASS_TABLE, type=mj.mjtGeom.mjGEOM_BOX, pos=[0, 0, top_z - th], size=[sx / 2, sy / 2, th],
         material="mat_table", friction=[0.9, 0.005, 0.0002])
    leg = 0.025
    for ix in (-1, 1):
        for iy in (-1, 1):
            geom(f"table_leg_{ix}_{iy}", CLASS_TABLE, type=mj.mjtGeom.mjGEOM_BOX,
                 pos=[ix * (sx / 2 - 0.06), iy * (sy / 2 - 0.06), (top_z - 2 * th) / 2],
                 size=[leg, leg, (top_z - 2 * th) / 2], material="mat_table")
    return geoms, {"back_m": back, "side_m": side, "front_m": front}, kinds


def add_lights(spec, rng: np.random.Generator, centre: F64) -> None:
    mj = load_mujoco()
    for k, L in enumerate(light_params(rng, centre, int(rng.integers(1, 4)))):
        li = spec.worldbody.add_light(name=f"light{k}", pos=L["pos"].tolist(), dir=L["dir"].tolist())
        li.type = mj.mjtLightType.mjLIGHT_SPOT
        li.castshadow = bool(L["castshadow"])
        li.diffuse = L["diffuse"].tolist()
        li.specular = L["specular"].tolist()
        li.ambient = [0.0, 0.0, 0.0]
        li.cutoff = float(L["cutoff_deg"])
        li.exponent = float(L["exponent"])


def add_objects(spec, cfg: SceneConfig, rng: np.random.Generator, placements,
                surfaces: Surfacer | None = None) -> list[dict]:
    """One free body per placed object: textured mesh parts (restyled by ``surfaces``) colliding as convex hulls."""
    mj = load_mujoco()
    info = []
    for k, (m, _rest, R, p) in enumerate(placements):
        px = cfg.texture_px * (2 if k == 0 else 1)  # the camera ends a few cm from the target: more texels
        for role, hint in m.materials.items():
            kind = str(rng.choice(hint.kinds))
            img = tx.random_texture(kind, px, rng, base=_colour_for(hint, rng, cfg.p_random_colour))
            mat = MaterialValues(img, (hint.texrepeat, hint.texrepeat), rng.uniform(*hint.specular),
                                 rng.uniform(*hint.shininess))
            if surfaces is not None:
                mat = surfaces.obj(k, role, mat, px)
            add_texture(spec, f"tex_o{k}_{role}", mat.image)
            add_material(spec, f"mat_o{k}_{role}", f"tex_o{k}_{role}", repeat=mat.repeat, specular=mat.specular,
                         shininess=mat.shininess, reflectance=mat.reflectance)
            info.append({"object": k + 1, "role": role, "texture": kind})
        body = spec.worldbody.add_body(name=f"obj{k}", pos=p.tolist(), quat=quat_wxyz(R))
        j = body.add_freejoint()
        j.damping = [0.002, 0.002, 0.002]
        vols = [_part_volume(part.mesh) for part in m.parts]
        for jp, part in enumerate(m.parts):
            me = spec.add_mesh(name=f"mesh_o{k}_{jp}")
            me.uservert = part.mesh.vertices_m.ravel().tolist()
            me.userface = part.mesh.faces.ravel().tolist()
            me.usertexcoord = part.mesh.uv.ravel().tolist()
            me.inertia = mj.mjtMeshInertia.mjMESH_INERTIA_CONVEX
            g = body.add_geom(name=f"o{k}_g{jp}", type=mj.mjtGeom.mjGEOM_MESH, meshname=me.name,
                              material=f"mat_o{k}_{part.role}")
            g.group = GROUP_TARGET if k == 0 else GROUP_OBJECT
            g.mass = max(m.mass_kg * vols[jp] / sum(vols), 1e-3)
            g.condim = 6  # with rolling friction: balls and cans come to rest
            g.friction = [0.9, 0.005, 0.0005]
            g.solref = [0.004, 1.0]  # stiff contacts: sub-millimetre penetration
    return info


def settle_objects(model, data, cfg: SceneConfig, dof_index: NDArray[np.int64] | None = None) -> int:
    """Step physics until every object is still (or ``settle_time_s``); returns the steps taken.

    ``dof_index`` (K, 6): the velocity entries of the K free bodies to watch (default: all of
    ``qvel``, when every joint is an object's free joint).
    """
    mj = load_mujoco()
    mj.mj_forward(model, data)
    steps = int(cfg.settle_time_s / model.opt.timestep)
    i = 0
    for i in range(steps):
        mj.mj_step(model, data)
        if i >= 150 and i % 25 == 0:  # at least 0.3 s of simulated time
            v = data.qvel.reshape(-1, 6) if dof_index is None else data.qvel[dof_index]
            speed = np.linalg.norm(v[:, :3], axis=1) + 0.05 * np.linalg.norm(v[:, 3:], axis=1)
            if speed.size == 0 or float(speed.max()) < cfg.settle_speed_mps:
                break
    data.qvel[:] = 0.0
    mj.mj_forward(model, data)
    return i + 1


def build_scene(cfg: SceneConfig, rng: np.random.Generator, *, intrinsics=None, target: str | None = None,
                n_objects: int | None = None, size_wh: tuple[int, int] = (640, 480), surfaces: Surfacer | None = None,
                hand: HandInView | None = None) -> Scene:
    """Draw, compile and settle a tabletop scene.

    Args:
        cfg: what to draw.
        rng: the only source of randomness.
        intrinsics: :class:`byogg.geometry.camera.Intrinsics` of the eye camera (MuJoCo's camera gets exactly
            this K, see :mod:`byogg.sim.render`); None = Hannes 640x480.
        target: catalogue name of the target (None: drawn from ``cfg.target_pool()``).
        n_objects: number of objects including the target (None: drawn in ``cfg``'s range).
        size_wh: largest image size renderers will ask for.
        surfaces: restyles the table and the objects (:mod:`byogg.sim.surfaces`; its own generator, so the
            scene is otherwise the same); info["surfaces"] says what was drawn.
        hand: parts of the hand in view (:mod:`byogg.sim.hand_in_view`; its own generator); info["hand"].

    Returns:
        The settled :class:`Scene` (target = ``objects[0]``, id 1).

    Raises:
        ConfigError: bad names, or no valid scene in ``cfg.max_tries`` draws.
    """
    K = intrinsics or HANNES_640x480
    size_wh = (max(size_wh[0], K.width_px), max(size_wh[1], K.height_px))
    last_reason = ""
    for attempt in range(cfg.max_tries):
        n = int(n_objects) if n_objects is not None else int(rng.integers(cfg.n_objects_min, cfg.n_objects_max + 1))
        models = [make_object(nm) for nm in choose_objects(cfg, rng, n, target)]
        sx, sy = rng.uniform(*cfg.table_size_x_m), rng.uniform(*cfg.table_size_y_m)
        top_z = rng.uniform(*cfg.table_height_m)
        placements = place_objects(models, cfg, rng, (sx, sy), top_z)
        spec, info = new_spec(cfg, rng, size_wh)
        structure, room, tex_kinds = add_structure(spec, cfg, rng, sx, sy, top_z, surfaces)
        add_lights(spec, rng, np.array([0.0, placements[0][3][1], top_z]))
        cam = spec.worldbody.add_camera(name="eye", pos=[0, -sy / 2 - 0.3, top_z + 0.3])  # posed per frame
        for key, val in camera_intrinsic_attributes(K).items():
            setattr(cam, key, val)
        obj_tex = add_objects(spec, cfg, rng, placements, surfaces)
        extra = {} if surfaces is None else {"surfaces": surfaces.info()}
        if hand is not None:
            extra["hand"] = hand.add_to_spec(spec)
        model = spec.compile()
        data = load_mujoco().MjData(model)
        steps = settle_objects(model, data, cfg)
        # ---- objects, labels, checks
        geom_label, geom_class, objs, fell = label_objects(model, data, structure, placements, top_z, sx, sy)
        if hand is not None:
            hand.bind(model, geom_label)
        ok = fell is None
        if fell is not None:
            last_reason = fell
        scene = Scene(model=model, data=data, objects=objs, table_top_z_m=float(top_z), table_size_m=(float(sx), float(sy)),
                      camera_id=int(model.camera("eye").id), geom_label=geom_label, geom_class=geom_class,
                      info={"room": room, "textures": tex_kinds, "object_textures": obj_tex,
                            "lights": lights_info(model), "settle_steps": steps, **info, **extra})
        if ok:
            pen = scene.max_penetration_m()
            if pen > cfg.max_penetration_m:
                ok = False
                last_reason = f"contact penetration {pen * 1000:.1f} mm"
        if ok:
            log.debug("scene: %d objects (%s) after %d tries", len(objs), ", ".join(o.name for o in objs), attempt + 1)
            return scene
        log.debug("scene draw %d rejected: %s", attempt, last_reason)
    raise ConfigError(f"scene: no valid scene in {cfg.max_tries} draws (last: {last_reason})")


def label_objects(model, data, structure, placements, top_z: float, sx: float, sy: float):
    """Segmentation ids and classes of every geom, the settled :class:`SceneObject` s, and why the draw fails.

    Returns:
        ``(geom_label (ngeom,), geom_class (ngeom,), objects, reason)``; ``reason`` is None unless an
        object fell off the table (below its top, or beyond its edges by more than 2 cm).
    """
    geom_label = np.zeros(model.ngeom, np.int32)
    geom_class = np.zeros(model.ngeom, np.int32)
    for name, cls in structure:
        geom_class[model.geom(name).id] = cls
    objs: list[SceneObject] = []
    reason = None
    for k, (m, rest_name, _, _) in enumerate(placements):
        bid = model.body(f"obj{k}").id
        gids = [int(g) for g in np.nonzero(model.geom_bodyid == bid)[0]]
        geom_label[gids] = k + 1
        geom_class[gids] = CLASS_OBJECT
        T = make_T(data.xmat[bid].reshape(3, 3), data.xpos[bid])
        so = SceneObject(id=k + 1, model=m, body_id=bid, geom_ids=gids, rest_pose=rest_name, T_mj_obj=T)
        v = so.vertices_mj()
        if v[:, 2].min() < top_z - 0.01 or np.abs(v[:, 0]).max() > sx / 2 + 0.02 or np.abs(v[:, 1]).max() > sy / 2 + 0.02:
            reason = f"{m.name} fell off the table"
        objs.append(so)
    return geom_label, geom_class, objs, reason


def lights_info(model) -> list[dict]:
    return [{"pos_mj": model.light_pos[i].tolist(), "dir_mj": model.light_dir[i].tolist(),
             "diffuse": model.light_diffuse[i].tolist(), "castshadow": bool(model.light_castshadow[i])}
            for i in range(model.nlight)]
