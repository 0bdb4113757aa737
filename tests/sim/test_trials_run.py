"""Closed-loop trials: a byogg trial and an SSC trial end with an outcome; trials.csv columns; determinism."""

from __future__ import annotations

import csv
import math

import pytest

pytest.importorskip("mujoco")

from byogg.geometry.camera import HANNES_640x480  # noqa: E402
from byogg.io.trials_csv import ALL_COLUMNS, TRIALS_CSV_COLUMNS  # noqa: E402
from byogg.sim.trials import (  # noqa: E402
    StudyConfig,
    StudySettings,
    TrialConfig,
    plan_trials,
    run_study,
    run_trial,
)

K_SMALL = HANNES_640x480.scaled(320, 240)


def _study(method: str, objects: tuple[str, ...], **study) -> StudyConfig:
    return StudyConfig(
        study=StudySettings(method=method, objects=objects, **study), trial=TrialConfig(camera=K_SMALL)
    )


def _strip(row: dict) -> dict:
    row = dict(row)
    row.pop("wall_s")
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}


def test_plan_trials_orders_sessions():
    specs = plan_trials(2, 2, ("mug", "baseball", "small_box"), seed=4)
    assert [s.trial for s in specs] == list(range(1, 13))
    for subj in (0, 1):
        objs = [s.object for s in specs if s.subject == subj]
        assert sorted(objs) == sorted(["mug", "baseball", "small_box"] * 2)
        assert all(a != b for a, b in zip(objs, objs[1:], strict=False))


@pytest.mark.slow
def test_byogg_trial_ends_with_an_outcome():
    spec = plan_trials(1, 1, ("small_box",), seed=0)[0]
    r = run_trial(spec, _study("byogg", ("small_box",)))
    assert (r.outcome == "success") == (r.failure_reason == "")
    assert r.method == "byogg" and r.depth == "sensor" and r.grasps == "antipodal"
    assert math.isfinite(r.start_s) and r.t_trigger_s == r.start_s
    assert r.n_frames > 1 and r.n_grasps > 0
    if r.outcome == "success":
        assert (
            r.total_time_s == pytest.approx(r.stop_s - r.start_s) and r.total_time_s > 2.0
        )  # t_grasp alone is 2 s
    else:
        assert r.failure_reason


@pytest.mark.slow
def test_ssc_trial_ends_with_an_outcome_and_is_deterministic():
    spec = plan_trials(1, 1, ("baseball",), seed=1)[0]
    cfg = _study("cc-ssc", ("baseball",))
    a, b = run_trial(spec, cfg), run_trial(spec, cfg)
    assert (a.outcome == "success") == (a.failure_reason == "")
    assert a.switches >= 1 and math.isfinite(a.t_first_emg_s) and a.start_s == a.t_first_emg_s
    assert _strip(a.row()) == _strip(b.row())


@pytest.mark.slow
def test_trials_csv_columns_exact(tmp_path):
    cfg = _study("b-ssc", ("small_box",), subjects=1, trials_per_object=2, seed=2, workers=1)
    path, results = run_study(cfg, tmp_path / "run", progress=False)
    with path.open() as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == ALL_COLUMNS and tuple(rows[0][:8]) == TRIALS_CSV_COLUMNS
    assert len(rows) == 3
    assert {r[4] for r in rows[1:]} <= {"success", "fail"}
    assert [r[3] for r in rows[1:]] == ["b-ssc", "b-ssc"]
    assert not list((tmp_path / "run").glob("*.tmp"))
    assert (tmp_path / "run" / "config.toml").is_file()
    # a second call finds every trial done and rewrites the same table
    parts = sorted((tmp_path / "run" / "parts").glob("trial_*.json"))
    stamps = [p.stat().st_mtime_ns for p in parts]
    path2, _ = run_study(cfg, tmp_path / "run", progress=False)
    assert [p.stat().st_mtime_ns for p in parts] == stamps  # not run again
    with path2.open() as f:
        assert list(csv.reader(f)) == rows
