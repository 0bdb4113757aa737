"""Bring your own grasp generator: a ten-line generator plugged into byogg.

Any object with ``generate(cloud, *, rng) -> GraspSet`` is a grasp generator. This one puts a
top-down grasp above the point nearest to the camera. Register it to use it by name
(``byogg run SEQ --grasps nearest_top``) from Python, or publish it as an entry point in the
group ``byogg.grasps`` of your own package so the CLI finds it:

    [project.entry-points."byogg.grasps"]
    nearest_top = "my_package.grasps"

Run: ``python examples/custom_grasp_generator.py SEQ OUT``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from byogg.grasp.base import GRASP
from byogg.pipeline import PipelineConfig, StageSpec
from byogg.run.config import RunConfig
from byogg.run.outputs import summary_lines
from byogg.run.replay import run_to_dir
from byogg.types import GraspSet, PointCloud


@dataclass(frozen=True)
class NearestTopConfig:
    width_m: float = 0.06


class NearestTopGenerator:
    def __init__(self, cfg: NearestTopConfig) -> None:
        self.cfg = cfg

    def generate(self, cloud: PointCloud, *, rng: np.random.Generator) -> GraspSet:
        if len(cloud) == 0:
            return GraspSet.empty()
        p = cloud.points_cam_m[np.argmin(cloud.points_cam_m[:, 2])].astype(np.float64)
        approach = np.array([[0.0, 0.0, 1.0]])  # along the optical axis, away from the camera
        baseline = np.array([[1.0, 0.0, 0.0]])
        contact = p[None] - 0.5 * self.cfg.width_m * baseline
        return GraspSet(contacts_m=contact, approaches=approach, baselines=baseline,
                        widths_m=np.array([self.cfg.width_m]), scores=np.array([1.0]))


@GRASP.register("nearest_top", config=NearestTopConfig, summary="example: one grasp on the nearest point")
def _make(cfg: NearestTopConfig) -> NearestTopGenerator:
    return NearestTopGenerator(cfg)


if __name__ == "__main__":
    seq, out = sys.argv[1], sys.argv[2]
    res = run_to_dir(seq, out, RunConfig(pipeline=PipelineConfig(grasps=StageSpec("nearest_top"))))
    print("\n".join(summary_lines(res)))
