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
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.cogload.pupil import TrialPupil, method_key

__all__ = ["MannWhitney", "MethodSummary", "MethodComparison", "mann_whitney", "holm", "summarise_methods",
           "compare_methods"]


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
        note: why a test could not be made (empty otherwise).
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


def summarise_methods(trials: Sequence[TrialPupil], baseline: str | None = None) -> list[MethodSummary]:
    """Per subject, method and eye: n, mean, SD, median and quartiles of the trial % values."""
    out = []
    for subj, by_m in _group(trials).items():
        for m in _order_methods(list(by_m), baseline):
            for eye in ("left", "right"):
                pct = _values(by_m[m], eye, "pct")
                mm = _values(by_m[m], eye, "mm")
                ok_mm = mm[np.isfinite(mm)]
                ok = pct[np.isfinite(pct)]
                nan = float("nan")
                out.append(MethodSummary(
                    subject=subj, method=m, eye=eye, n_trials=int(len(ok_mm)),
                    mean_pct=float(ok.mean()) if len(ok) else nan,
                    sd_pct=float(ok.std(ddof=1)) if len(ok) > 1 else nan,
                    median_pct=float(np.median(ok)) if len(ok) else nan,
                    q1_pct=float(np.percentile(ok, 25)) if len(ok) else nan,
                    q3_pct=float(np.percentile(ok, 75)) if len(ok) else nan,
                    mean_mm=float(ok_mm.mean()) if len(ok_mm) else nan,
                ))
    return out


def compare_methods(trials: Sequence[TrialPupil], baseline: str | None = None) -> list[MethodComparison]:
    """Every pair of methods within each subject and eye (baseline first, then by name)."""
    out: list[MethodComparison] = []
    nan = float("nan")
    for subj, by_m in _group(trials).items():
        methods = _order_methods(list(by_m), baseline)
        for eye in ("left", "right"):
            rows = []
            for ma, mb in itertools.combinations(methods, 2):
                a, b = _values(by_m[ma], eye, "mm"), _values(by_m[mb], eye, "mm")
                pa, pb = _values(by_m[ma], eye, "pct"), _values(by_m[mb], eye, "pct")
                r = mann_whitney(a, b)
                note = "" if r.n_a and r.n_b else "no trial values for one of the methods"
                med = lambda v: float(np.median(v[np.isfinite(v)])) if np.isfinite(v).any() else nan  # noqa: E731
                rows.append(dict(subject=subj, eye=eye, method_a=ma, method_b=mb, n_a=r.n_a, n_b=r.n_b,
                                 median_a_pct=med(pa), median_b_pct=med(pb), u_statistic=r.u, p_value=r.p_value,
                                 rank_biserial_r=r.rank_biserial_r, note=note))
            adj = holm([row["p_value"] for row in rows])
            out.extend(MethodComparison(p_holm=p, **row) for row, p in zip(rows, adj, strict=True))
    return out
