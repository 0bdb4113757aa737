"""The generated Hannes MJCF: it compiles, the wrist follows the Hannes model and every target stays in the limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from byogg.geometry.camera import HANNES_640x480
from byogg.geometry.se3 import inverse
from byogg.hand.hannes import HannesHand
from byogg.sim.hannes_mjcf import (
    HannesMjcfConfig,
    SimHannes,
    add_hannes,
    open_hand_envelope_m,
    open_hand_model,
)
from byogg.sim.mjspec import quat_wxyz
from byogg.sim.scene import SceneConfig
from byogg.sim.trial_scene import build_trial_scene
from byogg.types import HandCommand

mujoco = pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def world():
    hand = HannesHand()
    scene, sim = build_trial_scene(
        SceneConfig(texture_px=32, structure_texture_px=32, shadow_px=256),
        np.random.default_rng(0),
        intrinsics=HANNES_640x480,
        target="mustard_bottle",
        n_objects=1,
        hand=hand,
        hand_cfg=HannesMjcfConfig(),
    )
    return hand, scene, sim


def test_compiles_with_one_finger_actuator(world):
    hand, scene, sim = world
    m = scene.model
    names = [m.actuator(i).name for i in range(m.nu)]
    assert sorted(names) == ["hannes_act_fingers", "hannes_act_thumb_rot", "hannes_act_wfe", "hannes_act_wps"]
    assert m.actuator("hannes_act_fingers").trntype == mujoco.mjtTrn.mjTRN_TENDON
    assert m.neq >= 5  # 4 finger couplings + the forearm weld
    lo, hi = np.degrees(m.jnt_range[m.joint("hannes_wps").id])
    assert (lo, hi) == pytest.approx(hand.config.wps_limits_deg)
    lo, hi = np.degrees(m.jnt_range[m.joint("hannes_wfe").id])
    assert (lo, hi) == pytest.approx(hand.config.wfe_limits_deg)


def test_camera_pose_is_the_hannes_model(world):
    hand, scene, sim = world
    for q_deg in ([1.0, 6.35], [-60.0, 25.0], [40.0, -40.0]):
        q = np.radians(q_deg)
        sim.place_forearm(np.eye(4) @ _pose([0.1, 0.2, 2.5]))
        sim.set_wrist_rad(q)
        sim.reset_joints()
        mujoco.mj_forward(scene.model, scene.data)
        T_base_cam = inverse(sim.forearm()) @ sim.T_mj_cam()
        assert np.abs(T_base_cam - hand.kinematics.T_base_cam(q)).max() < 1e-6


def test_commands_never_leave_the_limits(world):
    hand, scene, sim = world
    lim = np.radians(np.array([hand.config.wps_limits_deg, hand.config.wfe_limits_deg]))
    for wps, wfe in ((500.0, -500.0), (-1e9, 1e9), (float("nan"), 3.0)):
        cmd = HandCommand(wps_deg=wps, wfe_deg=wfe, fingers=0.0, wps_cmd=10_000, wfe_cmd=-50, fingers_cmd=999)
        q = sim.wrist_targets_rad(cmd)
        assert np.all(q >= lim[:, 0] - 1e-12) and np.all(q <= lim[:, 1] + 1e-12)
    sim.set_fingers_cmd(1e6)
    assert sim.fingers_cmd == hand.config.fingers_cmd_limits[1]
    sim.set_fingers_cmd(-5)
    assert sim.fingers_cmd == hand.config.fingers_cmd_limits[0]
    # the joints follow the clamped targets under physics
    sim.send(
        HandCommand(wps_deg=-200.0, wfe_deg=200.0, fingers=0.0, wps_cmd=-300, wfe_cmd=300, fingers_cmd=0)
    )
    sim.step(800)
    q = sim.wrist_q()
    assert q[0] == pytest.approx(lim[0, 0], abs=0.04) and q[0] >= lim[0, 0] - 0.01
    assert q[1] == pytest.approx(lim[1, 1], abs=0.04) and q[1] <= lim[1, 1] + 0.01


def _pose(p):
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _finger_contact_angle_deg(width_m: float) -> float:
    """MCP angle (deg) at which the fingers first touch a ``width_m`` cylinder centred on the grasp centre G
    (axis along y_H, the thumb at ``pinch``), swept in 1 deg steps with the kinematics only."""

    hand, hc = HannesHand(), HannesMjcfConfig()
    spec = mujoco.MjSpec()
    add_hannes(spec, hand.config, hc, HANNES_640x480)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    G = SimHannes(m, d, hand, hc).T_mj_grasp()
    spec = mujoco.MjSpec()
    add_hannes(spec, hand.config, hc, HANNES_640x480)
    R = G[:3, :3] @ np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # cylinder axis (z) along y_H
    spec.worldbody.add_geom(
        name="probe",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[width_m / 2, 0.1, 0],
        pos=G[:3, 3].tolist(),
        quat=quat_wxyz(R),
    )
    m = spec.compile()
    d = mujoco.MjData(m)
    sim = SimHannes(m, d, hand, hc)
    sim.set_thumb("pinch")
    probe = m.geom("probe").id
    for a in np.arange(hc.finger_open_deg, hc.finger_closed_deg, 1.0):
        sim._ramps["fingers"].target = math.radians(a)
        sim.reset_joints()
        mujoco.mj_forward(m, d)
        for i in range(d.ncon):
            c = d.contact[i]
            other = c.geom2 if c.geom1 == probe else c.geom1 if c.geom2 == probe else None
            if other is not None and c.dist < 0 and "finger" in m.geom(other).name:
                return float(a)
    return float("nan")


@pytest.mark.parametrize("width_m", [0.04, 0.058, 0.073])
def test_closing_command_goes_past_the_object(width_m):
    """The authors' width map is a closing target: cmd(w) must drive the fingers well past the angle at which
    they touch a w-wide object on G (that squeeze is the grip); before the fix cmd(73 mm) stopped on the
    surface of a baseball and held nothing."""

    hand = HannesHand()
    touch = _finger_contact_angle_deg(width_m)
    sim_cfg = HannesMjcfConfig()
    lo, hi = hand.config.fingers_cmd_limits
    xs = [lo] + [k for k, _ in sim_cfg.finger_knots] + [hi]
    ys = [sim_cfg.finger_open_deg] + [a for _, a in sim_cfg.finger_knots] + [sim_cfg.finger_closed_deg]
    target = float(np.interp(hand.fingers_cmd_from_width(width_m), xs, ys))
    assert math.isfinite(touch) and touch > sim_cfg.finger_open_deg + 20  # the open hand clears the object
    assert target - touch >= 15.0, (width_m, touch, target)


def test_open_fingers_do_not_stick_out_past_the_grasp_centre(world):
    """Open (command 0), the fingertips stay within 1 cm in front of G along the approach, like an open hand's
    extended fingers: the grasp centre can reach a baseball's centre 36 mm above the table."""
    hand, scene, sim = world
    m, d = scene.model, scene.data
    sim.set_fingers_cmd(0)
    sim.reset_joints()
    mujoco.mj_forward(m, d)
    T_H_mj = inverse(sim.T_mj_grasp())
    tips = []
    for i in range(4):
        g = m.geom(f"hannes_finger{i}_dist").id
        R = d.geom_xmat[g].reshape(3, 3)
        for s in (-1.0, 1.0):
            p = d.geom_xpos[g] + s * m.geom_size[g][1] * R[:, 2]
            tips.append(T_H_mj[:3, :3] @ p + T_H_mj[:3, 3])
    z = np.array(tips)[:, 2] + m.geom_size[m.geom("hannes_finger0_dist").id][0]
    assert z.max() < 0.01, z.max()


def _hand_touches_slab(axis: int, sign: float, offset_m: float) -> bool:
    """Whether the open hand (home pre-shape) touches a large thin slab whose near face lies at ``sign * offset_m``
    along axis ``axis`` of the grasp frame H (the slab beyond it)."""

    hand, hc = HannesHand(), HannesMjcfConfig()
    _, _, sim = open_hand_model(hand, hc)
    T = sim.T_mj_grasp()
    half = np.full(3, 0.5)
    half[axis] = 0.005
    centre = np.zeros(3)
    centre[axis] = sign * (offset_m + half[axis])

    def add(spec):
        spec.worldbody.add_geom(
            name="slab",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=half.tolist(),
            pos=(T[:3, 3] + T[:3, :3] @ centre).tolist(),
            quat=quat_wxyz(T[:3, :3]),
        )

    m, d, _ = open_hand_model(hand, hc, add)
    slab = m.geom("slab").id
    return any(
        slab in (d.contact[i].geom1, d.contact[i].geom2) and d.contact[i].dist < 0 for i in range(d.ncon)
    )


@pytest.mark.parametrize("axis,sign", [(0, 1.0), (0, -1.0), (1, 1.0), (2, 1.0), (2, -1.0)])
def test_open_hand_envelope_holds_the_hand_tightly(axis, sign):
    """The measured envelope holds the open hand: a slab 1 mm beyond a face is not touched, one 3 mm inside is (on
    the fingers' side of x; the thumb side may be narrower, the envelope is symmetric)."""

    hx, hy, z0, z1 = open_hand_envelope_m(HannesHand(), HannesMjcfConfig())
    face = {(0, 1.0): hx, (0, -1.0): hx, (1, 1.0): hy, (2, 1.0): z1, (2, -1.0): -z0}[(axis, sign)]
    assert not _hand_touches_slab(axis, sign, face + 0.001)
    if (axis, sign) != (0, -1.0):
        assert _hand_touches_slab(axis, sign, face - 0.003)
    # the open fingers fan out far beyond a gripper's jaws (Panda: 4-5 cm from the centre)
    assert hx > 0.1
