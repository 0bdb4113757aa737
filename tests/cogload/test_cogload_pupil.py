import dataclasses

import numpy as np
import pytest

from byogg.cogload.pupil import (
    EyePupil,
    PupilConfig,
    SkippedTrial,
    TrialPupil,
    TrialSpec,
    analyze_pupil,
    fixation_mask,
    method_key,
    normalise_to_baseline,
    trial_pupil,
    usable_pupil_mask,
)
from byogg.cogload.recording import GazeRecording, direction_from_angles
from byogg.cogload.synthetic import SyntheticGazeConfig, synthetic_recording
from byogg.errors import ConfigError, ShapeError

FS = 100.0


def _rec(pl, pr=None, *, fixation=None, gaze=True, t0=0.0):
    pl = np.asarray(pl, dtype=float)
    n = len(pl)
    pr = pl.copy() if pr is None else np.asarray(pr, dtype=float)
    t = t0 + np.arange(n) / FS
    d = direction_from_angles(np.zeros(n), np.zeros(n)) if gaze else np.full((n, 3), np.nan)
    return GazeRecording(t_s=t, pupil_left_mm=pl, pupil_right_mm=pr, gaze_dir_left=d, gaze_dir_right=d,
                         fixation=fixation)


def _spec(subject="S1", method="m", trial="1", rec="r", start=None, stop=None):
    return TrialSpec(subject=subject, method=method, trial=trial, recording=rec, start_s=start, stop_s=stop)


def _trial(subject, method, left_mm, right_mm=None):
    return TrialPupil(spec=_spec(subject, method), start_s=0.0, stop_s=1.0, n_samples=100, fixation_fraction=1.0,
                      fixation_source="ivt", left=EyePupil(mm=left_mm, n_used=100),
                      right=EyePupil(mm=left_mm if right_mm is None else right_mm, n_used=100))


def test_masks_are_exclusive_and_cover_every_sample():
    rng = np.random.default_rng(0)
    data = synthetic_recording(rng, SyntheticGazeConfig(duration_s=10.0, blink_rate_hz=0.5))
    rec = data.recording
    cfg = PupilConfig(fixation_edge_trim_s=0.02)
    fix, source, _ = fixation_mask(rec, cfg)
    assert source == "ivt"
    m = usable_pupil_mask(rec.t_s, rec.pupil_left_mm, fix, cfg)
    stack = np.stack([m[k] for k in ("missing", "out_of_range", "not_fixation", "near_blink", "edge_trim", "used")])
    assert np.all(stack.sum(axis=0) == 1)
    assert m["missing"].sum() == np.isnan(rec.pupil_left_mm).sum()
    assert m["near_blink"].sum() > 0 and m["edge_trim"].sum() > 0 and m["not_fixation"].sum() > 0


def test_blink_margin_and_range():
    p = np.full(100, 3.0)
    p[50:60] = np.nan  # a 100 ms blink
    p[5] = 0.5  # implausible
    cfg = PupilConfig(fixations="none", blink_margin_s=0.05)
    m = usable_pupil_mask(np.arange(100) / FS, p, None, cfg)
    assert m["out_of_range"][5] and m["missing"][50:60].all()
    near = np.flatnonzero(m["near_blink"])
    # 5 samples on each side of the blink, and 5 on each side of the implausible sample
    assert set(range(45, 50)) | set(range(60, 65)) <= set(near.tolist())
    assert {0, 1, 2, 3, 4, 6, 7, 8, 9, 10} <= set(near.tolist())
    assert m["used"][44] and m["used"][65]


def test_timestamp_hole_counts_as_gap():
    t = np.concatenate([np.arange(50), np.arange(80, 130)]) / FS  # 300 ms without samples
    p = np.full(len(t), 3.0)
    m = usable_pupil_mask(t, p, None, PupilConfig(fixations="none", blink_margin_s=0.05))
    assert m["near_blink"][45:55].sum() >= 8


def test_trial_value_and_fixation_filter():
    p = np.full(200, 4.0)
    fix = np.ones(200, dtype=bool)
    p[100:110] = 2.0  # a saccade artefact
    fix[100:110] = False
    rec = _rec(p, fixation=fix)
    cfg = PupilConfig(blink_margin_s=0.0, fixation_edge_trim_s=0.0, statistic="mean")
    r = analyze_pupil([_spec(method="real-hand")], {"r": rec}, cfg)
    tr = r.trials[0]
    assert tr.left.mm == pytest.approx(4.0) and tr.fixation_source == "recording"
    assert tr.fixation_fraction == pytest.approx(0.95)
    assert tr.left.n_used == 190 and tr.left.n_not_fixation == 10
    r2 = analyze_pupil([_spec(method="real-hand")], {"r": rec}, dataclasses.replace(cfg, fixations="none"))
    assert r2.trials[0].left.mm == pytest.approx(3.9)  # the unfiltered mean is pulled down


def test_window_outside_partial_and_empty():
    rec = _rec(np.full(300, 3.0))  # 0 .. 2.99 s
    cfg = PupilConfig(fixations="none")
    out = trial_pupil(rec, _spec(start=5.0, stop=6.0), cfg)
    assert isinstance(out, SkippedTrial) and "outside the recording" in out.reason
    part = trial_pupil(rec, _spec(start=2.0, stop=4.0), cfg)
    assert isinstance(part, TrialPupil) and part.stop_s == pytest.approx(2.99)
    assert "clipped" in part.notes[0] and "50% covered" in part.notes[0] and part.status == "partial"
    bad = trial_pupil(rec, _spec(start=2.0, stop=1.0), cfg)
    assert isinstance(bad, SkippedTrial) and "not after" in bad.reason
    few = trial_pupil(_rec(np.full(5, 3.0)), _spec(), cfg)
    assert isinstance(few, TrialPupil) and np.isnan(few.left.mm) and few.status == "no_value"


def test_normalisation_hand_computed_and_missing_baseline():
    trials = [_trial("S1", "Real-Hand", 4.0, 3.0), _trial("S1", "real_hand", 4.4, 3.2), _trial("S1", "ours", 4.62, 3.3),
              _trial("S2", "ours", 5.0)]
    out, levels, msgs = normalise_to_baseline(trials, "real-hand")
    assert levels["S1"].left_mm == pytest.approx(4.2) and levels["S1"].n_trials == 2
    assert out[2].pd_left_pct == pytest.approx(110.0) and out[2].pd_right_pct == pytest.approx(106.4516129)
    assert "S2" not in levels and np.isnan(out[3].pd_left_pct) and out[3].left.mm == 5.0
    assert any("subject S2" in m and "no 'real-hand' trials" in m for m in msgs)
    assert method_key("Real Hand") == method_key("real-hand")


def test_fixation_sources():
    rec_nothing = _rec(np.full(100, 3.0), gaze=False)
    r = analyze_pupil([_spec()], {"r": rec_nothing}, PupilConfig())
    assert not r.trials and "--fixations none" in r.skipped[0].reason
    r = analyze_pupil([_spec()], {"r": rec_nothing}, PupilConfig(fixations="none"))
    assert r.trials[0].fixation_source == "none" and np.isnan(r.trials[0].fixation_fraction)
    r = analyze_pupil([_spec()], {"r": _rec(np.full(100, 3.0))}, PupilConfig(fixations="recording"))
    assert "no fixation classification" in r.skipped[0].reason
    r = analyze_pupil([_spec(rec="missing"), _spec(rec="bad")], {}, load_errors={"bad": "boom"})
    assert [s.reason for s in r.skipped] == ["recording 'missing' not found", "recording not loaded: boom"]


def test_exception():
    with pytest.raises(ConfigError, match="fixations"):
        PupilConfig(fixations="sometimes")
    with pytest.raises(ConfigError, match="statistic"):
        PupilConfig(statistic="mode")
    with pytest.raises(ConfigError, match="pupil_min_mm"):
        PupilConfig(pupil_min_mm=5.0, pupil_max_mm=4.0)
    with pytest.raises(ConfigError, match="min_samples"):
        PupilConfig(min_samples=0)
    with pytest.raises(ShapeError, match="strictly increasing"):
        GazeRecording(t_s=np.array([0.0, 0.0]), pupil_left_mm=np.ones(2), pupil_right_mm=np.ones(2),
                      gaze_dir_left=np.ones((2, 3)), gaze_dir_right=np.ones((2, 3)))
    with pytest.raises(ShapeError, match="pupil_right_mm"):
        GazeRecording(t_s=np.arange(3.0), pupil_left_mm=np.ones(3), pupil_right_mm=np.ones(2),
                      gaze_dir_left=np.ones((3, 3)), gaze_dir_right=np.ones((3, 3)))
