"""The approach-to-grasp pipeline: wires the stages together.

It takes component *instances*, never names or paths (``Pipeline.from_config`` builds them
from the registries). The stages it calls, per DESIGN.md §1:

* on the trigger (reference frame F0): depth D0 -> point cloud -> grasp candidates, and the
  odometry starts at F0 (world = F0 camera frame); when the generator returns nothing, the cloud is
  sampled from D0 anew and the generator runs again, at most ``grasp_attempts`` times in all (the cloud
  is a random sample of D0, and on a noisy D0 whether a grasp is found depends on it; the authors
  sample once);
* on every later frame: odometry pose -> nearest grasp -> distance trigger; with
  ``selection.prefer_executable`` and a hand model that offers ``executable_mask(grasps,
  T_world_cam)`` (optional, not part of :class:`byogg.hand.base.HandModel`), the nearest grasp the
  hand executes as planned, at the current camera pose (a hand without the method: as before);
* when the trigger fires: the candidate grasp -> hand command (always inside the limits).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from byogg.components import registries
from byogg.depth.base import DepthEstimator
from byogg.errors import ConfigError
from byogg.grasp.base import GraspGenerator
from byogg.hand.base import HandModel
from byogg.odometry.base import Odometry
from byogg.pointcloud import CloudConfig, depth_to_cloud
from byogg.selection import Selection, SelectionConfig, select_nearest, select_on_arrival
from byogg.types import DepthMap, GraspSet, HandCommand, OdometryResult, PointCloud, RgbFrame

__all__ = ["StageSpec", "PipelineConfig", "Reference", "TrackStep", "Pipeline"]


@dataclass(frozen=True)
class StageSpec:
    """A component choice: registry name and parameters of its config."""

    name: str
    params: Mapping[str, Any] = field(default_factory=dict)


def _check_grasp_attempts(n: Any) -> int:
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"grasp_attempts: expected an integer >= 1, got {n!r}")
    return n


@dataclass(frozen=True)
class PipelineConfig:
    """Everything that defines a pipeline (loaded from TOML in :mod:`byogg.io.config`)."""

    depth: StageSpec = StageSpec("sensor")
    grasps: StageSpec = StageSpec("antipodal")
    odometry: StageSpec = StageSpec("anchored")
    hand: StageSpec = StageSpec("hannes")
    cloud: CloudConfig = field(default_factory=CloudConfig)
    selection: SelectionConfig = field(default_factory=SelectionConfig)
    seed: int = 0
    grasp_attempts: int = 3

    def __post_init__(self) -> None:
        _check_grasp_attempts(self.grasp_attempts)


@dataclass(frozen=True)
class Reference:
    """What the pipeline computes at the trigger.

    Attributes:
        frame: F0.
        depth: D0 (metres).
        cloud: the sampled point cloud (F0 frame).
        grasps: the candidates (F0 frame = world).
        centres_m: (N, 3) grasp centres, cached for selection.
        timings_ms: ``depth``, ``pointcloud``, ``grasps`` (the last two summed over the attempts).
        grasp_attempts: clouds sampled and given to the generator (1 unless the first gave no grasp).
    """

    frame: RgbFrame
    depth: DepthMap
    cloud: PointCloud
    grasps: GraspSet
    centres_m: NDArray[np.float64]
    timings_ms: dict[str, float]
    grasp_attempts: int = 1


@dataclass(frozen=True)
class TrackStep:
    """One approach step: the pose, the candidate, and the time it took (odometry + selection)."""

    odometry: OdometryResult
    selection: Selection
    elapsed_ms: float


class Pipeline:
    """The stages of one controller, with their state during an approach."""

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
    ) -> None:
        self.depth = depth
        self.grasps = grasps
        self.odometry = odometry
        self.hand = hand
        self.cloud_cfg = cloud or CloudConfig()
        self.selection_cfg = selection or SelectionConfig()
        self.seed = int(seed)
        self.grasp_attempts = _check_grasp_attempts(grasp_attempts)
        self.names = dict(names or {})
        self.reference: Reference | None = None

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
            names={
                "depth": cfg.depth.name,
                "grasps": cfg.grasps.name,
                "odometry": cfg.odometry.name,
                "hand": cfg.hand.name,
            },
        )

    def on_trigger(self, frame0: RgbFrame) -> Reference:
        """Process the reference frame: D0, the cloud, the grasps; start the odometry at F0."""
        rng = np.random.default_rng(self.seed)
        t0 = time.perf_counter()
        depth0 = self.depth.predict(frame0)
        t1 = time.perf_counter()
        t_cloud = t_grasps = 0.0
        attempts = 0
        while True:  # a new sample of D0 while nothing is found
            attempts += 1
            ta = time.perf_counter()
            cloud = depth_to_cloud(depth0, frame0.image_rgb_u8, cfg=self.cloud_cfg, rng=rng)
            tb = time.perf_counter()
            grasps = self.grasps.generate(cloud, rng=rng)
            t_cloud, t_grasps = t_cloud + (tb - ta), t_grasps + (time.perf_counter() - tb)
            if len(grasps) or attempts >= self.grasp_attempts:
                break
        self.odometry.start(frame0, depth0)
        self.reference = Reference(
            frame=frame0,
            depth=depth0,
            cloud=cloud,
            grasps=grasps,
            centres_m=grasps.centres_m(),
            timings_ms={"depth": 1e3 * (t1 - t0), "pointcloud": 1e3 * t_cloud, "grasps": 1e3 * t_grasps},
            grasp_attempts=attempts,
        )
        return self.reference

    def track(self, frame: RgbFrame) -> TrackStep:
        """One approach step (the hot loop: odometry + selection)."""
        if self.reference is None:
            raise RuntimeError("Pipeline.track called before on_trigger")
        t0 = time.perf_counter()
        odo = self.odometry.update(frame)
        if odo.tracking_ok:
            ref, cfg = self.reference, self.selection_cfg
            sel = select_nearest(ref.centres_m, odo.position_m, cfg)
            if not sel.triggered and cfg.arrival_distance_m > 0:
                arrived = select_on_arrival(
                    ref.centres_m, ref.grasps.contacts_m, ref.cloud.points_cam_m, odo.T_world_cam, cfg
                )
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
                            ref.centres_m,
                            ref.grasps.contacts_m,
                            ref.cloud.points_cam_m,
                            odo.T_world_cam,
                            cfg,
                            mask,
                        )
        else:
            sel = Selection(None, float("inf"), False)
        return TrackStep(odometry=odo, selection=sel, elapsed_ms=1e3 * (time.perf_counter() - t0))

    def executable_mask(self, T_world_cam: NDArray[np.float64]) -> NDArray[np.bool_] | None:
        """(N,) bool: the reference grasps the hand executes as planned from ``T_world_cam``.

        None when ``selection.prefer_executable`` is off or the hand model has no ``executable_mask``.
        """
        fn = getattr(self.hand, "executable_mask", None)
        if self.reference is None or not self.selection_cfg.prefer_executable or fn is None:
            return None
        return fn(self.reference.grasps, T_world_cam)

    def map_grasp(self, index: int, T_world_cam: NDArray[np.float64]) -> tuple[HandCommand, float]:
        """Hand command for grasp ``index`` seen from ``T_world_cam``; returns (command, elapsed ms)."""
        if self.reference is None:
            raise RuntimeError("Pipeline.map_grasp called before on_trigger")
        t0 = time.perf_counter()
        cmd = self.hand.map_grasp(self.reference.grasps[index], T_world_cam)
        return cmd, 1e3 * (time.perf_counter() - t0)

    def reset(self) -> None:
        self.odometry.reset()
        self.reference = None
