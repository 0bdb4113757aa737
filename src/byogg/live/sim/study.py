"""The settings a live session takes from the study its sim world simulates (``byogg live --trials N``).

``byogg sim trials`` runs each byogg trial with the study's pipeline
(:func:`byogg.sim.trials.components.pipeline_config`: its components, the Hannes hand with the simulated hand's
right-hand rule, the antipodal generator given the simulated hand's open envelope, the trigger distance), the
co-contraction trigger of ``trial.cocontraction`` and a controller of its own (:class:`byogg.sim.trials.
byogg_trial.ByoggTrial`). :func:`study_run_config` is that configuration as a live session's run tables, so that a
live session against the world makes the study's decisions; :func:`study_run_table` is its TOML document, which
:func:`byogg.live.config.build_live_config` lays under the user's settings (a key the user set wins).
"""

from __future__ import annotations

from typing import Any

from byogg.control import ControllerConfig
from byogg.io.toml import to_table
from byogg.live.sim.config import SimWorldConfig, live_study
from byogg.run.config import RunConfig, TriggerSpec, run_config_table
from byogg.sim.trials import StudyConfig
from byogg.sim.trials.components import pipeline_config

__all__ = ["study_controller_config", "study_run_config", "study_run_table"]


def study_controller_config(study: StudyConfig) -> ControllerConfig:
    """The controller of the study's byogg trials: ``t_grasp_s`` of ``trial.byogg``, ``hold_s`` long enough for
    the judge's lift and hold (at least ``judge.lift_s + judge.hold_s + 2.5`` s, at least 5 s), the thumb's
    ``pinch`` pre-shape, a 15 s approach time-out (``tests/live/test_sim_study_settings.py`` checks that it is
    the controller :class:`byogg.sim.trials.byogg_trial.ByoggTrial` builds)."""
    tc = study.trial
    return ControllerConfig(
        t_grasp_s=tc.byogg.t_grasp_s,
        hold_s=max(5.0, tc.judge.lift_s + tc.judge.hold_s + 2.5),
        approach_timeout_s=15.0,
        thumb_preshape="pinch",
    )


def study_run_config(study: StudyConfig) -> RunConfig:
    """The study's pipeline, controller and EMG trigger (``cocontraction`` with ``trial.cocontraction``)."""
    trigger = TriggerSpec("cocontraction", to_table(study.trial.cocontraction), source="emg")
    return RunConfig(pipeline=pipeline_config(study), controller=study_controller_config(study), trigger=trigger)


def study_run_table(world: SimWorldConfig) -> dict[str, Any]:
    """The complete run tables (``[pipeline]``, ``[controller]``, ``[trigger]``) of the study ``world`` simulates
    (its study file and overrides, :func:`byogg.live.sim.config.live_study`).

    Raises:
        ConfigError: the study cannot be read or is not one the live world simulates.
    """
    table = run_config_table(study_run_config(live_study(world)))
    table["trigger"].pop("frame", None)
    return table
