"""One closed-loop trial (:func:`run_trial`): the world, the method's attempts, the row of ``trials.csv``."""

from __future__ import annotations

import time
from pathlib import Path

from byogg.errors import ConfigError
from byogg.pipeline import Pipeline
from byogg.sim.trials.byogg_trial import ByoggTrial
from byogg.sim.trials.components import build_pipeline
from byogg.sim.trials.config import StudyConfig
from byogg.sim.trials.result import TrialResult, TrialSpec, subject_name
from byogg.sim.trials.ssc_trial import SscTrial
from byogg.sim.trials.world import World
from byogg.viz.trials import write_trial_video

__all__ = ["run_trial"]


def run_trial(
    spec: TrialSpec,
    cfg: StudyConfig,
    *,
    pipeline: Pipeline | None = None,
    video_dir: str | Path | None = None,
) -> TrialResult:
    """Run one trial (deterministic for ``spec`` and ``cfg``).

    Args:
        spec: which trial.
        cfg: the study's configuration.
        pipeline: byogg's pipeline (reset by every attempt; its hand may be any
            :class:`byogg.hand.base.HandModel`); None: a new one from ``cfg`` (:func:`build_pipeline`). The SSC
            methods do not use it.
        video_dir: when given, write ``trial_NNNN.mp4`` and ``trial_NNNN_strip.png`` there.

    Returns:
        The trial's row; a world that cannot be drawn is a failed trial (``world: ...``).

    Raises:
        ByoggError: the pipeline cannot be made. Any exception but a component's
            :class:`byogg.errors.ByoggError` at the trigger (a failed attempt) propagates: a bug is not a result.
    """
    t_wall = time.perf_counter()
    method = cfg.study.method
    res = TrialResult(
        trial=spec.trial,
        subject=subject_name(spec.subject),
        object=spec.object,
        method=method,
        outcome="fail",
        total_time_s=float("nan"),
        start_s=float("nan"),
        stop_s=float("nan"),
        seed=spec.seed,
        session_index=spec.session_index,
        **cfg.components(),
    )
    try:
        w = World(spec, cfg, record=video_dir is not None)
    except ConfigError as exc:
        res.failure_reason = f"world: {exc}"
        res.wall_s = time.perf_counter() - t_wall
        return res
    try:
        if method == "byogg":
            res = ByoggTrial(w, spec, res, pipeline if pipeline is not None else build_pipeline(cfg)).run()
        else:
            res = SscTrial(w, spec, res).run()
        if video_dir is not None and w.recorder is not None:
            write_trial_video(
                Path(video_dir),
                spec.trial,
                w.recorder.frames,
                w.recorder.palm_frames,
                title=f"trial {spec.trial} {res.subject} {spec.object} {method}: {res.outcome}",
            )
    finally:
        w.close()
    res.wall_s = time.perf_counter() - t_wall
    return res
