"""Per-subject summaries and method-vs-method tests of the normalised pupil diameter.

Tests are two-sided Mann-Whitney U tests (``scipy.stats.mannwhitneyu``, exact p-values for
small samples without ties, the normal approximation otherwise) on the trial values of two
methods of the same subject and eye. The effect size is the rank-biserial correlation
``r = 2 U_a / (n_a n_b) - 1`` (Kerby 2014), where ``U_a`` is the U statistic of method a:
``r = P(a > b) - P(a < b)`` over all pairs of trials, in [-1, 1], positive when method a's
pupil tends to be larger. Within a subject the % values are the mm values times one constant,
so the test and the effect size are the same on either; they are computed on the mm values,
which also works for a subject without baseline trials. p-values are also given Holm-corrected
over the comparisons of each subject and eye.

Every summary and test names the trials it rests on (those with a value for that eye) and,
given the skipped rows, how many of the condition's trial-table rows that is and why the others
have no value; :func:`condition_warnings` flags a condition most of whose trials have none.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.cogload.pupil import SkippedTrial, TrialPupil, method_key

__all__ = ["MannWhitney", "MethodSummary", "MethodComparison", "mann_whitney", "holm", "summarise_methods",
           "compare_methods", "condition_warnings"]


@dataclass(frozen=True, slots=True)
class MannWhitney:
    """Result of :func:`mann_whitney`.

    Attributes:
        u: U statistic of the first sample.
        p_value: two-sided p-value.
        rank_biserial_r: ``2 u / (n_a n_b) - 1``.
        n_a: size of the first sample.
        n_b: size of the second sample.
    """

    u: float
    p_value: float
    rank_biserial_r: float
    n_a: int
    n_b: int


def mann_whitney(a: NDArray[np.float64], b: NDArray[np.float64]) -> MannWhitney:
    """Two-sided Mann-Whitney U test with the rank-biserial effect size (NaNs ignored).

    Example:
        >>> r = mann_whitney(np.array([5.0, 6.0, 7.0]), np.array([1.0, 2.0, 3.0]))
        >>> r.u, r.rank_biserial_r
        (9.0, 1.0)
    """
    # scipy.stats is imported here, not at the top: it is slow to import (longer than byogg), and every
    # `byogg` command imports this module through the `analyze` command.
    from scipy.stats import mannwhitneyu

    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if len(a) == 0 or len(b) == 0:
        return MannWhitney(float("nan"), float("nan"), float("nan"), len(a), len(b))
    res = mannwhitneyu(a, b, alternative="two-sided")
    u = float(res.statistic)
    return MannWhitney(u, float(res.pvalue), 2.0 * u / (len(a) * len(b)) - 1.0, len(a), len(b))


def holm(p: Sequence[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values (NaN entries stay NaN and do not count).

    Example:
        >>> [round(v, 3) for v in holm([0.01, 0.04, 0.03])]
        [0.03, 0.06, 0.06]
    """
    p = np.asarray(p, dtype=np.float64)
    out = np.full(len(p), np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    m = len(ok)
    if m == 0:
        return out.tolist()
    order = ok[np.argsort(p[ok], kind="stable")]
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return out.tolist()


@dataclass(frozen=True, slots=True, kw_only=True)
class MethodSummary:
    """Distribution of one subject's trials under one method, one eye.

    Attributes:
        subject: subject id.
        method: method name.
        eye: ``left`` or ``right``.
        n_trials: trials with a value.
        mean_pct: mean of the trial % values (NaN without baseline).
        sd_pct: sample standard deviation of the % values.
        median_pct: median % value.
        q1_pct: first quartile.
        q3_pct: third quartile.
        mean_mm: mean of the trial values in millimetres.
        n_trials_in_table: the condition's trial-table rows (analysed or skipped).
        n_without_value: rows without a value for this eye (``n_trials_in_table - n_trials``).
        why_without_value: why, counted: the step that took most samples of a trial
            (``edge_trim``, ``not_fixation``, ...) or ``skipped: <reason>``.
        trials: the trials the numbers rest on (ids with a value, space-separated).
    """

    subject: str
    method: str
    eye: str
    n_trials: int
    mean_pct: float
    sd_pct: float
    median_pct: float
    q1_pct: float
    q3_pct: float
    mean_mm: float
    n_trials_in_table: int = 0
    n_without_value: int = 0
    why_without_value: str = ""
    trials: str = ""


@dataclass(frozen=True, slots=True, kw_only=True)
class MethodComparison:
    """Mann-Whitney U test of method a vs method b for one subject and eye.

    Attributes:
        subject: subject id.
        eye: ``left`` or ``right``.
        method_a: first method.
        method_b: second method.
        n_a: trials of a with a value.
        n_b: trials of b with a value.
        median_a_pct: median % of a (NaN without baseline).
        median_b_pct: median % of b.
        u_statistic: U of method a.
        p_value: two-sided p-value.
        p_holm: Holm-adjusted over the subject's comparisons for this eye.
        rank_biserial_r: effect size, positive when a's pupil tends to be larger.
        note: why a test could not be made, or that a side rests on at most half of its trials.
        trials_a: the trials of a the test rests on (ids, space-separated).
        trials_b: the trials of b.
    """

    subject: str
    eye: str
    method_a: str
    method_b: str
    n_a: int
    n_b: int
    median_a_pct: float
    median_b_pct: float
    u_statistic: float
    p_value: float
    p_holm: float
    rank_biserial_r: float
    note: str = ""
    trials_a: str = ""
    trials_b: str = ""


def _order_methods(methods: Sequence[str], baseline: str | None) -> list[str]:
    ms = sorted(set(methods), key=lambda m: (baseline is None or method_key(m) != method_key(baseline), m))
    return ms


def _values(trials: Sequence[TrialPupil], eye: str, unit: str) -> NDArray[np.float64]:
    if unit == "pct":
        return np.array([t.pd_left_pct if eye == "left" else t.pd_right_pct for t in trials], dtype=np.float64)
    return np.array([getattr(t, eye).mm for t in trials], dtype=np.float64)


def _group(trials: Sequence[TrialPupil]) -> dict[str, dict[str, list[TrialPupil]]]:
    g: dict[str, dict[str, list[TrialPupil]]] = {}
    for t in trials:
        g.setdefault(t.spec.subject, {}).setdefault(t.spec.method, []).append(t)
    return g


def _skipped_by(skipped: Sequence[SkippedTrial]) -> dict[tuple[str, str], list[SkippedTrial]]:
    g: dict[tuple[str, str], list[SkippedTrial]] = {}
    for s in skipped:
        g.setdefault((s.spec.subject, s.spec.method), []).append(s)
    return g


def _with_value(trials: Sequence[TrialPupil], eye: str) -> list[TrialPupil]:
    return [t for t in trials if np.isfinite(getattr(t, eye).mm)]


def _why(trials: Sequence[TrialPupil], skipped: Sequence[SkippedTrial], eye: str) -> str:
    """``"2 edge_trim, 1 skipped: recording 'x' not found"``: why the condition's other trials have no value."""
    why: dict[str, int] = {}
    for t in trials:
        e = getattr(t, eye)
        if not np.isfinite(e.mm):
            why[e.no_value_reason or "no value"] = why.get(e.no_value_reason or "no value", 0) + 1
    for s in skipped:
        why[f"skipped: {s.reason}"] = why.get(f"skipped: {s.reason}", 0) + 1
    return "; ".join(f"{n} {k}" for k, n in sorted(why.items(), key=lambda kv: -kv[1]))


def _ids(trials: Sequence[TrialPupil]) -> str:
    return " ".join(t.spec.trial for t in trials)


def summarise_methods(
    trials: Sequence[TrialPupil], baseline: str | None = None, skipped: Sequence[SkippedTrial] = ()
) -> list[MethodSummary]:
    """Per subject, method and eye: n, mean, SD, median and quartiles of the trial % values.

    Args:
        trials: analysed trials (normalised).
        baseline: the baseline method (listed first).
        skipped: trial-table rows that could not be analysed: counted in ``n_trials_in_table``
            and ``why_without_value``.
    """
    out = []
    nan = float("nan")
    sk = _skipped_by(skipped)
    groups = _group(trials)
    for (subj, m) in sk:
        groups.setdefault(subj, {}).setdefault(m, [])
    for subj, by_m in groups.items():
        for m in _order_methods(list(by_m), baseline):
            ts, skm = by_m[m], sk.get((subj, m), [])
            for eye in ("left", "right"):
                pct = _values(ts, eye, "pct")
                mm = _values(ts, eye, "mm")
                ok_mm = mm[np.isfinite(mm)]
                ok = pct[np.isfinite(pct)]
                out.append(MethodSummary(
                    subject=subj, method=m, eye=eye, n_trials=int(len(ok_mm)),
                    mean_pct=float(ok.mean()) if len(ok) else nan,
                    sd_pct=float(ok.std(ddof=1)) if len(ok) > 1 else nan,
                    median_pct=float(np.median(ok)) if len(ok) else nan,
                    q1_pct=float(np.percentile(ok, 25)) if len(ok) else nan,
                    q3_pct=float(np.percentile(ok, 75)) if len(ok) else nan,
                    mean_mm=float(ok_mm.mean()) if len(ok_mm) else nan,
                    n_trials_in_table=len(ts) + len(skm),
                    n_without_value=len(ts) + len(skm) - int(len(ok_mm)),
                    why_without_value=_why(ts, skm, eye),
                    trials=_ids(_with_value(ts, eye)),
                ))
    return out


def compare_methods(
    trials: Sequence[TrialPupil], baseline: str | None = None, skipped: Sequence[SkippedTrial] = ()
) -> list[MethodComparison]:
    """Every pair of methods within each subject and eye (baseline first, then by name).

    Each test names the trials it rests on (``trials_a``, ``trials_b``); its ``note`` says when a
    side rests on at most half of that method's trial-table rows (``skipped`` counts too).
    """
    out: list[MethodComparison] = []
    nan = float("nan")
    sk = _skipped_by(skipped)
    for subj, by_m in _group(trials).items():
        methods = _order_methods(list(by_m), baseline)
        for eye in ("left", "right"):
            rows = []
            for ma, mb in itertools.combinations(methods, 2):
                a, b = _values(by_m[ma], eye, "mm"), _values(by_m[mb], eye, "mm")
                pa, pb = _values(by_m[ma], eye, "pct"), _values(by_m[mb], eye, "pct")
                r = mann_whitney(a, b)
                notes = [] if r.n_a and r.n_b else ["no trial values for one of the methods"]
                for m, k in ((ma, r.n_a), (mb, r.n_b)):
                    total = len(by_m[m]) + len(sk.get((subj, m), []))
                    if 0 < k and 2 * k <= total:
                        notes.append(f"{m} rests on {k} of {total} trials")
                med = lambda v: float(np.median(v[np.isfinite(v)])) if np.isfinite(v).any() else nan  # noqa: E731
                rows.append(dict(subject=subj, eye=eye, method_a=ma, method_b=mb, n_a=r.n_a, n_b=r.n_b,
                                 median_a_pct=med(pa), median_b_pct=med(pb), u_statistic=r.u, p_value=r.p_value,
                                 rank_biserial_r=r.rank_biserial_r, note="; ".join(notes),
                                 trials_a=_ids(_with_value(by_m[ma], eye)), trials_b=_ids(_with_value(by_m[mb], eye))))
            adj = holm([row["p_value"] for row in rows])
            out.extend(MethodComparison(p_holm=p, **row) for row, p in zip(rows, adj, strict=True))
    return out


def condition_warnings(
    summaries: Sequence[MethodSummary], *, max_missing_frac: float = 0.5
) -> list[str]:
    """One warning per subject and method most of whose trials have no value for an eye.

    Args:
        summaries: :func:`summarise_methods` rows (made with the skipped rows).
        max_missing_frac: a condition warns when more than this fraction of its trial-table rows
            have no value.

    Returns:
        ``"S1/cc-ssc: 11 of 12 trials have no left-eye value (9 edge_trim; 2 skipped: ...); its
        numbers rest on trial 3"``; one line without the eye when both eyes agree.
    """
    by: dict[tuple[str, str], list[MethodSummary]] = {}
    for s in summaries:
        if s.n_trials_in_table and s.n_without_value > max_missing_frac * s.n_trials_in_table:
            by.setdefault((s.subject, s.method), []).append(s)
    out = []
    for (subj, m), ss in by.items():
        same = len(ss) == 2 and (ss[0].n_without_value, ss[0].trials) == (ss[1].n_without_value, ss[1].trials)
        for s in ss[:1] if same else ss:
            what = "value" if same else f"{s.eye}-eye value"
            rest = f"trial{'s' if s.n_trials != 1 else ''} {s.trials}" if s.trials else "no trial"
            out.append(f"{subj}/{m}: {s.n_without_value} of {s.n_trials_in_table} trials have no {what} "
                       f"({s.why_without_value}); its numbers rest on {rest}")
    return out
