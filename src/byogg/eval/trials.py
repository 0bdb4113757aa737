"""Analysis of user trials: GSR and AGT per object, per subject and per method (the paper's Fig. 3/4, Table II).

Two input formats are read into the same :class:`Trial` records:

* byogg's ``trials.csv`` (``byogg sim trials``; the format: :mod:`byogg.io.trials_csv`):
  ``trial,subject,object,method,outcome,total_time_s,start_s,stop_s`` first, extra columns after; rows with a ``depth`` component are labelled ``"<method> (<depth>)"`` so that
  runs with different depth models are compared side by side;
* the authors' trial logger (``chrono``): ``Trial, Subject, Object, Outcome, Total Time, Start, Stop, Folder``
  (no method column: the method is given by the caller, default ``"unknown"``). ``Total Time`` is used
  when it is a number, else ``Stop - Start`` when both are numbers.

Labels (:func:`label_runs`, used by :func:`analyze_trials`): a byogg label also names the grasp generator and the
odometry when they differ between the runs analysed together, and runs that would still share a label (two
weights files of one model, two seeds, another user setting) keep apart with their folder's name in brackets.

Paired comparison (:func:`paired_comparison`): the simulated studies draw scenes, subjects and reaches from the
seed alone, so two runs with the same seed and trial plan met the same situations trial by trial. For each such
pair of labels it counts the trials only one of them held and tests the difference with the exact McNemar test
(a two-sided binomial test of the discordant trials); the time difference is over the trials both held.

Definitions (stated in the outputs):

* GSR of a group = successes / trials of the group;
* AGT of a group = mean +- std (ddof 0) of ``total_time_s`` over its *successful* trials (a failed
  trial has no grasp time);
* summary table (Table II): per method, GSR = mean +- std over the (subject, object) cells of the
  method, AGT = mean +- std over all successful trials of the method; where the CSV has byogg's ``attempts``
  column, also the GSR of the first attempt alone (successes with ``attempts`` <= 1, over all trials).
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from byogg.errors import InputError
from byogg.io.atomic import atomic_path
from byogg.io.trials_csv import TRIALS_CSV_COLUMNS, read_csv_table
from byogg.viz.trials import write_trials_figure

__all__ = [
    "TRIALS_CSV_COLUMNS",
    "Trial",
    "read_trials",
    "group_stats",
    "summary_table",
    "analyze_trials",
    "label_runs",
    "paired_comparison",
    "TrialsAnalysis",
]

_AUTHORS = ("trial", "subject", "object", "outcome", "total time", "start", "stop")
_SUCCESS = {"success", "succeeded", "ok", "true", "1", "yes", "s"}
_FAIL = {"fail", "failure", "failed", "false", "0", "no", "f"}


@dataclass(frozen=True)
class Trial:
    """One trial of either format.

    ``method`` is the label the analysis groups by (byogg: ``"<method> (<depth>)"``); ``method_column``, ``seed``,
    ``components`` (depth, grasps, odometry) and ``attempts`` are byogg's columns as read (empty or None for the
    trial logger).
    """

    trial: str
    subject: str
    object: str
    method: str
    success: bool
    total_time_s: float
    source: str
    seed: str = ""
    components: tuple[str, str, str] = ("", "", "")
    attempts: int | None = None
    method_column: str = ""


def _num(v: str | None) -> float:
    if v is None:
        return math.nan
    try:
        return float(str(v).strip())
    except ValueError:
        return math.nan


def _outcome(v: str, where: str) -> bool:
    s = str(v).strip().lower()
    if s in _SUCCESS:
        return True
    if s in _FAIL:
        return False
    raise InputError(f"{where}: outcome: expected success or fail, got {v!r}")


def read_trials(path: str | Path, *, method: str | None = None) -> list[Trial]:
    """Read a ``trials.csv`` or an authors' trial log.

    Args:
        path: the CSV.
        method: method name for the authors' log (it has no method column); overrides nothing in byogg CSVs.

    Raises:
        InputError: unreadable file, unknown header or bad outcome.
    """
    path = Path(path)
    raw_header, data = read_csv_table(path)
    rows = [raw_header, *data]
    header = [h.strip().lower() for h in raw_header]
    out: list[Trial] = []
    if all(c in header for c in TRIALS_CSV_COLUMNS):
        ix = {c: header.index(c) for c in TRIALS_CSV_COLUMNS}
        i_depth = header.index("depth") if "depth" in header else None
        opt = {c: header.index(c) for c in ("seed", "depth", "grasps", "odometry", "attempts") if c in header}

        def col(r: list[str], c: str) -> str:
            return r[opt[c]].strip() if c in opt and opt[c] < len(r) else ""

        for k, r in enumerate(rows[1:], start=2):
            if not any(x.strip() for x in r):
                continue
            if len(r) <= max(ix.values()):
                raise InputError(f"{path}:{k}: {len(r)} fields, too few for the header's {len(header)}")
            name = label = r[ix["method"]] or (method or "unknown")
            if i_depth is not None and i_depth < len(r) and r[i_depth].strip():
                label = f"{label} ({r[i_depth].strip()})"  # byogg runs with different depth models stay apart
            out.append(
                Trial(
                    trial=r[ix["trial"]],
                    subject=r[ix["subject"]],
                    object=r[ix["object"]],
                    method=label,
                    method_column=name,
                    success=_outcome(r[ix["outcome"]], f"{path}:{k}"),
                    total_time_s=_num(r[ix["total_time_s"]]),
                    source=str(path),
                    seed=col(r, "seed"),
                    components=(col(r, "depth"), col(r, "grasps"), col(r, "odometry")),
                    attempts=int(_num(col(r, "attempts")))
                    if math.isfinite(_num(col(r, "attempts")))
                    else None,
                )
            )
        return out
    if all(c in header for c in _AUTHORS):
        ix = {c: header.index(c) for c in _AUTHORS}
        for k, r in enumerate(rows[1:], start=2):
            if not any(x.strip() for x in r):
                continue
            if len(r) <= max(ix.values()):
                raise InputError(f"{path}:{k}: {len(r)} fields, too few for the header's {len(header)}")
            tt = _num(r[ix["total time"]])
            if not math.isfinite(tt):
                tt = _num(r[ix["stop"]]) - _num(r[ix["start"]])
            out.append(
                Trial(
                    trial=r[ix["trial"]],
                    subject=r[ix["subject"]],
                    object=r[ix["object"]],
                    method=method or "unknown",
                    success=_outcome(r[ix["outcome"]], f"{path}:{k}"),
                    total_time_s=tt,
                    source=str(path),
                )
            )
        return out
    raise InputError(
        f"{path}: header: expected byogg's {','.join(TRIALS_CSV_COLUMNS)} or the trial logger's "
        f"Trial,Subject,Object,Outcome,Total Time,Start,Stop,Folder; got {','.join(rows[0])}"
    )


def _stats(ts: Sequence[Trial]) -> dict:
    times = np.array(
        [t.total_time_s for t in ts if t.success and math.isfinite(t.total_time_s)], dtype=np.float64
    )
    n = len(ts)
    return {
        "n": n,
        "successes": int(sum(t.success for t in ts)),
        "gsr": (sum(t.success for t in ts) / n) if n else math.nan,
        "agt_mean": float(times.mean()) if times.size else math.nan,
        "agt_std": float(times.std()) if times.size else math.nan,
    }


def group_stats(trials: Iterable[Trial], key: str) -> dict[tuple[str, str], dict]:
    """``(group, method) -> {"n", "successes", "gsr", "agt_mean", "agt_std"}`` for key ``object`` or ``subject``."""
    groups: dict[tuple[str, str], list[Trial]] = {}
    for t in trials:
        groups.setdefault((getattr(t, key), t.method), []).append(t)
    return {k: _stats(v) for k, v in groups.items()}


def summary_table(trials: Sequence[Trial]) -> list[dict]:
    """Per method: GSR mean +- std over (subject, object) cells, AGT mean +- std over successful trials."""
    out = []
    for m in dict.fromkeys(t.method for t in trials):
        tm = [t for t in trials if t.method == m]
        cells = group_stats(
            [
                Trial(
                    t.trial,
                    f"{t.subject}|{t.object}",
                    t.object,
                    t.method,
                    t.success,
                    t.total_time_s,
                    t.source,
                )
                for t in tm
            ],
            "subject",
        )
        g = np.array([c["gsr"] for c in cells.values()])
        s = _stats(tm)
        known = all(t.attempts is not None for t in tm)
        first = sum(t.success and t.attempts is not None and t.attempts <= 1 for t in tm) / len(tm)
        out.append(
            {
                "method": m,
                "n_trials": len(tm),
                "n_success": s["successes"],
                "gsr_overall": s["gsr"],
                "gsr_mean": float(g.mean()),
                "gsr_std": float(g.std()),
                "agt_mean_s": s["agt_mean"],
                "agt_std_s": s["agt_std"],
                "gsr_first_attempt": first if known else math.nan,
            }
        )
    return out


def _run_name(source: str) -> str:
    p = Path(source)
    return p.parent.name if p.name == "trials.csv" and p.parent.name else p.stem


def label_runs(trials: Sequence[Trial]) -> list[Trial]:
    """The trials relabelled so that different runs never share a label.

    A byogg label ``"<method> (<depth>)"`` also gets the grasp generator and the odometry when these differ
    between the byogg trials given (``"byogg (sensor, my_grasps, anchored)"``). A label that still comes from more
    than one file gets each file's run name in brackets (the folder of a ``trials.csv``, else the file's stem;
    the whole path where those coincide).
    """
    byogg = [t for t in trials if any(t.components)]
    extra = [k for k in (1, 2) if len({t.components[k] for t in byogg}) > 1]

    def base(t: Trial) -> str:
        if not any(t.components) or not extra:
            return t.method
        return f"{t.method_column} ({', '.join([t.components[0]] + [t.components[k] for k in extra])})"

    labels = [base(t) for t in trials]
    sources: dict[str, list[str]] = {}
    for t, lab in zip(trials, labels, strict=True):
        sources.setdefault(lab, [])
        if t.source not in sources[lab]:
            sources[lab].append(t.source)
    out = []
    for t, lab in zip(trials, labels, strict=True):
        src = sources[lab]
        if len(src) > 1:
            names = [_run_name(x) for x in src]
            lab = f"{lab} [{_run_name(t.source) if len(set(names)) == len(names) else t.source}]"
        out.append(replace(t, method=lab))
    return out


def paired_comparison(trials: Sequence[Trial]) -> list[dict]:
    """Paired comparison of every two labels that ran the same trials (the same seed and the same
    ``(trial, subject, object)`` plan, each trial once): successes of each, the trials only one of them held, the
    exact McNemar p-value (two-sided binomial test of those discordant trials against 1/2) and the median
    per-trial time difference (second minus first) over the trials both held. Labels without a seed (the
    authors' logs) are not paired.
    """
    from scipy.stats import binomtest  # here: scipy.stats takes 0.5 s to import, every CLI start would pay it

    runs: dict[str, dict[tuple[str, str, str], Trial]] = {}
    seeds: dict[str, set[str]] = {}
    ok: dict[str, bool] = {}
    for t in trials:
        k = (t.trial, t.subject, t.object)
        r = runs.setdefault(t.method, {})
        ok[t.method] = ok.get(t.method, True) and k not in r
        r[k] = t
        seeds.setdefault(t.method, set()).add(t.seed)
    labels = [m for m in runs if ok[m] and len(seeds[m]) == 1 and "" not in seeds[m]]
    out = []
    for i, a in enumerate(labels):
        for b in labels[i + 1 :]:
            A, B = runs[a], runs[b]
            if seeds[a] != seeds[b] or A.keys() != B.keys():
                continue
            only_a = sum(A[k].success and not B[k].success for k in A)
            only_b = sum(B[k].success and not A[k].success for k in A)
            both = [k for k in A if A[k].success and B[k].success]
            dt = [B[k].total_time_s - A[k].total_time_s for k in both]
            dt = [d for d in dt if math.isfinite(d)]
            n = only_a + only_b
            out.append(
                {
                    "a": a,
                    "b": b,
                    "seed": next(iter(seeds[a])),
                    "n_trials": len(A),
                    "a_successes": sum(t.success for t in A.values()),
                    "b_successes": sum(t.success for t in B.values()),
                    "only_a": only_a,
                    "only_b": only_b,
                    "mcnemar_p": float(binomtest(min(only_a, only_b), n, 0.5).pvalue) if n else 1.0,
                    "n_both": len(both),
                    "agt_diff_median_s": float(np.median(dt)) if dt else math.nan,
                }
            )
    return out


@dataclass(frozen=True)
class TrialsAnalysis:
    """What :func:`analyze_trials` wrote."""

    trials: list[Trial]
    summary: list[dict]
    files: dict[str, Path]
    paired: list[dict] = field(default_factory=list)


def _natural(s: str) -> tuple:
    return tuple(int(p) if p.isdigit() else p for p in re.split(r"(\d+)", s))


def _write_csv(path: Path, header: list[str], rows: list[list]) -> Path:
    """A table written atomically (floats with 4 decimals, non-finite ones empty)."""
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        for r in rows:
            w.writerow(
                [
                    (f"{v:.4f}" if isinstance(v, float) and math.isfinite(v) else ("" if isinstance(v, float) else v))
                    for v in r
                ]
            )
    return path


_SUMMARY_KEYS = [
    "method",
    "n_trials",
    "n_success",
    "gsr_overall",
    "gsr_mean",
    "gsr_std",
    "agt_mean_s",
    "agt_std_s",
    "gsr_first_attempt",
]


def _fmt2(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.2f}"


def _summary_md(summ: list[dict], paired: list[dict]) -> list[str]:
    """The lines of ``summary.md``: the summary table and, when there are pairs, the paired comparison."""
    md = [
        "| Method | Trials | GSR (mean +- std over subject x object) | AGT [s] (mean +- std, successes) "
        "| GSR, first attempt |",
        "|---|---|---|---|---|",
    ]
    for r in summ:
        md.append(
            f"| {r['method']} | {r['n_trials']} | {_fmt2(r['gsr_mean'])} +- {_fmt2(r['gsr_std'])} "
            f"(overall {_fmt2(r['gsr_overall'])}) | {_fmt2(r['agt_mean_s'])} +- {_fmt2(r['agt_std_s'])} "
            f"| {_fmt2(r['gsr_first_attempt'])} |"
        )
    if paired:
        md += [
            "",
            "Paired (the same seed and trials; McNemar: exact two-sided test of the trials only one held; "
            "time: median of B - A over the trials both held):",
            "",
            "| A | B | Trials | successes A / B | only A / only B | McNemar p | time B - A [s] |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in paired:
            md.append(
                f"| {r['a']} | {r['b']} | {r['n_trials']} | {r['a_successes']} / {r['b_successes']} | "
                f"{r['only_a']} / {r['only_b']} | {r['mcnemar_p']:.3g} | {_fmt2(r['agt_diff_median_s'])} |"
            )
    return md


def analyze_trials(
    paths: Sequence[str | Path], out: str | Path, *, method: str | None = None, plot: bool = True
) -> TrialsAnalysis:
    """Read trial CSVs, write ``summary.csv``, ``summary.md``, ``per_object.csv``, ``per_subject.csv``
    (``paired.csv`` when runs pair up) and ``trials_gsr_agt.png`` into ``out``.

    Raises:
        InputError: no trials, or a file cannot be read.
    """
    trials: list[Trial] = []
    for p in paths:
        trials += read_trials(p, method=method)
    if not trials:
        raise InputError("analyze trials: no trials in " + ", ".join(str(p) for p in paths))
    trials = label_runs(trials)
    paired = paired_comparison(trials)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summ = summary_table(trials)
    po = group_stats(trials, "object")
    ps = group_stats(trials, "subject")
    files: dict[str, Path] = {}
    files["summary_csv"] = _write_csv(
        out / "summary.csv", _SUMMARY_KEYS, [[r[k] for k in _SUMMARY_KEYS] for r in summ]
    )
    for name, st, col in (("per_object.csv", po, "object"), ("per_subject.csv", ps, "subject")):
        rows = [
            [g, m, v["n"], v["successes"], v["gsr"], v["agt_mean"], v["agt_std"]]
            for (g, m), v in sorted(st.items(), key=lambda kv: (_natural(kv[0][0]), kv[0][1]))
        ]
        files[name.replace(".csv", "")] = _write_csv(
            out / name, [col, "method", "n", "successes", "gsr", "agt_mean_s", "agt_std_s"], rows
        )
    if paired:
        pk = list(paired[0])
        files["paired_csv"] = _write_csv(out / "paired.csv", pk, [[r[k] for k in pk] for r in paired])
    p = out / "summary.md"
    p.write_text("\n".join(_summary_md(summ, paired)) + "\n")
    files["summary_md"] = p
    if plot:
        methods = list(dict.fromkeys(t.method for t in trials))
        objects = sorted(dict.fromkeys(t.object for t in trials), key=_natural)
        subjects = sorted(dict.fromkeys(t.subject for t in trials), key=_natural)
        files["figure"] = write_trials_figure(
            out / "trials_gsr_agt.png",
            po,
            ps,
            objects,
            subjects,
            methods,
            title="GSR and AGT per object and per subject",
        )
    return TrialsAnalysis(trials=trials, summary=summ, files=files, paired=paired)
