"""Pipeline + executable preference: a PlanningHandModel's executable_mask steers the selection, a plain
HandModel does not."""

from __future__ import annotations

import numpy as np
import pytest

from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import rot_y, rot_z
from byogg.hand.base import PlanningHandModel
from byogg.hand.hannes import HannesConfig, HannesHand
from byogg.pipeline import Pipeline
from byogg.selection import SelectionConfig
from byogg.types import DepthMap, GraspSet, OdometryResult, RgbFrame

K = Intrinsics(fx=100.0, fy=100.0, cx=16.0, cy=12.0, width_px=32, height_px=24)
R_CORR = rot_z(np.radians(-90.0)) @ rot_y(np.radians(-45.0))


class FlatDepth:
    def predict(self, frame: RgbFrame) -> DepthMap:
        return DepthMap.from_raw(np.full((24, 32), 0.3, np.float32), frame.intrinsics)


class FixedGrasps:
    """Two grasps near one spot: 0 nearer but mirrored by the right-hand rule (PS +40), 1 executable (PS -30)."""

    def __init__(self, hand: HannesHand) -> None:
        kin = hand.kinematics
        R0 = kin.rotation_base_cam(hand.q_home_rad)
        a, b = [], []
        for q_deg in ((40.0, 5.0), (-30.0, 5.0)):
            R_wg = R0.T @ kin.rotation_base_cam(np.radians(q_deg)) @ R_CORR.T
            a.append(R_wg[:, 2])
            b.append(R_wg[:, 0])
        kw = dict(
            approaches=np.array(a),
            baselines=np.array(b),
            widths_m=np.array([0.05, 0.05]),
            scores=np.array([0.5, 0.5]),
        )
        offset = GraspSet(contacts_m=np.zeros((2, 3)), **kw).centres_m()
        centres = np.array([[0.0, 0.0, 0.26], [0.0, 0.03, 0.27]])  # 4 cm and 5.8 cm from the camera at z 0.22
        self.gs = GraspSet(contacts_m=centres - offset, **kw)

    def generate(self, cloud, *, rng):  # noqa: ANN001
        return self.gs


class StraightAhead:
    """Odometry: the camera moves 22 cm along its optical axis, no rotation."""

    def start(self, frame0, depth0):  # noqa: ANN001
        return OdometryResult(T_world_cam=np.eye(4), tracking_ok=True, timestamp_s=frame0.timestamp_s)

    def update(self, frame):  # noqa: ANN001
        T = np.eye(4)
        T[2, 3] = 0.22
        return OdometryResult(
            T_world_cam=T, tracking_ok=True, timestamp_s=frame.timestamp_s, index=frame.index
        )

    def reset(self) -> None:
        pass


class PlainHand:
    """A hand model without ``solve`` and ``executable_mask`` (only the HandModel protocol)."""

    def __init__(self) -> None:
        self._h = HannesHand()

    def home(self):  # noqa: ANN201
        return self._h.home()

    def map_grasp(self, grasp, T_world_cam):  # noqa: ANN001, ANN201
        return self._h.map_grasp(grasp, T_world_cam)


def _run(hand, selection: SelectionConfig | None = None):  # noqa: ANN001, ANN202
    pipe = Pipeline(
        depth=FlatDepth(),
        grasps=FixedGrasps(HannesHand()),
        odometry=StraightAhead(),
        hand=hand,
        selection=selection or SelectionConfig(trigger_distance_m=0.08),
    )
    img = np.zeros((24, 32, 3), np.uint8)
    pipe.on_trigger(RgbFrame(image_rgb_u8=img, intrinsics=K, timestamp_s=0.0, index=0))
    st = pipe.track(RgbFrame(image_rgb_u8=img, intrinsics=K, timestamp_s=0.1, index=1))
    cmd, _ = pipe.map_grasp(st.selection.index, st.odometry.T_world_cam)
    return pipe, st.selection, cmd


def test_pipeline_picks_the_executable_grasp_with_the_hannes_hand() -> None:
    pipe, sel, cmd = _run(HannesHand())
    assert pipe.executable_mask(np.eye(4)).tolist() == [False, True]
    assert sel.index == 1 and sel.triggered and sel.executable_preferred
    assert cmd.wps_deg == pytest.approx(np.degrees(cmd.ik.q_rad[0]), abs=1e-9)  # not folded: executed as planned
    assert abs(cmd.wps_deg + 30.0) < 0.1


def test_pipeline_with_a_plain_hand_or_with_the_flag_off_keeps_the_nearest_grasp() -> None:
    assert isinstance(HannesHand(), PlanningHandModel) and not isinstance(PlainHand(), PlanningHandModel)
    pipe, sel, cmd = _run(PlainHand())
    assert pipe.executable_mask(np.eye(4)) is None
    assert sel.index == 0 and sel.triggered and not sel.executable_preferred
    assert abs(cmd.wps_deg + 40.0) < 0.1  # the nearest, mirrored by the fold (IK +40)
    _, sel_off, _ = _run(HannesHand(), SelectionConfig(trigger_distance_m=0.08, prefer_executable=False))
    assert sel_off == sel
    _, sel_nofold, _ = _run(HannesHand(HannesConfig(right_hand_fold_wps=False)))
    assert sel_nofold == sel  # without the rule every grasp is executable
