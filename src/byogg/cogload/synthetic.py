"""Synthetic eye-tracking recordings with known truth, to test the pupil analysis.

A recording is a sequence of fixations (gaze jittering around a target) and saccades between
targets (minimum-jerk profiles, duration ``21 ms + 2.2 ms/deg``, the saccadic main sequence).
The true pupil diameter of each eye is a level with a slow fluctuation; the *measured* one
adds what a head-mounted tracker does to it:

- saccades change the measured diameter transiently (the pupil is seen foreshortened and
  blurred while the eye rotates): ``measured = true * (1 + saccade_artefact_frac * v / v_peak)``;
- blinks give empty samples (no data at all), and just before and after a blink the eyelid
  covers part of the pupil: the measured diameter drops by up to ``blink_edge_drop_frac`` and
  the gaze estimate is dragged downwards;
- one eye is lost now and then (its data missing), single samples drop out, and there is
  measurement noise on the pupil and on the gaze direction.

Methods that make the user switch gaze more have shorter fixations (``fixation_mean_s``),
hence more saccade artefacts: an analysis that ignores fixations is biased for them.

Directions are in a camera-like frame (x right, y down, z forward); yaw turns to +x, pitch
to +y. Everything is pure numpy and takes an explicit ``rng``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.cogload.pupil import method_key
from byogg.cogload.recording import GazeRecording, ReadReport, direction_from_angles
from byogg.validate import check_pair, check_positive, check_range

__all__ = [
    "SyntheticGazeConfig",
    "SyntheticRecording",
    "SyntheticTrial",
    "MethodProfile",
    "synthetic_recording",
    "make_synthetic_study",
    "study_truth_pct",
    "direction_from_angles",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class SyntheticGazeConfig:
    """Parameters of one synthetic recording.

    Attributes:
        sample_rate_hz: samples per second (Glasses 3: 50 or 100).
        duration_s: length.
        t0_s: first timestamp.
        pupil_left_mm: true left level.
        pupil_right_mm: true right level.
        pupil_fluctuation_frac: relative amplitude of a slow (0.05-0.2 Hz) true fluctuation.
        pupil_noise_mm: measurement noise (SD) of the pupil diameter.
        fixation_mean_s: mean fixation duration (gamma distributed, shape 3).
        fixation_min_s: shortest fixation.
        fixation_range_s: (shortest, longest) fixation, uniform; when given it replaces
            ``fixation_mean_s`` / ``fixation_min_s`` (None: gamma distributed).
        saccade_amplitude_deg: (min, max) saccade amplitude, uniform.
        field_deg: targets stay within +-field_deg in yaw and pitch.
        saccade_artefact_frac: relative change of the measured pupil at peak saccade velocity.
        saccade_artefact_tail_s: after each saccade the artefact decays exponentially with this
            time constant (post-saccadic eye-camera wobble; 0 = stops with the saccade).
        gaze_noise_deg: per-sample gaze noise (SD per axis), each eye independently.
        drift_degps: slow fixational drift speed.
        vergence_deg: angle between the two eyes' directions.
        blink_rate_hz: mean blink rate (Poisson).
        blink_duration_s: (min, max) blink duration, uniform.
        blink_edge_s: duration of the pupil drop-out before and after each blink.
        blink_edge_drop_frac: largest relative drop of the measured pupil at a blink edge.
        blink_edge_gaze_deg: largest downward drag of the gaze at a blink edge.
        eye_loss_rate_hz: how often one eye is lost (Poisson).
        eye_loss_duration_s: (min, max) duration of an eye loss.
        dropout_fraction: fraction of single samples that are empty.
        timestamp_jitter_s: SD of the timestamp jitter (kept strictly increasing).
    """

    sample_rate_hz: float = 100.0
    duration_s: float = 20.0
    t0_s: float = 0.0
    pupil_left_mm: float = 3.5
    pupil_right_mm: float = 3.6
    pupil_fluctuation_frac: float = 0.01
    pupil_noise_mm: float = 0.03
    fixation_mean_s: float = 0.4
    fixation_min_s: float = 0.1
    fixation_range_s: tuple[float, float] | None = None
    saccade_amplitude_deg: tuple[float, float] = (3.0, 20.0)
    field_deg: float = 25.0
    saccade_artefact_frac: float = -0.4
    saccade_artefact_tail_s: float = 0.0
    gaze_noise_deg: float = 0.1
    drift_degps: float = 0.3
    vergence_deg: float = 2.0
    blink_rate_hz: float = 0.25
    blink_duration_s: tuple[float, float] = (0.1, 0.3)
    blink_edge_s: float = 0.05
    blink_edge_drop_frac: float = 0.35
    blink_edge_gaze_deg: float = 3.0
    eye_loss_rate_hz: float = 0.05
    eye_loss_duration_s: tuple[float, float] = (0.2, 1.0)
    dropout_fraction: float = 0.003
    timestamp_jitter_s: float = 0.0

    def __post_init__(self) -> None:
        p = "SyntheticGazeConfig."
        check_range(p + "sample_rate_hz", self.sample_rate_hz, 10.0, 2000.0, unit="Hz")
        check_range(p + "duration_s", self.duration_s, 0.1, 7200.0, unit="s")
        check_positive(p + "pupil_left_mm", self.pupil_left_mm)
        check_positive(p + "pupil_right_mm", self.pupil_right_mm)
        check_positive(p + "fixation_min_s", self.fixation_min_s)
        check_range(p + "fixation_mean_s", self.fixation_mean_s, self.fixation_min_s, unit="s (>= fixation_min_s)")
        if self.fixation_range_s is not None:
            check_pair(p + "fixation_range_s", self.fixation_range_s, lo=0.0, hi=60.0, unit="s")
            check_positive(p + "fixation_range_s[0]", self.fixation_range_s[0])
        check_pair(p + "saccade_amplitude_deg", self.saccade_amplitude_deg, lo=0.0, hi=2 * self.field_deg, unit="deg")
        check_positive(p + "saccade_amplitude_deg[0]", self.saccade_amplitude_deg[0])
        check_range(p + "dropout_fraction", self.dropout_fraction, 0.0, 0.5, hi_open=True)
        check_range(p + "blink_edge_drop_frac", self.blink_edge_drop_frac, 0.0, 1.0, hi_open=True)


@dataclass(frozen=True, slots=True, kw_only=True)
class SyntheticRecording:
    """A synthetic recording and its truth.

    Attributes:
        recording: what a tracker would have written (measured values, gaps as NaN).
        true_pupil_left_mm: (N,) the true left diameter at every sample (also during blinks).
        true_pupil_right_mm: (N,) the true right diameter.
        true_fixation: (N,) bool, samples in a fixation phase (not saccade) of the true gaze.
        gaze3d_mm: (N, 3) the binocular gaze point 600 mm along the true direction (Glasses 3 ``gaze3d``).
    """

    recording: GazeRecording
    true_pupil_left_mm: NDArray[np.float64]
    true_pupil_right_mm: NDArray[np.float64]
    true_fixation: NDArray[np.bool_]
    gaze3d_mm: NDArray[np.float64]

    def true_mean_mm(self, start_s: float | None = None, stop_s: float | None = None) -> tuple[float, float]:
        """Time-averaged true diameter (left, right) over a window of the recording."""
        t = self.recording.t_s
        m = np.ones(len(t), dtype=bool)
        if start_s is not None:
            m &= t >= start_s
        if stop_s is not None:
            m &= t <= stop_s
        return float(self.true_pupil_left_mm[m].mean()), float(self.true_pupil_right_mm[m].mean())


def _poisson_intervals(rng: np.random.Generator, t0: float, t1: float, rate: float, dur: tuple[float, float],
                       min_sep: float = 0.0) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    if rate <= 0:
        return out
    t = t0 + rng.exponential(1.0 / rate)
    while t < t1:
        d = rng.uniform(*dur)
        out.append((t, t + d))
        t = t + d + min_sep + rng.exponential(1.0 / rate)
    return out


def _true_gaze(
    rng: np.random.Generator, cfg: SyntheticGazeConfig, rel: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """The true gaze (combined, noiseless) at times ``rel`` (N,) s: fixations with drift, minimum-jerk saccades.

    Returns:
        (yaw (N,) deg, pitch (N,) deg, saccade velocity / peak velocity (N,), on a fixation (N,)).
    """
    n = len(rel)
    yaw = np.zeros(n)
    pitch = np.zeros(n)
    vnorm = np.zeros(n)  # saccade velocity / peak velocity
    fix = np.zeros(n, dtype=bool)
    cur = rng.uniform(-0.5, 0.5, 2) * cfg.field_deg
    drift_dir = rng.normal(size=2)
    tt = 0.0
    while tt < cfg.duration_s + 1.0:
        if cfg.fixation_range_s is not None:
            fd = rng.uniform(*cfg.fixation_range_s)
        else:
            fd = max(cfg.fixation_min_s, rng.gamma(3.0, cfg.fixation_mean_s / 3.0))
        m = (rel >= tt) & (rel < tt + fd)
        drift_dir = drift_dir + 0.5 * rng.normal(size=2)
        drift = drift_dir / (np.linalg.norm(drift_dir) + 1e-12) * cfg.drift_degps
        yaw[m] = cur[0] + drift[0] * (rel[m] - tt)
        pitch[m] = cur[1] + drift[1] * (rel[m] - tt)
        fix[m] = True
        start = cur + drift * fd
        tt += fd
        amp = rng.uniform(*cfg.saccade_amplitude_deg)
        for _ in range(20):
            ang = rng.uniform(0, 2 * np.pi)
            nxt = start + amp * np.array([np.cos(ang), np.sin(ang)])
            if np.all(np.abs(nxt) <= cfg.field_deg):
                break
        else:
            nxt = np.clip(nxt, -cfg.field_deg, cfg.field_deg)
        sd = 0.021 + 0.0022 * float(np.linalg.norm(nxt - start))
        m = (rel >= tt) & (rel < tt + sd)
        s = (rel[m] - tt) / sd
        prof = 10 * s**3 - 15 * s**4 + 6 * s**5
        yaw[m] = start[0] + (nxt[0] - start[0]) * prof
        pitch[m] = start[1] + (nxt[1] - start[1]) * prof
        vnorm[m] = (30 * s**2 - 60 * s**3 + 30 * s**4) / 1.875
        if cfg.saccade_artefact_tail_s > 0:
            tail = (rel >= tt + sd) & (rel < tt + sd + 5 * cfg.saccade_artefact_tail_s)
            vnorm[tail] = np.maximum(vnorm[tail], 0.5 * np.exp(-(rel[tail] - tt - sd) / cfg.saccade_artefact_tail_s))
        cur = nxt
        tt += sd
    return yaw, pitch, vnorm, fix


def _blinks(
    rng: np.random.Generator, cfg: SyntheticGazeConfig, rel: NDArray[np.float64]
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Empty samples (drop-outs and blinks) at times ``rel`` (N,) s, and the eyelid ramp (N,) in [0, 1] around blinks."""
    n = len(rel)
    empty = rng.random(n) < cfg.dropout_fraction
    edge_drop = np.zeros(n)
    for b0, b1 in _poisson_intervals(rng, 0.0, cfg.duration_s, cfg.blink_rate_hz, cfg.blink_duration_s,
                                     min_sep=2 * cfg.blink_edge_s):
        empty |= (rel >= b0) & (rel <= b1)
        if cfg.blink_edge_s > 0:
            pre = (rel >= b0 - cfg.blink_edge_s) & (rel < b0)
            post = (rel > b1) & (rel <= b1 + cfg.blink_edge_s)
            ramp = np.zeros(n)
            ramp[pre] = 1.0 - (b0 - rel[pre]) / cfg.blink_edge_s
            ramp[post] = 1.0 - (rel[post] - b1) / cfg.blink_edge_s
            edge_drop = np.maximum(edge_drop, ramp)
    return empty, edge_drop


def synthetic_recording(rng: np.random.Generator, cfg: SyntheticGazeConfig | None = None, *,
                        source: str = "synthetic") -> SyntheticRecording:
    """One synthetic recording (see the module docstring for the model).

    Args:
        rng: random generator (the only source of randomness).
        cfg: parameters.
        source: the ``source`` string of the returned recording.

    Returns:
        The recording and its truth.
    """
    cfg = cfg or SyntheticGazeConfig()
    fs = cfg.sample_rate_hz
    n = int(round(cfg.duration_s * fs))
    t = cfg.t0_s + np.arange(n) / fs
    if cfg.timestamp_jitter_s > 0:
        t = t + np.clip(rng.normal(0, cfg.timestamp_jitter_s, n), -0.4 / fs, 0.4 / fs)
    rel = t - cfg.t0_s

    yaw, pitch, vnorm, fix = _true_gaze(rng, cfg, rel)

    # true pupil
    f = rng.uniform(0.05, 0.2)
    phase = rng.uniform(0, 2 * np.pi)
    shape = 1.0 + cfg.pupil_fluctuation_frac * np.sin(2 * np.pi * f * rel + phase)
    true_l = cfg.pupil_left_mm * shape
    true_r = cfg.pupil_right_mm * shape

    # measured
    art = 1.0 + cfg.saccade_artefact_frac * vnorm
    pl = true_l * art + rng.normal(0, cfg.pupil_noise_mm, n)
    pr = true_r * art + rng.normal(0, cfg.pupil_noise_mm, n)
    empty, edge_drop = _blinks(rng, cfg, rel)
    pl *= 1.0 - cfg.blink_edge_drop_frac * edge_drop
    pr *= 1.0 - cfg.blink_edge_drop_frac * edge_drop
    drag = cfg.blink_edge_gaze_deg * edge_drop

    def eye_dir(sign: float) -> NDArray[np.float64]:
        ny = rng.normal(0, cfg.gaze_noise_deg, n)
        npi = rng.normal(0, cfg.gaze_noise_deg, n)
        return direction_from_angles(yaw + sign * cfg.vergence_deg / 2 + ny, pitch + drag + npi)

    dl, dr = eye_dir(+1.0), eye_dir(-1.0)
    lost_l = np.zeros(n, dtype=bool)
    lost_r = np.zeros(n, dtype=bool)
    for a0, a1 in _poisson_intervals(rng, 0.0, cfg.duration_s, cfg.eye_loss_rate_hz, cfg.eye_loss_duration_s):
        m = (rel >= a0) & (rel <= a1)
        (lost_l if rng.random() < 0.5 else lost_r)[m] = True
    lost_l |= empty
    lost_r |= empty
    pl[lost_l] = np.nan
    pr[lost_r] = np.nan
    dl[lost_l] = np.nan
    dr[lost_r] = np.nan
    g3 = direction_from_angles(yaw, pitch + drag) * 600.0
    g3[empty] = np.nan

    report = ReadReport(n_records=n, n_samples=n, n_empty=int(empty.sum()), n_left_missing=int(lost_l.sum()),
                        n_right_missing=int(lost_r.sum()))
    rec = GazeRecording(t_s=t, pupil_left_mm=pl, pupil_right_mm=pr, gaze_dir_left=dl, gaze_dir_right=dr,
                        gaze_dir_combined=g3, source=source, format="synthetic", report=report,
                        meta={"sample_rate_hz": fs})
    for a in (true_l, true_r, fix, g3):
        a.flags.writeable = False
    return SyntheticRecording(recording=rec, true_pupil_left_mm=true_l, true_pupil_right_mm=true_r,
                              true_fixation=fix & ~empty, gaze3d_mm=g3)


@dataclass(frozen=True, slots=True, kw_only=True)
class MethodProfile:
    """How a method changes a subject's recordings.

    Attributes:
        pupil_factor: true pupil level relative to the subject's baseline level.
        fixation_mean_s: mean fixation duration under this method (less = more gaze switching).
        fixation_range_s: (shortest, longest) fixation under this method, uniform (replaces
            ``fixation_mean_s``; None: gamma distributed around ``fixation_mean_s``).
    """

    pupil_factor: float
    fixation_mean_s: float = 0.4
    fixation_range_s: tuple[float, float] | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class SyntheticTrial:
    """One trial of a synthetic study: a whole recording per trial."""

    subject: str
    method: str
    trial: int
    data: SyntheticRecording


DEFAULT_METHODS: dict[str, MethodProfile] = {
    "real-hand": MethodProfile(pupil_factor=1.00, fixation_mean_s=0.45),
    "ours": MethodProfile(pupil_factor=1.04, fixation_mean_s=0.35),
    "cc-ssc": MethodProfile(pupil_factor=1.10, fixation_mean_s=0.16),
}


def make_synthetic_study(
    rng: np.random.Generator,
    *,
    subjects: Sequence[str] = ("S1", "S2"),
    methods: Mapping[str, MethodProfile] | None = None,
    n_trials: int = 5,
    base: SyntheticGazeConfig | None = None,
    trial_sd_frac: float = 0.02,
    eye_sd_frac: float = 0.01,
) -> list[SyntheticTrial]:
    """A study: every subject does ``n_trials`` trials of every method.

    Each subject gets a random baseline level (left ~ U(2.8, 4.5) mm, right within 0.3 mm of
    it); a trial's true level is ``level * pupil_factor * (1 + N(0, trial_sd_frac))``.

    Args:
        rng: random generator.
        subjects: subject ids.
        methods: method -> profile (default: real-hand, ours, cc-ssc).
        n_trials: trials per subject and method.
        base: recording parameters shared by all trials.
        trial_sd_frac: trial-to-trial variability of the true level (both eyes).
        eye_sd_frac: trial-to-trial variability of each eye on its own.

    Returns:
        The trials, subject-major.
    """
    methods = dict(methods or DEFAULT_METHODS)
    base = base or SyntheticGazeConfig()
    out = []
    for subj in subjects:
        left = rng.uniform(2.8, 4.5)
        right = left + rng.uniform(-0.3, 0.3)
        for m, prof in methods.items():
            for k in range(1, n_trials + 1):
                j = 1.0 + rng.normal(0, trial_sd_frac)
                jl, jr = 1.0 + rng.normal(0, eye_sd_frac, 2)
                cfg = dataclasses.replace(base, pupil_left_mm=left * prof.pupil_factor * j * jl,
                                          pupil_right_mm=right * prof.pupil_factor * j * jr,
                                          fixation_mean_s=max(prof.fixation_mean_s, base.fixation_min_s),
                                          fixation_range_s=prof.fixation_range_s or base.fixation_range_s)
                out.append(SyntheticTrial(subject=subj, method=m, trial=k,
                                          data=synthetic_recording(rng, cfg, source=f"{subj}/{m}/{k}")))
    return out


def study_truth_pct(trials: Sequence[SyntheticTrial], baseline: str = "real-hand") -> dict[tuple[str, str], tuple[float, float]]:
    """True per-subject, per-method mean of the trial % values (left, right).

    The truth of a trial is its time-averaged true diameter; % is relative to the mean of the
    subject's baseline trials, and the method value is the mean over its trials, which is
    exactly what the analysis estimates.
    """
    key = method_key(baseline)
    means = {(t.subject, t.method, t.trial): t.data.true_mean_mm() for t in trials}
    out: dict[tuple[str, str], tuple[float, float]] = {}
    for subj in {t.subject for t in trials}:
        base = [v for (s, m, _), v in means.items() if s == subj and method_key(m) == key]
        if not base:
            continue
        bl = float(np.mean([b[0] for b in base]))
        br = float(np.mean([b[1] for b in base]))
        for m in {t.method for t in trials if t.subject == subj}:
            vals = [v for (s, mm, _), v in means.items() if s == subj and mm == m]
            out[(subj, m)] = (float(np.mean([100 * v[0] / bl for v in vals])),
                              float(np.mean([100 * v[1] / br for v in vals])))
    return out
