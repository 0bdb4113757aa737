"""Pipeline: when the trigger frame gives no grasp, later approach frames are tried as the reference
(``search_every_frames``), and the world stays F0."""

from __future__ import annotations

import numpy as np
import pytest

from byogg.errors import ConfigError
from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import make_T, so3_exp
from byogg.hand.hannes import HannesHand
from byogg.pipeline import Pipeline, PipelineConfig
from byogg.pointcloud import CloudConfig
from byogg.run.config import run_config_from_dict
from byogg.types import DepthMap, GraspSet, OdometryResult, RgbFrame

K = Intrinsics(fx=100.0, fy=100.0, cx=16.0, cy=12.0, width_px=32, height_px=24)
# the grasp the generator finds, in the camera frame of the image it was given
C_CAM, A_CAM, B_CAM = np.array([0.01, 0.02, 0.25]), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])


class FlatDepth:
    def predict(self, frame: RgbFrame) -> DepthMap:
        return DepthMap.from_raw(np.full((24, 32), 0.5, np.float32), frame.intrinsics)


class FindsOnFrame:
    """Gives one grasp on frames with index >= ``first_frame``; records the frames it was called on."""

    def __init__(self, first_frame: int) -> None:
        self.first_frame, self.frames = first_frame, []

    def generate(self, cloud, *, rng):  # noqa: ANN001
        n = 1 if self.current >= self.first_frame else 0
        self.frames.append(self.current)
        return GraspSet(
            contacts_m=np.tile(C_CAM, (n, 1)),
            approaches=np.tile(A_CAM, (n, 1)),
            baselines=np.tile(B_CAM, (n, 1)),
            widths_m=np.full(n, 0.05),
            scores=np.full(n, 0.5),
        )


def T_true(i: int) -> np.ndarray:
    """The camera of frame ``i`` in F0 (moving forward and turning)."""
    return make_T(so3_exp(np.array([0.0, 0.02 * i, 0.0])), np.array([0.005 * i, 0.0, 0.01 * i]))


class TrueOdometry:
    """Reports the true pose of each frame relative to the frame it was started on; records the starts and, per
    start, the frames it was given."""

    def __init__(self) -> None:
        self.starts: list[int] = []
        self.updates: dict[int, list[int]] = {}

    def start(self, frame0, depth0):  # noqa: ANN001
        self.starts.append(frame0.index)
        self.updates[frame0.index] = []
        return OdometryResult(T_world_cam=np.eye(4), tracking_ok=True, timestamp_s=frame0.timestamp_s)

    def update(self, frame):  # noqa: ANN001
        self.updates[self.starts[-1]].append(frame.index)
        T = np.linalg.inv(T_true(self.starts[-1])) @ T_true(frame.index)
        return OdometryResult(
            T_world_cam=T, tracking_ok=True, timestamp_s=frame.timestamp_s, index=frame.index
        )

    def reset(self) -> None:
        self.starts = []


class Depth(FlatDepth):
    def __init__(self, gen: FindsOnFrame) -> None:
        self.gen = gen

    def predict(self, frame: RgbFrame) -> DepthMap:
        self.gen.current = frame.index
        return super().predict(frame)


def _frame(i: int) -> RgbFrame:
    return RgbFrame(image_rgb_u8=np.zeros((24, 32, 3), np.uint8), intrinsics=K, timestamp_s=i / 30, index=i)


def _pipe(first_frame: int, every: int, attempts: int = 1) -> tuple[Pipeline, FindsOnFrame, TrueOdometry]:
    gen, odo = FindsOnFrame(first_frame), TrueOdometry()
    pipe = Pipeline(
        depth=Depth(gen),
        grasps=gen,
        odometry=odo,
        hand=HannesHand(),
        cloud=CloudConfig(n_points=100),
        grasp_attempts=attempts,
        search_every_frames=every,
    )
    return pipe, gen, odo


def test_a_later_frame_becomes_the_reference_and_the_world_stays_f0():
    pipe, gen, odo = _pipe(first_frame=7, every=3)
    ref0 = pipe.on_trigger(_frame(0))
    assert len(ref0.grasps) == 0 and pipe.awaiting_grasps
    steps = {i: pipe.track(_frame(i)) for i in range(1, 16)}
    # tried on frames 3, 6, 9 (every third tracked frame); 9 is the first at or after 7. Its grasps count three
    # frames later (its compute time), at frame 12, when the odometry starts again at frame 9, with its depth, and
    # catches up on frames 10-12
    assert gen.frames == [0, 3, 6, 9]
    assert [i for i, s in steps.items() if s.new_reference] == [12]
    assert odo.starts == [0, 9]
    assert odo.updates == {0: list(range(1, 13)), 9: list(range(10, 16))}
    ref = pipe.reference
    assert ref.frame.index == 9 and ref.searches == 3 and not pipe.awaiting_grasps
    np.testing.assert_allclose(ref.T_world_ref, T_true(9), atol=1e-12)
    # the grasps are carried into F0: the contact seen from frame 9 is T_true(9) applied to it
    T9 = T_true(9)
    np.testing.assert_allclose(ref.grasps.contacts_m[0], T9[:3, :3] @ C_CAM + T9[:3, 3], atol=1e-12)
    np.testing.assert_allclose(ref.grasps.approaches[0], T9[:3, :3] @ A_CAM, atol=1e-12)
    np.testing.assert_allclose(ref.grasps_in_reference().contacts_m[0], C_CAM, atol=1e-12)
    # every pose, before and after the new reference, is in F0
    for i, s in steps.items():
        np.testing.assert_allclose(s.odometry.T_world_cam, T_true(i), atol=1e-12)
    # while awaiting there is no candidate; afterwards the selection sees the grasp
    assert all(s.selection.index is None for i, s in steps.items() if i <= 12)
    assert steps[15].selection.index == 0
    np.testing.assert_allclose(
        steps[15].selection.distance_m, np.linalg.norm(ref.centres_m[0] - T_true(15)[:3, 3])
    )


def test_off_and_nothing_found():
    pipe, gen, _ = _pipe(first_frame=2, every=0)
    pipe.on_trigger(_frame(0))
    assert not pipe.awaiting_grasps
    assert not any(pipe.track(_frame(i)).new_reference for i in range(1, 6))
    assert gen.frames == [0]  # the authors' controller: the trigger frame only
    pipe, gen, _ = _pipe(first_frame=100, every=2, attempts=2)
    pipe.on_trigger(_frame(0))
    for i in range(1, 7):
        pipe.track(_frame(i))
    assert gen.frames == [0, 0, 2, 2, 4, 4, 6, 6]  # each try samples the cloud grasp_attempts times
    assert pipe.awaiting_grasps and pipe.reference.frame.index == 0


def test_found_at_the_trigger_no_search():
    pipe, gen, odo = _pipe(first_frame=0, every=1)
    assert len(pipe.on_trigger(_frame(0)).grasps) == 1 and not pipe.awaiting_grasps
    for i in range(1, 4):
        pipe.track(_frame(i))
    assert gen.frames == [0] and odo.starts == [0] and pipe.reference.searches == 0
    np.testing.assert_array_equal(pipe.reference.T_world_ref, np.eye(4))


def test_config():
    assert PipelineConfig().search_every_frames == 10
    assert run_config_from_dict({"pipeline": {"search_every_frames": 0}}).pipeline.search_every_frames == 0
    for bad in (-1, 2.5, "3", True):
        with pytest.raises(ConfigError, match="search_every_frames"):
            run_config_from_dict({"pipeline": {"search_every_frames": bad}})
