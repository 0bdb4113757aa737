"""Components are swappable: a user's own grasp generator and odometry plug into the pipeline."""

import importlib.util
from pathlib import Path

import numpy as np

from byogg.depth import DEPTH
from byogg.grasp.base import GRASP, GraspGenerator
from byogg.hand.base import HAND
from byogg.io.sequence import open_sequence
from byogg.pipeline import Pipeline
from byogg.run.replay import replay_sequence
from byogg.types import OdometryResult


def _load_example():
    path = Path(__file__).resolve().parents[1] / "examples" / "custom_grasp_generator.py"
    spec = importlib.util.spec_from_file_location("custom_grasp_generator", path)
    mod = importlib.util.module_from_spec(spec)
    if "nearest_top" not in GRASP.names():
        import sys

        sys.modules[spec.name] = mod  # dataclasses look their module up there
        spec.loader.exec_module(mod)
    return mod


class GroundTruthOdometry:
    """A user's odometry: reads poses from a list (structural Protocol, no subclassing)."""

    def __init__(self, poses):
        self.poses = poses

    def start(self, frame0, depth0):
        self.T0_inv = np.linalg.inv(self.poses[frame0.index])
        return OdometryResult(T_world_cam=np.eye(4), tracking_ok=True, timestamp_s=frame0.timestamp_s)

    def update(self, frame):
        return OdometryResult(T_world_cam=self.T0_inv @ self.poses[frame.index], tracking_ok=True,
                              timestamp_s=frame.timestamp_s, index=frame.index)

    def reset(self):
        pass


def test_example_generator_registers_and_runs(analytic_seq):
    _load_example()
    assert "nearest_top" in GRASP.names()
    gen = GRASP.create("nearest_top")
    assert isinstance(gen, GraspGenerator)
    root, _, poses = analytic_seq
    seq = open_sequence(root)
    pipe = Pipeline(depth=DEPTH.create("sensor"), grasps=gen, odometry=GroundTruthOdometry(np.asarray(poses)),
                    hand=HAND.create("hannes"))
    res = replay_sequence(seq, pipe)
    assert len(res.reference.grasps) == 1
    # With ground-truth odometry the trajectory is the ground truth, exactly.
    np.testing.assert_allclose(res.poses[-1].T_world_cam, poses[res.poses[-1].index], atol=1e-12)
    assert res.status in ("grasped", "not_reached")
