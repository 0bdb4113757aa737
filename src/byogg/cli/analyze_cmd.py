"""``byogg analyze ...``: offline analyses of study data.

``analyze`` is a click group: ``analyze pupil`` is the cognitive-load analysis, ``analyze trials``
the GSR/AGT tables of user trials. Another analysis adds itself to the same group::

    from byogg.cli.analyze_cmd import analyze

    @analyze.command("mine")
    def analyze_mine(...): ...

Every command is thin: the work is a Python function (here :func:`run_pupil_study`).
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import click

from byogg import __version__
from byogg.cogload.ivt import EYE_SELECTIONS, NOISE_REDUCTIONS, IVTConfig
from byogg.cogload.pupil import (
    FIXATION_SOURCES,
    STATISTICS,
    PupilAnalysis,
    PupilConfig,
    SkippedTrial,
    analyze_pupil,
)
from byogg.cogload.stats import (
    MethodComparison,
    MethodSummary,
    compare_methods,
    condition_warnings,
    summarise_methods,
)
from byogg.errors import InputError
from byogg.eval.trials import analyze_trials
from byogg.io.outputs import AtomicDir, check_out_dir, write_json
from byogg.io.pupil_csv import dataclass_rows, read_trial_table, write_pupil_trials_csv, write_rows_csv
from byogg.io.tobii import load_recordings
from byogg.viz.pupil import write_pupil_figure

__all__ = ["analyze", "analyze_pupil_cmd", "run_pupil_study", "PupilStudyResult"]

logger = logging.getLogger(__name__)

_IVT = IVTConfig()
_PUP = PupilConfig()


@click.group("analyze")
def analyze() -> None:
    """Offline analyses of study data (cognitive load from pupil diameter, ...)."""


@dataclasses.dataclass(frozen=True)
class PupilStudyResult:
    """What :func:`run_pupil_study` produced.

    Attributes:
        analysis: the analysis (trials, skipped trials, baselines, edge trim, messages).
        table_skipped: trial-table rows that could not be used at all.
        messages: every warning (tables, recordings, analysis).
        files: output name -> path.
        summaries: per subject, method and eye (``pupil_summary.csv``).
        condition_warnings: conditions most of whose trials have no value.
    """

    analysis: PupilAnalysis
    table_skipped: tuple[SkippedTrial, ...]
    messages: tuple[str, ...]
    files: dict[str, Path]
    summaries: tuple[MethodSummary, ...] = ()
    condition_warnings: tuple[str, ...] = ()

    @property
    def skipped(self) -> tuple[SkippedTrial, ...]:
        return self.table_skipped + self.analysis.skipped


def run_pupil_study(
    trial_tables: Sequence[str | Path],
    out: str | Path,
    cfg: PupilConfig | None = None,
    *,
    baseline: str = "real-hand",
    method: str | None = None,
    recordings_dir: str | Path | None = None,
    plot: bool = True,
    include_baseline_in_plot: bool = False,
) -> PupilStudyResult:
    """Read the trial tables and recordings, analyse, and write the outputs into ``out``.

    Outputs: ``pupil_trials.csv`` (one row per trial-table row), ``pupil_summary.csv`` (per
    subject, method and eye), ``pupil_stats.csv`` (method vs method per subject and eye),
    ``pupil_report.json`` (settings, counts, skipped trials, messages) and ``pupil_dilation.png``. They are
    written into a temporary sibling folder that replaces ``out`` when complete (``AtomicDir``).

    Raises:
        InputError: ``out`` cannot be made or holds files other than a pupil analysis' (checked first), or
            a trial table cannot be read at all.
    """
    out = check_out_dir(out)
    foreign = sorted(p.name for p in out.iterdir() if p.name not in _PUPIL_FILES) if out.is_dir() else []
    if foreign:  # the analysis replaces the whole folder (atomically): never a folder holding other data
        raise InputError(f"--out {out}: holds files other than a pupil analysis' ({', '.join(foreign[:3])}); "
                         f"give a new or empty folder, or a previous analysis' folder")
    cfg = cfg or PupilConfig()
    specs, table_skipped, messages = [], [], []
    for tbl in trial_tables:
        s, sk, m = read_trial_table(tbl, method=method, recordings_dir=recordings_dir)
        specs += s
        table_skipped += sk
        messages += m
    recs, errors = load_recordings([s.recording for s in specs])
    for e in errors.values():
        messages.append(f"recording not loaded: {e}")
    for k, r in recs.items():
        messages.extend(f"{k}: {m}" if not m.startswith(k) else m for m in r.report.messages)
    res = analyze_pupil(specs, recs, cfg, baseline=baseline, load_errors=errors)
    messages += list(res.messages)
    all_skipped = table_skipped + list(res.skipped)
    summ = summarise_methods(res.trials, baseline, skipped=all_skipped)
    comp = compare_methods(res.trials, baseline, skipped=all_skipped)
    warn = condition_warnings(summ)

    files: dict[str, Path] = {}
    with AtomicDir(out) as tmp:  # OUT is the previous complete analysis or this one, even after a kill -9
        files["trials"] = write_pupil_trials_csv(tmp / "pupil_trials.csv", res.trials, table_skipped + list(res.skipped),
                                                 res.baselines)
        files["summary"] = write_rows_csv(tmp / "pupil_summary.csv", [f.name for f in dataclasses.fields(MethodSummary)],
                                          dataclass_rows(summ))
        files["stats"] = write_rows_csv(tmp / "pupil_stats.csv", [f.name for f in dataclasses.fields(MethodComparison)],
                                        dataclass_rows(comp))
        if plot:
            files["figure"] = write_pupil_figure(tmp / "pupil_dilation.png", res.trials, baseline=baseline,
                                                 include_baseline=include_baseline_in_plot,
                                                 trials_in_table={(s.subject, s.method): s.n_trials_in_table
                                                                  for s in summ})
        report: dict[str, Any] = {
            "version": __version__,
            "baseline": baseline,
            "trial_tables": [str(t) for t in trial_tables],
            "config": dataclasses.asdict(cfg),
            "edge_trim": dataclasses.asdict(res.edge_trim) if res.edge_trim else None,
            "counts": {**res.counts(), "table_rows_unusable": len(table_skipped),
                       "trials_in_table": res.counts()["trials_in_table"] + len(table_skipped),
                       "trials_skipped": len(all_skipped), "recordings_not_loaded": len(errors)},
            "baselines": {k: dataclasses.asdict(v) for k, v in res.baselines.items()},
            "skipped": [{"subject": s.spec.subject, "method": s.spec.method, "trial": s.spec.trial,
                         "recording": s.spec.recording, "origin": s.spec.origin, "reason": s.reason} for s in all_skipped],
            "messages": messages,
            "condition_warnings": warn,
            "recordings": res.recordings,
            "files": {k: str(v) for k, v in files.items()},
            "effect_size": "rank-biserial r = 2 U_a / (n_a n_b) - 1 (positive: method_a larger); "
                           "two-sided Mann-Whitney U (scipy.stats.mannwhitneyu); p_holm: Holm over a subject's pairs",
        }
        files["report"] = tmp / "pupil_report.json"
        files = {k: out / v.name for k, v in files.items()}  # where they are once the folder is in place
        report["files"] = {k: str(v) for k, v in files.items()}
        write_json(tmp / "pupil_report.json", report)
    return PupilStudyResult(analysis=res, table_skipped=tuple(table_skipped), messages=tuple(messages), files=files,
                            summaries=tuple(summ), condition_warnings=tuple(warn))


_PUPIL_FILES = ("pupil_trials.csv", "pupil_summary.csv", "pupil_stats.csv", "pupil_dilation.png", "pupil_report.json")


def _edge_trim(value: str) -> float | None:
    if value.strip().lower() == "auto":
        return None
    try:
        return float(value)
    except ValueError:
        raise click.BadParameter(f"expected 'auto' or seconds, got {value!r}") from None


@analyze.command("pupil")
@click.option("--trials", "trial_tables", multiple=True, required=True, type=click.Path(path_type=Path),
              help="Trial table (subject,method,trial,recording,start_s,stop_s) or the trial logger's CSV; repeatable.")
@click.option("--baseline", default="real-hand", show_default=True,
              help="Method every subject's % is relative to (matched ignoring case, '-', '_' and spaces).")
@click.option("--out", required=True, type=click.Path(path_type=Path), help="Output folder.")
@click.option("--method", default=None, help="Method of the trials of a trial-logger CSV that has no Method column.")
@click.option("--recordings", "recordings_dir", default=None, type=click.Path(path_type=Path),
              help="Folder with the recording folders named in trial-logger CSVs (default: the CSV's folder).")
@click.option("--fixations", type=click.Choice(FIXATION_SOURCES), default=_PUP.fixations, show_default=True,
              help="auto: the recording's own classification if any, else I-VT; none: every valid sample.")
@click.option("--statistic", type=click.Choice(STATISTICS), default=_PUP.statistic, show_default=True,
              help="Per-trial summary of the usable samples.")
@click.option("--blink-margin-s", type=float, default=_PUP.blink_margin_s, show_default=True,
              help="Samples this close to a missing pupil value (blink, lost eye) are not used.")
@click.option("--edge-trim", "edge_trim", default="auto", show_default=True,
              help="Trim of each fixation's start and end: 'auto' (estimated from the data) or seconds; "
                   "either is bounded per fixation by --max-edge-trim-frac and --min-fixation-samples-kept.")
@click.option("--max-edge-trim-s", type=float, default=_PUP.max_edge_trim_s, show_default=True,
              help="Longest trim per end the estimate may choose.")
@click.option("--max-edge-trim-frac", type=float, default=_PUP.max_edge_trim_frac, show_default=True,
              help="The trim takes at most this fraction of each fixation's samples (both ends together).")
@click.option("--min-fixation-samples-kept", type=int, default=_PUP.min_fixation_samples_kept, show_default=True,
              help="And keeps at least this many samples of each fixation (all of a shorter one).")
@click.option("--pupil-range-mm", nargs=2, type=float, default=(_PUP.pupil_min_mm, _PUP.pupil_max_mm),
              show_default=True, help="Plausible pupil diameters.")
@click.option("--min-samples", type=int, default=_PUP.min_samples, show_default=True,
              help="Fewer usable samples in a trial gives no value for that eye.")
@click.option("--velocity-threshold-degps", type=float, default=_IVT.velocity_threshold_degps, show_default=True,
              help="I-VT: fixation below this angular velocity.")
@click.option("--velocity-window-s", type=float, default=_IVT.velocity_window_s, show_default=True)
@click.option("--gap-fill-max-s", type=float, default=_IVT.gap_fill_max_s, show_default=True, help="0 = off.")
@click.option("--eye-selection", type=click.Choice(EYE_SELECTIONS), default=_IVT.eye_selection, show_default=True)
@click.option("--noise-reduction", type=click.Choice(NOISE_REDUCTIONS), default=_IVT.noise_reduction,
              show_default=True)
@click.option("--noise-window-samples", type=int, default=_IVT.noise_window_samples, show_default=True)
@click.option("--merge-max-gap-s", type=float, default=_IVT.merge_max_gap_s, show_default=True, help="0 = off.")
@click.option("--merge-max-angle-deg", type=float, default=_IVT.merge_max_angle_deg, show_default=True)
@click.option("--min-fixation-s", type=float, default=_IVT.min_fixation_s, show_default=True, help="0 = off.")
@click.option("--plot/--no-plot", default=True, show_default=True, help="Write pupil_dilation.png.")
@click.option("--plot-baseline", is_flag=True, help="Also draw the baseline trials in the figure.")
def analyze_pupil_cmd(trial_tables: tuple[Path, ...], baseline: str, out: Path, method: str | None,
                      recordings_dir: Path | None, fixations: str, statistic: str, blink_margin_s: float,
                      edge_trim: str, max_edge_trim_s: float, max_edge_trim_frac: float,
                      min_fixation_samples_kept: int, pupil_range_mm: tuple[float, float], min_samples: int,
                      velocity_threshold_degps: float, velocity_window_s: float, gap_fill_max_s: float,
                      eye_selection: str, noise_reduction: str, noise_window_samples: int, merge_max_gap_s: float,
                      merge_max_angle_deg: float, min_fixation_s: float, plot: bool, plot_baseline: bool) -> None:
    """Cognitive load from pupil diameter: per trial and eye, the pupil diameter on fixations as % of the
    same subject's BASELINE trials (the paper's Fig. 5), with per-subject statistics.

    Writes OUT/pupil_trials.csv, pupil_summary.csv, pupil_stats.csv, pupil_report.json and pupil_dilation.png.
    """
    ivt = IVTConfig(gap_fill_max_s=gap_fill_max_s, eye_selection=eye_selection, noise_reduction=noise_reduction,
                    noise_window_samples=noise_window_samples, velocity_window_s=velocity_window_s,
                    velocity_threshold_degps=velocity_threshold_degps, merge_max_gap_s=merge_max_gap_s,
                    merge_max_angle_deg=merge_max_angle_deg, min_fixation_s=min_fixation_s)
    cfg = PupilConfig(fixations=fixations, ivt=ivt, statistic=statistic, blink_margin_s=blink_margin_s,
                      fixation_edge_trim_s=_edge_trim(edge_trim), max_edge_trim_s=max_edge_trim_s,
                      max_edge_trim_frac=max_edge_trim_frac, min_fixation_samples_kept=min_fixation_samples_kept,
                      pupil_min_mm=pupil_range_mm[0], pupil_max_mm=pupil_range_mm[1], min_samples=min_samples)
    r = run_pupil_study(trial_tables, out, cfg, baseline=baseline, method=method, recordings_dir=recordings_dir,
                        plot=plot, include_baseline_in_plot=plot_baseline)
    _print_pupil_study(r)
    if not r.analysis.trials:
        raise InputError(f"no trial could be analysed ({len(r.skipped)} skipped); see {r.files['report']}")


def _print_pupil_study(r: PupilStudyResult) -> None:
    """The per-condition table, the edge trim, the counts, skipped trials and warnings; condition warnings last."""
    a = r.analysis
    summ = {(s.subject, s.method, s.eye): s for s in r.summaries}
    fmt = lambda v: "-" if v != v else f"{v:.1f}"  # noqa: E731
    click.echo(f"{'subject':<12} {'method':<14} {'value':>7} {'left %':>8} {'right %':>8} {'fixations':>9} "
               f"{'trim ms':>9}")
    for (subj, meth) in dict.fromkeys((s, m) for s, m, _ in summ):
        sl, sr = summ[(subj, meth, "left")], summ[(subj, meth, "right")]
        ts = [t for t in a.trials if t.spec.subject == subj and t.spec.method == meth]
        ffm = sum(t.fixation_fraction for t in ts) / len(ts) if ts else float("nan")
        nf = sum(t.n_fixations for t in ts)
        trim = (f"{1e3 * sum(t.edge_trim_start_s * t.n_fixations for t in ts) / nf:.0f}/"
                f"{1e3 * sum(t.edge_trim_end_s * t.n_fixations for t in ts) / nf:.0f}") if nf else "-"
        n_val = f"{max(sl.n_trials, sr.n_trials)}/{sl.n_trials_in_table}"
        click.echo(f"{subj:<12} {meth:<14} {n_val:>7} {fmt(sl.mean_pct):>8} {fmt(sr.mean_pct):>8} "
                   f"{fmt(100 * ffm):>8}% {trim:>9}")
    c = a.counts()
    et = a.edge_trim
    if et is not None:
        click.echo(f"fixation edge trim: {1e3 * et.start_s:.0f} ms after onsets, {1e3 * et.end_s:.0f} ms before "
                   f"offsets ({'estimated' if et.estimated else 'fixed'}"
                   + (f" on {et.n_profiles} of {et.n_fixations} fixation-eye pairs" if et.estimated else "")
                   + "), bounded by each fixation's length ('trim ms' above: what the fixations got on average)")
    n_sk = len(r.skipped)
    click.echo(f"trials: {c['trials_analysed']} analysed, {n_sk} skipped, {c['trials_without_value']} without a value; "
               f"samples used L/R: {c['samples_used_left']}/{c['samples_used_right']}, not on fixations "
               f"{c['samples_not_fixation_left']}/{c['samples_not_fixation_right']}, near blinks "
               f"{c['samples_near_blink_left']}/{c['samples_near_blink_right']}, edge trim "
               f"{c['samples_edge_trim_left']}/{c['samples_edge_trim_right']}, missing "
               f"{c['samples_missing_left']}/{c['samples_missing_right']}; corrupt lines skipped "
               f"{c['recording_lines_corrupt']}")
    for s in r.skipped:
        click.echo(f"skipped {s.spec.subject}/{s.spec.method}/{s.spec.trial}: {s.reason}", err=True)
    for m in r.messages:
        click.echo(f"warning: {m}", err=True)
    for k, p in r.files.items():
        click.echo(f"{k}: {p}")
    for w in r.condition_warnings:
        click.echo(f"warning: {w}", err=True)


@analyze.command("trials")
@click.argument("csvs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--out", required=True, type=click.Path(path_type=Path), help="Output folder.")
@click.option("--method", default=None, help="Method of trial-logger CSVs (they have no Method column).")
@click.option("--plot/--no-plot", default=True, show_default=True, help="Write trials_gsr_agt.png.")
def analyze_trials_cmd(csvs: tuple[Path, ...], out: Path, method: str | None, plot: bool) -> None:
    """GSR and AGT per object, per subject and per method (the paper's Fig. 3/4 and Table II) from byogg's
    trials.csv files or the authors' trial-logger CSVs (Trial,Subject,Object,Outcome,Total Time,Start,Stop,Folder).

    Writes OUT/summary.md, summary.csv, per_object.csv, per_subject.csv and trials_gsr_agt.png. Runs of the same
    seed and trial plan (simulated studies) are also compared trial by trial: paired.csv and a table in
    summary.md (trials only one of them held, exact McNemar p, time difference). Runs that would share a label
    keep apart by their folder name.
    """
    check_out_dir(out)
    res = analyze_trials(csvs, out, method=method, plot=plot)
    click.echo(Path(res.files["summary_md"]).read_text().rstrip())
    for k, p in res.files.items():
        click.echo(f"{k}: {p}")
