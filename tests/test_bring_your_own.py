"""Components are swappable: a user's own grasp generator, odometry and hand model plug into the pipeline."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from byogg.depth import DEPTH
from byogg.grasp.base import GRASP, GraspGenerator
from byogg.hand.base import HAND, HandModel, PlanningHandModel
from byogg.io.sequence import open_sequence
from byogg.pipeline import Pipeline
from byogg.run.replay import replay_sequence
from byogg.types import GraspSet, HandCommand, OdometryResult


@pytest.fixture
def example_generator():
    """The example's module loaded (it registers ``nearest_top``), and the registration undone afterwards:
    the registries are process-wide, and other tests see every registered name."""
    path = Path(__file__).resolve().parents[1] / "examples" / "custom_grasp_generator.py"
    spec = importlib.util.spec_from_file_location("custom_grasp_generator", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    try:
        spec.loader.exec_module(mod)
        yield mod
    finally:
        if "nearest_top" in GRASP.names():
            GRASP.unregister("nearest_top")
        sys.modules.pop(spec.name, None)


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


def test_example_generator_registers_and_runs(analytic_seq, example_generator):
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


class OpenCloseHand:
    """A user's hand model: only ``home`` and ``map_grasp`` (the HandModel Protocol, no planning, not a
    HannesHand): the wrist stays where it is and the fingers open to the grasp's width."""

    def __init__(self):
        self.mapped = []

    def home(self):
        return HandCommand(wps_deg=0.0, wfe_deg=0.0, fingers=0.0, wps_cmd=0, wfe_cmd=50, fingers_cmd=0)

    def map_grasp(self, grasp, T_world_cam):
        closure = float(np.clip(1.0 - grasp.width_m / 0.08, 0.0, 1.0))
        cmd = HandCommand(wps_deg=0.0, wfe_deg=0.0, fingers=closure, wps_cmd=0, wfe_cmd=50,
                          fingers_cmd=int(round(70 * closure)))
        self.mapped.append((grasp, np.array(T_world_cam), cmd))
        return cmd


class GraspOnThePath:
    """A generator with one 6 cm grasp 3 cm ahead of the camera at frame ``k`` (F0 frame, from the poses)."""

    def __init__(self, poses, k):
        T = np.linalg.inv(poses[0]) @ poses[k]
        kw = dict(approaches=T[None, :3, 2], baselines=T[None, :3, 0], widths_m=np.array([0.06]),
                  scores=np.array([1.0]))
        offset = GraspSet(contacts_m=np.zeros((1, 3)), **kw).centres_m()
        self.grasps = GraspSet(contacts_m=(T[:3, 3] + 0.03 * T[:3, 2])[None] - offset, **kw)

    def generate(self, cloud, *, rng):
        return self.grasps


def test_a_users_hand_without_planning_runs_the_pipeline_and_the_replay(analytic_seq):
    hand = OpenCloseHand()
    assert isinstance(hand, HandModel) and not isinstance(hand, PlanningHandModel)
    assert isinstance(HAND.create("hannes"), PlanningHandModel)
    root, _, poses = analytic_seq  # 40 rendered frames of an approach
    poses = np.asarray(poses)
    pipe = Pipeline(depth=DEPTH.create("sensor"), grasps=GraspOnThePath(poses, 20),
                    odometry=GroundTruthOdometry(poses), hand=hand)
    assert pipe.selection_cfg.prefer_executable  # on by default: the pipeline must skip it for this hand
    res = replay_sequence(open_sequence(root), pipe)
    assert res.status == "grasped" and res.selected == 0 and res.grasp_frame == 20
    assert not res.executable_preferred  # a plain HandModel: no executable preference (pipeline docstring)
    assert pipe.executable_mask(np.eye(4)) is None
    (grasp, T_world_cam, cmd), = hand.mapped  # mapped once, at the trigger, from the pose there
    assert res.command == cmd and cmd.fingers_cmd == 18  # 70 * (1 - 0.06 / 0.08)
    assert grasp.width_m == 0.06
    np.testing.assert_allclose(T_world_cam, np.linalg.inv(poses[0]) @ poses[20], atol=1e-12)
