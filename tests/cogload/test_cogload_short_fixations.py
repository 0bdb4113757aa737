"""Frequent gaze switching: one condition with 60-150 ms fixations, the others with 0.25-0.7 s ones.

The issue's done-when, in memory and with the truth known: every trial gets a value and each
subject's per-condition mean % is within 1 point of the truth, for several seeds, with the trim
estimated and with a trim fixed by hand longer than the short fixations.
"""

from collections import defaultdict

import numpy as np
import pytest

from byogg.cogload.pupil import PupilConfig, TrialSpec, analyze_pupil
from byogg.cogload.synthetic import MethodProfile, SyntheticGazeConfig, make_synthetic_study, study_truth_pct

METHODS = {
    "real-hand": MethodProfile(pupil_factor=1.0, fixation_range_s=(0.25, 0.7)),
    "ours": MethodProfile(pupil_factor=1.04, fixation_range_s=(0.25, 0.7)),
    "cc-ssc": MethodProfile(pupil_factor=1.10, fixation_range_s=(0.06, 0.15)),  # gaze switching every ~0.1 s
}

CASES = {
    # saccades change the measured pupil only while the eye moves: nothing to trim
    "100hz": (SyntheticGazeConfig(duration_s=12.0, saccade_artefact_frac=-0.4), PupilConfig()),
    # a 10 ms post-saccadic tail (+15 % at the fixation onset): the estimate wants ~40 ms
    "tail_100hz": (SyntheticGazeConfig(duration_s=12.0, saccade_artefact_frac=0.3, saccade_artefact_tail_s=0.01),
                   PupilConfig()),
    "tail_50hz": (SyntheticGazeConfig(duration_s=12.0, sample_rate_hz=50.0, saccade_artefact_frac=0.3,
                                      saccade_artefact_tail_s=0.01), PupilConfig()),
    # a trim set by hand to 150 ms per end, longer than every short fixation
    "fixed_150ms": (SyntheticGazeConfig(duration_s=12.0, saccade_artefact_frac=-0.4),
                    PupilConfig(fixation_edge_trim_s=0.15)),
}


def _analyse(seed, base, cfg):
    study = make_synthetic_study(np.random.default_rng(seed), subjects=("S1", "S2"), methods=METHODS, n_trials=3,
                                 base=base)
    key = lambda t: f"{t.subject}/{t.method}/{t.trial}"  # noqa: E731
    specs = [TrialSpec(subject=t.subject, method=t.method, trial=str(t.trial), recording=key(t)) for t in study]
    return analyze_pupil(specs, {key(t): t.data.recording for t in study}, cfg), study_truth_pct(study)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("case", sorted(CASES))
def test_every_trial_has_a_value_within_one_point_of_the_truth(case, seed):
    base, cfg = CASES[case]
    res, truth = _analyse(seed, base, cfg)
    assert not res.skipped and len(res.trials) == 18
    no_value = [(t.spec.method, t.spec.trial, t.notes) for t in res.trials
                if not (np.isfinite(t.left.mm) and np.isfinite(t.right.mm))]
    assert not no_value
    est = defaultdict(list)
    for t in res.trials:
        est[(t.spec.subject, t.spec.method)].append((t.pd_left_pct, t.pd_right_pct))
    err = {k: np.mean(v, axis=0) - np.array(truth[k]) for k, v in est.items()}
    assert max(float(np.abs(e).max()) for e in err.values()) < 1.0, {k: np.round(v, 2) for k, v in err.items()}
    # the short fixations are what is bounded, and the trials say so
    short = [t for t in res.trials if t.spec.method == "cc-ssc"]
    long = [t for t in res.trials if t.spec.method != "cc-ssc"]
    assert all(t.n_fixations > 40 for t in short)
    if res.edge_trim.start_s + res.edge_trim.end_s > 0.05:
        assert all(t.n_fixations_trim_bounded > 0.9 * t.n_fixations for t in short)
        if res.edge_trim.estimated:  # 40 ms fits every fixation of 0.25 s or more (150 + 150 ms does not)
            assert all(t.n_fixations_trim_bounded < 0.1 * t.n_fixations for t in long)
        assert all(t.edge_trim_start_s + t.edge_trim_end_s < 0.08 for t in short)
        assert any("cc-ssc" in m and "shorter than the edge trim allows" in m for m in res.messages)


def test_the_estimate_is_the_same_with_and_without_the_short_condition():
    """The short fixations do not take part in the estimate (too short to have a middle): it reads
    the long fixations' tail whether or not a condition switches gaze every 0.1 s."""
    base, cfg = CASES["tail_100hz"]
    res, _ = _analyse(4, base, cfg)
    only_long = {m: p for m, p in METHODS.items() if m != "cc-ssc"}
    study = make_synthetic_study(np.random.default_rng(4), subjects=("S1", "S2"), methods=only_long, n_trials=3,
                                 base=base)
    specs = [TrialSpec(subject=t.subject, method=t.method, trial=str(t.trial), recording=str(i))
             for i, t in enumerate(study)]
    res_long = analyze_pupil(specs, {str(i): t.data.recording for i, t in enumerate(study)}, cfg)
    assert 0.02 <= res.edge_trim.start_s <= 0.06 and res.edge_trim.end_s <= 0.01
    assert abs(res.edge_trim.start_s - res_long.edge_trim.start_s) <= 0.0101
