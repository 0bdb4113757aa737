"""Closed-loop simulated user trials: byogg (shared autonomy) against CC-SSC and B-SSC.

One trial (:func:`run_trial`):

1. the world: a tabletop with the target (one of the paper's five objects, upright) and the Hannes
   hand (:mod:`byogg.sim.trial_scene`); the subject (:func:`byogg.sim.users.make_subject`) and the
   reach (:func:`byogg.sim.approach.plan_approach`: a minimum-jerk path with tremor at the subject's
   speed, the palm camera looking at the intended part of the target, wrist at home) are the same
   for every method: the seeds are ``(seed, subject, trial)``;
2. **byogg**: the user co-contracts (EMG envelopes into the controller's co-contraction trigger);
   on the trigger the pipeline (any registered depth / grasps / odometry) takes the palm camera's
   frame, then tracks every rendered frame of the approach; when the distance trigger fires the
   selected grasp is mapped to the hand (:meth:`byogg.pipeline.Pipeline.map_grasp`) and the real
   :class:`byogg.control.Controller` executes it on the simulated hand: wrist pre-shape, t_grasp,
   close. Meanwhile the user wraps the hand around the target (below);
3. **CC-SSC / B-SSC** (:mod:`byogg.sim.ssc`): the user makes the same reach but stops short of the
   target, orients the wrist to the object's grasp axis DoF by DoF with proportional EMG (switching
   by co-contraction or button), wraps the hand around the target and closes it by EMG;
4. the wrap (both): the user backs off, waits for the wrist, turns the forearm (swing across its axis,
   little roll) so that the hand's approach and closing axis match the grasp (byogg: the selected grasp,
   located where it really is from the camera pose at the trigger, on the real object the user sees:
   ``user_corrects_depth``; SSC: their ideal grasp), brings the
   grasp centre in front of the grasp point and onto it along the hand's approach, at the subject's wrap
   speed; they stop pushing when the hand meets resistance, and keep the hand off the table while it
   closes;
5. the judge (:mod:`byogg.sim.judge`, the same for all): lift 10 cm, hold 2 s, the object must stay
   in the hand.

Times are in the trial's simulated clock. ``start_s`` is the trigger (byogg) or the first EMG
activity (SSC); ``stop_s`` is the moment the lifted object's hold began (success) or the moment the
trial was given up; ``total_time_s = stop_s - start_s`` (the AGT of successful trials).

:func:`run_trials` runs many trials in worker processes (the result depends only on the seed),
with a progress bar, per-trial result files (resumable) and an atomic ``trials.csv``.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import logging
import math
import os
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from byogg.control.emg import CoContractionConfig, check_positive
from byogg.errors import ConfigError, InputError
from byogg.eval.trials import TRIALS_CSV_COLUMNS
from byogg.geometry.camera import HANNES_640x480, Intrinsics
from byogg.geometry.se3 import inverse, make_T
from byogg.io.atomic import write_text_atomic
from byogg.sim.approach import ApproachConfig, plan_approach
from byogg.sim.hannes_mjcf import HannesMjcfConfig
from byogg.sim.judge import JudgeConfig, JudgeResult, lift_and_hold, move_forearm, move_forearm_along
from byogg.sim.objects import PAPER_OBJECTS
from byogg.sim.scene import GROUP_OBJECT, GROUP_STRUCTURE, GROUP_TARGET, SceneConfig
from byogg.sim.ssc import SSC_METHODS, SscConfig, SscUser
from byogg.sim.users import EMG_RATE_HZ, EmgSynth, SubjectModel, Tremor, make_subject, session_order
from byogg.types import DepthMap

os.environ.setdefault("MUJOCO_GL", "egl")

__all__ = [
    "METHODS",
    "BYOGG_RETRIES",
    "SSC_RETRIES",
    "CSV_COLUMNS",
    "TrialConfig",
    "TrialSpec",
    "TrialResult",
    "plan_trials",
    "run_trial",
    "run_trials",
    "seen_grasp_centre",
    "write_trials_csv",
]

log = logging.getLogger(__name__)

METHODS = ("byogg", "cc-ssc", "b-ssc")
# the eight columns trials.csv starts with: the format byogg.eval.trials reads
CSV_COLUMNS = TRIALS_CSV_COLUMNS
EXTRA_COLUMNS = (
    "failure_reason",
    "depth",
    "grasps",
    "odometry",
    "seed",
    "session_index",
    "t_first_emg_s",
    "t_trigger_s",
    "approach_s",
    "n_frames",
    "n_grasps",
    "cloud_samples",
    "searches",
    "wps_deg",
    "wfe_deg",
    "fingers_cmd",
    "switches",
    "missed_switches",
    "false_switches",
    "lift_m",
    "contacts",
    "wrap_stop",
    "grasp_error_m",
    "closing_axis_error_deg",
    "approach_error_deg",
    "aim_shift_m",
    "attempts",
    "attempt_failures",
    "wall_s",
)
_RENDER_GROUPS = (GROUP_STRUCTURE, GROUP_OBJECT, GROUP_TARGET)
#: What a byogg user's further attempt is (:attr:`TrialConfig.byogg_retry`).
BYOGG_RETRIES = ("retrigger", "rewrap")
#: What an SSC user's further attempt is (:attr:`TrialConfig.ssc_retry`).
SSC_RETRIES = ("rereach", "rewrap")


@dataclass(frozen=True)
class TrialConfig:
    """Everything a study run shares.

    Attributes:
        method: ``byogg``, ``cc-ssc`` or ``b-ssc``.
        objects: target objects (catalogue names).
        n_objects: objects on the table (1: the paper's single-object trials).
        depth, grasps, odometry: byogg's components (registry names).
        grasp_attempts: byogg: clouds the pipeline samples from D0 until the generator finds a grasp
            (:attr:`byogg.pipeline.PipelineConfig.grasp_attempts`; 1: the authors' single sample).
        search_every_frames: byogg: when the trigger frame gives no grasp, every N-th tracked frame of the approach
            is tried as the reference until one gives grasps, which count N frames later
            (:attr:`byogg.pipeline.PipelineConfig.search_every_frames`; 0: never, the authors' controller).
        depth_params, grasps_params, odometry_params: their parameters (the fields of each component's config,
            e.g. ``{"weights": "runs/my_depth/model.onnx"}`` for ``tiny``; empty: the defaults). Checked here.
        camera: palm camera intrinsics (the pipeline's resolution).
        t_grasp_s: wrist command -> fingers close (paper: 2 s).
        trigger_distance_m: the end-of-approach distance (paper text: 5 cm; the authors' code: 8 cm, used here
            because the simulated hand's fingers reach past the palm camera and a 5 cm trigger needs the camera
            so close that the open fingers touch the target on the way).
        standoff_m: range of the reach's final camera-to-surface distance.
        max_wait_s: how long the byogg user waits at the end of the reach for the trigger before giving up.
        creep_m: meanwhile they edge the hand this far closer along their approach (0: they hold still).
        max_reach_draws: reaches drawn until one keeps the open hand clear of the scene (else the trial is
            void, failure ``world: ...``).
        max_trial_s: a trial is given up after this long (the authors' logger: 600 s).
        wrap_depth_m: how far in front of the target's intended part the wrap's first waypoint lies.
        wrap_push_m: how far past the intended part the user pushes the grasp centre.
        stop_force_n: the user stops pushing when the hand meets this much resistance (the table, other objects;
            three times this before the final move in).
        target_stop_force_n: in the final move the target itself may push back this much (it enters the hand).
        max_forearm_turn_deg: most the user swings the forearm (about axes across it) in the wrap.
        max_forearm_twist_deg: most the user rolls the forearm about its own axis in the wrap (no
            pronation-supination in a socket; shoulder rotation and trunk lean give a little).
        wrap_backoff_m: the wrap starts by backing the hand off this far along the user's approach.
        close_raise_step_m, close_raise_max_m: while the fingers close, the user raises the hand by a step
            whenever it presses on the table (or anything but the target), at most the max in all.
        ssc_reach_fraction: SSC users stop the reach at this fraction of the path (wrist adjustments
            happen clear of the object).
        max_attempts: attempts per trial (every method): when an attempt did not hold the object the user tries
            again, as ``byogg_retry`` / ``ssc_retry`` say; the time counts in the trial (1: no second attempt).
        retry_clearance: a further re-wrap (``"rewrap"``) backs off and turns the hand this many times further
            from the object than the one before.
        byogg_retry: what a byogg user's further attempt is. ``"retrigger"``: after any attempt that did not
            hold the object (no grasps, no distance trigger, not lifted) the controller ends its run (fingers
            open and wrist home after its hold time, as the authors' controller does after its reset time), the
            user lifts the open hand ``retry_lift_m``, takes it to the start of a new reach (drawn where the
            target is now) and co-contracts again: a new reference frame, new grasps, a new approach.
            ``"rewrap"`` (the model before the tenth session): only after a failed lift, the user opens the hand
            by EMG and re-wraps it onto the same grasp with the wrist unchanged, past the controller (which the
            authors' controller does not allow). ``attempts``
            counts either kind; ``attempt_failures`` in ``trials.csv`` lists why the earlier ones failed.
        ssc_retry: what an SSC user's further attempt is. ``"rewrap"``: after a failed lift, open the hand by EMG
            and re-wrap it with the wrist left where it is. ``"rereach"``: after any failed attempt, open the hand,
            take it back for a new reach (as the byogg user's new trigger does, drawn where the target is now) and
            set the wrist again for that reach, DoF by DoF, with the switches it costs.
        retry_lift_m: how far the user lifts the open hand before a new reach (``"retrigger"``, ``"rereach"``).
        right_hand_fold_wps: the authors' right-hand rule in the Hannes mapping (WPS = -|WPS|, only half of
            the pronation-supination range is used; :class:`byogg.hand.hannes.HannesConfig`); False uses the
            whole range, for the byogg pipeline and the simulated hand alike.
        wrist_plan: byogg: the Hannes mapping's wrist plan (:attr:`byogg.hand.hannes.HannesConfig.wrist_plan`):
            ``"camera"``, the authors' IK for the forearm where it is at the trigger, or ``"forearm_swing"``,
            planned for the forearm pose at the grasp (the user swings the forearm but does not roll it). The
            SSC users set the wrist themselves and do not use it.
        grasps_see_the_hand: byogg with ``antipodal`` grasps: True: the generator also keeps the simulated hand's
            open envelope off the table (:attr:`byogg.grasp.AntipodalConfig.hand_envelope_m`, measured on the MJCF
            hand by :func:`byogg.sim.hannes_mjcf.open_hand_envelope_m`); False (default): its Panda box gripper
            alone, as the authors' Contact-GraspNet sees the world (measured: no clear gain, docs/trials.md).
            Other generators are not told.
        user_corrects_depth: byogg: where the user wraps the hand. True (default): onto the selected grasp as
            it lies on the real object, which the user sees: its centre moved along its F0 viewing ray by the
            difference of the true and the estimated depth there (median over 9x9 pixels;
            :func:`seen_grasp_centre`). The grasp's orientation and width, the wrist and finger commands and the
            distance trigger stay the pipeline's. False: onto the grasp where the pipeline put it (its centre
            from D0, placed with the true camera pose at F0), so any error of the estimated depth moves the hand
            off the object by as much (the earlier model). With ``sensor`` depth the two are the same.
        prefer_executable: byogg: the selection prefers grasps the hand executes as planned (not mirrored
            by the right-hand rule; :attr:`byogg.selection.SelectionConfig.prefer_executable`); False: the
            nearest grasp whatever the rule does to it (the paper's selection).
        scene: tabletop drawing (textures small: the pipeline sees 640x480).
        hand: the simulated hand.
        judge: the success judge.
        ssc: the SSC firmware and switch.
        cocontraction: the co-contraction detector of both users, byogg's trigger and the CC-SSC switch (one
            detector, one setting: the default is the authors' trigger, both channels above 2.5 in one sample,
            no hold, 1 s refractory; docs/trials.md "User model").
    """

    method: str = "byogg"
    objects: tuple[str, ...] = PAPER_OBJECTS
    n_objects: int = 1
    depth: str = "sensor"
    grasps: str = "antipodal"
    odometry: str = "anchored"
    depth_params: dict[str, Any] = field(default_factory=dict)
    grasps_params: dict[str, Any] = field(default_factory=dict)
    odometry_params: dict[str, Any] = field(default_factory=dict)
    grasp_attempts: int = 3
    search_every_frames: int = 10
    camera: Intrinsics = HANNES_640x480
    t_grasp_s: float = 2.0
    trigger_distance_m: float = 0.08
    standoff_m: tuple[float, float] = (0.05, 0.08)
    max_wait_s: float = 1.5
    creep_m: float = 0.03
    max_reach_draws: int = 40
    max_trial_s: float = 90.0
    wrap_depth_m: float = 0.09
    wrap_push_m: float = 0.0
    stop_force_n: float = 2.0
    target_stop_force_n: float = 6.0
    max_forearm_turn_deg: float = 75.0
    max_forearm_twist_deg: float = 30.0
    right_hand_fold_wps: bool = True
    wrist_plan: str = "camera"
    prefer_executable: bool = True
    grasps_see_the_hand: bool = False
    user_corrects_depth: bool = True
    close_raise_step_m: float = 0.0015
    close_raise_max_m: float = 0.04
    wrap_backoff_m: float = 0.05
    ssc_reach_fraction: float = 0.7
    max_attempts: int = 2
    retry_clearance: float = 1.5
    byogg_retry: str = "retrigger"
    ssc_retry: str = "rereach"
    retry_lift_m: float = 0.10
    scene: SceneConfig = field(
        default_factory=lambda: SceneConfig(texture_px=128, structure_texture_px=256, shadow_px=512)
    )
    hand: HannesMjcfConfig = field(default_factory=HannesMjcfConfig)
    judge: JudgeConfig = field(default_factory=JudgeConfig)
    ssc: SscConfig = field(default_factory=SscConfig)
    cocontraction: CoContractionConfig = field(default_factory=CoContractionConfig)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ConfigError(f"--method: expected one of {list(METHODS)}, got {self.method!r}")
        from byogg.sim.objects import CATALOGUE

        if not self.objects:
            raise ConfigError("--objects: expected at least one object")
        for o in self.objects:
            if o not in CATALOGUE:
                raise ConfigError(f"--objects: expected names from {sorted(CATALOGUE)}, got {o!r}")
        if not 1 <= self.n_objects <= 8:
            raise ConfigError(f"n_objects: expected 1..8, got {self.n_objects}")
        for name in (
            "t_grasp_s",
            "trigger_distance_m",
            "max_wait_s",
            "max_trial_s",
            "wrap_depth_m",
            "stop_force_n",
        ):
            check_positive(name, getattr(self, name))
        if not (isinstance(self.max_attempts, int) and 1 <= self.max_attempts <= 5):
            raise ConfigError(f"max_attempts: expected an integer in 1..5, got {self.max_attempts!r}")
        if not 1.0 <= self.retry_clearance <= 3.0:
            raise ConfigError(f"retry_clearance: expected in [1, 3], got {self.retry_clearance!r}")
        if self.byogg_retry not in BYOGG_RETRIES:
            raise ConfigError(
                f"--byogg-retry: expected one of {list(BYOGG_RETRIES)}, got {self.byogg_retry!r}"
            )
        if self.ssc_retry not in SSC_RETRIES:
            raise ConfigError(f"--ssc-retry: expected one of {list(SSC_RETRIES)}, got {self.ssc_retry!r}")
        if not 0.0 <= self.retry_lift_m <= 0.3:
            raise ConfigError(f"retry_lift_m: expected in [0, 0.3] m, got {self.retry_lift_m!r}")
        if not (isinstance(self.grasp_attempts, int) and self.grasp_attempts >= 1):
            raise ConfigError(f"--grasp-attempts: expected an integer >= 1, got {self.grasp_attempts!r}")
        sef = self.search_every_frames
        if isinstance(sef, bool) or not isinstance(sef, int) or sef < 0:
            raise ConfigError(f"--search-every-frames: expected an integer >= 0 (0: off), got {sef!r}")
        if not (isinstance(self.max_reach_draws, int) and self.max_reach_draws >= 1):
            raise ConfigError(f"max_reach_draws: expected an integer >= 1, got {self.max_reach_draws!r}")
        if not 0.0 <= self.creep_m <= 0.06:
            raise ConfigError(f"creep_m: expected in [0, 0.06] m, got {self.creep_m!r}")
        if not 0.2 <= self.ssc_reach_fraction <= 1.0:
            raise ConfigError(f"ssc_reach_fraction: expected in [0.2, 1], got {self.ssc_reach_fraction}")
        from byogg.hand.hannes import WRIST_PLANS

        for name in ("grasps_see_the_hand", "user_corrects_depth"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name}: expected a bool, got {getattr(self, name)!r}")
        if self.wrist_plan not in WRIST_PLANS:
            raise ConfigError(f"--wrist-plan: expected one of {list(WRIST_PLANS)}, got {self.wrist_plan!r}")
        if self.method == "byogg":
            from byogg.components import registries

            regs = registries()
            for stage in ("depth", "grasps", "odometry"):
                params = getattr(self, f"{stage}_params")
                if not isinstance(params, dict):
                    raise ConfigError(f"{stage}_params: expected a table of parameters, got {params!r}")
                # unknown names and parameters fail here
                regs[stage].make_config(getattr(self, stage), params)
            if self.grasps_see_the_hand and "hand_envelope_m" in self.grasps_params:
                raise ConfigError(
                    "grasps_see_the_hand: sets hand_envelope_m itself; do not also give it in grasps_params"
                )

    def components(self) -> dict[str, str]:
        if self.method != "byogg":
            return {"depth": "", "grasps": "", "odometry": ""}
        return {"depth": self.depth, "grasps": self.grasps, "odometry": self.odometry}


@dataclass(frozen=True)
class TrialSpec:
    """One trial of a study: the global trial number (1-based), the subject, its place in the session."""

    trial: int
    subject: int
    session_index: int
    object: str
    seed: int


@dataclass
class TrialResult:
    """One row of ``trials.csv``."""

    trial: int
    subject: str
    object: str
    method: str
    outcome: str
    total_time_s: float
    start_s: float
    stop_s: float
    failure_reason: str = ""
    depth: str = ""
    grasps: str = ""
    odometry: str = ""
    seed: int = 0
    session_index: int = 0
    t_first_emg_s: float = float("nan")
    t_trigger_s: float = float("nan")
    approach_s: float = float("nan")
    n_frames: int = 0
    n_grasps: int = 0
    cloud_samples: int = 0
    searches: int = 0
    wps_deg: float = float("nan")
    wfe_deg: float = float("nan")
    fingers_cmd: int = 0
    switches: int = 0
    missed_switches: int = 0
    false_switches: int = 0
    lift_m: float = float("nan")
    contacts: str = ""
    wrap_stop: str = ""
    grasp_error_m: float = float("nan")
    closing_axis_error_deg: float = float("nan")
    approach_error_deg: float = float("nan")
    aim_shift_m: float = float("nan")
    attempts: int = 0
    attempt_failures: str = ""
    wall_s: float = 0.0

    def row(self) -> dict[str, Any]:
        return asdict(self)


def subject_name(index: int) -> str:
    return f"S{index + 1}"


def plan_trials(
    n_subjects: int, trials_per_object: int, objects: tuple[str, ...], seed: int
) -> list[TrialSpec]:
    """Every trial of the study, in the subjects' session orders (random order, no object twice in a row)."""
    if n_subjects < 1 or trials_per_object < 1:
        raise ConfigError(
            f"--subjects/--trials-per-object: expected >= 1, got {n_subjects}, {trials_per_object}"
        )
    specs = []
    n = 0
    for s in range(n_subjects):
        order = session_order(
            tuple(objects), trials_per_object, np.random.default_rng([int(seed), s, 104729])
        )
        for i, o in enumerate(order):
            n += 1
            specs.append(TrialSpec(trial=n, subject=s, session_index=i, object=o, seed=int(seed)))
    return specs


# ----------------------------------------------------------------------------------------------------------
# the world of one trial
# ----------------------------------------------------------------------------------------------------------


class _World:
    """Scene, hand, clock, renderer and the optional video recorder of one trial."""

    def __init__(self, spec: TrialSpec, cfg: TrialConfig, *, record: bool) -> None:
        from byogg.hand.hannes import HannesHand
        from byogg.sim.render import SceneRenderer
        from byogg.sim.trial_scene import build_trial_scene

        self.cfg = cfg
        from byogg.hand.hannes import HannesConfig

        self.hand = HannesHand(HannesConfig(right_hand_fold_wps=cfg.right_hand_fold_wps))
        ss = np.random.SeedSequence([spec.seed, spec.subject, spec.trial, 11])
        self.rng_world, self.rng_user, self.rng_method = (np.random.default_rng(s) for s in ss.spawn(3))
        self.scene, self.sim = build_trial_scene(
            cfg.scene,
            self.rng_world,
            intrinsics=cfg.camera,
            target=spec.object,
            n_objects=cfg.n_objects,
            hand=self.hand,
            hand_cfg=cfg.hand,
        )
        self.subject: SubjectModel = make_subject(spec.seed, spec.subject)
        acfg = ApproachConfig(
            mean_speed_mps=(0.9 * self.subject.reach_speed_mps, 1.1 * self.subject.reach_speed_mps),
            standoff_m=cfg.standoff_m,
            tremor_pos_m=(0.5 * self.subject.tremor_m, self.subject.tremor_m),
        )
        self.q_home = self.hand.q_home_rad.copy()
        self.acfg = acfg
        self.plan, self.forearm_path = self.draw_reach()
        self.tremor = Tremor.draw(self.subject.tremor_m, self.rng_user)
        self.target = self.scene.target
        self.t0_phys = float(self.scene.data.time)
        self.sim.place_forearm(self.forearm_path[0])
        self.sim.reset_joints()
        import mujoco

        mujoco.mj_forward(self.scene.model, self.scene.data)
        self.rest_com_z = float(self.scene.data.xipos[self.target.body_id][2])
        self.T_obj_rest = self.target_pose()
        self.renderer = SceneRenderer(self.scene, cfg.camera)
        self.recorder = _Recorder(self.scene) if record else None
        self.table_guard = False
        self._raised_m = 0.0
        self._steps = 0
        self._R_F_wrap0: np.ndarray | None = None

    def draw_reach(self) -> tuple[Any, np.ndarray]:
        """A reach to the target where the scene's objects are now: ``(plan, forearm path (n, 4, 4))``.

        The user's reach keeps the hand itself clear of everything (people see their hand): a reach whose hand
        (wrist at home) would touch the table or an object is drawn again, ``max_reach_draws`` times at most.
        The checks place the hand without physics and put everything back as it was.

        Raises:
            ConfigError: no reach keeps the hand clear of the scene.
        """
        for _ in range(self.cfg.max_reach_draws):
            plan = plan_approach(self.scene, self.acfg, self.rng_world, table_margin_m=0.04)
            path = np.array([self.sim.forearm_for_camera(T, self.q_home) for T in plan.T_mj_cam])
            if self._path_clear(path):
                return plan, path
        raise ConfigError("trial: no reach keeps the hand clear of the scene")

    def _path_clear(self, path: np.ndarray) -> bool:
        import mujoco

        m, d = self.scene.model, self.scene.data
        qpos, qvel, ctrl = d.qpos.copy(), d.qvel.copy(), d.ctrl.copy()
        mocap_pos, mocap_quat = d.mocap_pos.copy(), d.mocap_quat.copy()
        servos = self.sim.servo_state()
        ok = True
        for T in path[:: max(1, len(path) // 30)].tolist() + [path[-1]]:
            self.sim.place_forearm(np.asarray(T))
            self.sim.reset_joints()
            mujoco.mj_forward(m, d)
            if any(
                self.sim._geom_is_hand[int(d.contact[i].geom1)]
                or self.sim._geom_is_hand[int(d.contact[i].geom2)]
                for i in range(d.ncon)
            ):
                ok = False
                break
        d.qpos[:], d.qvel[:], d.ctrl[:] = qpos, qvel, ctrl
        d.mocap_pos[:], d.mocap_quat[:] = mocap_pos, mocap_quat
        self.sim.set_servo_state(servos)
        mujoco.mj_forward(m, d)
        return ok

    def new_reach(self) -> bool:
        """A further attempt's start: the user lifts the open hand ``retry_lift_m`` clear and takes it to the
        start of a new reach, drawn where the objects lie now (an attempt may have pushed or knocked them over:
        :meth:`resettle`). Returns False when no reach keeps the hand clear or the trial's time is up."""
        speed = self.subject.reach_speed_mps
        T_up = self.sim.forearm()
        T_up[2, 3] += self.cfg.retry_lift_m
        move_forearm(
            self.sim, T_up, max(0.3, self.cfg.retry_lift_m / speed), tremor=self.tremor, on_step=self._record
        )
        self.resettle()
        try:
            self.plan, self.forearm_path = self.draw_reach()
        except ConfigError:
            return False
        start = self.forearm_path[0]
        dist_m = float(np.linalg.norm(start[:3, 3] - T_up[:3, 3]))
        move_forearm(self.sim, start, max(0.5, dist_m / speed), tremor=self.tremor, on_step=self._record)
        self._R_F_wrap0 = None  # a new reach: the forearm's limits count from its new pose
        self._raised_m = 0.0
        return self.t < self.cfg.max_trial_s

    def resettle(self) -> None:
        """Take the objects' poses now as where they rest (after an attempt pushed or knocked them over): the
        reach planner, the judge's lift reference and :meth:`follow_target` use them from here on."""
        for o in self.scene.objects:
            T = self.body_pose(o.body_id)
            if float((T[:3, :3] @ o.T_mj_obj[:3, :3].T)[2, 2]) < math.cos(math.radians(20.0)):
                o.rest_pose = "moved"  # tipped over: no longer its drawn rest pose
            o.T_mj_obj = T
        self.rest_com_z = float(self.scene.data.xipos[self.target.body_id][2])
        self.T_obj_rest = self.target_pose()

    def body_pose(self, body_id: int) -> np.ndarray:
        """(4, 4) a body's pose now (MuJoCo world)."""
        d = self.scene.data
        return make_T(np.asarray(d.xmat[body_id], dtype=np.float64).reshape(3, 3), d.xpos[body_id])

    def target_pose(self) -> np.ndarray:
        """(4, 4) the target body's pose now (MuJoCo world)."""
        return self.body_pose(self.target.body_id)

    def follow_target(self, G_mj: np.ndarray, R_H_des: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The same grasp on the target where it is now (the user sees the object; it may have been pushed or
        knocked over by the first attempt): ``G_mj``/``R_H_des`` moved by the target's motion since rest."""
        T_d = self.target_pose() @ inverse(self.T_obj_rest)
        return T_d[:3, :3] @ np.asarray(G_mj) + T_d[:3, 3], T_d[:3, :3] @ np.asarray(R_H_des)

    def open_hand(self, max_s: float = 1.5) -> None:
        """The fingers back to open (the thumb keeps its pre-shape); steps until they stop."""
        self.table_guard = False
        self.sim.set_fingers_cmd(float(self.hand.config.fingers_cmd_limits[0]))
        self.wait_fingers(max_s)

    def retry(self, first: JudgeResult, attempt, *, max_attempts: int) -> tuple[JudgeResult, int]:
        """Further grasp attempts after a failed lift (every method alike).

        The user sees that the object did not come up with the hand: after a reaction time ``attempt(k)``
        (k = 2, 3, ...) opens the hand, re-wraps it onto the grasp and closes again, and the judge is run again.
        A world past ``max_trial_s`` gets no further attempt. Returns the last judgement and the attempts made.
        """
        j, n = first, 1
        while not j.success and n < max_attempts and self.t < self.cfg.max_trial_s:
            n += 1
            self.step_time(self.subject.reaction_s(self.rng_user))
            self._raised_m = 0.0
            attempt(n)
            self.step_time(self.subject.reaction_s(self.rng_user))
            j = self.judge()
        return j, n

    @property
    def t(self) -> float:
        return float(self.scene.data.time) - self.t0_phys

    def step_time(self, seconds: float) -> None:
        n = max(0, int(round(seconds / float(self.scene.model.opt.timestep))))
        for _ in range(n):
            self.sim.step(1)
            self._record()
            self._steps += 1
            if self.table_guard and self._steps % 5 == 0:
                self._keep_off_surfaces()

    def _keep_off_surfaces(self) -> None:
        """While the hand closes the user keeps it off the table (and other things): when the hand presses on
        anything but the target with more than ``stop_force_n`` they raise the forearm a little (at most
        ``close_raise_max_m`` in all), as people do when their fingertips scrape the table."""
        if self._raised_m >= self.cfg.close_raise_max_m:
            return
        if self.sim.contact_force_other(exclude_body=self.target.body_id) > self.cfg.stop_force_n:
            T = self.sim.forearm()
            dz = min(self.cfg.close_raise_step_m, self.cfg.close_raise_max_m - self._raised_m)
            T[2, 3] += dz
            self._raised_m += dz
            self.sim.set_forearm(T)

    def _record(self, *_: Any) -> None:
        if self.recorder is not None:
            self.recorder.maybe(self.t)

    def render_frame(self, index: int):
        from byogg.types import RgbFrame

        out = self.renderer.render(None, rgb=True, depth=True, labels=False, groups=_RENDER_GROUPS)
        if self.recorder is not None:
            self.recorder.palm(out.rgb)
        return RgbFrame(
            image_rgb_u8=out.rgb,
            intrinsics=self.cfg.camera,
            timestamp_s=self.t,
            index=index,
            depth_sensor_m=out.depth_m,
        )

    def close(self) -> None:
        self.renderer.close()
        if self.recorder is not None:
            self.recorder.close()

    # ---- the user's hand motions
    def follow_path(self, poses: np.ndarray, fps: float, on_frame=None) -> int | None:
        """Move the forearm through ``poses`` at ``fps`` (linear between samples, physics stepping);
        ``on_frame(k)`` after each sample; stops when it returns True (returns that k)."""
        dt = float(self.scene.model.opt.timestep)
        n_sub = max(1, int(round(1.0 / fps / dt)))
        for k in range(1, len(poses)):
            from byogg.sim.judge import minimum_jerk_pose

            for j in range(1, n_sub + 1):
                self.sim.set_forearm(minimum_jerk_pose(poses[k - 1], poses[k], j / n_sub))
                self.sim.step(1)
                self._record()
            if on_frame is not None and on_frame(k):
                return k
        return None

    def wrap(
        self,
        q_final_rad: np.ndarray,
        G_mj: np.ndarray,
        R_H_des: np.ndarray,
        approach_mj: np.ndarray,
        speed_mps: float,
        *,
        tick=None,
        clearance: float = 1.0,
    ) -> dict:
        """Wrap the hand around the target: the grasp centre G onto ``G_mj`` along the hand's approach axis.

        The path is planned for the wrist at ``q_final_rad`` (the user sees where the wrist goes). The hand's
        orientation is the wrist's times the forearm's; the user can point the forearm anywhere (elbow and
        shoulder) but cannot roll it about its own long axis (pronation-supination is the prosthesis' PS joint):
        of the forearm rotation that would put the hand frame onto ``R_H_des`` (closing axis x, approach z;
        the closing axis may be reversed, a grasp is symmetric) the user makes only the *swing* part, the
        rotation about axes perpendicular to the forearm, at most ``max_forearm_turn_deg``; the *twist* about
        the forearm axis is left (it is the wrist's job). With the authors' mapping the camera axis is 45 deg
        from the grasp approach about the closing axis, which only the arm can turn ("wrapping the hand
        around the object").

        The user backs the hand off along their own approach ``approach_mj`` (wrap_backoff_m), waits for the
        wrist to reach its target (they see the hand), turns the forearm about G and goes to ``wrap_depth_m``
        in front of ``G_mj``, and moves in along the hand's approach; they stop when the hand meets
        resistance (``stop_force_n`` from anything else, ``target_stop_force_n`` from the target).
        Returns what happened.
        """
        from byogg.sim.hannes_mjcf import grasp_frame_in_ee

        T_F = self.sim.forearm()
        # the forearm's limits (swing, and above all twist) count from where it was before the first wrap: a
        # second attempt cannot roll the forearm another max_forearm_twist_deg
        if self._R_F_wrap0 is None:
            self._R_F_wrap0 = T_F[:3, :3].copy()
        R_F0 = self._R_F_wrap0
        T_bH = self.hand.kinematics.fk(q_final_rad) @ grasp_frame_in_ee(self.hand.config, self.cfg.hand)
        R_H = R_F0 @ T_bH[:3, :3]
        R_des = np.asarray(R_H_des, dtype=np.float64)
        if float(R_des[:, 0] @ R_H[:, 0]) < 0:  # the symmetric grasp: closing axis reversed
            R_des = R_des @ np.diag([-1.0, -1.0, 1.0])
        R_turn, turn, twist = _forearm_turn(
            R_F0,
            T_bH[:3, :3],
            R_des,
            math.radians(self.cfg.max_forearm_turn_deg),
            math.radians(self.cfg.max_forearm_twist_deg),
        )
        R_F2 = R_turn @ R_F0
        R_H2 = R_F2 @ T_bH[:3, :3]
        G_now = T_F[:3, 3] + T_F[:3, :3] @ T_bH[:3, 3]
        a = R_H2[:, 2]
        G_goal = np.asarray(G_mj, dtype=np.float64)
        pre = G_goal - clearance * self.cfg.wrap_depth_m * a
        end = G_goal + self.cfg.wrap_push_m * a
        u = np.asarray(approach_mj, dtype=np.float64)
        back = G_now - clearance * self.cfg.wrap_backoff_m * u / max(np.linalg.norm(u), 1e-9)

        def forearm_for(G: np.ndarray, R_F: np.ndarray) -> np.ndarray:
            return make_T(R_F, G - R_F @ T_bH[:3, 3])

        stopped = ""
        t_start = self.t
        on_step = lambda k: (self._record(), tick(self.t) if tick and k % 5 == 0 else None)  # noqa: E731
        # 1. back off (the open hand may touch the target at the end of the reach: no stop here)
        move_forearm(
            self.sim,
            forearm_for(back, T_F[:3, :3]),
            max(0.25, clearance * self.cfg.wrap_backoff_m / speed_mps),
            tremor=self.tremor,
            on_step=on_step,
        )
        # 2. the user waits (hand clear of the object) until the wrist has (nearly) reached its target
        t_wait = 0.0
        while t_wait < 1.5 and float(np.max(np.abs(self.sim.wrist_q() - q_final_rad))) > math.radians(3.0):
            self.step_time(0.02)
            t_wait += 0.02
            if tick:
                tick(self.t)
        G_back = self.sim.T_mj_grasp()[:3, 3]
        # 3. turn about G and go in front of the grasp (G moves on a straight line, the hand turns about it)
        dur = max(0.4, float(np.linalg.norm(pre - G_back)) / speed_mps, abs(turn) / math.radians(120.0))
        stop, _ = _move_grasp_centre(
            self,
            G_back,
            pre,
            T_F[:3, :3],
            R_F2,
            T_bH,
            dur,
            stop_force_n=3 * self.cfg.stop_force_n,
            on_step=on_step,
        )
        if stop:
            stopped = "turn"
        # 4. in along the hand's approach, onto the grasp
        G_from = self.sim.T_mj_grasp()[:3, 3]
        log.debug(
            "wrap: pre %s reached %s (back %s)", np.round(pre, 3), np.round(G_from, 3), np.round(G_back, 3)
        )
        R_from = self.sim.forearm()[:3, :3]
        L = float(np.linalg.norm(end - G_from))
        stop, _ = _move_grasp_centre(
            self,
            G_from,
            end,
            R_from,
            R_F2,
            T_bH,
            max(0.3, L / speed_mps),
            stop_force_n=self.cfg.stop_force_n,
            target_body=self.target.body_id,
            target_stop_force_n=self.cfg.target_stop_force_n,
            on_step=on_step,
        )
        if stop:
            stopped = stopped or "in"
        TH = self.sim.T_mj_grasp()
        out = {
            "stopped": stopped,
            "wrap_s": round(self.t - t_start, 3),
            "forearm_turn_deg": round(math.degrees(turn), 1),
            "forearm_twist_deg": round(math.degrees(twist), 1),
            "G_error_m": round(float(np.linalg.norm(TH[:3, 3] - G_goal)), 4),
            "closing_axis_error_deg": round(
                math.degrees(math.acos(min(1.0, abs(float(TH[:3, 0] @ R_des[:, 0]))))), 1
            ),
            "approach_error_deg": round(
                math.degrees(math.acos(np.clip(float(TH[:3, 2] @ R_des[:, 2]), -1, 1))), 1
            ),
        }
        log.debug("wrap %s: G - goal %s", out, np.round(TH[:3, 3] - G_goal, 3))
        self.table_guard = True  # from here on the hand closes
        return out

    def wait_fingers(self, max_s: float = 1.5, tick=None) -> None:
        """Step until the fingers stop moving (they stall on the object or reach the command)."""
        still = 0.0
        t0 = self.t
        while self.t - t0 < max_s:
            self.step_time(0.01)
            if tick is not None:
                tick(self.t)
            still = still + 0.01 if abs(self.sim.finger_speed()) < 0.05 and self.sim.settled() else 0.0
            if still >= 0.15:
                break

    def judge(self, tick=None) -> JudgeResult:
        self.table_guard = False
        t_now = self.t
        cnt = [0]

        def on_step(k: int) -> None:
            self._record()
            cnt[0] += 1
            if tick is not None and cnt[0] % 5 == 0:
                tick(t_now + cnt[0] * float(self.scene.model.opt.timestep))

        return lift_and_hold(
            self.sim,
            self.target.body_id,
            self.rest_com_z,
            self.cfg.judge,
            t0_s=t_now,
            tremor=self.tremor,
            on_step=on_step,
        )


def _forearm_turn(
    R_F: np.ndarray,
    R_H_F: np.ndarray,
    R_H_des: np.ndarray,
    max_swing_rad: float,
    max_twist_rad: float,
    approach_weight: float = 4.0,
) -> tuple[np.ndarray, float, float]:
    """The forearm rotation a user makes to put the hand onto a desired orientation.

    The forearm can *swing* about any axis perpendicular to its long axis (base y; elbow and shoulder point
    it anywhere) but barely *twist* about that axis (a socket or a bypass stops forearm pronation-supination;
    shoulder rotation and trunk lean roll it a little). The turn ``R = exp(swing) exp(twist)`` (forearm frame,
    each part clamped to its limit) is chosen to put the hand's approach (z) on the desired one first and its
    closing axis (x) on the desired one (either sign) second: cost ``w (1 - z.z_des) + (1 - |x.x_des|)``.

    Args:
        R_F: (3, 3) forearm orientation now, world.
        R_H_F: (3, 3) hand (grasp frame) orientation in the forearm frame (the wrist's target).
        R_H_des: (3, 3) desired hand orientation, world (columns: closing axis, -, approach).
        max_swing_rad, max_twist_rad: the limits.
        approach_weight: weight of the approach error against the closing-axis error.

    Returns:
        ``(R_turn, swing_rad, twist_rad)``: ``R_turn @ R_F`` is the forearm orientation reached (world).
    """
    from scipy.optimize import minimize

    from byogg.geometry.se3 import so3_exp

    z_des, x_des = R_H_des[:, 2], R_H_des[:, 0]

    def turn(p: np.ndarray) -> np.ndarray:
        sw = np.array([p[0], 0.0, p[1]])
        n = float(np.linalg.norm(sw))
        if n > max_swing_rad:
            sw *= max_swing_rad / n
        tw = float(np.clip(p[2], -max_twist_rad, max_twist_rad))
        return so3_exp(sw) @ so3_exp(np.array([0.0, tw, 0.0]))

    def cost(p: np.ndarray) -> float:
        R_H = R_F @ turn(p) @ R_H_F
        return approach_weight * (1.0 - float(R_H[:, 2] @ z_des)) + (1.0 - abs(float(R_H[:, 0] @ x_des)))

    best = None
    for p0 in (np.zeros(3), np.array([0.5, 0.0, 0.0]), np.array([0.0, 0.5, 0.0]), np.array([-0.5, 0.0, 0.0])):
        r = minimize(cost, p0, method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-7, "maxiter": 600})
        if best is None or r.fun < best.fun:
            best = r
    assert best is not None
    p = best.x
    D = turn(p)
    sw = min(float(np.hypot(p[0], p[1])), max_swing_rad)
    tw = float(np.clip(p[2], -max_twist_rad, max_twist_rad))
    return R_F @ D @ R_F.T, sw, tw


def _move_grasp_centre(
    w: _World,
    G0: np.ndarray,
    G1: np.ndarray,
    R0: np.ndarray,
    R1: np.ndarray,
    T_bH: np.ndarray,
    duration_s: float,
    *,
    stop_force_n: float | None = None,
    target_body: int | None = None,
    target_stop_force_n: float | None = None,
    on_step=None,
) -> tuple[str, float]:
    """Move the forearm so that the grasp centre goes along the segment ``G0 -> G1`` (minimum jerk) while the
    forearm turns from ``R0`` to ``R1`` (geodesic), the hand at ``T_bH`` in the forearm: the user's move
    :func:`byogg.sim.judge.move_forearm_along` (tremor added, resistance checked every 2 steps); returns why
    it stopped (``"other"``: the table or another object, ``"target"``, ``""``: not stopped) and the time
    taken."""
    from byogg.geometry.se3 import so3_exp, so3_log

    rv = so3_log(R0.T @ R1)
    p = T_bH[:3, 3]

    def pose_at(s: float) -> np.ndarray:
        R = R0 @ so3_exp(s * rv)
        return make_T(R, (1 - s) * G0 + s * G1 - R @ p)

    return move_forearm_along(
        w.sim,
        pose_at,
        duration_s,
        tremor=w.tremor,
        stop_force_n=stop_force_n,
        target_body=target_body,
        target_stop_force_n=target_stop_force_n,
        check_every=2,
        on_step=on_step,
    )


class _Recorder:
    """Observer frames at 15 fps and palm frames, for ``--video``."""

    def __init__(self, scene) -> None:
        from byogg.sim.render import SceneRenderer
        from byogg.sim.trial_scene import OBSERVER_K, observer_scene

        self.r = SceneRenderer(observer_scene(scene), OBSERVER_K)
        self.frames: list[np.ndarray] = []
        self.palm_frames: list[np.ndarray] = []
        self.next_t = 0.0

    def maybe(self, t: float) -> None:
        if t + 1e-9 >= self.next_t:
            self.frames.append(self.r.render(None, rgb=True, depth=False, labels=False).rgb)
            self.next_t = t + 1.0 / 15.0

    def palm(self, rgb: np.ndarray) -> None:
        self.palm_frames.append(rgb)

    def close(self) -> None:
        self.r.close()


# ----------------------------------------------------------------------------------------------------------
# methods
# ----------------------------------------------------------------------------------------------------------

_PIPELINES: dict[tuple, Any] = {}


def _pipeline(cfg: TrialConfig):
    from byogg.pipeline import Pipeline, PipelineConfig, StageSpec
    from byogg.selection import SelectionConfig

    key = (
        cfg.depth,
        cfg.grasps,
        cfg.odometry,
        json.dumps([cfg.depth_params, cfg.grasps_params, cfg.odometry_params], sort_keys=True, default=str),
        cfg.grasp_attempts,
        cfg.search_every_frames,
        cfg.trigger_distance_m,
        cfg.right_hand_fold_wps,
        cfg.wrist_plan,
        cfg.prefer_executable,
        cfg.hand if cfg.grasps_see_the_hand else None,  # the envelope is measured on this hand
    )
    if key not in _PIPELINES:
        grasp_params: dict[str, Any] = dict(cfg.grasps_params)
        if cfg.grasps == "antipodal" and cfg.grasps_see_the_hand:
            from byogg.hand.hannes import HannesConfig, HannesHand
            from byogg.sim.hannes_mjcf import open_hand_envelope_m

            hand = HannesHand(HannesConfig(right_hand_fold_wps=cfg.right_hand_fold_wps))
            grasp_params["hand_envelope_m"] = open_hand_envelope_m(hand, cfg.hand)
        pc = PipelineConfig(
            depth=StageSpec(cfg.depth, dict(cfg.depth_params)),
            grasps=StageSpec(cfg.grasps, grasp_params),
            odometry=StageSpec(cfg.odometry, dict(cfg.odometry_params)),
            hand=StageSpec(
                "hannes", {"right_hand_fold_wps": cfg.right_hand_fold_wps, "wrist_plan": cfg.wrist_plan}
            ),
            selection=SelectionConfig(
                trigger_distance_m=cfg.trigger_distance_m, prefer_executable=cfg.prefer_executable
            ),
            grasp_attempts=cfg.grasp_attempts,
            search_every_frames=cfg.search_every_frames,
        )
        _PIPELINES[key] = Pipeline.from_config(pc)
    return _PIPELINES[key]


def _fail(res: TrialResult, reason: str, t: float) -> TrialResult:
    res.outcome = "fail"
    res.failure_reason = reason
    res.stop_s = float(t)
    res.total_time_s = float(t - res.start_s) if math.isfinite(res.start_s) else float("nan")
    return res


def _finish(res: TrialResult, w: _World, j: JudgeResult) -> TrialResult:
    res.lift_m = float(j.lift_m)
    res.contacts = ";".join(c.replace("hannes_", "") for c in j.contacts)
    if j.success:
        res.outcome = "success"
        res.stop_s = float(j.t_lifted_s)
        res.total_time_s = float(j.t_lifted_s - res.start_s)
        return res
    return _fail(res, "judge: " + j.reason, j.t_lifted_s)


def _run_byogg(w: _World, spec: TrialSpec, res: TrialResult) -> TrialResult:
    """A byogg trial: trigger, reference frame and grasps, approach, wrap, the controller's close, the judge.

    Further attempts (``max_attempts``) as ``cfg.byogg_retry`` says: ``"retrigger"``, after any attempt that
    did not hold the object (no grasps, no distance trigger, not lifted) the user lets the controller end its
    run (hand home), takes the hand back for a new reach and triggers again (:func:`_byogg_restart`);
    ``"rewrap"``, only after a failed lift, the same wrist re-wrapped (:meth:`_World.retry`).
    """
    from byogg.control import Controller, ControllerConfig, RequestGrasps
    from byogg.control.emg import CoContractionDetector

    cfg = w.cfg
    pipe = _pipeline(cfg)
    requested: list[Any] = []
    ccfg = ControllerConfig(
        t_grasp_s=cfg.t_grasp_s,
        hold_s=max(5.0, cfg.judge.lift_s + cfg.judge.hold_s + 2.5),
        approach_timeout_s=15.0,
        thumb_preshape="pinch",
    )
    ctl = Controller(
        w.sim,
        ccfg,
        trigger=CoContractionDetector(cfg.cocontraction),
        on_action=lambda a: requested.append(a) if isinstance(a, RequestGrasps) else None,
    )
    emg = EmgSynth(w.subject, w.rng_user, spec.session_index)

    def attempt(n: int) -> JudgeResult | str:
        pipe.reset()
        requested.clear()
        return _byogg_attempt(w, spec, res, pipe, ctl, emg, requested, first=n == 1)

    if cfg.byogg_retry == "rewrap":  # the re-wraps are made within the one attempt (_World.retry)
        return _end(res, w, attempt(1))
    return _attempts(w, res, attempt, lambda: _byogg_restart(w, ctl))


def _end(res: TrialResult, w: _World, out: JudgeResult | str) -> TrialResult:
    """The finished row of an attempt that was judged, or that ended before with failure reason ``out``."""
    return _finish(res, w, out) if isinstance(out, JudgeResult) else _fail(res, out, w.t)


def _attempts(w: _World, res: TrialResult, attempt, restart) -> TrialResult:
    """The attempts of one trial from new reaches, every method alike.

    ``attempt(n)`` (n = 1, 2, ...) runs one and returns the judge's result or why it ended before. After a failed
    one, while ``max_attempts`` and the trial's time allow, ``restart()`` takes the user to the next one's start
    (False: not possible). Fills in ``attempts`` and ``attempt_failures``; returns the finished row.
    """
    cfg = w.cfg
    failures: list[str] = []
    n = 0
    while True:
        n += 1
        if n > 1:
            _clear_attempt_columns(res)
        out = attempt(n)
        res.attempts = n
        if isinstance(out, JudgeResult) and out.success:
            break
        reason = ("judge: " + out.reason) if isinstance(out, JudgeResult) else out
        if n >= cfg.max_attempts or reason in ("no_trigger", "timeout") or w.t > cfg.max_trial_s:
            break
        if not restart():
            break
        failures.append(reason)
        res.attempt_failures = ";".join(failures)
    return _end(res, w, out)


#: The columns of ``trials.csv`` that describe one attempt (cleared before a new trigger, so that they describe
#: the last attempt only).
_ATTEMPT_COLUMNS = (
    "approach_s", "n_frames", "n_grasps", "cloud_samples", "searches", "wps_deg", "wfe_deg", "fingers_cmd", "lift_m",
    "contacts", "wrap_stop", "grasp_error_m", "closing_axis_error_deg", "approach_error_deg", "aim_shift_m",
)  # fmt: skip


def _clear_attempt_columns(res: TrialResult) -> None:
    defaults = {f.name: f.default for f in fields(TrialResult)}
    for name in _ATTEMPT_COLUMNS:
        setattr(res, name, defaults[name])


def _byogg_restart(w: _World, ctl) -> bool:
    """Between two byogg attempts: the user sees the attempt failed, the controller ends its run (the hand
    opens and the wrist goes home after its hold time, as the authors' controller does after its reset
    time), the user lifts the open hand ``retry_lift_m`` clear and takes it to the start of a new reach,
    drawn where the target is now (it may have been pushed or knocked over). Returns False when that is not
    possible (the controller is not idle in time, no reach is clear, the trial's time is up)."""
    from byogg.types import ControllerState

    cfg = w.cfg
    w.table_guard = False
    w.step_time(w.subject.reaction_s(w.rng_user))
    ctl.tick(w.t)
    t_limit = w.t + ctl.config.hold_s + ctl.config.release_s + 1.0
    while ctl.state is not ControllerState.IDLE:
        if w.t > min(t_limit, cfg.max_trial_s):
            return False
        w.step_time(0.02)
        ctl.tick(w.t)
    w.wait_fingers()
    return w.new_reach()


def _byogg_attempt(
    w: _World,
    spec: TrialSpec,
    res: TrialResult,
    pipe,
    ctl,
    emg: EmgSynth,
    requested: list[Any],
    *,
    first: bool,
) -> JudgeResult | str:
    """One byogg attempt from the user's co-contraction to the judge; the judge's result, or why the attempt
    ended before it (a failure reason of ``trials.csv``). The trial's start and trigger times are the first
    attempt's. With ``byogg_retry = "rewrap"`` the re-wraps after a failed lift are made here."""
    from byogg.types import ControllerState

    cfg = w.cfg
    dt_emg = 1.0 / EMG_RATE_HZ
    # 1. co-contraction until the trigger fires (misses are repeated after a pause)
    w.step_time(w.subject.reaction_s(w.rng_user))
    t_first = None
    for _attempt in range(6):
        acts, _leak = emg.cocontraction()
        for a in acts:
            if t_first is None:
                t_first = w.t
            e_o, e_c = emg.sample(float(a[0]), float(a[1]))
            ctl.update_emg(w.t, e_o, e_c)
            w.step_time(dt_emg)
            if requested:
                break
        if requested:
            break
        for _ in range(int(round(rng_pause(w) / dt_emg))):  # the user notices nothing happened and retries
            e_o, e_c = emg.sample(0.0, 0.0)
            ctl.update_emg(w.t, e_o, e_c)
            w.step_time(dt_emg)
    if first:
        res.t_first_emg_s = float(t_first) if t_first is not None else float("nan")
    if not requested:
        if first:
            res.start_s = res.t_first_emg_s
        return "no_trigger"
    t_trig = w.t
    if first:
        res.t_trigger_s = res.start_s = float(t_trig)
    # 2. the reference frame and the grasps
    frame0 = w.render_frame(0)
    T_mj_F0 = w.sim.T_mj_cam()  # where the reference frame really is (the user sees the object, not F0)
    try:
        ref = pipe.on_trigger(frame0)
    except Exception as exc:  # a component failing on this frame is a failed trial, not a crash
        log.warning("trial %d: pipeline failed at the trigger: %s", spec.trial, exc)
        ctl.abort(w.t)
        return f"pipeline: {type(exc).__name__}"
    res.n_grasps = len(ref.grasps)
    res.cloud_samples = int(ref.grasp_attempts)
    if len(ref.grasps) or not pipe.awaiting_grasps:
        ctl.grasps_ready(w.t, len(ref.grasps))
        if ctl.state is not ControllerState.APPROACH:
            return "no_grasps"
    # 3. the approach: render, track, select, until the distance trigger; while the reference has no grasp the
    # pipeline tries later frames as the reference (search_every_frames; the world stays F0)
    w.step_time(0.15)  # the user starts moving
    state = {"frames": 1, "cmd": None, "T_mj_ref": T_mj_F0}
    T_mj_at: dict[float, np.ndarray] = {}  # where each approach frame really was, by its time

    def on_frame(k: int) -> bool:
        frame = w.render_frame(k)
        if pipe.awaiting_grasps:
            T_mj_at[frame.timestamp_s] = w.sim.T_mj_cam()
        st = pipe.track(frame)
        state["frames"] += 1
        if st.new_reference:  # a later frame's grasps, computed while the hand moved on: where it really was
            state["T_mj_ref"] = T_mj_at[pipe.reference.frame.timestamp_s]
            res.n_grasps = len(pipe.reference.grasps)
            res.cloud_samples = int(pipe.reference.grasp_attempts)
            ctl.grasps_ready(w.t, len(pipe.reference.grasps))
        ctl.tracking(w.t, st.odometry.tracking_ok)
        if ctl.state is not ControllerState.APPROACH:
            return True
        sel = st.selection
        state["min_d"] = min(state.get("min_d", 9.0), sel.distance_m)
        if sel.triggered and sel.index is not None:
            cmd, _ = pipe.map_grasp(sel.index, st.odometry.T_world_cam)
            state["cmd"] = cmd
            state["grasp"] = pipe.reference.grasps_in_reference()[sel.index]  # in the reference camera
            if log.isEnabledFor(logging.DEBUG):
                g = pipe.reference.grasps[sel.index]
                mp = pipe.hand.solve(g, st.odometry.T_world_cam)
                T_w = w.sim.T_mj_cam() @ inverse(
                    np.asarray(st.odometry.T_world_cam)
                )  # mj <- F0 world (estimated)
                b_mj = T_w[:3, :3] @ g.baseline
                a_mj = T_w[:3, :3] @ g.approach
                log.debug(
                    "trial %d: grasp w=%.3f baseline_mj %s approach_mj %s; IK q %s deg ok=%s res=%.3f; cmd %s",
                    spec.trial,
                    g.width_m,
                    np.round(b_mj, 2),
                    np.round(a_mj, 2),
                    np.round(np.degrees(mp.ik.q_rad), 1) if mp.ik else None,
                    mp.ik.success if mp.ik else None,
                    mp.ik.residual if mp.ik else float("nan"),
                    (cmd.wps_deg, cmd.wfe_deg, cmd.fingers_cmd),
                )
            ctl.distance_reached(w.t, cmd)
            return True
        return False

    hit = w.follow_path(w.forearm_path, 30.0, on_frame)
    if hit is None and ctl.state is ControllerState.APPROACH:
        # the hand does not respond at the end of the reach: the user edges it slowly closer along their
        # approach (at most creep_m over max_wait_s; stops if the hand touches anything) before giving up
        last = w.forearm_path[-1]
        n_hold = int(round(cfg.max_wait_s * 30.0))
        u = np.asarray(w.plan.approach_mj, dtype=np.float64)
        hold = np.array([last] * n_hold)
        for k in range(n_hold):
            hold[k][:3, 3] += cfg.creep_m * (k + 1) / n_hold * u / max(np.linalg.norm(u), 1e-9)

        def on_hold(k: int) -> bool:
            return on_frame(k) or w.sim.contact_force_other() > cfg.stop_force_n

        w.follow_path(hold, 30.0, on_hold)
    res.n_frames, res.searches = int(state["frames"]), pipe.searches
    log.debug(
        "trial %d: closest grasp during the approach %.3f m", spec.trial, state.get("min_d", float("nan"))
    )
    res.approach_s = float(w.t - t_trig)
    cmd = state["cmd"]
    if cmd is None or ctl.state is not ControllerState.GRASPING:
        if ctl.state is ControllerState.APPROACH:
            ctl.abort(w.t)
        if not len(pipe.reference.grasps):  # no later frame gave a grasp either
            return "no_grasps"
        status = str(ctl.status) if ctl.status is not None else "not_reached"
        return "approach: " + (status if status != "aborted" else "no distance trigger")
    res.wps_deg, res.wfe_deg, res.fingers_cmd = float(cmd.wps_deg), float(cmd.wfe_deg), int(cmd.fingers_cmd)
    # 4. the user wraps the hand around the target while the controller runs its timers
    tick = ctl.tick
    w.step_time(w.subject.reaction_s(w.rng_user))
    tick(w.t)
    q_final = w.sim.wrist_targets_rad(cmd)
    ref, T_mj_ref = pipe.reference, state["T_mj_ref"]
    G_mj, R_H_des = _grasp_in_mj(state["grasp"], T_mj_ref)
    if cfg.user_corrects_depth:
        c_ref, res.aim_shift_m = seen_grasp_centre(state["grasp"], ref.frame.depth_sensor_m, ref.depth)
        if res.aim_shift_m != 0.0:
            G_mj = T_mj_ref[:3, :3] @ c_ref + T_mj_ref[:3, 3]
    info = w.wrap(q_final, G_mj, R_H_des, w.plan.approach_mj, w.subject.wrap_speed_mps, tick=tick)
    _note_wrap(res, info)
    TH = w.sim.T_mj_grasp()
    log.debug(
        "trial %d: wrap %s, G - aim %s, wrist %s deg, hand closing %s approach %s",
        spec.trial,
        info,
        np.round(TH[:3, 3] - w.plan.aim_mj, 3),
        np.round(np.degrees(w.sim.wrist_q()), 1),
        np.round(TH[:3, 0], 2),
        np.round(TH[:3, 2], 2),
    )
    # wait for the controller's close (t_grasp after the wrist command) and the fingers
    while not w.sim.log or w.sim.log[-1][0] != "close_fingers":
        w.step_time(0.01)
        tick(w.t)
        if w.t > cfg.max_trial_s:
            return "timeout"
    w.wait_fingers(tick=tick)
    log.debug("trial %d: closed, contacts %s", spec.trial, w.sim.contacts_with(w.target.body_id))
    w.step_time(w.subject.reaction_s(w.rng_user))  # the user sees the hand closed
    tick(w.t)
    j = w.judge(tick=tick)

    def again(_n: int) -> None:
        # the user opens the hand (EMG), re-wraps it onto the same grasp (wrist unchanged) and closes it again
        # by EMG to the same command; the controller's part of the trial ended with its close
        w.open_hand()
        G2, R2 = w.follow_target(G_mj, R_H_des)
        _note_wrap(
            res,
            w.wrap(
                q_final, G2, R2, w.plan.approach_mj, w.subject.wrap_speed_mps, clearance=_n_clear(_n, cfg)
            ),
        )
        w.step_time(w.subject.reaction_s(w.rng_user))
        w.sim.close_fingers(int(cmd.fingers_cmd), thumb="pinch")
        w.wait_fingers()

    if cfg.byogg_retry == "rewrap":
        j, res.attempts = w.retry(j, again, max_attempts=cfg.max_attempts)
    return j


def _n_clear(attempt: int, cfg: TrialConfig) -> float:
    """How much more room the user leaves in attempt ``attempt`` (2, 3, ...): after a failed attempt they back off
    further and turn the hand further in front of the object (``retry_clearance`` times the first wrap's)."""
    return cfg.retry_clearance ** (attempt - 1)


def rng_pause(w: _World) -> float:
    return float(w.rng_user.uniform(0.6, 1.2))


def _note_wrap(res: TrialResult, info: dict) -> None:
    res.wrap_stop = str(info["stopped"])
    res.grasp_error_m = float(info["G_error_m"])
    res.closing_axis_error_deg = float(info["closing_axis_error_deg"])
    res.approach_error_deg = float(info["approach_error_deg"])


def _grasp_in_mj(g, T_mj_F0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The selected grasp in the MuJoCo world: the point between its finger contacts (where the hand should
    close: the contact plus half the width along the closing axis) and the hand rotation it asks for, the
    rotation of ``Grasp.T_grasp`` (columns closing axis = baseline, approach x baseline, approach) turned by
    the camera pose at F0."""
    R, T_g = T_mj_F0[:3, :3], g.T_grasp
    G = R @ _grasp_centre_F0(g) + T_mj_F0[:3, 3]
    # column by column (matrix-vector products: the float operations of the reference studies)
    return G, np.stack([R @ T_g[:3, k] for k in range(3)], 1)


def _grasp_centre_F0(g) -> np.ndarray:
    """(3,) the point between a grasp's finger contacts, in its own (F0) frame."""
    return g.contact_m + 0.5 * float(g.width_m) * g.T_grasp[:3, 0]


def seen_grasp_centre(
    g, depth_true_m: np.ndarray | None, depth0: DepthMap, half_window_px: int = 4
) -> tuple[np.ndarray, float]:
    """Where the user puts the selected grasp's centre when they see the real object (F0 frame).

    The centre (the point between the finger contacts) is moved along its viewing ray in F0 by the median
    difference of the true and the estimated depth over the ``2 * half_window_px + 1`` pixels square around its
    projection (pixels valid in both). The grasp's other properties are the pipeline's.

    Args:
        g: the selected :class:`byogg.types.Grasp` (F0 frame).
        depth_true_m: (H, W) true depth of F0 (metres, 0 = none), or None.
        depth0: the pipeline's D0.

    Returns:
        ``(centre_F0 (3,), shift_m)``: the moved centre and the depth shift along z (0 where no pixel is valid).
    """
    c = _grasp_centre_F0(g)
    if depth_true_m is None:
        return c, 0.0
    K = depth0.intrinsics
    uv, _ = K.project(c[None])
    if not np.isfinite(uv).all():  # behind the camera
        return c, 0.0
    u, v = (int(round(x)) for x in uv[0])
    if not (0 <= u < K.width_px and 0 <= v < K.height_px):
        return c, 0.0
    r = half_window_px
    win = np.s_[max(0, v - r) : v + r + 1, max(0, u - r) : u + r + 1]
    t, e, ok = np.asarray(depth_true_m)[win], depth0.depth_m[win], depth0.valid_mask[win]
    ok = ok & (t > 0) & np.isfinite(t)
    if not ok.any():
        return c, 0.0
    shift = float(np.median(t[ok].astype(np.float64) - e[ok].astype(np.float64)))
    if shift == 0.0:
        return c, 0.0
    return c * (1.0 + shift / c[2]), shift


def _ssc_target_rotation(w: _World) -> np.ndarray:
    """The hand rotation of the SSC user's ideal grasp: approach = the reach's, closing axis horizontal."""
    a = np.asarray(w.plan.approach_mj, dtype=np.float64)
    b = np.cross(a, np.array([0.0, 0.0, 1.0]))
    b = b / np.linalg.norm(b) if np.linalg.norm(b) > 1e-6 else np.array([1.0, 0.0, 0.0])
    return np.stack([b, np.cross(a, b), a], 1)


def _ssc_target_q(w: _World) -> np.ndarray:
    """The wrist configuration the SSC user aims for: the Hannes mapping of the ideal grasp of the target
    (:func:`_ssc_target_rotation`) at its intended part, from where the reach ended (IK, unfolded)."""
    from byogg.types import Grasp

    R_H = _ssc_target_rotation(w)
    T_cam = w.sim.T_mj_cam()
    R = T_cam[:3, :3].T
    g = Grasp(
        contact_m=R @ (w.plan.contact_mj - T_cam[:3, 3]),
        approach=R @ R_H[:, 2],
        baseline=R @ R_H[:, 0],
        width_m=0.06,
        score=1.0,
    )
    m = w.hand.solve(g, np.eye(4), w.sim.wrist_q())
    return np.asarray(m.ik.q_rad if m.ik is not None else w.sim.wrist_q(), dtype=np.float64)


def _run_ssc(w: _World, spec: TrialSpec, res: TrialResult) -> TrialResult:
    """An SSC trial: part of the reach, the wrist DoF by DoF, the wrap, the close by EMG, the judge.

    Further attempts (``max_attempts``) as ``cfg.ssc_retry`` says: ``"rewrap"``, the hand opened and re-wrapped
    with the wrist left where it is (:meth:`_World.retry`); ``"rereach"``, after any failed attempt the hand
    opened, taken back for a new reach (:meth:`_World.new_reach`) and the wrist set again for it.
    """
    cfg = w.cfg
    scfg = replace(cfg.ssc, switch=SSC_METHODS[cfg.method])
    sim = w.sim

    def advance(dt: float, q_deg: np.ndarray, fingers_cmd: float) -> tuple[np.ndarray, float]:
        sim.set_wrist_rad(np.radians(q_deg))
        sim.set_fingers_cmd(fingers_cmd)
        w.step_time(dt)
        return np.degrees(sim.wrist_q()), sim.finger_speed()

    lims = np.array([w.hand.config.wps_limits_deg, w.hand.config.wfe_limits_deg], dtype=np.float64)
    user = SscUser(
        w.subject,
        scfg,
        w.rng_method,
        spec.session_index,
        advance,
        lambda: w.t,
        np.degrees(sim.wrist_q()),
        float(sim.fingers_cmd),
        w.hand.config.fingers_cmd_limits,
        lims,
        cocontraction=cfg.cocontraction,
    )

    def restart() -> bool:
        user.react()  # the user sees the attempt failed
        user.open_hand()
        return w.new_reach()

    def attempt(n: int) -> JudgeResult | str:
        return _ssc_attempt(w, spec, res, user, first=n == 1)

    if cfg.ssc_retry == "rewrap":  # the re-wraps are made within the one attempt (_World.retry)
        return _end(res, w, attempt(1))
    return _attempts(w, res, attempt, restart)


def _ssc_attempt(
    w: _World, spec: TrialSpec, res: TrialResult, user: SscUser, *, first: bool
) -> JudgeResult | str:
    """One SSC attempt along the world's reach; the judge's result or why it ended before (``"timeout"``). The
    trial's start (the first EMG) is the first attempt's. With ``ssc_retry = "rewrap"`` the re-wraps after a
    failed lift are made here."""
    cfg = w.cfg
    sim = w.sim
    # 1. the reach (wrist at home), stopping short of the target
    user.react()
    n = max(2, int(round(cfg.ssc_reach_fraction * len(w.forearm_path))))
    w.follow_path(w.forearm_path[:n], 30.0)
    q_goal = np.degrees(_ssc_target_q(w))
    # 2. the wrist, DoF by DoF (only those that need it), then back to the hand
    for k, dof in enumerate(("wps", "wfe")):
        if abs(q_goal[k] - user.q_meas[k]) > w.subject.wrist_tol_deg:
            if user.log.first_emg_s is None:
                user.log.first_emg_s = w.t
            user.switch_to(dof)
            user.adjust(dof, float(q_goal[k]))
        if w.t > cfg.max_trial_s:
            break
    user.switch_to("hand")
    if first:
        res.start_s = res.t_first_emg_s = float(
            user.log.first_emg_s if user.log.first_emg_s is not None else w.t
        )
    res.switches, res.missed_switches, res.false_switches = (
        user.log.switches,
        user.log.missed_switches,
        user.log.false_switches,
    )
    q = sim.wrist_q()
    res.wps_deg, res.wfe_deg = float(np.degrees(q[0])), float(np.degrees(q[1]))
    if w.t > cfg.max_trial_s:
        return "timeout"
    # 3. wrap, close by EMG, judge
    user.react()
    info = w.wrap(q, w.plan.aim_mj, _ssc_target_rotation(w), w.plan.approach_mj, w.subject.wrap_speed_mps)
    _note_wrap(res, info)
    user.react()
    user.close_hand()
    log.debug("trial %d: closed, contacts %s", spec.trial, w.sim.contacts_with(w.target.body_id))
    res.fingers_cmd = int(round(user.fingers))
    w.step_time(w.subject.reaction_s(w.rng_user))
    if w.t > cfg.max_trial_s:
        return "timeout"
    j = w.judge()
    if cfg.ssc_retry != "rewrap":
        return j

    def again(_n: int) -> None:
        # open (EMG), re-wrap (wrist unchanged), close (EMG)
        user.open_hand()
        G2, R2 = w.follow_target(w.plan.aim_mj, _ssc_target_rotation(w))
        user.react()
        _note_wrap(
            res, w.wrap(q, G2, R2, w.plan.approach_mj, w.subject.wrap_speed_mps, clearance=_n_clear(_n, cfg))
        )
        user.react()
        user.close_hand()

    j, res.attempts = w.retry(j, again, max_attempts=cfg.max_attempts)
    return j


def run_trial(spec: TrialSpec, cfg: TrialConfig, *, video_dir: str | Path | None = None) -> TrialResult:
    """Run one trial (deterministic for ``spec``).

    Args:
        spec: which trial.
        cfg: the study's configuration.
        video_dir: when given, write ``trial_NNNN.mp4`` and ``trial_NNNN_strip.png`` there.
    """
    t_wall = time.perf_counter()
    comps = cfg.components()
    res = TrialResult(
        trial=spec.trial,
        subject=subject_name(spec.subject),
        object=spec.object,
        method=cfg.method,
        outcome="fail",
        total_time_s=float("nan"),
        start_s=float("nan"),
        stop_s=float("nan"),
        seed=spec.seed,
        session_index=spec.session_index,
        **comps,
    )
    try:
        w = _World(spec, cfg, record=video_dir is not None)
    except ConfigError as exc:
        res.failure_reason = f"world: {exc}"
        res.wall_s = time.perf_counter() - t_wall
        return res
    try:
        res = _run_byogg(w, spec, res) if cfg.method == "byogg" else _run_ssc(w, spec, res)
        if video_dir is not None and w.recorder is not None:
            from byogg.viz.trials import write_trial_video

            write_trial_video(
                Path(video_dir),
                spec.trial,
                w.recorder.frames,
                w.recorder.palm_frames,
                title=f"trial {spec.trial} {res.subject} {spec.object} {cfg.method}: {res.outcome}",
            )
    finally:
        w.close()
    res.wall_s = time.perf_counter() - t_wall
    return res


# ----------------------------------------------------------------------------------------------------------
# many trials
# ----------------------------------------------------------------------------------------------------------


def _fmt(v: Any) -> Any:
    if isinstance(v, float):
        return "" if not math.isfinite(v) else f"{v:.4f}"
    return v


def write_trials_csv(path: str | Path, results: list[TrialResult]) -> Path:
    """Write ``trials.csv`` atomically: the eight required columns first, then the extras."""
    buf = io.StringIO()
    cols = list(CSV_COLUMNS) + list(EXTRA_COLUMNS)
    wr = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    wr.writeheader()
    for r in sorted(results, key=lambda r: r.trial):
        row = r.row()
        wr.writerow({c: _fmt(row[c]) for c in cols})
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_text_atomic(path, buf.getvalue())


def _task(args: tuple) -> int:
    spec, cfg, parts, video_dir = args
    res = run_trial(spec, cfg, video_dir=video_dir)
    write_text_atomic(Path(parts) / f"trial_{spec.trial:05d}.json", json.dumps(res.row()))
    return 1


def run_trials(
    cfg: TrialConfig,
    *,
    n_subjects: int,
    trials_per_object: int,
    seed: int,
    out: str | Path,
    workers: int = 2,
    progress: bool = True,
    video_trials: tuple[int, ...] = (),
) -> tuple[Path, list[TrialResult]]:
    """Run a study and write ``out/trials.csv`` (+ ``out/config.json``); per-trial results in ``out/parts/``.

    Trials already in ``out/parts`` (same configuration) are not run again. The results depend only on the
    seed, not on ``workers``.
    """
    from byogg.io.outputs import write_json
    from byogg.sim.sequences import run_parallel

    if workers < 1:
        raise ConfigError(f"--workers: expected >= 1, got {workers}")
    out = Path(out)
    specs = plan_trials(n_subjects, trials_per_object, tuple(cfg.objects), seed)
    bad = [t for t in video_trials if not 1 <= t <= len(specs)]
    if bad:
        raise InputError(f"--video: expected trial numbers in 1..{len(specs)}, got {bad}")
    parts = out / "parts"
    parts.mkdir(parents=True, exist_ok=True)
    desc = {
        "method": cfg.method,
        "components": cfg.components(),
        "objects": list(cfg.objects),
        "seed": int(seed),
        "subjects": int(n_subjects),
        "trials_per_object": int(trials_per_object),
        "n_objects": cfg.n_objects,
        "t_grasp_s": cfg.t_grasp_s,
        "trigger_distance_m": cfg.trigger_distance_m,
        # every parameter (hand, user, judge): parts of a run with another hand model are not reused
        "config_sha1": hashlib.sha1(
            json.dumps(asdict(cfg), default=str, sort_keys=True).encode()
        ).hexdigest()[:16],
    }
    cfg_file = out / "config.json"
    if cfg_file.exists() and json.loads(cfg_file.read_text()).get("run") != desc:
        for p in parts.glob("trial_*.json"):
            p.unlink()
    if not cfg_file.exists() or json.loads(cfg_file.read_text()).get("run") != desc:
        write_json(cfg_file, {"run": desc, "config": json.loads(json.dumps(asdict(cfg), default=str))})
    todo = [s for s in specs if not (parts / f"trial_{s.trial:05d}.json").exists() or s.trial in video_trials]
    vdir = str(out / "videos")
    tasks = [(s, cfg, str(parts), vdir if s.trial in video_trials else None) for s in todo]
    run_parallel(
        _task,
        tasks,
        workers=min(workers, max(1, len(tasks))),
        progress=progress,
        desc=f"trials {cfg.method}",
        total=len(specs),
        done=len(specs) - len(todo),
        unit="trial",
    )
    results = []
    for s in specs:
        d = json.loads((parts / f"trial_{s.trial:05d}.json").read_text())
        results.append(TrialResult(**d))
    return write_trials_csv(out / "trials.csv", results), results
