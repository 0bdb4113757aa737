"""A Hannes hand for MuJoCo, generated in code: forearm, 2R wrist, palm camera, coupled fingers, thumb.

Frames and units: metres, radians inside, degrees and integer commands only at the command
boundary (:class:`byogg.hand.hannes.HannesHand`). The chain follows the project's Hannes model
(DESIGN.md §6, :class:`byogg.hand.hannes.HannesKinematics`):

* ``forearm``: a mocap body (the simulated user moves it; 6-DoF, kinematic), its frame is the
  wrist *base* frame: y along the forearm;
* ``wps``: hinge about base y through the origin (pronation-supination), limits ``wps_limits_deg``;
* ``wfe``: hinge about ``(0, 0, -1)`` through ``(0, L1, 0)`` (flexion-extension), limits ``wfe_limits_deg``;
* ``hand``: the end-effector frame ``(0, L1 + L2, 0)`` at home; ``R_base_ee(q) = Ry(q_ps) Rz(-q_fe)``;
* ``palm_cam``: the palm camera at ``T_ee_cam`` (rotation Rz(90) Ry(90) Rx(-15), offset (-20, 0, 0) mm)
  with the exact pinhole intrinsics of the pipeline (:func:`byogg.sim.render.camera_intrinsic_attributes`).
  Rendered frames come from this camera, so the camera pose the pipeline estimates is the wrist's.

The grasping part is built in the *grasp frame* ``H`` fixed to the hand: ``H`` is the parallel-jaw
gripper frame that the authors' mapping puts on the hand at home (``R_ee_H = R_ee_cam (Rz(gamma) Ry(beta))^T``
with gamma = -90, beta = -45 deg): z_H is the grasp approach, x_H the closing direction (the gripper
baseline), the origin G is the point the hand closes on, ``grasp_depth_m`` in front of the palm. A grasp
mapped by :meth:`byogg.hand.hannes.HannesHand.map_grasp` is therefore executed with the generator's own
approach and baseline; the real Hannes finger geometry is not public, so this is the modelling choice
that keeps the mapping and the hand consistent.

* palm: a box behind G, normal z_H;
* fingers: four fingers (two phalanges each) on the +x_H side driven by ONE actuator on a fixed
  tendon whose length is the mean MCP angle (a differential, as the Hannes' single motor: a finger
  stopped by the object lets the others close on), each distal joint coupled to its MCP by a joint
  equality (``pip = distal_coupling * (mcp - open)``: straight when open); they close towards the thumb
  (-x_H). Open, the fingers lie back towards the palm plane (MCP -70 deg, tips level with G, as an open
  hand's extended fingers). The finger command (0 open .. 70 closed, authors' units) maps piecewise
  linearly onto the MCP angle (``finger_knots``), calibrated so that the authors' width map, a closing
  target past the object, drives the fingers 15-45 deg past first contact; a stiff position servo with
  a torque limit gives a bounded grip force (an adaptive grip: the fingers stop on the object and
  squeeze it);
* thumb: one hinge on the -x_H side with discrete positions (``lateral``, ``pinch``, ``power``), as
  the Hannes API (thumb pre-shapes are discrete, reference §1.1);
* collision: capsules and boxes (group 3, hidden from the pipeline's renders) with rubber-like
  friction, torsional friction (condim 4) and stiff contacts; the forearm and wrist shells do not
  collide.

:class:`SimHannes` is the runtime: it maps :class:`~byogg.types.HandCommand` to actuator targets
through the Hannes model (every target clamped to the joint limits), rate-limits the wrist and
fingers, moves the forearm, reads the camera pose and the hand-object contacts. It satisfies the
controller's ``HandActuator`` protocol (``send``, ``close_fingers``, ``go_home``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from byogg.control.emg import check_positive
from byogg.errors import ConfigError, require_package
from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import inverse, make_T, rot_y, rot_z
from byogg.hand.hannes import HannesConfig, HannesHand
from byogg.sim.render import R_MJCAM_CV
from byogg.sim.scene import _quat_wxyz
from byogg.types import HandCommand

os.environ.setdefault("MUJOCO_GL", "egl")

__all__ = [
    "HAND_GROUP",
    "HannesMjcfConfig",
    "add_hannes",
    "SimHannes",
    "grasp_frame_in_ee",
    "open_hand_envelope_m",
    "open_hand_model",
    "R_MJCAM_CV",
]

F64 = NDArray[np.float64]

HAND_GROUP = 3  # geom group of the hand (renders for the pipeline leave it out)
_PREFIX = "hannes_"


def _mj():
    return require_package("mujoco", "sim")


@dataclass(frozen=True)
class HannesMjcfConfig:
    """Geometry, actuators and contact parameters of the simulated Hannes hand.

    Attributes:
        grasp_depth_m: palm surface to the grasp centre G along the approach z_H.
        palm_half_m: half sizes (x_H, y_H, z_H) of the palm box.
        finger_hinge_x_m: x_H of the finger MCP hinges (the thumb is on the other side).
        finger_spacing_m: distance between neighbouring fingers along y_H.
        finger_radius_m: finger capsule radius.
        finger_lengths_m: (proximal, distal) phalanx lengths.
        distal_coupling: distal joint angle = this times the MCP angle past open (joint equality; the open
            finger is straight).
        finger_open_deg: MCP angle at the open command (negative = away from the thumb: at -70 deg the open,
            straight fingers lie back towards the palm plane with their tips level with G, as an open hand's
            extended fingers; they do not stick out in front of the palm like gripper jaws).
        finger_closed_deg: MCP angle at the closed end of the command range (``fingers_cmd_limits[1]``).
        finger_knots: interior ``(command, MCP angle deg)`` knots of the piecewise-linear command map. The
            authors' width map (``95 - 875 w``, offset 25) is a *closing target* past the object; the knots
            put ``cmd(w)`` 23-58 deg past the MCP angle at which the fingers touch a w-wide object centred on
            G (measured on this hand: 8 deg for 73 mm, 13 deg for 58 mm, 20 deg for 40 mm), so the grip
            squeezes (``tests/sim/test_hannes_mjcf.py``).
        thumb_hinge_x_m: x_H of the thumb hinge.
        thumb_y_m: y_H of the thumb (between the index and middle fingers).
        thumb_length_m: thumb capsule length.
        thumb_radius_m: thumb capsule radius.
        thumb_positions_deg: thumb pre-shape -> hinge angle (positive = towards the fingers).
        thumb_flex_deg: the thumb also flexes with the finger motor (Hannes: one motor): its target is the
            pre-shape angle plus this times the finger closure fraction (0 open .. 1 at the closed command).
        home_thumb: thumb position at home (authors: ``lateral``).
        finger_kp: finger servo stiffness, N m / rad.
        finger_torque_nm: finger servo torque limit (bounds the grip force).
        thumb_kp: thumb servo stiffness, N m / rad.
        thumb_torque_nm: thumb servo torque limit.
        wrist_kp: wrist servo stiffness, N m / rad.
        wrist_torque_nm: wrist servo torque limit.
        wrist_speed_dps: largest wrist joint speed (targets are rate-limited), deg/s.
        finger_speed_dps: largest finger MCP speed, deg/s (about 1.1 s from open to closed).
        friction: (sliding, torsional, rolling) friction of the hand's contact geoms.
        condim: contact dimensionality of the hand's geoms.
        solref: contact solref of the hand's geoms.
        solimp: contact solimp of the hand's geoms.
        hand_mass_kg: mass of the hand (palm + fingers + thumb), gravity-compensated (the user holds it).
        park_m: where the forearm waits before a trial (MuJoCo world), metres.
    """

    grasp_depth_m: float = 0.045
    palm_half_m: tuple[float, float, float] = (0.055, 0.045, 0.008)
    finger_hinge_x_m: float = 0.058
    finger_spacing_m: float = 0.019
    finger_radius_m: float = 0.009
    finger_lengths_m: tuple[float, float] = (0.046, 0.034)
    distal_coupling: float = 0.5
    finger_open_deg: float = -70.0
    finger_closed_deg: float = 100.0
    finger_knots: tuple[tuple[float, float], ...] = ((25.0, 28.0), (45.0, 45.0))
    thumb_hinge_x_m: float = -0.058
    thumb_y_m: float = 0.0
    thumb_length_m: float = 0.075
    thumb_radius_m: float = 0.011
    thumb_positions_deg: tuple[tuple[str, float], ...] = (("lateral", -55.0), ("pinch", 12.0), ("power", 5.0))
    thumb_flex_deg: float = 30.0
    home_thumb: str = "lateral"
    finger_kp: float = 30.0
    finger_torque_nm: float = 1.6
    thumb_kp: float = 12.0
    thumb_torque_nm: float = 1.2
    wrist_kp: float = 80.0
    wrist_torque_nm: float = 8.0
    wrist_speed_dps: float = 90.0
    finger_speed_dps: float = 150.0
    friction: tuple[float, float, float] = (1.1, 0.02, 0.001)
    condim: int = 4
    solref: tuple[float, float] = (0.004, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    hand_mass_kg: float = 0.45
    park_m: tuple[float, float, float] = (0.0, 0.0, 3.5)

    def __post_init__(self) -> None:
        pos = (
            "grasp_depth_m",
            "finger_radius_m",
            "thumb_length_m",
            "thumb_radius_m",
            "finger_kp",
            "finger_torque_nm",
            "thumb_kp",
            "thumb_torque_nm",
            "wrist_kp",
            "wrist_torque_nm",
            "wrist_speed_dps",
            "finger_speed_dps",
            "hand_mass_kg",
            "finger_spacing_m",
        )
        for name in pos:
            check_positive(f"sim.hannes.{name}", getattr(self, name))
        if not self.finger_open_deg < self.finger_closed_deg:
            raise ConfigError(
                f"sim.hannes.finger_open_deg/closed_deg: expected open < closed, got "
                f"{self.finger_open_deg}, {self.finger_closed_deg}"
            )
        if not self.finger_hinge_x_m > 0 > self.thumb_hinge_x_m:
            raise ConfigError(
                "sim.hannes.finger_hinge_x_m/thumb_hinge_x_m: expected fingers at x > 0, thumb at x < 0"
            )
        names = [n for n, _ in self.thumb_positions_deg]
        if self.home_thumb not in names:
            raise ConfigError(f"sim.hannes.home_thumb: expected one of {names}, got {self.home_thumb!r}")
        if self.condim not in (1, 3, 4, 6):
            raise ConfigError(f"sim.hannes.condim: expected 1, 3, 4 or 6, got {self.condim}")
        xs = [k for k, _ in self.finger_knots]
        ys = [self.finger_open_deg] + [a for _, a in self.finger_knots] + [self.finger_closed_deg]
        if xs != sorted(xs) or ys != sorted(ys):
            raise ConfigError(
                f"sim.hannes.finger_knots: expected increasing commands and angles, got {self.finger_knots}"
            )
        if not 0 <= self.distal_coupling <= 2:
            raise ConfigError(f"sim.hannes.distal_coupling: expected in [0, 2], got {self.distal_coupling}")

    @property
    def thumb_angles_deg(self) -> dict[str, float]:
        return dict(self.thumb_positions_deg)


def grasp_frame_in_ee(hand: HannesConfig, cfg: HannesMjcfConfig) -> F64:
    """``T_ee_H`` (4, 4): the grasp frame (approach z, closing x, origin G) in the hand (end-effector) frame.

    The rotation is the gripper orientation the authors' correction puts on the hand at home; G lies
    ``grasp_depth_m`` along the approach from the camera (the camera sits in the palm).
    """
    from byogg.hand.hannes import rotation_from_intrinsic_euler_zyx_deg

    R_ee_cam = rotation_from_intrinsic_euler_zyx_deg(*hand.eul_e2c_deg)
    R_corr = rot_z(math.radians(hand.grasp_correction_rz_deg)) @ rot_y(
        math.radians(hand.grasp_correction_ry_deg)
    )
    R = R_ee_cam @ R_corr.T
    return make_T(R, np.asarray(hand.t_e2c_m, dtype=np.float64) + cfg.grasp_depth_m * R[:, 2])


def add_hannes(spec, hand: HannesConfig, cfg: HannesMjcfConfig, K: Intrinsics) -> None:
    """Add the forearm, wrist, hand, palm camera, actuators and the finger coupling to an ``MjSpec``.

    Names start with ``hannes_``; the forearm is a mocap body parked at ``cfg.park_m``.
    """
    mj = _mj()
    from byogg.sim.render import camera_intrinsic_attributes

    P = _PREFIX
    spec.compiler.degree = True  # joint ranges below are in degrees (MJCF's default)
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
    # palm camera (OpenCV frame -> MuJoCo camera frame)
    from byogg.hand.hannes import rotation_from_intrinsic_euler_zyx_deg

    R_ee_cam = rotation_from_intrinsic_euler_zyx_deg(*hand.eul_e2c_deg)
    cam = ee.add_camera(name=P + "palm_cam", pos=list(hand.t_e2c_m), quat=_quat_wxyz(R_ee_cam @ R_MJCAM_CV))
    for key, val in camera_intrinsic_attributes(K).items():
        setattr(cam, key, val)
    # the grasp frame H and the grasping geometry
    T_ee_H = grasp_frame_in_ee(hand, cfg)
    hb = ee.add_body(name=P + "grip", pos=T_ee_H[:3, 3].tolist(), quat=_quat_wxyz(T_ee_H[:3, :3]))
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
    m_finger = 0.3 * cfg.hand_mass_kg / 8.0
    m_thumb = 0.2 * cfg.hand_mass_kg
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


@dataclass
class _Ramp:
    target: float
    ctrl: float
    speed_rad_s: float

    def advance(self, dt: float) -> float:
        d = self.target - self.ctrl
        step = self.speed_rad_s * dt
        self.ctrl = self.target if abs(d) <= step else self.ctrl + math.copysign(step, d)
        return self.ctrl


@dataclass
class ContactSummary:
    """Contacts between the hand and one body: total normal force (N), whether a finger or the thumb (not
    only the palm) touches it, the names of the hand geoms touched."""

    normal_force_n: float = 0.0
    finger_or_thumb: bool = False
    geoms: set[str] = field(default_factory=set)


class SimHannes:
    """Runtime of the simulated hand in a compiled model (wrist, fingers, thumb, forearm, camera).

    Args:
        model: the compiled ``MjModel`` (built with :func:`add_hannes`).
        data: its ``MjData``.
        hand: the Hannes model (limits, command maps); the same one the pipeline maps grasps with.
        cfg: the simulated hand's parameters.
    """

    def __init__(self, model, data, hand: HannesHand, cfg: HannesMjcfConfig) -> None:
        mj = _mj()
        self._mj = mj
        self.model, self.data, self.hand, self.cfg = model, data, hand, cfg
        P = _PREFIX
        self.mocap_id = int(model.body_mocapid[model.body(P + "forearm_target").id])
        fj = int(model.joint(P + "forearm_free").id)
        self._free_q = int(model.jnt_qposadr[fj])
        self._free_v = int(model.jnt_dofadr[fj])
        self.cam_id = int(model.camera(P + "palm_cam").id)
        self.site_id = int(model.site(P + "grasp_centre").id)
        joints = ["wps", "wfe", "thumb_rot"] + [f"mcp{i}" for i in range(4)] + [f"pip{i}" for i in range(4)]
        self.j = {n: int(model.joint(P + n).id) for n in joints}
        self.qadr = {n: int(model.jnt_qposadr[j]) for n, j in self.j.items()}
        self.dadr = {n: int(model.jnt_dofadr[j]) for n, j in self.j.items()}
        self.act = {n: int(model.actuator(P + "act_" + n).id) for n in ("wps", "wfe", "fingers", "thumb_rot")}
        self.hand_body_ids = {int(b) for b in range(model.nbody) if model.body(b).name.startswith(P)}
        self.geom_ids = np.array(
            [
                g
                for g in range(model.ngeom)
                if model.geom_bodyid[g] in self.hand_body_ids and model.geom_contype[g] != 0
            ],
            dtype=np.int32,
        )
        self._geom_is_hand = np.zeros(model.ngeom, bool)
        self._geom_is_hand[self.geom_ids] = True
        names = {g: model.geom(g).name for g in self.geom_ids}
        self._geom_is_palm = {g: n.endswith("palm") for g, n in names.items()}
        self.q_lim = np.radians(np.array([hand.config.wps_limits_deg, hand.config.wfe_limits_deg]))
        c = hand.config
        self._fing_lim = c.fingers_cmd_limits
        w = math.radians(cfg.wrist_speed_dps)
        f = math.radians(cfg.finger_speed_dps)
        q_home = np.radians([c.home_wps_deg, c.home_wfe_deg])
        self._ramps = {
            "wps": _Ramp(q_home[0], q_home[0], w),
            "wfe": _Ramp(q_home[1], q_home[1], w),
            "fingers": _Ramp(
                self.finger_angle_rad(c.home_fingers_cmd), self.finger_angle_rad(c.home_fingers_cmd), f
            ),
            "thumb_rot": _Ramp(
                self.thumb_angle_rad(cfg.home_thumb), self.thumb_angle_rad(cfg.home_thumb), 2 * f
            ),
        }
        self.thumb = cfg.home_thumb
        self.fingers_cmd = int(c.home_fingers_cmd)
        self.log: list[tuple[str, dict]] = []
        self.reset_joints()

    # ------------------------------------------------------------------ mapping
    def finger_angle_rad(self, fingers_cmd: float) -> float:
        """MCP angle (rad) of a finger command (clamped into ``fingers_cmd_limits`` first; piecewise linear
        through ``finger_knots``)."""
        lo, hi = self._fing_lim
        c = min(max(float(fingers_cmd), lo), hi)
        xs = [lo] + [k for k, _ in self.cfg.finger_knots] + [hi]
        ys = [self.cfg.finger_open_deg] + [a for _, a in self.cfg.finger_knots] + [self.cfg.finger_closed_deg]
        return math.radians(float(np.interp(c, xs, ys)))

    def thumb_angle_rad(self, name: str) -> float:
        ang = self.cfg.thumb_angles_deg
        if name not in ang:
            raise ConfigError(f"thumb: expected one of {sorted(ang)}, got {name!r}")
        return math.radians(ang[name])

    def wrist_targets_rad(self, cmd: HandCommand) -> F64:
        """(2,) wrist targets (PS, FE) of a command: its model angles, clamped into the joint limits."""
        c = self.hand.clamp_command(
            cmd.wps_cmd, cmd.wfe_cmd, cmd.fingers_cmd, wps_deg=cmd.wps_deg, wfe_deg=cmd.wfe_deg
        )
        q = np.radians([c.wps_deg, c.wfe_deg])
        return np.clip(q, self.q_lim[:, 0], self.q_lim[:, 1])

    # ------------------------------------------------------------- HandActuator
    def send(self, cmd: HandCommand, *, fingers: bool = False) -> None:
        """Wrist (and optionally fingers) to ``cmd`` (rate-limited, inside the limits)."""
        q = self.wrist_targets_rad(cmd)
        self._ramps["wps"].target, self._ramps["wfe"].target = float(q[0]), float(q[1])
        self.log.append(("send", {"wps_deg": math.degrees(q[0]), "wfe_deg": math.degrees(q[1])}))
        if fingers:
            self.set_fingers_cmd(cmd.fingers_cmd)

    def close_fingers(self, fingers_cmd: int, *, thumb: str | None = None) -> None:
        if thumb is not None:
            self.set_thumb(thumb)
        self.set_fingers_cmd(fingers_cmd)
        self.log.append(("close_fingers", {"fingers_cmd": self.fingers_cmd, "thumb": self.thumb}))

    def go_home(self) -> None:
        c = self.hand.config
        q = np.radians([c.home_wps_deg, c.home_wfe_deg])
        self._ramps["wps"].target, self._ramps["wfe"].target = float(q[0]), float(q[1])
        self.set_fingers_cmd(c.home_fingers_cmd)
        self.set_thumb(self.cfg.home_thumb)
        self.log.append(("go_home", {}))

    # ----------------------------------------------------------------- commands
    def set_fingers_cmd(self, fingers_cmd: float) -> None:
        lo, hi = self._fing_lim
        self.fingers_cmd = int(min(max(round(float(fingers_cmd)), lo), hi))
        self._ramps["fingers"].target = self.finger_angle_rad(self.fingers_cmd)

    def set_thumb(self, name: str) -> None:
        self._ramps["thumb_rot"].target = self.thumb_angle_rad(name)
        self.thumb = name

    def set_wrist_rad(self, q_rad: F64) -> None:
        """Wrist targets (PS, FE) in radians (clamped into the limits)."""
        q = np.clip(np.asarray(q_rad, dtype=np.float64), self.q_lim[:, 0], self.q_lim[:, 1])
        self._ramps["wps"].target, self._ramps["wfe"].target = float(q[0]), float(q[1])

    def servo_state(self) -> dict[str, tuple[float, float]]:
        """Each servo's ``(target, ctrl)`` (radians), for :meth:`set_servo_state` after a probe without physics."""
        return {n: (r.target, r.ctrl) for n, r in self._ramps.items()}

    def set_servo_state(self, state: dict[str, tuple[float, float]]) -> None:
        """Put the servos back as :meth:`servo_state` found them."""
        for n, (target, ctrl) in state.items():
            self._ramps[n].target, self._ramps[n].ctrl = target, ctrl

    def reset_joints(self) -> None:
        """Put every hand joint at its current target, at rest (no physics)."""
        d = self.data
        u = self._closure(self._ramps["fingers"].target)
        for n, r in self._ramps.items():
            r.ctrl = r.target
            q = r.target + (math.radians(self.cfg.thumb_flex_deg) * u if n == "thumb_rot" else 0.0)
            d.ctrl[self.act[n]] = q
            joints = [f"mcp{i}" for i in range(4)] if n == "fingers" else [n]
            for jn in joints:
                d.qpos[self.qadr[jn]] = q
                d.qvel[self.dadr[jn]] = 0.0
        for i in range(4):
            d.qpos[self.qadr[f"pip{i}"]] = self.cfg.distal_coupling * (
                self._ramps["fingers"].target - math.radians(self.cfg.finger_open_deg)
            )
            d.qvel[self.dadr[f"pip{i}"]] = 0.0

    # ----------------------------------------------------------------- forearm
    def forearm_for_camera(self, T_mj_cam: F64, q_rad: F64 | None = None) -> F64:
        """Forearm (wrist base) pose that puts the palm camera at ``T_mj_cam`` with the wrist at ``q_rad``."""
        q = self.wrist_q() if q_rad is None else np.asarray(q_rad, dtype=np.float64)
        return np.asarray(T_mj_cam, dtype=np.float64) @ inverse(self.hand.kinematics.T_base_cam(q))

    def set_forearm(self, T_mj_forearm: F64) -> None:
        """Move the forearm's target (the forearm follows through a stiff weld during physics steps)."""
        T = np.asarray(T_mj_forearm, dtype=np.float64)
        self.data.mocap_pos[self.mocap_id] = T[:3, 3]
        self.data.mocap_quat[self.mocap_id] = _quat_wxyz(T[:3, :3])

    def place_forearm(self, T_mj_forearm: F64) -> None:
        """Put the forearm (and its target) at a pose at once, at rest (no physics; call ``mj_forward`` after)."""
        T = np.asarray(T_mj_forearm, dtype=np.float64)
        self.set_forearm(T)
        d = self.data
        d.qpos[self._free_q : self._free_q + 3] = T[:3, 3]
        d.qpos[self._free_q + 3 : self._free_q + 7] = _quat_wxyz(T[:3, :3])
        d.qvel[self._free_v : self._free_v + 6] = 0.0

    def forearm(self) -> F64:
        """Current forearm (wrist base) pose in the MuJoCo world."""
        buf = np.zeros(9)
        self._mj.mju_quat2Mat(buf, self.data.mocap_quat[self.mocap_id])
        return make_T(buf.reshape(3, 3), self.data.mocap_pos[self.mocap_id])

    # ----------------------------------------------------------------- state
    def wrist_q(self) -> F64:
        return np.array([self.data.qpos[self.qadr["wps"]], self.data.qpos[self.qadr["wfe"]]])

    def finger_q(self) -> float:
        """Mean MCP angle of the four fingers (the tendon length), radians."""
        return float(np.mean([self.data.qpos[self.qadr[f"mcp{i}"]] for i in range(4)]))

    def finger_speed(self) -> float:
        """Mean MCP speed, rad/s."""
        return float(np.mean([self.data.qvel[self.dadr[f"mcp{i}"]] for i in range(4)]))

    def T_mj_cam(self) -> F64:
        """Palm camera pose (OpenCV frame) in the MuJoCo world, from the current kinematics."""
        return make_T(
            self.data.cam_xmat[self.cam_id].reshape(3, 3) @ R_MJCAM_CV, self.data.cam_xpos[self.cam_id]
        )

    def T_mj_grasp(self) -> F64:
        """Grasp frame H (approach z, closing x, origin G) in the MuJoCo world."""
        return make_T(self.data.site_xmat[self.site_id].reshape(3, 3), self.data.site_xpos[self.site_id])

    # ----------------------------------------------------------------- physics
    def _closure(self, finger_ctrl_rad: float) -> float:
        lo, hi = math.radians(self.cfg.finger_open_deg), math.radians(self.cfg.finger_closed_deg)
        return min(max((finger_ctrl_rad - lo) / (hi - lo), 0.0), 1.0)

    def step(self, n: int = 1) -> None:
        """Advance physics ``n`` steps, moving the actuator targets towards the commands at their speeds."""
        mj, m, d = self._mj, self.model, self.data
        dt = float(m.opt.timestep)
        flex = math.radians(self.cfg.thumb_flex_deg)
        a_thumb = self.act["thumb_rot"]
        for _ in range(n):
            for name, r in self._ramps.items():
                d.ctrl[self.act[name]] = r.advance(dt)
            d.ctrl[a_thumb] += flex * self._closure(self._ramps["fingers"].ctrl)
            mj.mj_step(m, d)

    def settled(self) -> bool:
        """Whether the wrist and fingers reached their ramps' targets."""
        return all(abs(r.target - r.ctrl) < 1e-9 for r in self._ramps.values())

    def contacts_with(self, body_id: int) -> ContactSummary:
        """Contacts between the hand's collision geoms and body ``body_id`` right now."""
        mj, m, d = self._mj, self.model, self.data
        out = ContactSummary()
        f6 = np.zeros(6)
        for i in range(d.ncon):
            con = d.contact[i]
            g1, g2 = int(con.geom1), int(con.geom2)
            if self._geom_is_hand[g1] and m.geom_bodyid[g2] == body_id:
                hg = g1
            elif self._geom_is_hand[g2] and m.geom_bodyid[g1] == body_id:
                hg = g2
            else:
                continue
            mj.mj_contactForce(m, d, i, f6)
            out.normal_force_n += abs(float(f6[0]))
            out.geoms.add(m.geom(hg).name)
            if not self._geom_is_palm[hg]:
                out.finger_or_thumb = True
        return out

    def contact_force_other(self, exclude_body: int | None = None) -> float:
        """Total normal force between the hand and everything except ``exclude_body`` (the table, walls, ...)."""
        mj, m, d = self._mj, self.model, self.data
        f6 = np.zeros(6)
        tot = 0.0
        for i in range(d.ncon):
            con = d.contact[i]
            g1, g2 = int(con.geom1), int(con.geom2)
            if self._geom_is_hand[g1] == self._geom_is_hand[g2]:
                continue
            other = g2 if self._geom_is_hand[g1] else g1
            if exclude_body is not None and m.geom_bodyid[other] == exclude_body:
                continue
            mj.mj_contactForce(m, d, i, f6)
            tot += abs(float(f6[0]))
        return tot


def open_hand_model(hand: HannesHand, cfg: HannesMjcfConfig, extra=None):
    """The hand alone, compiled and posed at its home pre-shape (fingers at ``home_fingers_cmd``, thumb at
    ``home_thumb``), kinematics only: ``(model, data, SimHannes)``. ``extra(spec)`` may add to the world first."""
    mj = _mj()
    from byogg.geometry.camera import HANNES_640x480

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
    mj = _mj()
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
