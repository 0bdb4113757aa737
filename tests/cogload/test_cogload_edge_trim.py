"""The fixation edge trim: the bound per fixation (hand-computed), and the estimate on data whose answer is known."""

import numpy as np
import pytest

from byogg.cogload.pupil import PupilConfig, estimate_edge_trim, fixation_mask, usable_pupil_mask
from byogg.cogload.pupil.edge_trim import bounded_trim_samples, fixation_trims
from byogg.cogload.synthetic import SyntheticGazeConfig, synthetic_recording
from byogg.errors import ConfigError

FS = 100.0


@pytest.mark.parametrize(
    "n, want, frac, keep, expect",
    [
        (60, (15, 15), 0.5, 3, (15, 15)),  # long enough: the whole trim
        (20, (15, 15), 0.5, 3, (5, 5)),  # half of 20 kept, shared by the two ends
        (14, (15, 0), 0.5, 3, (7, 0)),  # one-sided: the least affected half is kept
        (6, (15, 15), 0.5, 3, (1, 2)),  # 3 kept; 3 to share, floor to the onset
        (6, (15, 15), 0.9, 3, (1, 2)),  # the minimum kept wins over the fraction
        (2, (15, 15), 0.5, 3, (0, 0)),  # shorter than the minimum: all kept
        (10, (2, 1), 0.5, 3, (2, 1)),  # a trim within the bound is not touched
        (10, (0, 0), 0.5, 3, (0, 0)),
    ],
)
def test_bounded_trim_hand_computed(n, want, frac, keep, expect):
    cfg = PupilConfig(max_edge_trim_frac=frac, min_fixation_samples_kept=keep)
    a, b = bounded_trim_samples(np.array([n]), np.array([want[0]]), np.array([want[1]]), cfg)
    assert (int(a[0]), int(b[0])) == expect


def test_no_fixation_is_emptied_by_any_trim():
    rng = np.random.default_rng(0)
    fix = np.zeros(5000, dtype=bool)
    i = 0
    while i < 4900:  # fixations of 1..80 samples with 1..5 samples between
        n = int(rng.integers(1, 80))
        fix[i : i + n] = True
        i += n + int(rng.integers(1, 6))
    t = np.arange(len(fix)) / FS
    seen = set()
    for frac, keep in ((0.5, 3), (0.25, 1), (0.9, 5)):
        cfg = PupilConfig(max_edge_trim_frac=frac, min_fixation_samples_kept=keep)
        for trim in ((0.15, 0.15), (1.0, 0.0), (0.03, 0.02)):
            tr = fixation_trims(t, fix, trim, cfg)
            n = tr.runs[:, 1] - tr.runs[:, 0]
            kept = n - tr.start_n - tr.end_n
            assert np.all(kept >= np.minimum(n, keep)) and np.all(kept >= np.ceil((1 - frac) * n) - 1e-9)
            assert np.all(tr.start_n <= round(trim[0] * FS)) and np.all(tr.end_n <= round(trim[1] * FS))
            ws, we = np.minimum(round(trim[0] * FS), n), np.minimum(round(trim[1] * FS), n)
            fits = ws + we <= n - np.maximum(keep, np.ceil((1 - frac) * n))
            assert np.all(tr.start_n[fits] == ws[fits]) and np.all(tr.end_n[fits] == we[fits])
            assert np.array_equal(tr.bounded, ~fits)
            seen |= {bool(f) for f in fits}
            # the mask of the usable samples agrees with the counts
            m = usable_pupil_mask(t, np.full(len(t), 3.0), fix, cfg, edge_trim_s=trim)
            assert m["edge_trim"].sum() == (tr.start_n + tr.end_n).sum()
            assert all(m["used"][s:e].sum() == k for (s, e), k in zip(tr.runs, kept, strict=True))
    assert seen == {True, False}  # both fixations the trim fits and fixations it had to be bounded for


def _fixation_items(n_fix, lengths, level_of, artefact, rng, gap=4):
    """One recording-eye item built by hand: fixations of the given lengths, each at its own level, gaps between."""
    runs, p = [], []
    for k in range(n_fix):
        n = int(lengths[k])
        lvl = level_of(n)
        runs.append((len(p), n))
        p.extend((lvl * (1.0 + 0.004 * rng.normal(size=n)) * artefact(n)).tolist())
        p.extend([lvl] * gap)
    p = np.asarray(p)
    fix = np.zeros(len(p), dtype=bool)
    i = 0
    for _, n in runs:
        fix[i : i + n] = True
        i += n + gap
    t = np.arange(len(p)) / FS
    cfg = PupilConfig()
    used = usable_pupil_mask(t, p, fix, cfg, edge_trim_s=(0.0, 0.0))["used"]
    return t, p, fix, used


def test_estimate_reads_a_known_edge_artefact():
    rng = np.random.default_rng(1)

    def artefact(n):
        a = np.ones(n)
        a[:4] = 1.05  # 4 samples after every onset 5 % too large
        a[-2:] = 0.95  # 2 before every offset 5 % too small
        return a

    item = _fixation_items(300, rng.integers(6, 80, 300), lambda n: 3.5, artefact, rng)
    et = estimate_edge_trim([item], PupilConfig())
    assert et.start_s == pytest.approx(0.04) and et.end_s == pytest.approx(0.02) and not et.note
    assert et.profile_start_pct[0] == pytest.approx(5.0, abs=0.3) and et.profile_end_pct[0] == pytest.approx(-5.0, abs=0.3)
    assert et.min_fixation_s == pytest.approx(0.39) and et.n_fixations == 300
    assert 0 < et.n_profiles < 300  # only the fixations long enough to have a middle


@pytest.mark.parametrize("n_short, n_long, level_gap", [(400, 150, 0.2), (300, 200, 0.1), (500, 100, 0.05),
                                                         (200, 200, 0.1)])
def test_estimate_is_not_moved_by_levels_that_differ_between_fixations(n_short, n_long, level_gap):
    """No edge artefact, but each fixation has its own level (gaze-dependent foreshortening) and short
    fixations have larger pupils than long ones (``level_gap`` mm), as in the real Glasses 3 calibration
    recordings: a reference shared by the whole recording sees an artefact at every offset; the
    fixation's own middle sees none."""
    for seed in (0, 1):
        rng = np.random.default_rng(seed)
        lengths = np.concatenate([rng.integers(6, 15, n_short), rng.integers(25, 80, n_long)])
        rng.shuffle(lengths)

        def level_of(n, rng=rng):
            return (3.5 + level_gap / 2 if n < 15 else 3.5 - level_gap / 2) * (1 + 0.01 * rng.normal())

        item = _fixation_items(len(lengths), lengths, level_of, lambda n: np.ones(n), rng)
        et = estimate_edge_trim([item], PupilConfig())
        assert (et.start_s, et.end_s) == (0.0, 0.0), (seed, et)
        assert max(abs(v) for v in et.profile_start_pct + et.profile_end_pct) < 0.3


def test_estimate_finds_post_saccadic_artefact_only_when_present():
    rng = np.random.default_rng(5)
    cfg = PupilConfig()
    for tail, expect_trim in ((0.0, False), (0.03, True)):
        items = []
        for _ in range(3):
            data = synthetic_recording(rng, SyntheticGazeConfig(duration_s=15.0, saccade_artefact_frac=-0.4,
                                                                saccade_artefact_tail_s=tail))
            rec = data.recording
            fix, _, _ = fixation_mask(rec, cfg)
            for p in (rec.pupil_left_mm, rec.pupil_right_mm):
                items.append((rec.t_s, p, fix, usable_pupil_mask(rec.t_s, p, fix, cfg, edge_trim_s=(0, 0))["used"]))
        et = estimate_edge_trim(items, cfg)
        assert et.estimated and et.n_profiles > 50
        if expect_trim:
            assert 0.05 <= et.start_s <= cfg.max_edge_trim_s + 1e-9 and et.profile_start_pct[0] < -5.0
        else:
            assert et.start_s <= 0.02 and abs(et.profile_start_pct[0]) < 1.0
        assert et.end_s <= 0.05


def test_estimate_needs_long_fixations_and_stays_within_the_cap():
    rng = np.random.default_rng(3)
    short = _fixation_items(200, rng.integers(6, 15, 200), lambda n: 3.5, lambda n: np.ones(n), rng)
    et = estimate_edge_trim([short], PupilConfig())
    assert et.start_s == 0.0 and et.n_profiles == 0 and "not estimated" in et.note and "--edge-trim" in et.note
    # an artefact longer than the longest trim considered: the cap, never more, and a note
    item = _fixation_items(300, rng.integers(40, 90, 300), lambda n: 3.5,
                           lambda n: 1.0 + 0.05 * (np.arange(n) < 25), rng)
    for cap in (0.15, 0.155, 0.08):
        et = estimate_edge_trim([item], PupilConfig(max_edge_trim_s=cap))
        assert et.start_s == pytest.approx(np.floor(cap * FS + 1e-6) / FS) and et.start_s <= cap
        assert "longest trim considered" in et.note


def test_exception():
    with pytest.raises(ConfigError, match="max_edge_trim_frac"):
        PupilConfig(max_edge_trim_frac=1.0)
    with pytest.raises(ConfigError, match="min_fixation_samples_kept"):
        PupilConfig(min_fixation_samples_kept=0)
