"""The open simulated hand alone: its compiled model at the home pre-shape and the box that holds it.

The box (:func:`open_hand_envelope_m`) is what the grasp generator keeps off the table
(:attr:`byogg.grasp.AntipodalConfig.hand_envelope_m`); it is measured in the grasp frame ``H``
(origin G, closing axis x, approach z; :func:`byogg.sim.hannes_mjcf.grasp_frame_in_ee`), metres.
"""

from __future__ import annotations

import numpy as np

from byogg.geometry.camera import HANNES_640x480
from byogg.hand.hannes import HannesHand
from byogg.sim.hannes_mjcf.build import add_hannes
from byogg.sim.hannes_mjcf.config import HannesMjcfConfig
from byogg.sim.hannes_mjcf.runtime import SimHannes
from byogg.sim.mjspec import load_mujoco

__all__ = ["open_hand_model", "open_hand_envelope_m"]


def open_hand_model(hand: HannesHand, cfg: HannesMjcfConfig, extra=None):
    """The hand alone, compiled and posed at its home pre-shape (fingers at ``home_fingers_cmd``, thumb at
    ``home_thumb``), kinematics only: ``(model, data, SimHannes)``. ``extra(spec)`` may add to the world first."""
    mj = load_mujoco()
    spec = mj.MjSpec()
    add_hannes(spec, hand.config, cfg, HANNES_640x480)
    if extra is not None:
        extra(spec)
    model = spec.compile()
    data = mj.MjData(model)
    sim = SimHannes(model, data, hand, cfg)
    sim.set_thumb(cfg.home_thumb)
    sim.set_fingers_cmd(hand.config.home_fingers_cmd)
    sim.reset_joints()
    mj.mj_forward(model, data)
    return model, data, sim


def open_hand_envelope_m(hand: HannesHand, cfg: HannesMjcfConfig) -> tuple[float, float, float, float]:
    """The box that holds the open simulated hand, in its grasp frame: ``(half_x, half_y, z_from, z_to)``.

    Measured on the compiled hand at its home pre-shape (fingers at ``home_fingers_cmd``, thumb at
    ``home_thumb``: how the hand approaches), over its collision geoms (capsules exactly, boxes by their
    corners, anything else by its bounding box), in the grasp frame ``H`` (origin G, closing axis x, approach
    z; :func:`grasp_frame_in_ee`). ``half_x`` is taken over both sides (a grasp may put the fingers on either),
    ``half_y`` likewise. This is what :attr:`byogg.grasp.AntipodalConfig.hand_envelope_m` takes: with it the
    grasp generator keeps this hand, not only its box gripper, off the table.
    """
    mj = load_mujoco()
    model, data, sim = open_hand_model(hand, cfg)
    T = sim.T_mj_grasp()
    R, G = T[:3, :3], T[:3, 3]
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
    for g in sim.geom_ids:
        Rg = data.geom_xmat[g].reshape(3, 3)
        size = model.geom_size[g]
        if model.geom_type[g] == mj.mjtGeom.mjGEOM_CAPSULE:  # segment +- radius
            ends = data.geom_xpos[g] + np.outer([-size[1], size[1]], Rg[:, 2])
            loc = (ends - G) @ R
            lo, hi = np.minimum(lo, loc.min(0) - size[0]), np.maximum(hi, loc.max(0) + size[0])
            continue
        if model.geom_type[g] == mj.mjtGeom.mjGEOM_BOX:
            centre, half = np.zeros(3), size[:3]
        else:
            centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        corners = data.geom_xpos[g] + (centre + signs * half) @ Rg.T
        loc = (corners - G) @ R
        lo, hi = np.minimum(lo, loc.min(0)), np.maximum(hi, loc.max(0))
    return (
        round(float(max(-lo[0], hi[0])), 4),
        round(float(max(-lo[1], hi[1])), 4),
        round(float(lo[2]), 4),
        round(float(hi[2]), 4),
    )
