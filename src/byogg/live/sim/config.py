"""The configuration of a simulated live rig (:class:`SimWorldConfig`) and the study it simulates.

The ``sim`` camera, EMG source and hand take the same config: the three share one world (named by
``world``), and the first of them to open creates it. The world simulates the trials of a
``byogg sim trials`` study (its ``[study]`` and ``[trial]`` tables: subjects, objects, seed, the
user model, the judge), in the study's order, the first ``trials`` of them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from byogg.errors import ConfigError
from byogg.sim.trials import StudyConfig, TrialSpec, load_study_config, study_trials
from byogg.validate import check_bool, check_int, check_positive, fail

__all__ = ["SimWorldConfig", "live_study", "live_trials"]


@dataclass(frozen=True, slots=True, kw_only=True)
class SimWorldConfig:
    """A simulated rig: the world, the user's trials and the palm camera (``camera``/``emg``/``prosthesis`` ``sim``).

    Attributes:
        world: the name the three components share: components with the same name (and an equal config)
            drive one world; another name is another, independent world.
        study: a ``byogg sim trials`` study file (TOML); "" = the default study. Its ``study.method`` must be
            ``byogg``. Its ``[pipeline]`` (with its trigger and controller) is the session's default under
            ``byogg live --trials N`` (:mod:`byogg.live.sim.study`); the world itself does not use it.
        overrides: ``KEY=VALUE`` dotted overrides of the study (as ``byogg sim trials --set``).
        trials: how many trials to run, the first of the study's plan in its order (0 = all of them).
        size_wh: the rendered palm camera's size in pixels; the study's intrinsics are scaled to it. 320x240
            (default) renders in about half the time of the study's 640x480 (docs/live.md, "Without hardware"),
            which keeps a loop on two cores at 30 fps; the pipeline works at either size.
        fps: the camera's nominal frame rate (frames are rendered when read, at most this often).
        depth_mm: give the depth in millimetre steps, as a depth camera and a recording's depth PNGs do (so a
            recorded session replays to the same decisions); False gives the renderer's float depth, as
            ``byogg sim trials`` sees it.
        trials_csv: where the trials' rows go (``byogg.io.trials_csv``), rewritten after every trial;
            "" = kept in memory only (:attr:`SimRig.rows`).
        release_wait_s: without the session's events, how long the user waits after the hand went home
            before they take the controller to be idle again (the controller's ``release_s``).
        controller_wait_s: without the session's events, how long after a trigger the user waits at most
            for any sign of the controller (a command) before they give the attempt up.
        release_timeout_s: after a trial, how long the user waits at most for the controller to release
            the hand before the next trial's scene replaces the scene.
    """

    world: str = "sim"
    study: str = ""
    overrides: tuple[str, ...] = ()
    trials: int = 0
    size_wh: tuple[int, int] = (320, 240)
    fps: float = 30.0
    depth_mm: bool = True
    trials_csv: str = ""
    release_wait_s: float = 1.0
    controller_wait_s: float = 20.0
    release_timeout_s: float = 30.0

    def __post_init__(self) -> None:
        if not isinstance(self.world, str) or not self.world:
            fail("sim.world", "a non-empty name", self.world)
        if not isinstance(self.study, str):
            fail("sim.study", "a path to a study TOML file, or ''", self.study)
        object.__setattr__(self, "overrides", tuple(self.overrides))
        if not all(isinstance(o, str) for o in self.overrides):
            fail("sim.overrides", "KEY=VALUE strings", self.overrides)
        check_int("sim.trials", self.trials, min_value=0)
        size = tuple(self.size_wh)
        if len(size) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 16 for v in size):
            fail("sim.size_wh", "(width, height) integers >= 16", self.size_wh)
        object.__setattr__(self, "size_wh", size)
        check_positive("sim.fps", self.fps)
        check_bool("sim.depth_mm", self.depth_mm)
        if not isinstance(self.trials_csv, str):
            fail("sim.trials_csv", "a file path, or ''", self.trials_csv)
        check_positive("sim.release_wait_s", self.release_wait_s, allow_zero=True)
        check_positive("sim.controller_wait_s", self.controller_wait_s)
        check_positive("sim.release_timeout_s", self.release_timeout_s)


def live_study(cfg: SimWorldConfig) -> StudyConfig:
    """The study the world simulates: the file and overrides of ``cfg``, its palm camera scaled to ``size_wh``.

    Raises:
        ConfigError: the study cannot be read, is not a byogg study, or asks for re-wraps (``trial.retry.byogg =
            "rewrap"`` opens the hand past the controller, which a live controller does not allow).
    """
    study = load_study_config(cfg.study or None, cfg.overrides)
    if study.study.method != "byogg":
        fail("study.method", "'byogg' (the live world simulates byogg users)", study.study.method)
    if study.trial.retry.byogg != "retrigger":
        fail("trial.retry.byogg", "'retrigger' (a re-wrap opens the hand past the controller)", study.trial.retry.byogg)
    cam = study.trial.camera
    if cam.size_wh != cfg.size_wh:
        cam = cam.scaled(*cfg.size_wh)
        study = dataclasses.replace(study, trial=dataclasses.replace(study.trial, camera=cam))
    return study


def live_trials(cfg: SimWorldConfig, study: StudyConfig) -> list[TrialSpec]:
    """The trials the world runs: the first ``cfg.trials`` of the study's plan (all of them for 0).

    Raises:
        ConfigError: more trials than the study plans.
    """
    specs = study_trials(study)
    if cfg.trials > len(specs):
        raise ConfigError(
            f"sim.trials: expected at most the study's {len(specs)} trials "
            f"(study.subjects x objects x trials_per_object), got {cfg.trials}"
        )
    return specs[: cfg.trials] if cfg.trials else specs
