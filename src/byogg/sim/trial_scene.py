"""Tabletop scenes with the simulated Hannes hand in them (the closed-loop trials' world).

The scene is drawn exactly like :func:`byogg.sim.scene.build_scene` (room, table, lights, the
target in its upright pose, settled objects, the same building blocks and checks), with the hand
of :mod:`byogg.sim.hannes_mjcf` added before compiling: its forearm waits high above the table
while the objects settle. The scene's camera is the hand's palm camera (``Scene.camera_id``), so
:class:`byogg.sim.render.SceneRenderer` renders what the hand sees; a fixed ``observer`` camera
looks at the table for videos.
"""

from __future__ import annotations

import logging
import os
from dataclasses import replace

import numpy as np

from byogg.errors import ConfigError, require_package
from byogg.geometry.camera import Intrinsics
from byogg.hand.hannes import HannesHand
from byogg.sim.hannes_mjcf import HannesMjcfConfig, SimHannes, add_hannes
from byogg.sim.objects import make_object
from byogg.sim.render import camera_intrinsic_attributes
from byogg.sim.scene import (
    Scene,
    SceneConfig,
    add_lights,
    add_objects,
    add_structure,
    choose_objects,
    label_objects,
    lights_info,
    new_spec,
    place_objects,
    settle_objects,
)

os.environ.setdefault("MUJOCO_GL", "egl")

__all__ = ["OBSERVER_K", "build_trial_scene", "observer_scene"]

log = logging.getLogger(__name__)

#: intrinsics of the fixed observer camera (videos)
OBSERVER_K = Intrinsics(fx=390.0, fy=390.0, cx=239.5, cy=179.5, width_px=480, height_px=360)


def _settle_objects(model, data, cfg: SceneConfig) -> int:
    """Step until the objects' free joints are still (the hand's joints are ignored)."""
    mj = require_package("mujoco", "sim")
    free = [
        int(model.jnt_dofadr[j])
        for j in range(model.njnt)
        if model.jnt_type[j] == mj.mjtJoint.mjJNT_FREE and not model.joint(j).name.startswith("hannes_")
    ]
    idx = np.array([[a + k for k in range(6)] for a in free], dtype=np.int64).reshape(-1, 6)
    return settle_objects(model, data, cfg, idx)


def build_trial_scene(
    cfg: SceneConfig,
    rng: np.random.Generator,
    *,
    intrinsics: Intrinsics,
    target: str,
    n_objects: int,
    hand: HannesHand,
    hand_cfg: HannesMjcfConfig,
) -> tuple[Scene, SimHannes]:
    """Draw, compile and settle a tabletop with the hand in it.

    Args:
        cfg: what to draw (``target_upright`` is forced on, as in the user trials).
        rng: the only source of randomness.
        intrinsics: the palm camera's K (the pipeline's resolution).
        target: catalogue name of the target.
        n_objects: objects on the table, target included.
        hand: the Hannes model (limits, camera mount).
        hand_cfg: the simulated hand.

    Returns:
        ``(scene, sim_hand)``; ``scene.camera_id`` is the palm camera.

    Raises:
        ConfigError: no valid scene in ``cfg.max_tries`` draws.
    """
    cfg = replace(cfg, target_upright=True)
    K = intrinsics
    size = (max(K.width_px, OBSERVER_K.width_px), max(K.height_px, OBSERVER_K.height_px))
    reason = ""
    for _attempt in range(cfg.max_tries):
        scene, sim, rejected = _draw_scene(cfg, rng, K, size, target, n_objects, hand, hand_cfg)
        if rejected is None:
            return scene, sim
        reason = rejected
        log.debug("trial scene rejected: %s", reason)
    raise ConfigError(f"trial scene: no valid scene in {cfg.max_tries} draws (last: {reason})")


def _draw_scene(
    cfg: SceneConfig,
    rng: np.random.Generator,
    K: Intrinsics,
    size: tuple[int, int],
    target: str,
    n_objects: int,
    hand: HannesHand,
    hand_cfg: HannesMjcfConfig,
) -> tuple[Scene, SimHannes, str | None]:
    """One draw of :func:`build_trial_scene`: ``(scene, sim_hand, why it is rejected; None: accepted)``."""
    mj = require_package("mujoco", "sim")
    models = [make_object(nm) for nm in choose_objects(cfg, rng, n_objects, target)]
    sx, sy = rng.uniform(*cfg.table_size_x_m), rng.uniform(*cfg.table_size_y_m)
    top_z = rng.uniform(*cfg.table_height_m)
    placements = place_objects(models, cfg, rng, (sx, sy), top_z)
    spec, info = new_spec(cfg, rng, size)
    # grasping: elliptic friction cones with a high impedance ratio (no creep of held objects)
    spec.option.cone = mj.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    structure, room, kinds = add_structure(spec, cfg, rng, sx, sy, top_z)
    centre = np.array([0.0, placements[0][3][1], top_z])
    add_lights(spec, rng, centre)
    obs = spec.worldbody.add_camera(name="observer", pos=[0.75, placements[0][3][1] - 0.75, top_z + 0.55])
    obs.mode = mj.mjtCamLight.mjCAMLIGHT_TARGETBODY
    obj_tex = add_objects(spec, cfg, rng, placements)
    obs.targetbody = "obj0"
    for key, val in camera_intrinsic_attributes(OBSERVER_K).items():
        setattr(obs, key, val)
    add_hannes(spec, hand.config, hand_cfg, K)
    model = spec.compile()
    data = mj.MjData(model)
    sim = SimHannes(model, data, hand, hand_cfg)
    steps = _settle_objects(model, data, cfg)
    geom_label, geom_class, objs, fell = label_objects(model, data, structure, placements, top_z, sx, sy)
    scene = Scene(
        model=model,
        data=data,
        objects=objs,
        table_top_z_m=float(top_z),
        table_size_m=(float(sx), float(sy)),
        camera_id=sim.cam_id,
        geom_label=geom_label,
        geom_class=geom_class,
        info={
            "room": room,
            "textures": kinds,
            "object_textures": obj_tex,
            "lights": lights_info(model),
            "settle_steps": steps,
            **info,
        },
    )
    if fell is not None:
        return scene, sim, fell
    pen = _max_object_penetration(model, data, sim)
    if pen > cfg.max_penetration_m:
        return scene, sim, f"contact penetration {pen * 1000:.1f} mm"
    return scene, sim, None


def _max_object_penetration(model, data, sim: SimHannes) -> float:
    worst = 0.0
    for i in range(data.ncon):
        c = data.contact[i]
        if sim.is_hand_geom(int(c.geom1)) or sim.is_hand_geom(int(c.geom2)):
            continue
        worst = max(worst, -float(c.dist))
    return worst


def observer_scene(scene: Scene) -> Scene:
    """The same scene seen by the fixed ``observer`` camera (for videos)."""
    return replace(scene, camera_id=int(scene.model.camera("observer").id))
