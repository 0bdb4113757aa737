"""Pipeline.on_trigger samples the cloud anew while the generator finds nothing (``grasp_attempts``)."""

from __future__ import annotations

import numpy as np
import pytest

from byogg.errors import ConfigError
from byogg.geometry.camera import Intrinsics
from byogg.hand.hannes import HannesHand
from byogg.pipeline import Pipeline, PipelineConfig
from byogg.pointcloud import CloudConfig
from byogg.run.config import run_config_from_dict
from byogg.types import DepthMap, GraspSet, OdometryResult, RgbFrame

K = Intrinsics(fx=100.0, fy=100.0, cx=16.0, cy=12.0, width_px=32, height_px=24)


class RampDepth:
    def predict(self, frame: RgbFrame) -> DepthMap:
        return DepthMap.from_raw(
            np.linspace(0.3, 0.6, 24 * 32, dtype=np.float32).reshape(24, 32), frame.intrinsics
        )


class FindsOnCall:
    """Returns nothing until its ``succeed_on``-th call; records the clouds it was given."""

    def __init__(self, succeed_on: int) -> None:
        self.succeed_on, self.clouds = succeed_on, []

    def generate(self, cloud, *, rng):  # noqa: ANN001
        self.clouds.append(np.array(cloud.points_cam_m))
        n = 1 if len(self.clouds) >= self.succeed_on else 0
        return GraspSet(
            contacts_m=np.tile([0.0, 0.0, 0.4], (n, 1)),
            approaches=np.tile([0.0, 0.0, 1.0], (n, 1)),
            baselines=np.tile([1.0, 0.0, 0.0], (n, 1)),
            widths_m=np.full(n, 0.05),
            scores=np.full(n, 0.5),
        )


class Still:
    def start(self, frame0, depth0):  # noqa: ANN001
        return OdometryResult(T_world_cam=np.eye(4), tracking_ok=True, timestamp_s=0.0)

    def update(self, frame):  # noqa: ANN001
        return OdometryResult(T_world_cam=np.eye(4), tracking_ok=True, timestamp_s=frame.timestamp_s)


def _pipe(gen: FindsOnCall, attempts: int) -> Pipeline:
    return Pipeline(
        depth=RampDepth(),
        grasps=gen,
        odometry=Still(),
        hand=HannesHand(),
        cloud=CloudConfig(n_points=200),
        grasp_attempts=attempts,
    )


def _frame() -> RgbFrame:
    return RgbFrame(image_rgb_u8=np.zeros((24, 32, 3), np.uint8), intrinsics=K, timestamp_s=0.0)


@pytest.mark.parametrize(
    ("succeed_on", "attempts", "calls", "n"), [(1, 3, 1, 1), (3, 3, 3, 1), (4, 3, 3, 0), (2, 1, 1, 0)]
)
def test_new_cloud_samples_until_a_grasp_is_found(succeed_on, attempts, calls, n):
    gen = FindsOnCall(succeed_on)
    ref = _pipe(gen, attempts).on_trigger(_frame())
    assert len(gen.clouds) == calls == ref.grasp_attempts
    assert len(ref.grasps) == n
    np.testing.assert_array_equal(ref.cloud.points_cam_m, gen.clouds[-1])  # the cloud the grasps came from
    for a, b in zip(gen.clouds[:-1], gen.clouds[1:], strict=True):
        assert not np.array_equal(a, b)  # each attempt is a new sample of D0
    assert set(ref.timings_ms) == {"depth", "pointcloud", "grasps"}


def test_attempts_are_deterministic_and_configurable():
    a, b = FindsOnCall(3), FindsOnCall(3)
    _pipe(a, 3).on_trigger(_frame())
    _pipe(b, 3).on_trigger(_frame())
    for x, y in zip(a.clouds, b.clouds, strict=True):
        np.testing.assert_array_equal(x, y)
    assert PipelineConfig().grasp_attempts == 3
    assert run_config_from_dict({"pipeline": {"grasp_attempts": 1}}).pipeline.grasp_attempts == 1
    for bad in (0, 2.5, "3"):
        with pytest.raises(ConfigError, match="grasp_attempts"):
            run_config_from_dict({"pipeline": {"grasp_attempts": bad}})
    with pytest.raises(ConfigError, match="grasp_attempts"):
        _pipe(FindsOnCall(1), 0)
