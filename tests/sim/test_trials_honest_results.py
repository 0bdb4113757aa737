"""A study records byogg's own errors as failed trials and fails loudly on anything else (a bug is not a
result); with a plain hand model (no planning capability) a byogg trial still runs to an outcome."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

pytest.importorskip("mujoco")

from byogg.cli.main import main  # noqa: E402
from byogg.components import registries  # noqa: E402
from byogg.errors import InputError  # noqa: E402
from byogg.geometry.camera import HANNES_640x480  # noqa: E402
from byogg.hand.base import HandModel, PlanningHandModel  # noqa: E402
from byogg.hand.hannes import HannesHand  # noqa: E402
from byogg.pipeline import StageSpec  # noqa: E402
from byogg.sim.trials import (  # noqa: E402
    PipelineSettings,
    RetryConfig,
    StudyConfig,
    StudySettings,
    TrialConfig,
    plan_trials,
    run_study,
    run_trial,
)
from byogg.sim.trials.ssc_trial import wrist_target_rad  # noqa: E402
from byogg.types import Grasp  # noqa: E402

K_SMALL = HANNES_640x480.scaled(320, 240)


class _Raises:
    """A grasp generator with a bug (or a refusal) in ``generate``."""

    def __init__(self, error: Exception) -> None:
        self.error = error

    def generate(self, cloud, *, rng):
        raise self.error


class MinimalHand:
    """A user's own hand model: only the two methods of :class:`byogg.hand.base.HandModel`."""

    def __init__(self, config=None) -> None:
        self._hannes = HannesHand()

    def home(self):
        return self._hannes.home()

    def map_grasp(self, grasp, T_world_cam):
        return self._hannes.map_grasp(grasp, T_world_cam)


@pytest.fixture(autouse=True, scope="module")
def _test_components():
    """The test's components, registered for this module only (the registries are process-wide)."""
    regs = registries()
    regs["grasps"].register("test_buggy")(lambda cfg: _Raises(TypeError("a bug in generate")))
    regs["grasps"].register("test_refusing")(lambda cfg: _Raises(InputError("cloud: expected points")))
    regs["hand"].register("test_minimal_hand")(MinimalHand)
    yield
    regs["grasps"].unregister("test_buggy")
    regs["grasps"].unregister("test_refusing")
    regs["hand"].unregister("test_minimal_hand")


def _study(grasps: str = "antipodal", hand: str = "hannes", **study) -> StudyConfig:
    return StudyConfig(
        study=StudySettings(objects=("small_box",), subjects=1, trials_per_object=1, workers=1, **study),
        pipeline=PipelineSettings(grasps=StageSpec(grasps), hand=StageSpec(hand)),
        trial=TrialConfig(camera=K_SMALL, retry=RetryConfig(max_attempts=1)),
    )


@pytest.mark.slow
def test_a_bug_in_a_component_fails_the_study(tmp_path):
    with pytest.raises(TypeError, match="a bug in generate"):
        run_study(_study("test_buggy"), tmp_path / "run", progress=False)
    assert not (tmp_path / "run" / "trials.csv").exists()
    with pytest.raises(TypeError, match="a bug in generate"):  # through the CLI: a traceback, not a row
        main(["sim", "trials", "--method", "byogg", "--subjects", "1", "--trials-per-object", "1"]
             + ["--objects", "small_box", "--workers", "1", "--no-progress", "--grasps", "test_buggy"]
             + ["--out", str(tmp_path / "cli")])  # fmt: skip
    assert not (tmp_path / "cli" / "trials.csv").exists()


@pytest.mark.slow
def test_a_components_own_error_is_a_failed_trial(tmp_path):
    path, rows = run_study(_study("test_refusing"), tmp_path / "run", progress=False)
    assert [r.failure_reason for r in rows] == ["pipeline: InputError"] and rows[0].outcome == "fail"
    assert math.isfinite(rows[0].t_trigger_s) and rows[0].n_grasps == 0


def test_the_wrist_target_degrades_without_the_planning_capability():
    """A planning hand gives its IK solution; a plain one the angles of its command (inside the limits)."""
    plain, hannes = MinimalHand(), HannesHand()
    assert isinstance(plain, HandModel) and not isinstance(plain, PlanningHandModel)
    assert isinstance(hannes, PlanningHandModel)
    g = Grasp(
        contact_m=np.array([0.0, 0.02, 0.25]),
        approach=np.array([0.0, 0.6, 0.8]),
        baseline=np.array([1.0, 0.0, 0.0]),
        width_m=0.05,
        score=1.0,
    )
    q0 = np.zeros(2)
    cmd = hannes.map_grasp(g, np.eye(4))
    assert np.array_equal(wrist_target_rad(plain, g, q0), np.radians([cmd.wps_deg, cmd.wfe_deg]))
    plan = hannes.solve(g, np.eye(4), q0)
    assert np.array_equal(wrist_target_rad(hannes, g, q0), np.asarray(plan.ik.q_rad))


@pytest.mark.slow
def test_a_byogg_trial_with_a_plain_hand_model_runs_to_an_outcome(caplog):
    spec = plan_trials(2, 2, StudySettings().objects, 0)[9]  # the mustard bottle (held with the Hannes model)
    cfg = StudyConfig(
        pipeline=PipelineSettings(hand=StageSpec("test_minimal_hand")), trial=TrialConfig(camera=K_SMALL)
    )
    with caplog.at_level(
        logging.DEBUG, logger="byogg.sim.trials.byogg_trial"
    ):  # the debug log asks for the IK
        r = run_trial(spec, cfg)
    assert r.outcome in ("success", "fail") and (r.outcome == "success") == (r.failure_reason == "")
    assert r.n_grasps > 0 and math.isfinite(r.wps_deg), r  # the grasp was mapped by the plain hand
    assert any("IK q None" in m for m in caplog.messages)  # no IK trace without the capability
