"""`byogg run` when the trigger frame gives no grasp: a later frame becomes the reference, the outputs stay in F0."""

from __future__ import annotations

import json

import numpy as np

from byogg.eval.trajectory import ate
from byogg.io.trajectory import read_tum
from byogg.pipeline import Pipeline
from byogg.run.config import RunConfig
from byogg.run.outputs import summary_lines
from byogg.run.replay import run_to_dir
from byogg.types import GraspSet


class Blind:
    """Wraps the depth and the generator: no grasp on frames before ``first_frame``; records the frames tried."""

    def __init__(self, pipe: Pipeline, first_frame: int) -> None:
        self.depth, self.grasps, self.first_frame, self.frames = pipe.depth, pipe.grasps, first_frame, []
        pipe.depth, pipe.grasps = self, self

    def predict(self, frame):  # noqa: ANN001
        self.frames.append(frame.index)
        return self.depth.predict(frame)

    def generate(self, cloud, *, rng):  # noqa: ANN001
        g = self.grasps.generate(cloud, rng=rng)
        return g if self.frames[-1] >= self.first_frame else GraspSet.empty()


def _run(root, out, every: int, first_frame: int):
    cfg = RunConfig()
    pipe = Pipeline.from_config(cfg.pipeline)
    pipe.search_every_frames = every
    blind = Blind(pipe, first_frame)
    run = run_to_dir(root, out, cfg, pipeline=pipe)
    return json.loads((out / "result.json").read_text()), blind, run


def test_a_later_reference_grasps_and_the_world_stays_f0(analytic_seq, tmp_path):
    root, _, poses = analytic_seq
    base, _, _ = _run(root, tmp_path / "base", every=2, first_frame=0)
    res, blind, run = _run(root, tmp_path / "late", every=2, first_frame=5)
    assert base["status"] == res["status"] == "grasped"
    assert base["reference_frame"] == 0 and base["searches"] == 0
    # frame 0 (3 cloud samples), then every second tracked frame until one at or after frame 5
    assert blind.frames == [0, 2, 4, 6]
    assert res["trigger_frame"] == 0 and res["reference_frame"] == 6 and res["searches"] == 3
    # the trajectory is every processed frame from the trigger on, in F0, as without the search
    ts, Ts = read_tum(tmp_path / "late" / "trajectory.txt")
    assert len(ts) == res["grasp_frame"] + 1 and ts[0] == 0.0
    np.testing.assert_allclose(Ts[0], np.eye(4), atol=1e-9)
    assert ate(Ts, np.asarray(poses)[: len(Ts)]).rmse < 0.01
    # the grasps of frame 6 are carried into F0: the selected one lies where frame 0's grasps are
    c_late = np.array(res["selected"]["centre_m"])
    c_base = np.array(
        [g["centre_m"] for g in json.loads((tmp_path / "base" / "grasps.json").read_text())["grasps"]]
    )
    assert np.min(np.linalg.norm(c_base - c_late, axis=1)) < 0.01
    assert any("the grasps come from frame 6" in line for line in summary_lines(run))
    assert (tmp_path / "late" / "summary.png").stat().st_size > 50_000


def test_no_frame_gives_a_grasp(analytic_seq, tmp_path):
    root, _, _ = analytic_seq
    res, blind, run = _run(root, tmp_path / "none", every=10, first_frame=10**6)
    assert res["status"] == "no_grasps" and res["selected"] is None and res["hand"] is None
    assert blind.frames == [0, 10, 20, 30]  # the 40-frame sequence, every tenth tracked frame
    assert res["searches"] == 3 and res["reference_frame"] == 0
    assert "nor did the 3 approach frames tried after it" in " ".join(summary_lines(run))
    ops = [r["op"] for r in res["hand_log"]]
    assert ops and ops[-1] == "go_home" and "send" not in ops
