"""The generated Hannes MJCF: it compiles, the wrist follows the Hannes model and every target stays in the limits."""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from byogg.geometry.camera import HANNES_640x480  # noqa: E402
from byogg.geometry.se3 import inverse  # noqa: E402
from byogg.hand.hannes import HannesHand  # noqa: E402
from byogg.sim.hannes_mjcf import HannesMjcfConfig  # noqa: E402
from byogg.sim.scene import SceneConfig  # noqa: E402
from byogg.sim.trial_scene import build_trial_scene  # noqa: E402
from byogg.types import HandCommand  # noqa: E402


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
