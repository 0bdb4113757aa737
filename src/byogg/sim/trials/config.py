"""The configuration of a simulated user-trial study: nested frozen dataclasses, one TOML table each.

A study is one TOML file (``byogg sim trials --config STUDY.toml``); every key may be left out (its
default is the documented operating point) and overridden with ``--set KEY=VALUE`` (dotted keys).
The study's output folder holds ``config.toml``, the complete resolved config
(:func:`study_table`), which reproduces the study's rows.

```toml
[study]                  # what is run (StudySettings)
method = "byogg"         # byogg | cc-ssc | b-ssc
subjects = 5
trials_per_object = 6
seed = 0
objects = ["mustard_bottle", "baseball", "mug", "small_box", "spray_bottle"]
clutter = 1              # objects on the table, target included
workers = 2              # processes (the rows do not depend on it)

[pipeline]               # byogg's pipeline (PipelineSettings; the SSC methods do not use it)
grasp_attempts = 3
search_every_frames = 10
trigger_distance_m = 0.08
prefer_executable = true
grasps_see_the_hand = false
[pipeline.depth]         # a component: registry name + the fields of its config (`byogg list`)
name = "tiny"
params = { weights = "runs/my_depth/model.onnx" }
[pipeline.grasps]
name = "antipodal"
[pipeline.odometry]
name = "anchored"
[pipeline.hand]          # any registered hand model; "hannes" gets trial.right_hand_fold_wps
name = "hannes"
params = { wrist_plan = "camera" }

[trial]                  # one trial (TrialConfig)
max_trial_s = 90.0
right_hand_fold_wps = true
[trial.camera]           # the palm camera (byogg.geometry.camera.Intrinsics)
[trial.user]             # the reach and the wrap, every method (UserConfig)
[trial.byogg]            # the byogg controller and user (ByoggConfig)
[trial.retry]            # further attempts (RetryConfig): byogg = "retrigger" | "rewrap", ssc = "rereach" | "rewrap"
[trial.ssc]              # the SSC firmware, switch and user (byogg.sim.ssc.SscConfig; switch: set by study.method)
[trial.scene]            # byogg.sim.scene.SceneConfig
[trial.hand]             # the simulated hand (byogg.sim.hannes_mjcf.HannesMjcfConfig)
[trial.judge]            # byogg.sim.judge.JudgeConfig
[trial.cocontraction]    # byogg.control.emg.CoContractionConfig: byogg's trigger and the CC-SSC switch
```
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from byogg.components import check_value_kind, component_params, registries
from byogg.control.emg import CoContractionConfig
from byogg.errors import ConfigError
from byogg.geometry.camera import HANNES_640x480, Intrinsics
from byogg.io.toml import parse_with_overrides, read_toml, to_table
from byogg.pipeline import StageSpec
from byogg.sim.hannes_mjcf import HannesMjcfConfig
from byogg.sim.judge import JudgeConfig
from byogg.sim.objects import CATALOGUE, PAPER_OBJECTS
from byogg.sim.scene import SceneConfig
from byogg.sim.ssc import SSC_METHODS, SscConfig
from byogg.validate import (
    check_bool,
    check_int,
    check_one_of,
    check_pair,
    check_positive,
    check_range,
    fail,
)

__all__ = [
    "BYOGG_RETRIES",
    "COMPONENT_STAGES",
    "METHODS",
    "SSC_RETRIES",
    "ByoggConfig",
    "PipelineSettings",
    "RetryConfig",
    "StudyConfig",
    "StudySettings",
    "TrialConfig",
    "UserConfig",
    "load_study_config",
    "stage_spec",
    "study_config_from_table",
    "study_table",
]

METHODS = ("byogg", "cc-ssc", "b-ssc")
#: What a byogg user's further attempt is (:attr:`RetryConfig.byogg`).
BYOGG_RETRIES = ("retrigger", "rewrap")
#: What an SSC user's further attempt is (:attr:`RetryConfig.ssc`).
SSC_RETRIES = ("rereach", "rewrap")
#: byogg's components a study chooses (``[pipeline.<stage>]``).
COMPONENT_STAGES = ("depth", "grasps", "odometry", "hand")


@dataclass(frozen=True)
class StudySettings:
    """``[study]``: what is run.

    Attributes:
        method: ``byogg``, ``cc-ssc`` or ``b-ssc``.
        subjects: simulated subjects.
        trials_per_object: trials of each object per subject.
        seed: the study seed (scenes, subjects, reaches: the seeds are ``(seed, subject, trial)``).
        objects: target objects (catalogue names).
        clutter: objects on the table, target included (1: the paper's single-object trials).
        workers: processes; the rows do not depend on it.
    """

    method: str = "byogg"
    subjects: int = 5
    trials_per_object: int = 6
    seed: int = 0
    objects: tuple[str, ...] = PAPER_OBJECTS
    clutter: int = 1
    workers: int = 2

    def __post_init__(self) -> None:
        check_one_of("study.method", self.method, METHODS)
        check_int("study.subjects", self.subjects, min_value=1)
        check_int("study.trials_per_object", self.trials_per_object, min_value=1)
        check_int("study.seed", self.seed, min_value=0)
        if not isinstance(self.objects, tuple) or not self.objects:
            fail("study.objects", "a non-empty list of object names", self.objects)
        for o in self.objects:
            check_one_of("study.objects", o, CATALOGUE)
        check_int("study.clutter", self.clutter, min_value=1, max_value=8)
        check_int("study.workers", self.workers, min_value=1)


@dataclass(frozen=True)
class PipelineSettings:
    """``[pipeline]``: byogg's pipeline in the trials (the SSC methods do not use it).

    Attributes:
        depth, grasps, odometry, hand: the components (registry name and the fields of its config, e.g.
            ``{"weights": "runs/my_depth/model.onnx"}`` for ``tiny``; empty: the defaults). A ``hannes`` hand
            gets :attr:`TrialConfig.right_hand_fold_wps`; its ``wrist_plan``
            (:attr:`byogg.hand.hannes.HannesConfig.wrist_plan`) is ``"camera"``, the authors' IK for the forearm
            where it is at the trigger, or ``"forearm_swing"``, planned for the forearm pose at the grasp. Any
            :class:`byogg.hand.base.HandModel` works; without the planning capability
            (:class:`byogg.hand.base.PlanningHandModel`) the selection does not prefer executable grasps.
        grasp_attempts: clouds the pipeline samples from D0 until the generator finds a grasp
            (:attr:`byogg.pipeline.PipelineConfig.grasp_attempts`; 1: the authors' single sample).
        search_every_frames: when the trigger frame gives no grasp, every N-th tracked frame of the approach is
            tried as the reference until one gives grasps, which count N frames later
            (:attr:`byogg.pipeline.PipelineConfig.search_every_frames`; 0: never, the authors' controller).
        trigger_distance_m: the end-of-approach distance (paper text: 5 cm; the authors' code: 8 cm, used here
            because the simulated hand's fingers reach past the palm camera and a 5 cm trigger needs the camera
            so close that the open fingers touch the target on the way).
        prefer_executable: the selection prefers grasps the hand executes as planned (not mirrored by the
            right-hand rule; :attr:`byogg.selection.SelectionConfig.prefer_executable`); False: the nearest grasp
            whatever the rule does to it (the paper's selection).
        grasps_see_the_hand: with ``antipodal`` grasps, True: the generator also keeps the simulated hand's open
            envelope off the table (:attr:`byogg.grasp.AntipodalConfig.hand_envelope_m`, measured on the MJCF hand
            by :func:`byogg.sim.hannes_mjcf.open_hand_envelope_m`); False (default): its Panda box gripper alone,
            as the authors' Contact-GraspNet sees the world. Other generators are not told.
    """

    depth: StageSpec = StageSpec("sensor")
    grasps: StageSpec = StageSpec("antipodal")
    odometry: StageSpec = StageSpec("anchored")
    hand: StageSpec = StageSpec("hannes")
    grasp_attempts: int = 3
    search_every_frames: int = 10
    trigger_distance_m: float = 0.08
    prefer_executable: bool = True
    grasps_see_the_hand: bool = False

    def __post_init__(self) -> None:
        regs = registries()
        for stage in COMPONENT_STAGES:
            spec = getattr(self, stage)
            if not isinstance(spec, StageSpec) or not isinstance(spec.name, str):
                fail(f"pipeline.{stage}", "a table with a 'name' and optional 'params'", spec)
            if not isinstance(spec.params, Mapping):
                fail(f"pipeline.{stage}.params", "a table of parameters", spec.params)
            # an unknown name or parameter, or a bad value, fails here (naming the valid ones)
            params = component_params(regs[stage], spec.name, spec.params)
            object.__setattr__(self, stage, StageSpec(spec.name, params))
        check_int("pipeline.grasp_attempts", self.grasp_attempts, min_value=1)
        check_int("pipeline.search_every_frames", self.search_every_frames, min_value=0)
        check_positive("pipeline.trigger_distance_m", self.trigger_distance_m)
        check_bool("pipeline.prefer_executable", self.prefer_executable)
        check_bool("pipeline.grasps_see_the_hand", self.grasps_see_the_hand)


@dataclass(frozen=True)
class UserConfig:
    """``[trial.user]``: the simulated user's reach and wrap (every method).

    Attributes:
        standoff_m: range of the reach's final camera-to-surface distance.
        max_reach_draws: reaches drawn until one keeps the open hand clear of the scene (else the trial is
            void, failure ``world: ...``).
        wrap_depth_m: how far in front of the target's intended part the wrap's first waypoint lies.
        wrap_push_m: how far past the intended part the user pushes the grasp centre.
        wrap_backoff_m: the wrap starts by backing the hand off this far along the user's approach.
        stop_force_n: the user stops pushing when the hand meets this much resistance (the table, other objects;
            three times this before the final move in).
        target_stop_force_n: in the final move the target itself may push back this much (it enters the hand).
        max_forearm_turn_deg: most the user swings the forearm (about axes across it) in the wrap.
        max_forearm_twist_deg: most the user rolls the forearm about its own axis in the wrap (no
            pronation-supination in a socket; shoulder rotation and trunk lean give a little).
        close_raise_step_m, close_raise_max_m: while the fingers close, the user raises the hand by a step
            whenever it presses on the table (or anything but the target), at most the max in all.
    """

    standoff_m: tuple[float, float] = (0.05, 0.08)
    max_reach_draws: int = 40
    wrap_depth_m: float = 0.09
    wrap_push_m: float = 0.0
    wrap_backoff_m: float = 0.05
    stop_force_n: float = 2.0
    target_stop_force_n: float = 6.0
    max_forearm_turn_deg: float = 75.0
    max_forearm_twist_deg: float = 30.0
    close_raise_step_m: float = 0.0015
    close_raise_max_m: float = 0.04

    def __post_init__(self) -> None:
        check_pair("trial.user.standoff_m", self.standoff_m, lo=0.0, unit="m")
        check_int("trial.user.max_reach_draws", self.max_reach_draws, min_value=1)
        check_positive("trial.user.wrap_depth_m", self.wrap_depth_m)
        check_positive("trial.user.stop_force_n", self.stop_force_n)
        for name in ("target_stop_force_n", "wrap_backoff_m", "close_raise_step_m", "close_raise_max_m"):
            check_positive(f"trial.user.{name}", getattr(self, name), allow_zero=True)
        check_range("trial.user.wrap_push_m", self.wrap_push_m, unit="m")
        for name in ("max_forearm_turn_deg", "max_forearm_twist_deg"):
            check_range(f"trial.user.{name}", getattr(self, name), 0.0, 180.0, unit="deg")


@dataclass(frozen=True)
class ByoggConfig:
    """``[trial.byogg]``: the byogg trials' controller and user.

    Attributes:
        t_grasp_s: the controller's wrist command -> fingers close (paper: 2 s).
        max_wait_s: how long the user waits at the end of the reach for the distance trigger before giving up.
        creep_m: meanwhile they edge the hand this far closer along their approach (0: they hold still).
        user_corrects_depth: where the user wraps the hand. True (default): onto the selected grasp as it lies on
            the real object, which the user sees: its centre moved along its F0 viewing ray by the difference of
            the true and the estimated depth there (median over 9x9 pixels;
            :func:`byogg.sim.trials.aim.seen_grasp_centre`). The grasp's orientation and width, the wrist and
            finger commands and the distance trigger stay the pipeline's. False: onto the grasp where the
            pipeline put it (its centre from D0, placed with the true camera pose at F0), so any error of the
            estimated depth moves the hand off the object by as much. With ``sensor`` depth the two are the same.
    """

    t_grasp_s: float = 2.0
    max_wait_s: float = 1.5
    creep_m: float = 0.03
    user_corrects_depth: bool = True

    def __post_init__(self) -> None:
        check_positive("trial.byogg.t_grasp_s", self.t_grasp_s)
        check_positive("trial.byogg.max_wait_s", self.max_wait_s)
        check_range("trial.byogg.creep_m", self.creep_m, 0.0, 0.06, unit="m")
        check_bool("trial.byogg.user_corrects_depth", self.user_corrects_depth)


@dataclass(frozen=True)
class RetryConfig:
    """``[trial.retry]``: further attempts when an attempt did not hold the object (every method).

    Attributes:
        max_attempts: attempts per trial; the time counts in the trial (1: no second attempt).
        byogg: what a byogg user's further attempt is. ``"retrigger"``: after any attempt that did not hold the
            object (no grasps, no distance trigger, not lifted) the controller ends its run (fingers open and
            wrist home after its hold time, as the authors' controller does after its reset time), the user lifts
            the open hand ``lift_m``, takes it to the start of a new reach (drawn where the target is now) and
            co-contracts again: a new reference frame, new grasps, a new approach. ``"rewrap"``: only after a
            failed lift, the user opens the hand by EMG and re-wraps it onto the same grasp with the wrist
            unchanged, past the controller (which the authors' controller does not allow).
        ssc: what an SSC user's further attempt is. ``"rewrap"``: after a failed lift, open the hand by EMG and
            re-wrap it with the wrist left where it is. ``"rereach"``: after any failed attempt, open the hand,
            take it back for a new reach (drawn where the target is now) and set the wrist again for that reach,
            DoF by DoF, with the switches it costs.
        clearance: a further re-wrap backs off and turns the hand this many times further from the object than
            the one before.
        lift_m: how far the user lifts the open hand before a new reach (``"retrigger"``, ``"rereach"``).

    ``attempts`` in ``trials.csv`` counts either kind; ``attempt_failures`` lists why the earlier ones failed.
    """

    max_attempts: int = 2
    byogg: str = "retrigger"
    ssc: str = "rereach"
    clearance: float = 1.5
    lift_m: float = 0.10

    def __post_init__(self) -> None:
        check_int("trial.retry.max_attempts", self.max_attempts, min_value=1, max_value=5)
        check_one_of("trial.retry.byogg", self.byogg, BYOGG_RETRIES)
        check_one_of("trial.retry.ssc", self.ssc, SSC_RETRIES)
        check_range("trial.retry.clearance", self.clearance, 1.0, 3.0)
        check_range("trial.retry.lift_m", self.lift_m, 0.0, 0.3, unit="m")


def _trial_scene() -> SceneConfig:
    return SceneConfig(texture_px=128, structure_texture_px=256, shadow_px=512)  # the pipeline sees 640x480


@dataclass(frozen=True)
class TrialConfig:
    """``[trial]``: one trial, every method.

    Attributes:
        camera: palm camera intrinsics (the pipeline's resolution).
        max_trial_s: a trial is given up after this long (the authors' logger: 600 s).
        right_hand_fold_wps: the authors' right-hand rule in the Hannes mapping (WPS = -|WPS|, only half of the
            pronation-supination range is used; :class:`byogg.hand.hannes.HannesConfig`); False uses the whole
            range, for the simulated hand and a ``hannes`` pipeline hand alike.
        user: the reach and the wrap.
        byogg: the byogg controller and user.
        retry: further attempts.
        ssc: the SSC firmware, switch and user (``switch`` follows ``study.method``).
        scene: the tabletop drawing (small textures: the pipeline sees 640x480).
        hand: the simulated hand.
        judge: the success judge.
        cocontraction: the co-contraction detector of both users, byogg's trigger and the CC-SSC switch (one
            detector, one setting: the default is the authors' trigger, both channels above 2.5 in one sample,
            no hold, 1 s refractory).
    """

    camera: Intrinsics = HANNES_640x480
    max_trial_s: float = 90.0
    right_hand_fold_wps: bool = True
    user: UserConfig = field(default_factory=UserConfig)
    byogg: ByoggConfig = field(default_factory=ByoggConfig)
    retry: RetryConfig = field(default_factory=RetryConfig)
    ssc: SscConfig = field(default_factory=SscConfig)
    scene: SceneConfig = field(default_factory=_trial_scene)
    hand: HannesMjcfConfig = field(default_factory=HannesMjcfConfig)
    judge: JudgeConfig = field(default_factory=JudgeConfig)
    cocontraction: CoContractionConfig = field(default_factory=CoContractionConfig)

    def __post_init__(self) -> None:
        check_positive("trial.max_trial_s", self.max_trial_s)
        check_bool("trial.right_hand_fold_wps", self.right_hand_fold_wps)


@dataclass(frozen=True)
class StudyConfig:
    """A whole study: ``[study]``, ``[pipeline]`` and ``[trial]``.

    The SSC switch (``trial.ssc.switch``) is the method's: ``"cc"`` for CC-SSC, ``"button"`` for B-SSC.

    Raises:
        ConfigError: a component or a parameter the registry does not know, or settings that contradict each
            other (naming the key).
    """

    study: StudySettings = field(default_factory=StudySettings)
    pipeline: PipelineSettings = field(default_factory=PipelineSettings)
    trial: TrialConfig = field(default_factory=TrialConfig)

    def __post_init__(self) -> None:
        switch = SSC_METHODS.get(self.study.method)
        if switch is not None and self.trial.ssc.switch != switch:  # the method is the SSC switch
            ssc = dataclasses.replace(self.trial.ssc, switch=switch)
            object.__setattr__(self, "trial", dataclasses.replace(self.trial, ssc=ssc))
        hand = self.pipeline.hand
        fold = hand.params.get("right_hand_fold_wps", self.trial.right_hand_fold_wps)
        if hand.name == "hannes" and fold != self.trial.right_hand_fold_wps:
            fail(
                "pipeline.hand.params.right_hand_fold_wps",
                f"trial.right_hand_fold_wps ({self.trial.right_hand_fold_wps}), the simulated hand's rule",
                fold,
            )
        regs = registries()
        for stage in COMPONENT_STAGES:
            spec = stage_spec(self, stage)
            regs[stage].make_config(spec.name, spec.params)  # unknown names and parameters fail here
        envelope = self.pipeline.grasps.params.get("hand_envelope_m", ())
        if self.pipeline.grasps_see_the_hand and tuple(envelope) != ():
            fail(
                "pipeline.grasps.params.hand_envelope_m",
                "none with grasps_see_the_hand (it sets it)",
                envelope,
            )

    def components(self) -> dict[str, str]:
        """The ``depth``, ``grasps``, ``odometry`` columns of ``trials.csv`` (empty for the SSC methods)."""
        if self.study.method != "byogg":
            return {"depth": "", "grasps": "", "odometry": ""}
        p = self.pipeline
        return {"depth": p.depth.name, "grasps": p.grasps.name, "odometry": p.odometry.name}


def stage_spec(cfg: StudyConfig, stage: str) -> StageSpec:
    """The component of ``stage`` as the pipeline gets it: a ``hannes`` hand with the simulated hand's
    right-hand rule (:attr:`TrialConfig.right_hand_fold_wps`), the others as configured."""
    spec: StageSpec = getattr(cfg.pipeline, stage)
    if stage == "hand" and spec.name == "hannes":
        return StageSpec(spec.name, {**spec.params, "right_hand_fold_wps": cfg.trial.right_hand_fold_wps})
    return StageSpec(spec.name, dict(spec.params))


def _tuples(value: Any) -> Any:
    """TOML arrays as tuples (recursively), tables as dicts."""
    if isinstance(value, list | tuple):
        return tuple(_tuples(v) for v in value)
    if isinstance(value, Mapping):
        return {k: _tuples(v) for k, v in value.items()}
    return value


def _merged(current: Any, table: Any, where: str) -> Any:
    """``current`` (a dataclass) with the keys of ``table`` set, nested dataclasses merged table by table;
    ``where`` is the dotted key of ``table`` ("" for the document)."""
    name = where or "study config"
    if not isinstance(table, Mapping):
        fail(name, "a table", table)
    names = [f.name for f in dataclasses.fields(current)]
    unknown = sorted(set(table) - set(names))
    if unknown:
        raise ConfigError(f"{name}: unknown key(s) {unknown}; valid: {names}")
    kw: dict[str, Any] = {}
    types = {f.name: f.type for f in dataclasses.fields(current)}
    for key, value in table.items():
        now = getattr(current, key)
        check_value_kind(f"{where}.{key}" if where else key, value, now, types[key])
        if dataclasses.is_dataclass(now):
            kw[key] = _merged(now, value, f"{where}.{key}" if where else key)
        else:
            kw[key] = _tuples(value)
    try:
        return dataclasses.replace(current, **kw)
    except TypeError as exc:
        raise ConfigError(f"{name}: {exc}") from None


def study_config_from_table(table: Mapping[str, Any], base: StudyConfig | None = None) -> StudyConfig:
    """A :class:`StudyConfig` from a parsed TOML document: ``base`` (default: the defaults) with the document's
    keys set, nested table by nested table.

    Raises:
        ConfigError: an unknown key (naming the valid ones), a table where a value belongs or the reverse, or a
            value its config rejects.
    """
    cfg = _merged(base or StudyConfig(), table, "")
    switch = table.get("trial", {}).get("ssc", {}).get("switch")  # both tables (_merged checked them)
    wanted = SSC_METHODS.get(cfg.study.method)
    if switch is not None and wanted is not None and switch != wanted:
        fail("trial.ssc.switch", f"{wanted!r}, set by study.method ({cfg.study.method})", switch)
    return cfg


def load_study_config(path: str | Path | None = None, overrides: Iterable[str] = ()) -> StudyConfig:
    """The study of the TOML file ``path`` (None: the defaults) with the ``KEY=VALUE`` ``overrides``.

    Raises:
        ConfigError: a missing or invalid file, a malformed override, unknown keys or bad values.
    """
    table = read_toml(path) if path is not None else {}
    return parse_with_overrides(table, overrides, study_config_from_table, path)


def study_table(cfg: StudyConfig) -> dict[str, Any]:
    """The complete resolved study as a TOML table: every field, each component's parameters resolved to the
    fields of its config (the registry's ``make_config``). :func:`study_config_from_table` of it gives a study
    with the same rows."""
    table = to_table(cfg)
    regs = registries()
    for stage in COMPONENT_STAGES:
        spec = stage_spec(cfg, stage)
        conf = regs[stage].make_config(spec.name, spec.params)
        table["pipeline"][stage] = {"name": spec.name, "params": to_table(conf) if conf is not None else {}}
    return table
