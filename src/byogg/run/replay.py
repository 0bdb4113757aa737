"""Replay a recorded sequence through the controller and the pipeline (``byogg run``).

The controller (state machine) sees the recording's clock: frame ``i`` happens at its
timestamp; EMG samples at theirs. The start trigger is a frame index (``trigger="frame"``) or
an EMG detector on ``emg.csv`` (``trigger="emg"``). After the trigger, each frame goes to the
odometry and the selection; when the distance trigger fires, the selected grasp is mapped to
a hand command and the controller executes the grasp on a simulated hand (timers t_grasp,
hold, release) until it is IDLE again. Every failure ends in the safe state (hand home).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

from byogg.control import TRIGGER, Controller, ControllerConfig, Outcome, RequestGrasps, TriggerDetector
from byogg.errors import InputError
from byogg.hw.simulated import SimulatedProsthesis
from byogg.io.outputs import check_out_dir
from byogg.io.sequence import Sequence, open_sequence
from byogg.pipeline import Pipeline
from byogg.run.attempt import AttemptLog, approach_step, transitions_table
from byogg.run.config import RunConfig, run_config_table
from byogg.run.outputs import write_run
from byogg.run.result import FramePose, RunResult
from byogg.types import ControllerState, RgbFrame

__all__ = ["FramePose", "RunResult", "replay_sequence", "run_to_dir"]

logger = logging.getLogger(__name__)


def _check_trigger(seq: Sequence, trigger: str, trigger_frame: int, emg_detector: TriggerDetector | None) -> None:
    n = len(seq)
    if trigger not in ("frame", "emg"):
        raise InputError(f"trigger: expected 'frame' or 'emg', got {trigger!r}")
    if trigger == "frame" and not (0 <= trigger_frame < n):
        raise InputError(f"--trigger-frame: expected 0..{n - 1} for this {n}-frame sequence, got {trigger_frame}")
    if trigger == "emg":
        if seq.emg is None:
            raise InputError(f"{seq.root}: --trigger emg needs an emg.csv with header 't_s,open,close'")
        if emg_detector is None:
            raise InputError("trigger: an EMG detector is required for --trigger emg")


class _Replay:
    """The state of one replay: the controller on a simulated hand, and what the frames gave so far."""

    def __init__(self, seq: Sequence, pipeline: Pipeline, cfg: ControllerConfig, trigger: str, trigger_frame: int,
                 emg_detector: TriggerDetector | None) -> None:
        self.pipeline, self.cfg = pipeline, cfg
        self.trigger, self.trigger_frame = trigger, trigger_frame
        self.requested: list[RequestGrasps] = []
        self.hand = SimulatedProsthesis(clock=lambda: float(self.ctl.now_s or 0.0))
        self.ctl = Controller(self.hand, cfg, trigger=emg_detector,
                              on_action=lambda a: self.requested.append(a) if isinstance(a, RequestGrasps) else None)
        self.log = AttemptLog(pipeline.search_every_frames)
        self.first: RgbFrame | None = None
        self.emg = seq.emg if trigger == "emg" else None
        self.emg_pos = 0
        self.t_last = 0.0
        self.status = str(Outcome.NOT_TRIGGERED)
        self.hand_log: list[dict] = []

    def step(self, frame: RgbFrame) -> bool:
        """Process one frame; False when the approach is over (no more frames needed)."""
        self.t_last = frame.timestamp_s
        if self.first is None:
            self.first = frame
        if self.log.reference is None:
            return self._wait_for_trigger(frame)
        return self.log.apply(self.ctl, frame.timestamp_s, approach_step(self.pipeline, frame))

    def _wait_for_trigger(self, frame: RgbFrame) -> bool:
        ctl, t = self.ctl, frame.timestamp_s
        if self.trigger == "frame":
            if frame.index == self.trigger_frame:
                ctl.trigger(t, source="frame")
            else:
                ctl.tick(t)
        else:
            assert self.emg is not None
            while self.emg_pos < len(self.emg) and self.emg[self.emg_pos, 0] <= t:
                ts, o, c = self.emg[self.emg_pos]
                ctl.update_emg(float(ts), float(o), float(c))
                self.emg_pos += 1
            ctl.tick(t)
        if not self.requested or ctl.state is not ControllerState.APPROACH:
            self.requested.clear()
            return True
        self.requested.clear()
        return self.log.start(ctl, t, self.pipeline.on_trigger(frame))

    def finish(self) -> None:
        """Let the controller finish (fingers close, hold, home) or end the approach safely; the outcome."""
        ctl = self.ctl
        if ctl.state is ControllerState.APPROACH:
            ctl.abort(self.t_last, Outcome.NO_GRASPS if self.pipeline.awaiting_grasps else Outcome.NOT_REACHED)
        if ctl.state is not ControllerState.IDLE:
            ctl.tick(float(ctl.now_s or self.t_last) + self.cfg.max_run_s + 1.0)
        self.status = self.log.status(ctl.status)
        self.hand_log = [
            {"t_s": r.t_s, "op": r.op, "requested": r.requested, "clamped": r.clamped, "refused": r.refused}
            for r in self.hand.records
        ]

    def result(self, n_frames: int) -> RunResult:
        return self.log.result(
            status=self.status,
            components=dict(self.pipeline.names),
            first_frame=self.first,
            hand_log=self.hand_log,
            transitions=transitions_table(self.ctl.transitions),
            n_frames=n_frames,
        )


def replay_sequence(
    seq: Sequence,
    pipeline: Pipeline,
    *,
    controller: ControllerConfig | None = None,
    trigger: str = "frame",
    trigger_frame: int = 0,
    emg_detector: TriggerDetector | None = None,
    progress: Callable[[int], None] | None = None,
) -> RunResult:
    """Run the controller over a recorded sequence.

    Args:
        seq: an opened sequence.
        pipeline: the stages (fresh or reset).
        controller: timers and budgets.
        trigger: ``"frame"`` (start at ``trigger_frame``) or ``"emg"`` (``emg_detector`` on ``seq.emg``).
        trigger_frame: reference frame index for ``trigger="frame"``.
        emg_detector: detector for ``trigger="emg"``.
        progress: called with the number of frames read so far.

    Raises:
        InputError: ``trigger_frame`` outside the sequence, or ``trigger="emg"`` without ``emg.csv``.
    """
    _check_trigger(seq, trigger, trigger_frame, emg_detector)
    pipeline.reset()
    run = _Replay(seq, pipeline, controller or ControllerConfig(), trigger, trigger_frame, emg_detector)
    with run.hand:
        for frame in seq.frames():
            if progress:
                progress(frame.index + 1)
            if not run.step(frame):
                break
        run.finish()  # inside: the hand's log before it closes
    return run.result(len(seq))


def run_to_dir(
    seq_path: str | Path,
    out: str | Path,
    cfg: RunConfig | None = None,
    *,
    intrinsics_path: str | Path | None = None,
    pipeline: Pipeline | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> RunResult:
    """Open ``seq_path``, replay it with ``cfg`` and write the outputs to ``out`` (the library form of ``byogg run``).

    ``out`` and the configuration are checked before any work; ``OUT/config.toml`` is the complete
    configuration (:func:`byogg.run.config.run_config_table`), which runs the same again.

    Args:
        seq_path: a sequence folder or a video.
        out: the output folder (written atomically).
        cfg: the pipeline, controller and start trigger (default: the defaults).
        intrinsics_path: intrinsics file for a video.
        pipeline: a pipeline built from ``cfg.pipeline`` to reuse (reset here); default: built from it.
        progress: called with (frames read, total frames).

    Raises:
        InputError: an ``out`` that cannot be written, or a bad sequence.
        ConfigError, UnknownComponentError: a bad configuration.
    """
    check_out_dir(out)
    cfg = cfg or RunConfig()
    table = run_config_table(cfg)  # every component's config built: bad parameters fail before any work
    pipeline = pipeline or Pipeline.from_config(cfg.pipeline)
    trig = cfg.trigger
    detector = TRIGGER.create(trig.name, **dict(trig.params)) if trig.source == "emg" else None
    seq = open_sequence(seq_path, intrinsics_path=intrinsics_path)
    res = replay_sequence(
        seq,
        pipeline,
        controller=cfg.controller,
        trigger=trig.source,
        trigger_frame=trig.frame,
        emg_detector=detector,
        progress=(lambda k: progress(k, len(seq))) if progress else None,
    )
    write_run(out, res, sequence=str(seq_path), gt_T_world_cams=seq.poses_gt, config=table)
    return res
