"""The rows of a study depend on its config only: one worker and two workers give the same trials.csv."""

from __future__ import annotations

import csv

import pytest

pytest.importorskip("mujoco")

from byogg.geometry.camera import HANNES_640x480  # noqa: E402
from byogg.parallel import ExecutorConfig, run_units  # noqa: E402
from byogg.sim.trials import StudyConfig, StudySettings, TrialConfig, TrialSpec, run_study  # noqa: E402
from byogg.sim.trials.study import trial_units  # noqa: E402


def _rows(path) -> list[dict]:
    with open(path) as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r.pop("wall_s")
    return rows


@pytest.mark.slow
def test_one_and_two_workers_give_the_same_rows(tmp_path):
    def study(workers: int) -> StudyConfig:
        return StudyConfig(
            study=StudySettings(
                method="b-ssc",
                objects=("baseball", "small_box"),
                subjects=1,
                trials_per_object=2,
                seed=3,
                workers=workers,
            ),  # fmt: skip
            trial=TrialConfig(camera=HANNES_640x480.scaled(320, 240)),
        )

    one, _ = run_study(study(1), tmp_path / "one", progress=False)
    two, _ = run_study(study(2), tmp_path / "two", progress=False)
    a, b = _rows(one), _rows(two)
    assert len(a) == 4 and [r["trial"] for r in a] == ["1", "2", "3", "4"]
    assert a == b


@pytest.mark.slow
def test_an_exception_in_a_worker_ends_the_study(tmp_path):
    """A trial that raises in a worker process (here: a seed numpy refuses) is raised by the study, with the
    worker's traceback as a note; the other worker is stopped."""
    cfg = StudyConfig(study=StudySettings(method="b-ssc", workers=2))
    bad = TrialSpec(trial=1, subject=0, session_index=0, object="baseball", seed=-1)
    good = TrialSpec(trial=2, subject=0, session_index=1, object="mug", seed=0)
    with pytest.raises(ValueError) as info:
        run_units(trial_units(cfg, [bad, good]), tmp_path, ExecutorConfig(workers=2), progress=False)
    assert any("in trial 1, in a worker process" in n for n in info.value.__notes__)
