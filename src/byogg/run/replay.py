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

import numpy as np

from byogg.control import TRIGGER, Controller, ControllerConfig, Outcome, RequestGrasps, TriggerDetector
from byogg.errors import InputError
from byogg.hw.simulated import SimulatedProsthesis
from byogg.io.sequence import Sequence, open_sequence
from byogg.pipeline import Pipeline, Reference
from byogg.run.config import RunConfig
from byogg.run.outputs import write_run
from byogg.run.result import FramePose, RunResult
from byogg.types import ControllerState, HandCommand, RgbFrame

__all__ = ["FramePose", "RunResult", "replay_sequence", "run_to_dir"]

logger = logging.getLogger(__name__)


def _percentile(x: list[float], q: float) -> float | None:
    return float(np.percentile(x, q)) if x else None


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
    cfg = controller or ControllerConfig()
    pipeline.reset()
    requested: list[RequestGrasps] = []
    ctl: Controller
    hand = SimulatedProsthesis(clock=lambda: float(ctl.now_s or 0.0))
    ctl = Controller(hand, cfg, trigger=emg_detector, on_action=lambda a: requested.append(a) if isinstance(a, RequestGrasps) else None)

    poses: list[FramePose] = []
    track_ms: list[float] = []
    mapping_ms: float | None = None
    reference: Reference | None = None
    trig_idx: int | None = None
    grasp_idx: int | None = None
    selected: int | None = None
    selection_rule: str | None = None
    executable_preferred: bool | None = None
    command: HandCommand | None = None
    first: RgbFrame | None = None
    emg = seq.emg if trigger == "emg" else None
    emg_pos = 0
    t_last = 0.0

    with hand:
        for frame in seq.frames():
            if progress:
                progress(frame.index + 1)
            t = frame.timestamp_s
            t_last = t
            if first is None:
                first = frame
            if reference is None:
                # Waiting for the start trigger.
                if trigger == "frame":
                    if frame.index == trigger_frame:
                        ctl.trigger(t, source="frame")
                    else:
                        ctl.tick(t)
                else:
                    assert emg is not None
                    while emg_pos < len(emg) and emg[emg_pos, 0] <= t:
                        ts, o, c = emg[emg_pos]
                        ctl.update_emg(float(ts), float(o), float(c))
                        emg_pos += 1
                    ctl.tick(t)
                if not requested or ctl.state is not ControllerState.APPROACH:
                    requested.clear()
                    continue
                requested.clear()
                trig_idx = frame.index
                reference = pipeline.on_trigger(frame)
                if len(reference.grasps) or not pipeline.awaiting_grasps:  # else later frames are tried
                    ctl.grasps_ready(t, len(reference.grasps))
                poses.append(FramePose(frame.index, t, np.eye(4), True, None, float("inf")))
                if ctl.state is not ControllerState.APPROACH:
                    break
                continue

            # Approach: odometry + selection on every frame.
            st = pipeline.track(frame)
            track_ms.append(st.elapsed_ms)
            if st.new_reference:  # a later frame gave the grasps (search_every_frames)
                reference = pipeline.reference
                ctl.grasps_ready(t, len(reference.grasps))
            sel = st.selection
            poses.append(FramePose(frame.index, t, np.array(st.odometry.T_world_cam), st.odometry.tracking_ok, sel.index, sel.distance_m))
            ctl.tracking(t, st.odometry.tracking_ok)
            if ctl.state is not ControllerState.APPROACH:
                break
            if sel.triggered and sel.index is not None:
                command, mapping_ms = pipeline.map_grasp(sel.index, st.odometry.T_world_cam)
                selected, grasp_idx, selection_rule = sel.index, frame.index, sel.rule
                executable_preferred = sel.executable_preferred
                ctl.distance_reached(t, command)
                break

        # Let the controller finish (fingers close, hold, home) or end the approach safely.
        if ctl.state is ControllerState.APPROACH:
            ctl.abort(t_last, Outcome.NO_GRASPS if pipeline.awaiting_grasps else Outcome.NOT_REACHED)
        if ctl.state is not ControllerState.IDLE:
            ctl.tick(float(ctl.now_s or t_last) + cfg.max_run_s + 1.0)
        status = str(ctl.status) if ctl.status is not None else str(Outcome.NOT_TRIGGERED)
        if reference is None:
            status = str(Outcome.NOT_TRIGGERED)
        elif not len(reference.grasps):  # no frame gave a grasp, whatever ended the approach
            status = str(Outcome.NO_GRASPS)
        hand_log = [
            {"t_s": r.t_s, "op": r.op, "requested": r.requested, "clamped": r.clamped, "refused": r.refused}
            for r in hand.records
        ]
    transitions = [
        {"t_s": tr.t_s, "event": tr.event.value, "from": tr.from_state.value, "to": tr.to_state.value,
         "actions": [type(a).__name__ for a in tr.actions]}
        for tr in ctl.transitions
    ]
    timings: dict[str, float | None] = {
        "depth": reference.timings_ms["depth"] if reference else None,
        "pointcloud": reference.timings_ms["pointcloud"] if reference else None,
        "grasps": reference.timings_ms["grasps"] if reference else None,
        "odometry_median": _percentile(track_ms, 50),
        "odometry_p95": _percentile(track_ms, 95),
        "mapping": mapping_ms,
    }
    return RunResult(
        status=status,
        trigger_frame=trig_idx,
        grasp_frame=grasp_idx,
        reference=reference,
        poses=poses,
        selected=selected,
        selection_rule=selection_rule,
        executable_preferred=executable_preferred,
        command=command,
        timings_ms=timings,
        components=dict(pipeline.names),
        first_frame=first,
        hand_log=hand_log,
        transitions=transitions,
        n_frames=n,
        searches=pipeline.searches,
    )


def run_to_dir(
    seq_path: str | Path,
    out: str | Path,
    cfg: RunConfig | None = None,
    *,
    trigger: str = "frame",
    trigger_frame: int = 0,
    intrinsics_path: str | Path | None = None,
    pipeline: Pipeline | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> RunResult:
    """Open ``seq_path``, replay it with ``cfg`` and write the outputs to ``out`` (the library form of ``byogg run``).

    Args:
        progress: called with (frames read, total frames).
    """

    cfg = cfg or RunConfig()
    pipeline = pipeline or Pipeline.from_config(cfg.pipeline)  # unknown names fail before any work
    detector = TRIGGER.create(cfg.trigger.name, **dict(cfg.trigger.params)) if trigger == "emg" else None
    seq = open_sequence(seq_path, intrinsics_path=intrinsics_path)
    res = replay_sequence(
        seq,
        pipeline,
        controller=cfg.controller,
        trigger=trigger,
        trigger_frame=trigger_frame,
        emg_detector=detector,
        progress=(lambda k: progress(k, len(seq))) if progress else None,
    )
    write_run(out, res, sequence=str(seq_path), gt_T_world_cams=seq.poses_gt)
    return res
