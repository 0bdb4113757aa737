"""The approach-to-grasp pipeline: wires the stages together.

It takes component *instances*, never names or paths (``Pipeline.from_config`` builds them
from the registries). The stages it calls (the data flow of a run, ``docs/design.md``):

* on the trigger (reference frame F0): depth D0 -> point cloud -> grasp candidates, and the
  odometry starts at F0 (world = F0 camera frame); when the generator returns nothing, the cloud is
  sampled from D0 anew and the generator runs again, at most ``grasp_attempts`` times in all (the cloud
  is a random sample of D0, and on a noisy D0 whether a grasp is found depends on it; the authors
  sample once);
* with ``search_every_frames`` = N > 0, when the trigger frame still gives no grasp, every N-th frame of the
  approach that the odometry tracks is tried as a new reference (its depth, cloud, generator), until one
  gives grasps or the controller ends the approach. A try is given N frames to compute (one in flight at a
  time): its grasps count N frames after its own, when the odometry starts again at the new reference, with
  its depth, and catches up on the frames in between. The world stays the trigger frame's camera (F0): the
  new reference's pose in it is the odometry's, its grasps are carried into F0 (:attr:`Reference.T_world_ref`).
  The authors' controller ends the run when the trigger frame gives no grasp (``search_every_frames = 0``);
* on every later frame: odometry pose -> nearest grasp -> distance trigger; with
  ``selection.prefer_executable`` and a hand that is a :class:`byogg.hand.base.PlanningHandModel` (an
  optional capability on top of :class:`~byogg.hand.base.HandModel`, checked with ``isinstance``), the
  nearest grasp the hand executes as planned, at the current camera pose. With a plain ``HandModel`` (only
  ``home`` and ``map_grasp``) :meth:`Pipeline.executable_mask` is None and the selection does not prefer
  executable grasps: it keeps the grasp its rule (distance or arrival) chose;
* when the trigger fires: the candidate grasp -> hand command (always inside the limits).

A per-frame budget (``frame_budget_ms`` > 0) bounds what :meth:`Pipeline.track` spends on one frame, so that a
hard frame cannot stall the loop that calls it; the work past it is deferred and counted
(:meth:`Pipeline.budget_counts`, :class:`TrackStep`):

* a search's try (depth, cloud, grasps: a trigger's work, hundreds of ms) runs off the frame, on the pipeline's
  search thread, one at a time; its grasps count at the first frame, ``search_every_frames`` or more after
  its own, at which it has finished (each later frame is a deferred one);
* adopting a new reference, the odometry catches up on as many of the frames since as the budget's rest
  affords (at their median update time), evenly spread and the newest last; the others are skipped;
* an odometry that is a :class:`DeadlineOdometry` is given the frame's deadline;
* a frame whose work still ran past the budget is counted as over budget.

The odometry's own update and the selection (about 0.1 ms) are never cut. With a budget, what a run decides
depends on how fast the machine is; without one (the default), a replay of the same frames makes the same
decisions on any machine.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from byogg.components import registries
from byogg.depth.base import DepthEstimator
from byogg.geometry.se3 import inverse, transform_points
from byogg.grasp.base import GraspGenerator
from byogg.hand.base import HandModel, PlanningHandModel
from byogg.odometry.base import Odometry
from byogg.pointcloud import CloudConfig, depth_to_cloud
from byogg.selection import Selection, SelectionConfig, select_nearest, select_on_arrival
from byogg.types import DepthMap, GraspSet, HandCommand, OdometryResult, PointCloud, RgbFrame
from byogg.validate import check_int, check_positive

__all__ = ["StageSpec", "PipelineConfig", "Reference", "TrackStep", "Pipeline", "DeadlineOdometry"]


@dataclass(frozen=True)
class StageSpec:
    """A component choice: registry name and parameters of its config."""

    name: str
    params: Mapping[str, Any] = field(default_factory=dict)


def _check_grasp_attempts(n: Any) -> int:
    check_int("grasp_attempts", n, min_value=1)
    return n


def _check_search_every(n: Any) -> int:
    check_int("search_every_frames", n, min_value=0)  # 0: off
    return n


def _check_budget(ms: Any) -> float:
    check_positive("frame_budget_ms", ms, allow_zero=True)  # finite; 0: no budget
    return float(ms)


@runtime_checkable
class DeadlineOdometry(Protocol):
    """An odometry whose update can bound its own work (the per-frame budget's hook, module docstring).

    ``update_by(frame, deadline_s)`` is ``update(frame)`` that returns by ``deadline_s`` (``time.perf_counter``
    seconds), cutting what it can cut (iterations, features, a relocalisation) and saying so in its result.
    """

    def update_by(self, frame: RgbFrame, deadline_s: float) -> OdometryResult: ...


@dataclass(frozen=True)
class PipelineConfig:
    """Everything that defines a pipeline (loaded from TOML in :mod:`byogg.run.config`)."""

    depth: StageSpec = StageSpec("sensor")
    grasps: StageSpec = StageSpec("antipodal")
    odometry: StageSpec = StageSpec("anchored")
    hand: StageSpec = StageSpec("hannes")
    cloud: CloudConfig = field(default_factory=CloudConfig)
    selection: SelectionConfig = field(default_factory=SelectionConfig)
    seed: int = 0
    grasp_attempts: int = 3
    search_every_frames: int = 10
    frame_budget_ms: float = 0.0

    def __post_init__(self) -> None:
        _check_grasp_attempts(self.grasp_attempts)
        _check_search_every(self.search_every_frames)
        _check_budget(self.frame_budget_ms)


@dataclass(frozen=True)
class Reference:
    """What the pipeline computes at the trigger (or at a later frame, when the trigger frame gave no grasp).

    Attributes:
        frame: the reference frame: F0, or a later frame of the approach (``search_every_frames``).
        depth: its depth (metres).
        cloud: the sampled point cloud (the reference frame's camera).
        grasps: the candidates (world = F0 camera frame).
        centres_m: (N, 3) grasp centres (world), cached for selection.
        timings_ms: ``depth``, ``pointcloud``, ``grasps`` (the last two summed over the attempts).
        grasp_attempts: clouds sampled and given to the generator (1 unless the first gave no grasp).
        T_world_ref: (4, 4) the reference frame's camera in the world (the identity for F0).
        searches: approach frames tried as the reference, this one included (0: F0 gave the grasps).
    """

    frame: RgbFrame
    depth: DepthMap
    cloud: PointCloud
    grasps: GraspSet
    centres_m: NDArray[np.float64]
    timings_ms: dict[str, float]
    grasp_attempts: int = 1
    T_world_ref: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))
    searches: int = 0

    def grasps_in_reference(self) -> GraspSet:
        """The candidates in the reference frame's camera (to draw them on its image)."""
        if self.searches == 0:  # F0: the world
            return self.grasps
        return self.grasps.transformed(inverse(self.T_world_ref), frame="cam")


@dataclass(frozen=True)
class TrackStep:
    """One approach step: the pose (world), the candidate, the time it took (odometry + selection; a search
    for a new reference is not counted) and whether this frame became the reference, with grasps.

    With a per-frame budget (module docstring): ``over_budget``, the frame's work ran past it;
    ``search_deferred``, a try's grasps were due and it was still computing; ``catchup_skipped``, the frames
    the odometry skipped catching up on a new reference.
    """

    odometry: OdometryResult
    selection: Selection
    elapsed_ms: float
    new_reference: bool = False
    over_budget: bool = False
    search_deferred: bool = False
    catchup_skipped: int = 0


class Pipeline:
    """The stages of one controller, with their state during an approach.

    ``hand`` is any :class:`~byogg.hand.base.HandModel`; one that is also a
    :class:`~byogg.hand.base.PlanningHandModel` makes the selection prefer the grasps it executes as planned
    (with ``selection.prefer_executable``, :meth:`executable_mask`), a plain one does not.
    """

    def __init__(
        self,
        *,
        depth: DepthEstimator,
        grasps: GraspGenerator,
        odometry: Odometry,
        hand: HandModel,
        cloud: CloudConfig | None = None,
        selection: SelectionConfig | None = None,
        seed: int = 0,
        names: Mapping[str, str] | None = None,
        grasp_attempts: int = 3,
        search_every_frames: int = 10,
        frame_budget_ms: float = 0.0,
    ) -> None:
        self.depth = depth
        self.grasps = grasps
        self.odometry = odometry
        self.hand = hand
        self.cloud_cfg = cloud or CloudConfig()
        self.selection_cfg = selection or SelectionConfig()
        self.seed = int(seed)
        self.grasp_attempts = _check_grasp_attempts(grasp_attempts)
        self.search_every_frames = _check_search_every(search_every_frames)
        self.names = dict(names or {})
        self.reference: Reference | None = None
        self._T_world_ref: NDArray[np.float64] | None = None  # the latest reference in F0 (None: F0 itself)
        self._points_world_m: NDArray[np.float64] | None = None
        self._since_search = 0
        self._searches = 0
        self._pending: Reference | None = None  # a try that gave grasps, and the frames since it
        self._pending_frames: list[RgbFrame] = []
        self._rng = np.random.default_rng(self.seed)
        self.frame_budget_ms = _check_budget(frame_budget_ms)
        self._inflight: Future[Reference | None] | None = None  # a try on the search thread (with a budget)
        self._search_thread: ThreadPoolExecutor | None = None
        self._update_ms: list[float] = []  # the odometry's update times (catch-up estimate)
        self._counts = dict.fromkeys(("frames_over_budget", "search_frames_deferred", "catchup_frames_skipped"), 0)

    @classmethod
    def from_config(cls, cfg: PipelineConfig) -> Pipeline:
        """Create every component from its registry (errors list the valid names)."""
        regs = registries()
        comps = {
            stage: regs[stage].create(spec.name, **dict(spec.params))
            for stage, spec in (
                ("depth", cfg.depth),
                ("grasps", cfg.grasps),
                ("odometry", cfg.odometry),
                ("hand", cfg.hand),
            )
        }
        return cls(
            **comps,
            cloud=cfg.cloud,
            selection=cfg.selection,
            seed=cfg.seed,
            grasp_attempts=cfg.grasp_attempts,
            search_every_frames=cfg.search_every_frames,
            frame_budget_ms=cfg.frame_budget_ms,
            names={
                "depth": cfg.depth.name,
                "grasps": cfg.grasps.name,
                "odometry": cfg.odometry.name,
                "hand": cfg.hand.name,
            },
        )

    def _reference_at(self, frame: RgbFrame, rng: np.random.Generator) -> Reference:
        """Depth, cloud and grasps of ``frame`` (grasps in its camera frame; a new cloud sample while none)."""
        t0 = time.perf_counter()
        depth = self.depth.predict(frame)
        t1 = time.perf_counter()
        t_cloud = t_grasps = 0.0
        attempts = 0
        while True:  # a new sample of the depth while nothing is found
            attempts += 1
            ta = time.perf_counter()
            cloud = depth_to_cloud(depth, frame.image_rgb_u8, cfg=self.cloud_cfg, rng=rng)
            tb = time.perf_counter()
            grasps = self.grasps.generate(cloud, rng=rng)
            t_cloud, t_grasps = t_cloud + (tb - ta), t_grasps + (time.perf_counter() - tb)
            if len(grasps) or attempts >= self.grasp_attempts:
                break
        return Reference(
            frame=frame,
            depth=depth,
            cloud=cloud,
            grasps=grasps,
            centres_m=grasps.centres_m(),
            timings_ms={"depth": 1e3 * (t1 - t0), "pointcloud": 1e3 * t_cloud, "grasps": 1e3 * t_grasps},
            grasp_attempts=attempts,
        )

    def on_trigger(self, frame0: RgbFrame) -> Reference:
        """Process the reference frame: D0, the cloud, the grasps; start the odometry at F0.

        A try still computing on the search thread (an earlier attempt's) is waited for and dropped first.
        """
        self._restart()
        self._rng = np.random.default_rng(self.seed)
        self.reference = self._reference_at(frame0, self._rng)
        self.odometry.start(frame0, self.reference.depth)
        return self.reference

    def _restart(self) -> None:
        """The approach's state back to the trigger's (a try on the search thread waited for and dropped)."""
        if self._inflight is not None:
            self._inflight.exception()  # waits; no two calls of a component at once
            self._inflight = None
        self._T_world_ref = None
        self._points_world_m = None
        self._since_search = self._searches = 0
        self._pending, self._pending_frames = None, []
        self._update_ms.clear()
        self._counts = dict.fromkeys(self._counts, 0)

    @property
    def searches(self) -> int:
        """Approach frames tried as the reference since the trigger (0 when the trigger frame gave grasps)."""
        return self._searches

    def budget_counts(self) -> dict[str, int]:
        """The per-frame budget's counts since the trigger: ``frames_over_budget`` (frames whose work ran past
        it), ``search_frames_deferred`` (frames a finished try's grasps were due but it was still computing)
        and ``catchup_frames_skipped`` (frames the odometry skipped catching up on a new reference)."""
        return dict(self._counts)

    @property
    def awaiting_grasps(self) -> bool:
        """True while the reference has no grasp and later frames will be tried (``search_every_frames``)."""
        return self.reference is not None and not len(self.reference.grasps) and self.search_every_frames > 0

    def _try(
        self, frame: RgbFrame, T_world_cam: NDArray[np.float64], rng: np.random.Generator, searches: int, world: str
    ) -> Reference | None:
        """``frame`` (tracked at ``T_world_cam``) as a new reference, its grasps carried into the world (frame name
        ``world``); None: no grasp. Runs on the search thread with a budget: it reads no state of the approach."""
        ref = self._reference_at(frame, rng)
        if not len(ref.grasps):
            return None
        T = np.array(T_world_cam, dtype=np.float64)
        grasps = ref.grasps.transformed(T, frame=world)
        return replace(ref, grasps=grasps, centres_m=grasps.centres_m(), T_world_ref=T, searches=searches)

    def _start_try(self, frame: RgbFrame, T_world_cam: NDArray[np.float64]) -> None:
        """Try ``frame`` as the reference: now (no budget) or on the search thread."""
        assert self.reference is not None
        self._searches += 1
        args = (frame, T_world_cam, self._rng, self._searches, self.reference.grasps.frame)
        if self.frame_budget_ms <= 0:
            self._pending = self._try(*args)
            return
        if self._search_thread is None:
            self._search_thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="byogg-search")
        self._inflight = self._search_thread.submit(self._try, *args)

    def _adopt(
        self, ref: Reference, frames_since: list[RgbFrame], deadline_s: float | None
    ) -> tuple[OdometryResult, int]:
        """Make ``ref`` the reference: the odometry starts at its frame with its depth and catches up on the
        frames that came while it was computed (with a deadline, those it affords); returns the last one's pose
        (world) and the frames skipped."""
        self.reference, self._T_world_ref, self._points_world_m = ref, ref.T_world_ref, None
        odo = self.odometry.start(ref.frame, ref.depth)
        frames = frames_since if deadline_s is None else self._affordable(frames_since, deadline_s)
        for f in frames:
            odo = self.odometry.update(f)
        return replace(odo, T_world_cam=ref.T_world_ref @ odo.T_world_cam), len(frames_since) - len(frames)

    def _affordable(self, frames: list[RgbFrame], deadline_s: float) -> list[RgbFrame]:
        """The frames of a catch-up that fit before ``deadline_s`` at the median update time: evenly spread, the
        newest always (the pose must be the current frame's)."""
        per_ms = float(np.median(self._update_ms)) if self._update_ms else 0.0
        left_ms = 1e3 * (deadline_s - time.perf_counter())
        n = len(frames) if per_ms <= 0 else int(min(len(frames), max(1.0, left_ms // per_ms)))
        keep = np.unique(np.round(np.linspace(len(frames) - 1, 0, n)).astype(np.int64))
        return [frames[i] for i in keep]

    def _cloud_world_m(self) -> NDArray[np.float64]:
        """(M, 3) the reference cloud in the world (cached; the cloud itself for F0)."""
        assert self.reference is not None
        if self._points_world_m is None:
            p, T = self.reference.cloud.points_cam_m, self._T_world_ref
            self._points_world_m = p if T is None else transform_points(T, p)
        return self._points_world_m

    def track(self, frame: RgbFrame) -> TrackStep:
        """One approach step (the hot loop: odometry + selection; while awaiting grasps, the search)."""
        if self.reference is None:
            raise RuntimeError("Pipeline.track called before on_trigger")
        t0 = time.perf_counter()
        deadline = t0 + self.frame_budget_ms / 1e3 if self.frame_budget_ms > 0 else None
        if deadline is not None and isinstance(self.odometry, DeadlineOdometry):
            odo = self.odometry.update_by(frame, deadline)
        else:
            odo = self.odometry.update(frame)
        if deadline is not None:
            self._update_ms.append(1e3 * (time.perf_counter() - t0))
            del self._update_ms[:-32]
        if self._T_world_ref is not None:  # the odometry runs from the latest reference
            odo = replace(odo, T_world_cam=self._T_world_ref @ odo.T_world_cam)
        if self.awaiting_grasps:  # nothing to select yet; a search's time is in the new reference's timings
            return self._search_step(frame, odo, t0, deadline)
        sel = self._select(odo) if odo.tracking_ok else Selection(None, float("inf"), False)
        return self._step(odo, sel, 1e3 * (time.perf_counter() - t0), deadline)

    def _step(
        self, odo: OdometryResult, sel: Selection, elapsed_ms: float, deadline_s: float | None, **flags: Any
    ) -> TrackStep:
        """The :class:`TrackStep`, counted over budget when the frame's work ran past ``deadline_s``."""
        over = deadline_s is not None and time.perf_counter() > deadline_s
        self._counts["frames_over_budget"] += int(over)
        return TrackStep(odometry=odo, selection=sel, elapsed_ms=elapsed_ms, over_budget=over, **flags)

    def _search_step(
        self, frame: RgbFrame, odo: OdometryResult, t0: float, deadline_s: float | None
    ) -> TrackStep:
        """A step while awaiting grasps: a try given ``search_every_frames`` frames to compute, adopted when its
        grasps count; else, every N-th tracked frame, a new try."""
        elapsed_ms = 1e3 * (time.perf_counter() - t0)
        n = self.search_every_frames
        found = deferred = False
        skipped = 0
        if self._pending is not None or self._inflight is not None:  # a try gave grasps, or computes
            self._pending_frames.append(frame)
            if len(self._pending_frames) >= n:
                ref, done = self._pending, True
                if self._inflight is not None and (done := self._inflight.done()):
                    ref, self._inflight = self._inflight.result(), None
                deferred = not done
                if done:
                    frames, self._pending, self._pending_frames = self._pending_frames, None, []
                    if ref is not None:
                        odo, skipped = self._adopt(ref, frames, deadline_s)
                        found = True
                    else:  # the try found none: the next one is due now, N frames after it
                        self._since_search = len(frames) - 1
        if not found and self._pending is None and self._inflight is None:
            self._since_search += 1
            if odo.tracking_ok and self._since_search >= n:
                self._since_search = 0
                self._start_try(frame, odo.T_world_cam)
        self._counts["search_frames_deferred"] += int(deferred)
        self._counts["catchup_frames_skipped"] += skipped
        return self._step(odo, Selection(None, float("inf"), False), elapsed_ms, deadline_s, new_reference=found,
                          search_deferred=deferred, catchup_skipped=skipped)

    def _select(self, odo: OdometryResult) -> Selection:
        """The candidate at the tracked pose ``odo`` (distance, else arrival; the executable preference)."""
        assert self.reference is not None
        ref, cfg = self.reference, self.selection_cfg
        sel = select_nearest(ref.centres_m, odo.position_m, cfg)
        if not sel.triggered and cfg.arrival_distance_m > 0:
            arrived = select_on_arrival(ref.centres_m, ref.grasps.contacts_m, self._cloud_world_m(), odo.T_world_cam, cfg)
            sel = arrived if arrived.triggered else sel
        if sel.triggered and sel.index is not None:
            # the choice is made now: when the hand would not execute it as planned, choose again
            # among the grasps it does (the same rule, masked; it keeps the trigger)
            mask = self.executable_mask(odo.T_world_cam)
            if mask is not None and not mask[sel.index]:
                if sel.rule == "distance":
                    sel = select_nearest(ref.centres_m, odo.position_m, cfg, mask)
                else:
                    sel = select_on_arrival(
                        ref.centres_m, ref.grasps.contacts_m, self._cloud_world_m(), odo.T_world_cam, cfg, mask
                    )
        return sel

    def executable_mask(self, T_world_cam: NDArray[np.float64]) -> NDArray[np.bool_] | None:
        """(N,) bool: the reference grasps the hand executes as planned from ``T_world_cam``.

        None when ``selection.prefer_executable`` is off, before :meth:`on_trigger`, or when the hand is not
        a :class:`~byogg.hand.base.PlanningHandModel` (then the selection keeps the nearest grasp).
        """
        if self.reference is None or not self.selection_cfg.prefer_executable:
            return None
        if not isinstance(self.hand, PlanningHandModel):
            return None
        return self.hand.executable_mask(self.reference.grasps, T_world_cam)

    def map_grasp(self, index: int, T_world_cam: NDArray[np.float64]) -> tuple[HandCommand, float]:
        """Hand command for grasp ``index`` seen from ``T_world_cam``; returns (command, elapsed ms)."""
        if self.reference is None:
            raise RuntimeError("Pipeline.map_grasp called before on_trigger")
        t0 = time.perf_counter()
        cmd = self.hand.map_grasp(self.reference.grasps[index], T_world_cam)
        return cmd, 1e3 * (time.perf_counter() - t0)

    def reset(self) -> None:
        """Forget the attempt (a try on the search thread is waited for and dropped)."""
        self._restart()
        self.odometry.reset()
        self.reference = None
