"""The physical judge: the right pre-shape holds the mustard bottle, wrong ones (wrist 90 deg off, fingers
opened too little) do not."""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from byogg.geometry.camera import HANNES_640x480  # noqa: E402
from byogg.geometry.se3 import inverse  # noqa: E402
from byogg.hand.hannes import HannesHand  # noqa: E402
from byogg.sim.hannes_mjcf import HannesMjcfConfig, grasp_frame_in_ee  # noqa: E402
from byogg.sim.judge import JudgeConfig, lift_and_hold, move_forearm  # noqa: E402
from byogg.sim.scene import SceneConfig  # noqa: E402
from byogg.sim.trial_scene import build_trial_scene  # noqa: E402


def _grasp(wrong: str, obj: str = "mustard_bottle", elevation_deg: float = 0.0):
    hand, hc = HannesHand(), HannesMjcfConfig()
    scene, sim = build_trial_scene(
        SceneConfig(texture_px=32, structure_texture_px=32, shadow_px=256),
        np.random.default_rng(1),
        intrinsics=HANNES_640x480,
        target=obj,
        n_objects=1,
        hand=hand,
        hand_cfg=hc,
    )
    m, d = scene.model, scene.data
    o = scene.target
    aim = o.aims_mj()[0]
    v = o.vertices_mj()
    # close across the narrowest horizontal extent, approach horizontally (or from above) from the user's side
    best = min(
        (float(np.ptp(v @ np.array([np.cos(a), np.sin(a), 0.0]))), a)
        for a in np.linspace(0, np.pi, 36, endpoint=False)
    )
    ext, ang = best
    x = np.array([np.cos(ang), np.sin(ang), 0.0])
    z = np.cross([0.0, 0.0, 1.0], x)
    z = z if z[1] > 0 else -z
    el = np.radians(elevation_deg)
    z = np.cos(el) * z + np.array([0.0, 0.0, -np.sin(el)])
    if wrong == "wrist_90":
        x = np.cross(z, x)  # the closing axis turned 90 deg about the approach
    R = np.stack([x, np.cross(z, x), z], 1)
    T_H = np.eye(4)
    T_H[:3, :3], T_H[:3, 3] = R, aim
    q = hand.q_home_rad
    T_fore = T_H @ inverse(hand.kinematics.fk(q) @ grasp_frame_in_ee(hand.config, hc))
    pre = T_fore.copy()
    pre[:3, 3] -= 0.10 * z
    sim.place_forearm(pre)
    if wrong == "fingers_too_closed":
        sim.set_fingers_cmd(55)  # opened far too little for a 58 mm bottle
    sim.reset_joints()
    mujoco.mj_forward(m, d)
    rest = float(d.xipos[o.body_id][2])
    move_forearm(sim, T_fore, 1.0, stop_force_n=2.0)
    sim.close_fingers(int(round(hand.fingers_cmd_from_width(min(ext, 0.08)))), thumb="pinch")
    sim.step(600)
    return lift_and_hold(sim, o.body_id, rest, JudgeConfig(), t0_s=0.0)


@pytest.mark.slow
def test_right_preshape_holds_the_bottle():
    r = _grasp("")
    assert r.success, r
    assert r.lift_m > 0.07
    assert any("finger" in c for c in r.contacts) and any("thumb" in c for c in r.contacts)


@pytest.mark.slow
@pytest.mark.parametrize("wrong", ["wrist_90", "fingers_too_closed"])
def test_wrong_preshape_fails(wrong):
    r = _grasp(wrong)
    assert not r.success
    assert r.lift_m < 0.02


@pytest.mark.slow
def test_baseball_from_above_is_held():
    r = _grasp("", obj="baseball", elevation_deg=50.0)
    assert r.success, r
