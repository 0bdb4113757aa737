"""The pupil analysis on real Glasses 3 recordings that have no cognitive-load effect in them.

Give it a folder that holds Glasses 3 recording folders (each with a ``gazedata.gz``; a
``recording.g3`` is not needed). For each recording it prints what the reader kept (samples,
rate, empty samples, missing eyes, the reader's messages), the pupil per eye and the I-VT
fixations (how many, their durations). Then it runs ``byogg analyze pupil``'s library function
(:func:`byogg.cli.analyze_cmd.run_pupil_study`) end to end on a trial table it writes: each
recording is a subject, cut into ``--window-s`` windows labelled alternately ``a`` (the baseline)
and ``b``. The recordings have no effect to find, so every ``b`` mean should be near 100 % and no
test should be significant; what the analysis must show is that it reads and analyses them, every
window gets a value, and what the edge trim does.

    python scripts/check_real_pupil.py /path/to/tobii_g3_eyedentify3d --out /tmp/real_pupil

Nothing is written next to the recordings (they may be read-only); the outputs go to ``--out``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from byogg.cli.analyze_cmd import run_pupil_study
from byogg.cogload.ivt import runs_of
from byogg.cogload.pupil import PupilConfig, TrialSpec, fixation_mask
from byogg.cogload.stats import compare_methods
from byogg.io.pupil_csv import write_trial_table
from byogg.io.tobii import load_recording


def _recordings(root: Path) -> list[Path]:
    found = sorted(p.parent for p in root.rglob("gazedata.gz"))
    if not found:
        sys.exit(f"{root}: no folder with a gazedata.gz under it")
    return found


def _describe(path: Path, cfg: PupilConfig) -> float:
    """Print one recording's reader counts, pupil and fixations; return its duration (s)."""
    rec = load_recording(path)
    rep = rec.report
    print(f"{path.name}: {len(rec)} samples, {rec.duration_s:.1f} s, {1.0 / rec.sample_interval_s:.1f} Hz; "
          f"empty {rep.n_empty}, left eye missing {rep.n_left_missing}, right {rep.n_right_missing}, "
          f"corrupt lines {rep.n_corrupt}, out of order {rep.n_out_of_order}, truncated {rep.truncated}")
    for m in rep.messages:
        print(f"  reader: {m}")
    for eye, p in (("left", rec.pupil_left_mm), ("right", rec.pupil_right_mm)):
        ok = p[np.isfinite(p)]
        print(f"  pupil {eye}: median {np.median(ok):.2f} mm ({ok.min():.2f}-{ok.max():.2f}), "
              f"{100 * (1 - len(ok) / len(p)):.1f} % missing")
    fix, source, info = fixation_mask(rec, cfg)
    if fix is None:
        print(f"  fixations: {source} ({info.get('reason', '')})")
        return rec.duration_s
    dur = np.diff(runs_of(fix), axis=1).ravel() * rec.sample_interval_s
    q = np.percentile(dur, [10, 25, 50, 75, 90]) * 1e3
    print(f"  fixations ({source}): {len(dur)}, {100 * fix.mean():.0f} % of samples; duration ms p10/25/50/75/90 "
          + "/".join(f"{v:.0f}" for v in q) + f"; {100 * np.mean(dur < 0.15):.0f} % shorter than 150 ms")
    return rec.duration_s


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path, help="folder holding Glasses 3 recording folders")
    ap.add_argument("--out", type=Path, default=Path("/tmp/check_real_pupil"), help="output folder")
    ap.add_argument("--window-s", type=float, default=5.0, help="length of each trial window")
    args = ap.parse_args(argv)
    cfg = PupilConfig()
    specs = []
    for path in _recordings(args.root):
        duration = _describe(path, cfg)
        for k in range(int(math.floor(duration / args.window_s))):
            specs.append(TrialSpec(subject=path.name, method="a" if k % 2 == 0 else "b", trial=str(k + 1),
                                   recording=str(path.resolve()), start_s=k * args.window_s,
                                   stop_s=(k + 1) * args.window_s))
    args.out.mkdir(parents=True, exist_ok=True)
    table = write_trial_table(args.out / "trials.csv", specs)
    res = run_pupil_study([table], args.out / "analysis", cfg, baseline="a")
    a = res.analysis
    et = a.edge_trim
    if et is not None:
        print(f"edge trim wanted: {1e3 * et.start_s:.0f} ms after onsets, {1e3 * et.end_s:.0f} ms before offsets, "
              f"estimated on {et.n_profiles} of {et.n_fixations} fixation-eye pairs (>= {1e3 * et.min_fixation_s:.0f} "
              f"ms){'; ' + et.note if et.note else ''}")
        print("  onset profile %: " + " ".join(f"{v:.2f}" for v in et.profile_start_pct))
        print("  offset profile %: " + " ".join(f"{v:.2f}" for v in et.profile_end_pct))
    c = a.counts()
    print(f"trials: {c['trials_in_table']} windows, {c['trials_analysed']} analysed, {len(res.skipped)} skipped, "
          f"{c['trials_without_value']} without a value")
    for t in a.trials:
        print(f"  {t.spec.subject} {t.spec.method} {t.spec.trial:>2}: {t.status:8s} L {t.pd_left_pct:6.1f} % "
              f"R {t.pd_right_pct:6.1f} %  used L/R {t.left.n_used}/{t.right.n_used}, {t.n_fixations} fixations, "
              f"trim {1e3 * t.edge_trim_start_s:.0f}/{1e3 * t.edge_trim_end_s:.0f} ms, "
              f"{t.n_fixations_trim_bounded} bounded")
    for s in res.summaries:
        if s.method == "b":
            print(f"summary {s.subject} b {s.eye}: {s.n_trials}/{s.n_trials_in_table} windows with a value, "
                  f"mean {s.mean_pct:.1f} % (sd {s.sd_pct:.1f})")
    for cmp in compare_methods(a.trials, "a", skipped=res.skipped):
        print(f"test {cmp.subject} {cmp.eye} a vs b: n {cmp.n_a}/{cmp.n_b}, p {cmp.p_value:.3f} "
              f"(Holm {cmp.p_holm:.3f}), rank-biserial r {cmp.rank_biserial_r:+.2f}")
    for m in res.messages:
        print(f"warning: {m}")
    for w in res.condition_warnings:
        print(f"warning: {w}")
    for k, p in res.files.items():
        print(f"{k}: {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
