"""The fixation edge trim: how long saccade artefacts reach into fixations, and how much of each fixation it takes.

Two parts:

- :func:`estimate_edge_trim` measures, on the study's own data, how many samples after a
  fixation's onset (and before its offset) the pupil still deviates from the same fixation's
  middle. Only fixations long enough to have a middle beyond the longest trim considered take
  part, and each is compared with itself, so neither the mix of short and long fixations nor
  slow pupil drift or the gaze-dependent foreshortening (one level per fixation) moves the
  estimate.
- :func:`fixation_trims` applies a trim to every fixation of a recording, bounded so that it
  takes at most ``max_edge_trim_frac`` of each fixation's samples and keeps at least
  ``min_fixation_samples_kept`` of them: a study whose fixations are shorter than the
  artefacts keeps the least affected samples of each fixation instead of none.

Written here (no library estimates this); pure numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.cogload.ivt import runs_of
from byogg.cogload.pupil.config import PupilConfig
from byogg.cogload.pupil.results import EdgeTrim

__all__ = ["FixationTrims", "bounded_trim_samples", "estimate_edge_trim", "fixation_trims"]

_GUARD_BINS = 3  # offsets judged beyond the longest trim: the trim ends where three in a row are clean
_MIN_MIDDLE = 3  # usable samples a fixation's middle needs to serve as its own reference


@dataclass(frozen=True, slots=True)
class FixationTrims:
    """The trim applied to every fixation of a recording.

    Attributes:
        runs: (F, 2) int, ``[start, stop)`` sample indices of the fixations.
        start_n: (F,) samples trimmed after each onset.
        end_n: (F,) samples trimmed before each offset.
        bounded: (F,) bool, the bound reduced this fixation's trim.
        dt_s: the recording's nominal sample interval, seconds.
    """

    runs: NDArray[np.int64]
    start_n: NDArray[np.int64]
    end_n: NDArray[np.int64]
    bounded: NDArray[np.bool_]
    dt_s: float

    def mask(self, n: int) -> NDArray[np.bool_]:
        """(n,) bool: the samples the trim takes."""
        m = np.zeros(n, dtype=bool)
        for (s, e), a, b in zip(self.runs, self.start_n, self.end_n, strict=True):
            m[s : s + a] = True
            m[e - b : e] = True
        return m


def bounded_trim_samples(
    n: NDArray[np.int64], want_start: NDArray[np.int64], want_end: NDArray[np.int64], cfg: PupilConfig
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The trim of fixations of ``n`` samples, bounded by the fixation's length.

    A fixation keeps at least ``max(min_fixation_samples_kept, ceil((1 - max_edge_trim_frac) n))``
    samples (all of them when it has fewer). Where the wanted trims leave fewer, the samples the
    fixation may lose are shared between its ends in proportion to the wanted trims.

    Args:
        n: (F,) samples per fixation.
        want_start: (F,) samples wanted off each onset.
        want_end: (F,) samples wanted off each offset.
        cfg: ``max_edge_trim_frac`` and ``min_fixation_samples_kept``.

    Returns:
        (start, end): (F,) samples trimmed at each end.

    Example:
        >>> a, b = bounded_trim_samples(np.array([6, 14, 60]), np.array([15, 15, 15]), np.array([0, 0, 0]),
        ...                             PupilConfig())
        >>> a.tolist(), b.tolist()
        ([3, 7, 15], [0, 0, 0])
    """
    n = np.asarray(n, dtype=np.int64)
    ws = np.minimum(np.asarray(want_start, dtype=np.int64), n)
    we = np.minimum(np.asarray(want_end, dtype=np.int64), n)
    keep = np.maximum(cfg.min_fixation_samples_kept, np.ceil((1.0 - cfg.max_edge_trim_frac) * n - 1e-9))
    avail = n - np.minimum(n, keep.astype(np.int64))
    want = ws + we
    over = want > avail
    safe = np.where(want > 0, want, 1)
    a = np.where(over, (avail * ws) // safe, ws)
    b = np.where(over, avail - a, we)
    return a.astype(np.int64), b.astype(np.int64)


def fixation_trims(
    t_s: NDArray[np.float64], fixation: NDArray[np.bool_], trim_s: tuple[float, float], cfg: PupilConfig
) -> FixationTrims:
    """The bounded trim of every fixation of a recording.

    The wanted trim of a fixation is its samples less than ``trim_s[0]`` after its first sample
    (more than ``trim_s[1]`` before its last one); :func:`bounded_trim_samples` bounds it.

    Args:
        t_s: (N,) seconds.
        fixation: (N,) bool.
        trim_s: (start, end) wanted trim, seconds.
        cfg: the bound.
    """
    t = np.asarray(t_s, dtype=np.float64)
    runs = runs_of(np.asarray(fixation, dtype=bool)).reshape(-1, 2)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else float("nan")
    ts, te = trim_s
    ws = np.zeros(len(runs), dtype=np.int64)
    we = np.zeros(len(runs), dtype=np.int64)
    if ts > 0 or te > 0:
        for i, (s, e) in enumerate(runs):
            seg = t[s:e]
            ws[i] = int(np.count_nonzero(seg < seg[0] + ts - 1e-9))
            we[i] = int(np.count_nonzero(seg > seg[-1] - te + 1e-9))
    n = runs[:, 1] - runs[:, 0]
    a, b = bounded_trim_samples(n, ws, we, cfg)
    return FixationTrims(runs=runs, start_n=a, end_n=b, bounded=(a < np.minimum(ws, n)) | (b < np.minimum(we, n)),
                         dt_s=dt)


def _judge(devs: list[list[float]], abs_tol: float, min_n: int) -> tuple[int, list[float], list[int]]:
    """Offsets to trim (the first offset from which three in a row are clean), medians and counts per offset."""
    med: list[float] = []
    cnt: list[int] = []
    bad: list[bool] = []
    for d in devs:
        a = np.asarray(d, dtype=np.float64)
        cnt.append(len(a))
        if len(a) < min_n:
            med.append(float("nan"))
            bad.append(False)
            continue
        m = float(np.median(a))
        spread = 1.4826 * float(np.median(np.abs(a - m)))  # robust SD (MAD)
        se = 1.2533 * spread / math.sqrt(len(a))  # standard error of a median
        med.append(m)
        bad.append(abs(m) > max(abs_tol, 3.0 * se))
    k = 0
    while k < len(bad) and any(bad[k : k + _GUARD_BINS]):
        k += 1
    return k, med, cnt


def estimate_edge_trim(
    items: Sequence[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]],
    cfg: PupilConfig,
    *,
    abs_tol_frac: float = 0.002,
    min_fixations: int = 20,
) -> EdgeTrim:
    """Estimate how long saccade artefacts reach into fixations, from the pupil itself.

    With ``K = floor(max_edge_trim_s / dt)`` (the longest trim considered, in samples), only
    fixations of at least ``2 (K + 3) + 3`` samples take part: each is its own reference, the
    median of its usable samples more than ``K + 3`` from both ends (its middle). The deviation
    ``pupil / middle - 1`` of the k-th sample after the onset (before the offset), medianed over
    every such fixation and eye, is zero where the signal is clean. The trim is the first offset
    from which three consecutive offsets deviate by less than ``max(abs_tol_frac, 3 standard
    errors)`` (standard error of the median from the MAD), at most ``K`` samples.

    Args:
        items: per recording and eye: ``(t_s, pupil_mm, fixation, used)``, where ``used`` is the
            :func:`usable_pupil_mask` ``used`` mask without edge trim.
        cfg: ``max_edge_trim_s`` is the longest trim considered.
        abs_tol_frac: smallest deviation (fraction of the level) that counts as an artefact.
        min_fixations: offsets seen in fewer fixation-eye pairs are not judged; with fewer long
            fixations than this the trim is 0 and ``note`` says why.

    Returns:
        The trim, the profiles it was read from and how many fixation-eye pairs they rest on.
    """
    dts = [float(np.median(np.diff(t))) for t, *_ in items if len(t) > 1]
    if not dts:
        return EdgeTrim(start_s=0.0, end_s=0.0, estimated=True, note="no recording with samples to estimate it from")
    dt = float(np.median(dts))
    nb = max(1, int(math.floor(cfg.max_edge_trim_s / dt + 1e-6)))
    zone = nb + _GUARD_BINS
    min_len = 2 * zone + _MIN_MIDDLE
    start: list[list[float]] = [[] for _ in range(zone)]
    end: list[list[float]] = [[] for _ in range(zone)]
    n_fix = n_long = 0
    for _, p, fix, used in items:
        for s, e in runs_of(fix):
            n_fix += 1
            if e - s < min_len:
                continue
            mid = used[s + zone : e - zone]
            if np.count_nonzero(mid) < _MIN_MIDDLE:
                continue
            n_long += 1
            ref = float(np.median(p[s + zone : e - zone][mid]))
            for k in range(zone):
                if used[s + k]:
                    start[k].append(float(p[s + k] / ref - 1.0))
                if used[e - 1 - k]:
                    end[k].append(float(p[e - 1 - k] / ref - 1.0))
    min_fix_s = min_len * dt
    if n_long < min_fixations:
        return EdgeTrim(
            start_s=0.0, end_s=0.0, estimated=True, n_profiles=n_long, n_fixations=n_fix, min_fixation_s=min_fix_s,
            dt_s=dt,
            note=f"not estimated: {n_long} fixation-eye pairs of at least {1e3 * min_fix_s:.0f} ms "
                 f"(needs {min_fixations}); no trim applied (--edge-trim SECONDS sets one)",
        )
    ks, ms, cs = _judge(start, abs_tol_frac, min_fixations)
    ke, me, ce = _judge(end, abs_tol_frac, min_fixations)
    pct = lambda v: tuple(round(100.0 * x, 3) if np.isfinite(x) else float("nan") for x in v)  # noqa: E731
    return EdgeTrim(
        start_s=min(ks, nb) * dt,
        end_s=min(ke, nb) * dt,
        estimated=True,
        profile_start_pct=pct(ms),
        profile_end_pct=pct(me),
        n_profiles=n_long,
        n_fixations=n_fix,
        min_fixation_s=min_fix_s,
        dt_s=dt,
        note="at the longest trim considered (--max-edge-trim-s): artefacts may last longer"
        if max(ks, ke) >= nb else "",
    )
