"""byogg's pipeline in a study: the :class:`byogg.pipeline.PipelineConfig` of ``[pipeline]`` and the pipeline.

The study runner builds one pipeline per process (:class:`byogg.sim.trials.study.TrialRunner`) and hands it to
each byogg trial; every attempt resets it.
"""

from __future__ import annotations

from byogg.hand.hannes import HannesConfig, HannesHand
from byogg.pipeline import Pipeline, PipelineConfig, StageSpec
from byogg.selection import SelectionConfig
from byogg.sim.hannes_mjcf import open_hand_envelope_m
from byogg.sim.trials.config import StudyConfig, stage_spec

__all__ = ["build_pipeline", "pipeline_config"]


def pipeline_config(cfg: StudyConfig) -> PipelineConfig:
    """The pipeline of ``cfg``: its components (a ``hannes`` hand with the simulated hand's right-hand rule;
    with ``grasps_see_the_hand`` the ``antipodal`` generator gets the simulated hand's open envelope, measured
    on the MJCF hand), the selection's trigger distance and preference, the grasp attempts and the search."""
    p = cfg.pipeline
    grasps = stage_spec(cfg, "grasps")
    if grasps.name == "antipodal" and p.grasps_see_the_hand:
        hand = HannesHand(HannesConfig(right_hand_fold_wps=cfg.trial.right_hand_fold_wps))
        envelope = open_hand_envelope_m(hand, cfg.trial.hand)
        grasps = StageSpec(grasps.name, {**grasps.params, "hand_envelope_m": envelope})
    return PipelineConfig(
        depth=stage_spec(cfg, "depth"),
        grasps=grasps,
        odometry=stage_spec(cfg, "odometry"),
        hand=stage_spec(cfg, "hand"),
        selection=SelectionConfig(
            trigger_distance_m=p.trigger_distance_m, prefer_executable=p.prefer_executable
        ),
        grasp_attempts=p.grasp_attempts,
        search_every_frames=p.search_every_frames,
    )


def build_pipeline(cfg: StudyConfig) -> Pipeline:
    """A new pipeline for the byogg trials of ``cfg`` (its components from the registries).

    Raises:
        ByoggError: a component cannot be made (unknown name, bad parameters, missing weights or extra).
    """
    return Pipeline.from_config(pipeline_config(cfg))
