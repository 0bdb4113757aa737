"""The fixation edge trim: how long saccade artefacts reach into fixations, estimated from the pupil."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from byogg.cogload.ivt import runs_of
from byogg.cogload.pupil.config import PupilConfig
from byogg.cogload.pupil.results import EdgeTrim

__all__ = ["estimate_edge_trim"]


def _trim_bins(devs: list[list[float]], abs_tol: float, min_n: int) -> tuple[int, list[float]]:
    """Bins to trim: the first bin from which three consecutive bins are clean."""
    med, bad = [], []
    for d in devs:
        a = np.asarray(d, dtype=np.float64)
        if len(a) < min_n:
            med.append(float("nan"))
            bad.append(False)
            continue
        m = float(np.median(a))
        se = 1.2533 * float(np.std(a)) / np.sqrt(len(a))
        med.append(m)
        bad.append(abs(m) > max(abs_tol, 3.0 * se))
    k = 0
    while k < len(bad) and any(bad[k : k + 3]):
        k += 1
    return k, med


def estimate_edge_trim(
    items: Sequence[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]],
    cfg: PupilConfig,
    *,
    abs_tol_frac: float = 0.002,
    min_fixations: int = 20,
) -> EdgeTrim:
    """Estimate how long saccade artefacts reach into fixations, from the pupil itself.

    For every fixation, the pupil at the k-th sample after its onset (and before its offset)
    is compared with the median pupil of that recording and eye (over fixation samples away
    from blinks). Averaged (median) over all fixations, the deviation is zero where the signal
    is clean; the trim is the first sample offset from which three consecutive offsets deviate
    by less than ``max(abs_tol_frac, 3 standard errors)``, at most ``cfg.max_edge_trim_s``.

    Args:
        items: per recording and eye: ``(t_s, pupil_mm, fixation, used)``, where ``used`` is the
            :func:`usable_pupil_mask` ``used`` mask without edge trim.
        cfg: ``max_edge_trim_s`` is the longest trim considered.
        abs_tol_frac: smallest deviation (fraction of the level) that counts as an artefact.
        min_fixations: offsets seen in fewer fixations are not judged.

    Returns:
        The trim and the profiles it was read from.
    """
    dts = [float(np.median(np.diff(t))) for t, *_ in items if len(t) > 1]
    if not dts:
        return EdgeTrim(start_s=0.0, end_s=0.0, estimated=True)
    dt = float(np.median(dts))
    nb = max(1, int(round(cfg.max_edge_trim_s / dt)))
    runs = [runs_of(fix) for _, _, fix, _ in items]
    ks = ke = 0
    ms: list[float] = []
    me: list[float] = []
    n_fix = 0
    for _ in range(6):  # the level is re-estimated without the trimmed samples until the trim settles
        start: list[list[float]] = [[] for _ in range(nb + 3)]
        end: list[list[float]] = [[] for _ in range(nb + 3)]
        n_fix = 0
        for (_, p, _, used), rr in zip(items, runs, strict=True):
            if not used.any():
                continue
            core = used.copy()
            for s, e in rr:
                core[s : min(e, s + ks)] = False
                core[max(s, e - ke) : e] = False
            level = float(np.median(p[core] if core.any() else p[used]))
            dev = p / level - 1.0
            for s, e in rr:
                n_fix += 1
                for k in range(min(nb + 3, e - s)):
                    # an onset profile sample must not lie in the offset trim, and vice versa
                    if used[s + k] and s + k < e - ke:
                        start[k].append(float(dev[s + k]))
                    if used[e - 1 - k] and e - 1 - k >= s + ks:
                        end[k].append(float(dev[e - 1 - k]))
        ks_new, ms = _trim_bins(start, abs_tol_frac, min_fixations)
        ke_new, me = _trim_bins(end, abs_tol_frac, min_fixations)
        ks_new, ke_new = min(ks_new, nb), min(ke_new, nb)
        if (ks_new, ke_new) == (ks, ke):
            break
        ks, ke = ks_new, ke_new
    pct = lambda v: tuple(round(100.0 * x, 3) if np.isfinite(x) else float("nan") for x in v[:nb])  # noqa: E731
    return EdgeTrim(
        start_s=ks * dt,
        end_s=ke * dt,
        estimated=True,
        profile_start_pct=pct(ms),
        profile_end_pct=pct(me),
        n_profiles=n_fix,
    )
