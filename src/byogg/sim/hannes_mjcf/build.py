"""The simulated Hannes hand as MuJoCo model elements: forearm, 2R wrist, palm camera, fingers, thumb.

:func:`add_hannes` adds the hand to an ``MjSpec`` (the scene's, before it is compiled); the
elements are created in a fixed order (forearm and wrist, palm camera, grip, fingers, thumb,
actuators), so the compiled ids are the same for the same config. Joint ranges are in degrees
(MJCF's default); everything else in metres, kilograms, radians.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from byogg.geometry.camera import Intrinsics
from byogg.hand.hannes import HannesConfig, rotation_from_intrinsic_euler_zyx_deg
from byogg.sim.hannes_mjcf.config import HAND_GROUP, PREFIX, HannesMjcfConfig, grasp_frame_in_ee
from byogg.sim.mjspec import load_mujoco, quat_wxyz
from byogg.sim.render import R_MJCAM_CV, camera_intrinsic_attributes

__all__ = ["add_hannes"]

P = PREFIX


def add_hannes(spec: Any, hand: HannesConfig, cfg: HannesMjcfConfig, K: Intrinsics) -> None:
    """Add the forearm, wrist, hand, palm camera, actuators and the finger coupling to an ``MjSpec``.

    Names start with ``hannes_``; the forearm is a mocap body parked at ``cfg.park_m``.
    """
    mj = load_mujoco()
    spec.compiler.degree = True  # joint ranges below are in degrees (MJCF's default)
    ee = _add_forearm_and_wrist(spec, mj, hand, cfg)
    _add_palm_camera(ee, hand, K)
    hb, contact = _add_grip(ee, mj, hand, cfg)
    _add_fingers(spec, mj, hb, cfg, contact)
    _add_thumb(mj, hb, cfg, contact)
    _add_actuators(spec, mj, cfg)


def _add_forearm_and_wrist(spec: Any, mj: Any, hand: HannesConfig, cfg: HannesMjcfConfig) -> Any:
    """The mocap forearm target, the forearm welded to it, the PS and FE wrist joints -> the hand (ee) body."""
    spec.worldbody.add_body(name=P + "forearm_target", pos=list(cfg.park_m), mocap=True)
    # the forearm is a free body welded to the mocap target: it moves with real velocities, so contacts
    # (friction) see the motion (a mocap body teleports and drags nothing)
    fore = spec.worldbody.add_body(name=P + "forearm", pos=list(cfg.park_m))
    fore.add_freejoint(name=P + "forearm_free")
    fore.gravcomp = 1.0
    shell = dict(contype=0, conaffinity=0, group=HAND_GROUP, rgba=[0.25, 0.25, 0.28, 1.0])
    fore.add_geom(
        name=P + "forearm_shell",
        type=mj.mjtGeom.mjGEOM_CAPSULE,
        size=[0.03, 0.0, 0.0],
        fromto=[0, -0.20, 0, 0, -0.02, 0],
        mass=1.0,
        **shell,
    )
    weld = spec.add_equality(
        name=P + "forearm_weld", type=mj.mjtEq.mjEQ_WELD, name1=P + "forearm", name2=P + "forearm_target"
    )
    weld.objtype = mj.mjtObj.mjOBJ_BODY
    weld.solref = [0.01, 1.0]
    ps = fore.add_body(name=P + "ps")
    ps.add_joint(
        name=P + "wps",
        type=mj.mjtJoint.mjJNT_HINGE,
        axis=[0, 1, 0],
        pos=[0, 0, 0],
        range=list(hand.wps_limits_deg),
        limited=mj.mjtLimited.mjLIMITED_TRUE,
        damping=0.5,
        armature=0.01,
    )
    ps.add_geom(name=P + "wrist_shell", type=mj.mjtGeom.mjGEOM_SPHERE, size=[0.028, 0, 0], mass=0.05, **shell)
    ps.gravcomp = 1.0
    fe = ps.add_body(name=P + "fe", pos=[0.0, hand.L1_m, 0.0])
    fe.add_joint(
        name=P + "wfe",
        type=mj.mjtJoint.mjJNT_HINGE,
        axis=[0, 0, -1],
        pos=[0, 0, 0],
        range=list(hand.wfe_limits_deg),
        limited=mj.mjtLimited.mjLIMITED_TRUE,
        damping=0.5,
        armature=0.01,
    )
    fe.add_geom(
        name=P + "fe_shell",
        type=mj.mjtGeom.mjGEOM_CAPSULE,
        size=[0.022, 0, 0],
        fromto=[0, 0.0, 0, 0, hand.L2_m - 0.03, 0],
        mass=0.05,
        **shell,
    )
    fe.gravcomp = 1.0
    ee = fe.add_body(name=P + "hand", pos=[0.0, hand.L2_m, 0.0])
    ee.gravcomp = 1.0
    return ee


def _add_palm_camera(ee: Any, hand: HannesConfig, K: Intrinsics) -> None:
    """The palm camera at ``T_ee_cam`` (OpenCV frame -> MuJoCo camera frame), rendering exactly with ``K``."""
    R_ee_cam = rotation_from_intrinsic_euler_zyx_deg(*hand.eul_e2c_deg)
    cam = ee.add_camera(name=P + "palm_cam", pos=list(hand.t_e2c_m), quat=quat_wxyz(R_ee_cam @ R_MJCAM_CV))
    for key, val in camera_intrinsic_attributes(K).items():
        setattr(cam, key, val)


def _add_grip(ee: Any, mj: Any, hand: HannesConfig, cfg: HannesMjcfConfig) -> tuple[Any, dict]:
    """The grasp frame H (a body with the grasp-centre site) and the palm -> ``(grip body, contact attributes)``."""
    T_ee_H = grasp_frame_in_ee(hand, cfg)
    hb = ee.add_body(name=P + "grip", pos=T_ee_H[:3, 3].tolist(), quat=quat_wxyz(T_ee_H[:3, :3]))
    hb.gravcomp = 1.0
    hb.add_site(name=P + "grasp_centre", pos=[0, 0, 0], size=[0.004, 0, 0], group=HAND_GROUP)
    # contype 2 / conaffinity 1: the hand touches the world (contype 1) but not itself
    contact = dict(
        friction=list(cfg.friction),
        condim=cfg.condim,
        solref=list(cfg.solref),
        solimp=list(cfg.solimp),
        group=HAND_GROUP,
        contype=2,
        conaffinity=1,
    )
    m_palm = 0.5 * cfg.hand_mass_kg
    px, py, pz = cfg.palm_half_m
    z_palm = -cfg.grasp_depth_m
    hb.add_geom(
        name=P + "palm",
        type=mj.mjtGeom.mjGEOM_BOX,
        size=[px, py, pz],
        pos=[0, 0, z_palm - pz],
        mass=m_palm,
        rgba=[0.15, 0.15, 0.17, 1.0],
        **contact,
    )
    return hb, contact


def _add_fingers(spec: Any, mj: Any, hb: Any, cfg: HannesMjcfConfig, contact: dict) -> None:
    """Four two-phalanx fingers on +x_H, each distal joint coupled to its MCP, on one tendon (a differential)."""
    z_palm = -cfg.grasp_depth_m
    m_finger = 0.3 * cfg.hand_mass_kg / 8.0
    L1, L2 = cfg.finger_lengths_m
    r = cfg.finger_radius_m
    hx = cfg.finger_hinge_x_m
    ys = (np.arange(4) - 1.5) * cfg.finger_spacing_m
    tendon = spec.add_tendon(name=P + "fingers")
    for i, y in enumerate(ys):
        prox = hb.add_body(name=P + f"finger{i}_prox", pos=[hx, float(y), z_palm + r])
        prox.gravcomp = 1.0
        prox.add_joint(
            name=P + f"mcp{i}",
            type=mj.mjtJoint.mjJNT_HINGE,
            axis=[0, -1, 0],
            range=[cfg.finger_open_deg - 5, cfg.finger_closed_deg + 25],
            limited=mj.mjtLimited.mjLIMITED_TRUE,
            damping=0.02,
            armature=0.001,
        )
        prox.add_geom(
            name=P + f"finger{i}_prox",
            type=mj.mjtGeom.mjGEOM_CAPSULE,
            size=[r, 0, 0],
            fromto=[0, 0, 0, 0, 0, L1],
            mass=m_finger,
            rgba=[0.2, 0.2, 0.22, 1.0],
            **contact,
        )
        dist = prox.add_body(name=P + f"finger{i}_distal", pos=[0, 0, L1])
        dist.gravcomp = 1.0
        dist.add_joint(
            name=P + f"pip{i}",
            type=mj.mjtJoint.mjJNT_HINGE,
            axis=[0, -1, 0],
            range=[-5.0, cfg.distal_coupling * (cfg.finger_closed_deg + 25 - cfg.finger_open_deg) + 1],
            limited=mj.mjtLimited.mjLIMITED_TRUE,
            damping=0.02,
            armature=0.001,
        )
        dist.add_geom(
            name=P + f"finger{i}_dist",
            type=mj.mjtGeom.mjGEOM_CAPSULE,
            size=[0.9 * r, 0, 0],
            fromto=[0, 0, 0, 0, 0, L2 - 0.9 * r],
            mass=m_finger,
            rgba=[0.2, 0.2, 0.22, 1.0],
            **contact,
        )
        eq = spec.add_equality(
            name=P + f"coupling{i}", type=mj.mjtEq.mjEQ_JOINT, name1=P + f"pip{i}", name2=P + f"mcp{i}"
        )
        # pip = coupling * (mcp - open): the open finger is straight
        eq.data[:5] = [
            -cfg.distal_coupling * math.radians(cfg.finger_open_deg),
            cfg.distal_coupling,
            0.0,
            0.0,
            0.0,
        ]
        eq.solref = [0.005, 1.0]
        tendon.wrap_joint(P + f"mcp{i}", 0.25)  # tendon length = mean MCP angle (a differential)


def _add_thumb(mj: Any, hb: Any, cfg: HannesMjcfConfig, contact: dict) -> None:
    """The thumb on -x_H: one hinge with discrete pre-shape positions."""
    z_palm = -cfg.grasp_depth_m
    m_thumb = 0.2 * cfg.hand_mass_kg
    th = hb.add_body(name=P + "thumb", pos=[cfg.thumb_hinge_x_m, cfg.thumb_y_m, z_palm + cfg.thumb_radius_m])
    th.gravcomp = 1.0
    angles = list(cfg.thumb_angles_deg.values())
    th.add_joint(
        name=P + "thumb_rot",
        type=mj.mjtJoint.mjJNT_HINGE,
        axis=[0, 1, 0],
        range=[min(angles) - 5, max(angles) + cfg.thumb_flex_deg + 10],
        limited=mj.mjtLimited.mjLIMITED_TRUE,
        damping=0.05,
        armature=0.002,
    )
    th.add_geom(
        name=P + "thumb_geom",
        type=mj.mjtGeom.mjGEOM_CAPSULE,
        size=[cfg.thumb_radius_m, 0, 0],
        fromto=[0, 0, 0, 0, 0, cfg.thumb_length_m - cfg.thumb_radius_m],
        mass=m_thumb,
        rgba=[0.2, 0.2, 0.22, 1.0],
        **contact,
    )


def _add_actuators(spec: Any, mj: Any, cfg: HannesMjcfConfig) -> None:
    """Position servos with torque limits on the wrist joints, the finger tendon and the thumb."""
    # actuators: position servos with torque limits
    for jn, kp, tq in (
        ("wps", cfg.wrist_kp, cfg.wrist_torque_nm),
        ("wfe", cfg.wrist_kp, cfg.wrist_torque_nm),
        ("fingers", cfg.finger_kp, cfg.finger_torque_nm),
        ("thumb_rot", cfg.thumb_kp, cfg.thumb_torque_nm),
    ):
        trn = mj.mjtTrn.mjTRN_TENDON if jn == "fingers" else mj.mjtTrn.mjTRN_JOINT
        a = spec.add_actuator(name=P + "act_" + jn, target=P + jn, trntype=trn)
        a.set_to_position(kp=kp, kv=0.08 * kp)
        a.forcelimited = mj.mjtLimited.mjLIMITED_TRUE
        a.forcerange = [-tq, tq]
