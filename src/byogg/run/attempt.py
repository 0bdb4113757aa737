"""One attempt's approach, from its reference frame F0 to the distance trigger, in the run contract's terms.

The pipeline's part of an approach frame is :func:`approach_step` (odometry, selection and, when the distance
trigger fired, the hand command of the selected grasp); :class:`AttemptLog` hands each step to the controller
and keeps what the run outputs (:class:`~byogg.run.result.RunResult`) are written from. A replay
(:mod:`byogg.run.replay`) calls both on one thread, frame after frame; the live loop (``byogg.live``) computes
the steps in its perception worker and applies them on its own thread in frame order. Both therefore make the
same decisions from the same frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from byogg.control import Controller, Outcome
from byogg.pipeline import Pipeline, Reference, TrackStep
from byogg.run.result import FramePose, RunResult
from byogg.types import ControllerState, HandCommand, RgbFrame

__all__ = ["ApproachStep", "AttemptLog", "approach_step", "transitions_table"]


def _percentile(x: list[float], q: float) -> float | None:
    return float(np.percentile(x, q)) if x else None


@dataclass(frozen=True)
class ApproachStep:
    """What the pipeline computed for one approach frame.

    Attributes:
        frame: the frame.
        track: the pipeline's step (pose in the world = F0 camera, selection, time).
        reference: the pipeline's reference after this step when the step adopted a new one (a search's), else None.
        searches: approach frames tried as the reference so far (:attr:`Pipeline.searches` after the step).
        command: the hand command of the selected grasp when the distance trigger fired, else None.
        mapping_ms: the time of that mapping.
    """

    frame: RgbFrame
    track: TrackStep
    reference: Reference | None = None
    searches: int = 0
    command: HandCommand | None = None
    mapping_ms: float | None = None


def approach_step(pipeline: Pipeline, frame: RgbFrame) -> ApproachStep:
    """Track ``frame`` (after :meth:`Pipeline.on_trigger`) and, when the distance trigger fires, map the grasp.

    The mapping is pure (the hand model keeps no state), so computing it before the controller has seen the
    frame changes nothing: :meth:`AttemptLog.apply` uses it only when the controller is still approaching.
    """
    st = pipeline.track(frame)
    sel = st.selection
    cmd, mapping_ms = None, None
    if sel.triggered and sel.index is not None:
        cmd, mapping_ms = pipeline.map_grasp(sel.index, st.odometry.T_world_cam)
    return ApproachStep(
        frame=frame,
        track=st,
        reference=pipeline.reference if st.new_reference else None,
        searches=pipeline.searches,
        command=cmd,
        mapping_ms=mapping_ms,
    )


class AttemptLog:
    """The frames of one attempt's approach as the controller takes them, and the run result they give.

    Args:
        search_every_frames: the pipeline's :attr:`Pipeline.search_every_frames` (whether a reference without
            grasps waits for a later frame's).
    """

    def __init__(self, search_every_frames: int) -> None:
        self.search_every_frames = int(search_every_frames)
        self.poses: list[FramePose] = []
        self.track_ms: list[float] = []
        self.mapping_ms: float | None = None
        self.reference: Reference | None = None
        self.trig_idx: int | None = None
        self.grasp_idx: int | None = None
        self.selected: int | None = None
        self.selection_rule: str | None = None
        self.executable_preferred: bool | None = None
        self.command: HandCommand | None = None
        self.searches = 0
        # the pipeline's per-frame budget (byogg.pipeline): frames over it, deferred tries, skipped catch-up frames
        self.budget = {"frames_over_budget": 0, "search_frames_deferred": 0, "catchup_frames_skipped": 0}

    @property
    def awaiting_grasps(self) -> bool:
        """True while the reference has no grasp and later frames will be tried (:attr:`Pipeline.awaiting_grasps`)."""
        return self.reference is not None and not len(self.reference.grasps) and self.search_every_frames > 0

    def start(self, ctl: Controller, t_s: float, reference: Reference) -> bool:
        """F0's reference is ready: announce its grasps to the controller (unless later frames will be tried).

        Args:
            ctl: the controller (in APPROACH since the trigger).
            t_s: the controller's time of the event.
            reference: what :meth:`Pipeline.on_trigger` returned.

        Returns:
            Whether the approach goes on.
        """
        frame = reference.frame
        self.trig_idx = frame.index
        self.reference = reference
        if len(reference.grasps) or not self.awaiting_grasps:
            ctl.grasps_ready(t_s, len(reference.grasps))
        self.poses.append(FramePose(frame.index, frame.timestamp_s, np.eye(4), True, None, float("inf")))
        return ctl.state is ControllerState.APPROACH

    def apply(self, ctl: Controller, t_s: float, step: ApproachStep) -> bool:
        """Hand one approach step to the controller; the distance trigger sends the mapped command.

        Returns:
            Whether the approach goes on (False once the controller left APPROACH or the grasp was sent).
        """
        st, frame = step.track, step.frame
        self.track_ms.append(st.elapsed_ms)
        self.searches = step.searches
        self.budget["frames_over_budget"] += int(st.over_budget)
        self.budget["search_frames_deferred"] += int(st.search_deferred)
        self.budget["catchup_frames_skipped"] += st.catchup_skipped
        if st.new_reference:  # a later frame gave the grasps (search_every_frames)
            assert step.reference is not None
            self.reference = step.reference
            ctl.grasps_ready(t_s, len(self.reference.grasps))
        sel = st.selection
        self.poses.append(FramePose(frame.index, frame.timestamp_s, np.array(st.odometry.T_world_cam),
                                    st.odometry.tracking_ok, sel.index, sel.distance_m))
        ctl.tracking(t_s, st.odometry.tracking_ok)
        if ctl.state is not ControllerState.APPROACH:
            return False
        if sel.triggered and sel.index is not None:
            assert step.command is not None
            self.command, self.mapping_ms = step.command, step.mapping_ms
            self.selected, self.grasp_idx, self.selection_rule = sel.index, frame.index, sel.rule
            self.executable_preferred = sel.executable_preferred
            ctl.distance_reached(t_s, self.command)
            return False
        return True

    def status(self, outcome: Outcome | None) -> str:
        """The run status of the controller's ``outcome``: ``not_triggered`` without a reference, ``no_grasps``
        when no frame gave a grasp (whatever ended the approach)."""
        if self.reference is None:
            return str(Outcome.NOT_TRIGGERED)
        if not len(self.reference.grasps):
            return str(Outcome.NO_GRASPS)
        return str(outcome) if outcome is not None else str(Outcome.NOT_TRIGGERED)

    def result(
        self,
        *,
        status: str,
        components: dict[str, str],
        first_frame: RgbFrame | None,
        hand_log: list[dict[str, Any]],
        transitions: list[dict[str, Any]],
        n_frames: int,
    ) -> RunResult:
        """The attempt as a :class:`RunResult` (what ``byogg run`` writes)."""
        ref = self.reference
        timings: dict[str, float | None] = {
            "depth": ref.timings_ms["depth"] if ref else None,
            "pointcloud": ref.timings_ms["pointcloud"] if ref else None,
            "grasps": ref.timings_ms["grasps"] if ref else None,
            "odometry_median": _percentile(self.track_ms, 50),
            "odometry_p95": _percentile(self.track_ms, 95),
            "mapping": self.mapping_ms,
            **self.budget,  # counts, not times
        }
        return RunResult(
            status=status,
            trigger_frame=self.trig_idx,
            grasp_frame=self.grasp_idx,
            reference=ref,
            poses=self.poses,
            selected=self.selected,
            selection_rule=self.selection_rule,
            executable_preferred=self.executable_preferred,
            command=self.command,
            timings_ms=timings,
            components=dict(components),
            first_frame=first_frame,
            hand_log=hand_log,
            transitions=transitions,
            n_frames=n_frames,
            searches=self.searches,
        )


def transitions_table(transitions: list[Any]) -> list[dict[str, Any]]:
    """The controller's logged transitions (:attr:`Controller.transitions`) as the run contract's dicts."""
    return [
        {"t_s": tr.t_s, "event": tr.event.value, "from": tr.from_state.value, "to": tr.to_state.value,
         "actions": [type(a).__name__ for a in tr.actions]}
        for tr in transitions
    ]
