"""Closed-loop simulated user trials: byogg (shared autonomy) against CC-SSC and B-SSC.

One trial (:func:`run_trial`):

1. the world (:mod:`.world`): a tabletop with the target (one of the paper's five objects, upright) and the
   Hannes hand (:mod:`byogg.sim.trial_scene`); the subject (:func:`byogg.sim.users.make_subject`) and the reach
   (:func:`byogg.sim.approach.plan_approach`: a minimum-jerk path with tremor at the subject's speed, the palm
   camera looking at the intended part of the target, wrist at home) are the same for every method: the seeds
   are ``(seed, subject, trial)``;
2. **byogg** (:mod:`.byogg_trial`): the user co-contracts; on the trigger the pipeline takes the palm camera's
   frame and its grasps, then tracks every rendered frame of the approach; at the distance trigger the real
   :class:`byogg.control.Controller` executes the selected grasp on the simulated hand (wrist pre-shape,
   t_grasp, close) while the user wraps the hand around the target;
3. **CC-SSC / B-SSC** (:mod:`.ssc_trial`, :mod:`byogg.sim.ssc`): the user makes the same reach but stops short
   of the target, orients the wrist DoF by DoF with proportional EMG (switching by co-contraction or button),
   wraps the hand around the target and closes it by EMG;
4. the wrap (:mod:`.wrap`, both): the user backs off, waits for the wrist, turns the forearm (swing across its
   axis, little roll) so that the hand's approach and closing axis match the grasp (byogg: the selected grasp,
   where it really is on the object the user sees, :mod:`.aim`; SSC: their ideal grasp), and brings the grasp
   centre onto the grasp point along the hand's approach; they stop pushing when the hand meets resistance
   and keep the hand off the table while it closes;
5. the judge (:mod:`byogg.sim.judge`, the same for all): lift 10 cm, hold 2 s, the object must stay in the hand.

Further attempts after a failed one (:mod:`.attempts`): a new reach or a re-wrap, as ``[trial.retry]`` says.
The rows (:mod:`.result`; the file: :mod:`byogg.io.trials_csv`) are in the trial's simulated clock.

A study (:func:`run_study`, :mod:`.study`) runs every trial of a :class:`StudyConfig` (:mod:`.config`: one
TOML file of nested tables, ``byogg sim trials --config``) in worker processes, each with its own pipeline,
and writes ``config.toml``, ``parts/`` (resumable) and ``trials.csv``. The rows depend only on the config.
"""

from byogg.sim.trials.aim import seen_grasp_centre
from byogg.sim.trials.config import (
    BYOGG_RETRIES,
    METHODS,
    SSC_RETRIES,
    ByoggConfig,
    PipelineSettings,
    RetryConfig,
    StudyConfig,
    StudySettings,
    TrialConfig,
    UserConfig,
    load_study_config,
    study_config_from_table,
    study_table,
)
from byogg.sim.trials.result import TrialResult, TrialSpec, plan_trials
from byogg.sim.trials.study import TrialRunner, run_study, study_trials
from byogg.sim.trials.trial import run_trial

__all__ = [
    "BYOGG_RETRIES",
    "METHODS",
    "SSC_RETRIES",
    "ByoggConfig",
    "PipelineSettings",
    "RetryConfig",
    "StudyConfig",
    "StudySettings",
    "TrialConfig",
    "TrialResult",
    "TrialRunner",
    "TrialSpec",
    "UserConfig",
    "load_study_config",
    "plan_trials",
    "run_study",
    "run_trial",
    "seen_grasp_centre",
    "study_config_from_table",
    "study_table",
    "study_trials",
]
