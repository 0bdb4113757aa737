"""Per-subject pupil-dilation figure in the style of the paper's Fig. 5.

For every subject: a scatter of left vs right pupil diameter (% of that subject's baseline
method), one point per trial, one colour per method, with each method's covariance ellipse
(``ellipse_coverage`` of a 2-D normal, 68 % by default) and mean; above and to the right, the
per-method distributions of the left and right values (Gaussian kernel density, or the single
values when there are fewer than three). The background darkens towards the upper right
(larger pupils, more cognitive effort, as in the paper); dashed lines mark 100 % (the baseline).
Each subject's title counts, per method, the trials drawn (those with a % value for both eyes)
and, given the trial table's counts, of how many; a method none of whose trials has a value is
named in the panel.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from byogg.cogload.pupil import TrialPupil, method_key

__all__ = ["covariance_ellipse", "write_pupil_figure"]


def covariance_ellipse(xy: NDArray[np.float64], coverage: float = 0.68) -> tuple[NDArray[np.float64], float, float, float]:
    """Centre, width, height (full axes) and angle (deg) of the covariance ellipse of 2-D points.

    The ellipse holds ``coverage`` of a 2-D normal with the points' mean and covariance
    (axis half-length ``sqrt(chi2_2(coverage) * eigenvalue)``).

    Args:
        xy: (N, 2) points, N >= 2.
        coverage: probability mass inside, in (0, 1).

    Example:
        >>> c, w, h, a = covariance_ellipse(np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0], [2.0, 2.0]]))
        >>> c.tolist(), round(w, 3) == round(h, 3)
        ([1.0, 1.0], True)
    """
    xy = np.asarray(xy, dtype=np.float64)
    c = xy.mean(axis=0)
    cov = np.cov(xy, rowvar=False) if len(xy) > 1 else np.zeros((2, 2))
    vals, vecs = np.linalg.eigh(cov)
    vals = np.clip(vals, 0.0, None)
    k2 = -2.0 * math.log(1.0 - coverage)  # chi-square quantile with 2 degrees of freedom
    w, h = 2.0 * np.sqrt(k2 * vals[::-1])
    ang = math.degrees(math.atan2(vecs[1, -1], vecs[0, -1]))
    return c, float(w), float(h), ang


def _kde(v: NDArray[np.float64], grid: NDArray[np.float64]) -> NDArray[np.float64] | None:
    if len(v) < 3 or np.std(v) < 1e-9:
        return None
    from scipy.stats import gaussian_kde  # scipy.stats costs ~0.7 s to import: only when a figure is drawn

    return gaussian_kde(v)(grid)


def write_pupil_figure(
    path: str | Path,
    trials: Sequence[TrialPupil],
    *,
    baseline: str = "real-hand",
    include_baseline: bool = False,
    ellipse_coverage: float = 0.68,
    max_columns: int = 3,
    dpi: int = 130,
    trials_in_table: Mapping[tuple[str, str], int] | None = None,
) -> Path:
    """Write the per-subject figure (PNG, or any format matplotlib knows from the suffix).

    Args:
        path: output file.
        trials: normalised trials (``pd_left_pct`` / ``pd_right_pct``).
        baseline: the baseline method (left out unless ``include_baseline``).
        include_baseline: also draw the baseline trials.
        ellipse_coverage: probability mass of the covariance ellipses.
        max_columns: subjects per row.
        dpi: resolution.
        trials_in_table: (subject, method) -> the trial table's rows of that condition (analysed or
            skipped); given, the titles read "drawn/rows" and list methods without any value.

    Returns:
        The path written.
    """
    # matplotlib (and its Agg backend) is loaded only to draw: it costs ~0.4 s, which commands that draw nothing skip
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Ellipse

    path = Path(path)
    bkey = method_key(baseline)
    table = dict(trials_in_table or {})
    subjects = list(dict.fromkeys([t.spec.subject for t in trials] + [s for s, _ in table]))
    first_seen = {m: i for i, m in enumerate(dict.fromkeys([t.spec.method for t in trials] + [m for _, m in table]))}
    methods_all = sorted(first_seen, key=lambda m: (method_key(m) != bkey, first_seen[m]))
    cmap = plt.get_cmap("tab10")
    colour = {m: ("0.45" if method_key(m) == bkey else cmap(i % 10)) for i, m in enumerate(
        [m for m in methods_all if method_key(m) != bkey])}
    for m in methods_all:
        colour.setdefault(m, "0.45")
    ns = max(1, len(subjects))
    ncol = min(max_columns, ns)
    nrow = math.ceil(ns / ncol)
    fig = plt.figure(figsize=(4.6 * ncol, 4.6 * nrow), dpi=dpi)
    outer = fig.add_gridspec(nrow, ncol, wspace=0.32, hspace=0.38)
    legend_done = False
    if not subjects:
        fig.text(0.5, 0.5, "no trials to plot", ha="center", va="center")
    for si, subj in enumerate(subjects):
        st = [t for t in trials if t.spec.subject == subj
              and (include_baseline or method_key(t.spec.method) != bkey)]
        shown = [m for m in methods_all if include_baseline or method_key(m) != bkey]
        rows = {m: table[(subj, m)] for m in shown if (subj, m) in table}
        ax, drawn = _draw_subject(fig, outer[si // ncol, si % ncol], subj, st, methods_all, colour,
                                  baseline=baseline, has_trials=any(t.spec.subject == subj for t in trials),
                                  ellipse_coverage=ellipse_coverage, ellipse_cls=Ellipse, rows=rows)
        if drawn and not legend_done:
            ax.legend(loc="lower right", fontsize=7, framealpha=0.85)
            legend_done = True
    fig.suptitle(f"Pupil diameter on fixations, % of each subject's {baseline} trials "
                 f"(ellipses: {100 * ellipse_coverage:.0f}% covariance, X: mean)", fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path


def _draw_subject(
    fig: Any,
    cell: Any,
    subj: str,
    st: Sequence[TrialPupil],
    methods_all: Sequence[str],
    colour: dict[str, Any],
    *,
    baseline: str,
    has_trials: bool,
    ellipse_coverage: float,
    ellipse_cls: Any,
    rows: Mapping[str, int] | None = None,
) -> tuple[Any, bool]:
    """One subject's panel in ``cell`` of the figure's grid: the left/right scatter and its two margins.

    ``rows``: method -> the trial table's rows of this subject and method (titles read "drawn/rows").

    Returns:
        The scatter's axes, and whether any method had points to draw.
    """
    g = cell.subgridspec(2, 2, width_ratios=(4, 1), height_ratios=(1, 4), wspace=0.05, hspace=0.05)
    ax = fig.add_subplot(g[1, 0])
    axt = fig.add_subplot(g[0, 0], sharex=ax)
    axr = fig.add_subplot(g[1, 1], sharey=ax)
    axt.axis("off")
    axr.axis("off")
    pts = {m: np.array([[t.pd_left_pct, t.pd_right_pct] for t in st if t.spec.method == m], dtype=np.float64)
           for m in methods_all}
    pts = {m: p[np.isfinite(p).all(axis=1)] if len(p) else p.reshape(0, 2) for m, p in pts.items()}
    pts = {m: p for m, p in pts.items() if len(p)}
    allp = np.concatenate(list(pts.values())) if pts else np.zeros((0, 2))
    if len(allp):
        lo = min(allp.min(), 100.0)
        hi = max(allp.max(), 100.0)
        pad = max(3.0, 0.12 * (hi - lo))
        lo, hi = lo - pad, hi + pad
    else:
        lo, hi = 80.0, 120.0
    grid = np.linspace(lo, hi, 200)
    # background: effort grows towards the upper right
    gx, gy = np.meshgrid(grid, grid)
    ax.imshow((gx + gy), extent=(lo, hi, lo, hi), origin="lower", cmap="Greys", alpha=0.3,
              aspect="auto", zorder=0)
    ax.axvline(100.0, color="0.4", ls="--", lw=0.8, zorder=1)
    ax.axhline(100.0, color="0.4", ls="--", lw=0.8, zorder=1)
    rows = dict(rows or {})
    n_txt = []
    for m, p in pts.items():
        _draw_method(ax, axt, axr, p, colour[m], m, grid, ellipse_coverage, ellipse_cls)
        n_txt.append(f"{m} {len(p)}" + (f"/{rows[m]}" if m in rows else ""))
    no_baseline = not pts and any(np.isfinite(t.left.mm) or np.isfinite(t.right.mm) for t in st)
    empty = [] if no_baseline else [m for m in methods_all if m in rows and m not in pts]
    n_txt += [f"{m} 0/{rows[m]}" for m in empty]
    for k, m in enumerate(empty):
        ax.text(0.02, 0.02 + 0.06 * k, f"no value: {m}", transform=ax.transAxes, ha="left",
                va="bottom", fontsize=8, color=colour[m], fontweight="bold")
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel(f"PD left [% of {baseline}]")
    ax.set_ylabel(f"PD right [% of {baseline}]")
    ax.text(0.98, 0.98, "more effort", transform=ax.transAxes, ha="right", va="top", fontsize=7, color="0.35")
    if not pts and not empty:  # no baseline (mm values only) or no trials
        ax.text(0.5, 0.5, f"no '{baseline}' baseline:\nno % values" if has_trials else "no trials",
                transform=ax.transAxes, ha="center", va="center", fontsize=9)
    label = "trials with a value" if rows else "trials"
    axt.set_title(f"{subj}" + (f"  ({label}: {', '.join(n_txt)})" if n_txt else ""), fontsize=9)
    return ax, bool(pts)


def _draw_method(
    ax: Any,
    axt: Any,
    axr: Any,
    p: NDArray[np.float64],
    col: Any,
    m: str,
    grid: NDArray[np.float64],
    ellipse_coverage: float,
    ellipse_cls: Any,
) -> None:
    """One method's (N, 2) left/right points ``p``: scatter, covariance ellipse, mean, margin densities."""
    ax.scatter(p[:, 0], p[:, 1], s=22, color=col, edgecolor="white", linewidth=0.5, zorder=3, label=f"{m}")
    if len(p) >= 3:
        c, w, h, a = covariance_ellipse(p, ellipse_coverage)
        ax.add_patch(ellipse_cls(tuple(c), w, h, angle=a, facecolor=col, alpha=0.18, edgecolor=col, lw=1.4,
                                 zorder=2))
    ax.scatter([p[:, 0].mean()], [p[:, 1].mean()], marker="X", s=70, color=col, edgecolor="black",
               linewidth=0.6, zorder=4)
    for k, axm in ((0, axt), (1, axr)):
        dens = _kde(p[:, k], grid)
        if dens is None:
            for v in p[:, k]:
                (axm.axvline if k == 0 else axm.axhline)(v, color=col, lw=1.2)
        elif k == 0:
            axm.fill_between(grid, dens, color=col, alpha=0.3)
            axm.plot(grid, dens, color=col, lw=1.2)
        else:
            axm.fill_betweenx(grid, dens, color=col, alpha=0.3)
            axm.plot(dens, grid, color=col, lw=1.2)
