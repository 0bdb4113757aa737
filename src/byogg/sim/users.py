"""Simulated users: per-subject parameters, two EMG envelope channels, reaction times, fatigue, tremor.

Every number of :class:`SubjectModel` is drawn once per subject from a seeded generator
(:func:`make_subject`), so a subject is the same person in every trial and for every method.
Sources and modelling choices are listed in ``docs/trials.md`` (section "User model"); in short:

* EMG envelopes (normalised units, the amplitudes the Hannes firmware compares with thresholds
  of 2.0-2.5): ``e(t) = MVC * a(t) * (1 + 0.15 eta) + baseline noise (3-5 % MVC)``, low-passed at
  3 Hz, sampled at 100 Hz (reference §3, "proposed simulated EMG user"); MVC is chosen so that the
  authors' co-contraction threshold 2.5 is about 40-55 % MVC for a rested subject.
* Reaction times: lognormal, median 0.22-0.32 s (visual simple reaction times).
* A co-contraction: both channels to 50-75 % MVC for 0.25-0.40 s, rise 150-300 ms; with the
  subject's *leak* probability (5-10 %) one channel under-shoots and the switch is missed.
* Fatigue: MVC drops linearly with the trials already done in the session (0.2-0.8 % per trial),
  so late co-contractions reach the threshold less often (a modelling choice; the paper blames
  fatigue for part of the spread between subjects but gives no rate).
* Tremor: 6-11 Hz sinusoids, 0.2-1 mm (:class:`Tremor`, also the reaches' tremor of
  :mod:`byogg.sim.approach`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["EMG_RATE_HZ", "SubjectModel", "make_subject", "EmgSynth", "Tremor", "session_order"]

F64 = NDArray[np.float64]

EMG_RATE_HZ = 100.0


@dataclass(frozen=True)
class SubjectModel:
    """One simulated person.

    Attributes:
        index: subject number (0-based).
        mvc_norm: envelope value at 100 % MVC per channel (open, close), normalised units.
        noise_frac: baseline noise, fraction of MVC.
        reaction_median_s: median visual reaction time.
        reaction_sigma: lognormal sigma of the reaction time.
        cocontraction_level: (low, high) fraction of MVC reached by a co-contraction.
        cocontraction_s: (low, high) duration of a co-contraction.
        leak_prob: probability that one channel under-shoots in a co-contraction (a missed switch).
        false_cc_per_s: rate of unintended co-contractions during strong single-channel use (a false switch).
        fatigue_per_trial: fractional MVC drop per trial already done.
        reach_speed_mps: the subject's mean hand speed in reaches.
        wrap_speed_mps: hand speed when wrapping the hand around the object.
        tremor_m: tremor amplitude.
        wrist_tol_deg: a wrist DoF counts as "there" for this subject within this error (SSC).
        check_s: time to check visually which DoF is active after a switch (SSC).
        feedback_delay_s: visual-motor delay of proportional control (SSC).
        gain_per_deg: fraction of MVC per degree of remaining error (SSC proportional control).
        max_activation: largest activation used for proportional control.
    """

    index: int
    mvc_norm: tuple[float, float]
    noise_frac: float
    reaction_median_s: float
    reaction_sigma: float
    cocontraction_level: tuple[float, float]
    cocontraction_s: tuple[float, float]
    leak_prob: float
    false_cc_per_s: float
    fatigue_per_trial: float
    reach_speed_mps: float
    wrap_speed_mps: float
    tremor_m: float
    wrist_tol_deg: float
    check_s: float
    feedback_delay_s: float
    gain_per_deg: float
    max_activation: float

    def as_dict(self) -> dict:
        return asdict(self)

    def mvc_after(self, trials_done: int) -> tuple[float, float]:
        f = max(0.5, 1.0 - self.fatigue_per_trial * trials_done)
        return self.mvc_norm[0] * f, self.mvc_norm[1] * f

    def reaction_s(self, rng: np.random.Generator) -> float:
        return float(self.reaction_median_s * math.exp(self.reaction_sigma * rng.standard_normal()))


def make_subject(seed: int, index: int) -> SubjectModel:
    """The subject ``index`` of a study seeded ``seed`` (the same whatever the method or trial)."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(index), 7919]))
    mvc = rng.uniform(4.6, 6.2)
    return SubjectModel(
        index=int(index),
        mvc_norm=(float(mvc * rng.uniform(0.95, 1.05)), float(mvc * rng.uniform(0.95, 1.05))),
        noise_frac=float(rng.uniform(0.03, 0.05)),
        reaction_median_s=float(rng.uniform(0.22, 0.32)),
        reaction_sigma=0.25,
        cocontraction_level=(float(rng.uniform(0.48, 0.58)), float(rng.uniform(0.65, 0.78))),
        cocontraction_s=(0.25, 0.40),
        leak_prob=float(rng.uniform(0.05, 0.10)),
        false_cc_per_s=float(rng.uniform(0.02, 0.05)),
        fatigue_per_trial=float(rng.uniform(0.002, 0.008)),
        reach_speed_mps=float(rng.uniform(0.16, 0.30)),
        wrap_speed_mps=float(rng.uniform(0.12, 0.20)),
        tremor_m=float(rng.uniform(0.0002, 0.001)),
        wrist_tol_deg=float(rng.uniform(4.0, 8.0)),
        check_s=float(rng.uniform(0.4, 0.8)),
        feedback_delay_s=float(rng.uniform(0.15, 0.25)),
        gain_per_deg=float(rng.uniform(0.025, 0.04)),
        max_activation=float(rng.uniform(0.55, 0.75)),
    )


class EmgSynth:
    """Two envelope channels (open, close) from intended activations, with noise and a 3 Hz low-pass.

    Args:
        subject: the person.
        rng: noise source.
        trials_done: trials already done in the session (fatigue).
    """

    def __init__(self, subject: SubjectModel, rng: np.random.Generator, trials_done: int = 0) -> None:
        self.s = subject
        self.rng = rng
        self.mvc = subject.mvc_after(trials_done)
        self._y = np.zeros(2)
        fc = 3.0
        dt = 1.0 / EMG_RATE_HZ
        self._alpha = dt / (dt + 1.0 / (2 * math.pi * fc))

    def sample(self, act_open: float, act_close: float) -> tuple[float, float]:
        """Next sample (open, close) for activations in [0, 1] (fraction of MVC)."""
        a = np.array([act_open, act_close], dtype=np.float64)
        raw = np.array(self.mvc) * a * (1.0 + 0.15 * self.rng.standard_normal(2))
        raw += np.array(self.mvc) * self.s.noise_frac * np.abs(self.rng.standard_normal(2))
        self._y += self._alpha * (raw - self._y)
        return float(max(self._y[0], 0.0)), float(max(self._y[1], 0.0))

    def cocontraction(self) -> tuple[F64, bool]:
        """(T, 2) activations of one co-contraction attempt and whether a channel was made to under-shoot."""
        s, rng = self.s, self.rng
        dur = rng.uniform(*s.cocontraction_s)
        rise = rng.uniform(0.15, 0.30)
        lvl = rng.uniform(*s.cocontraction_level, size=2)
        leak = bool(rng.random() < s.leak_prob)
        if leak:
            k = int(rng.integers(2))
            lvl[k] *= rng.uniform(0.45, 0.7)
        n = int(round((rise + dur + rise) * EMG_RATE_HZ))
        t = np.arange(n) / EMG_RATE_HZ
        env = np.clip(np.minimum(t / rise, (rise + dur + rise - t) / rise), 0.0, 1.0)
        return env[:, None] * lvl[None, :], leak


class Tremor:
    """Physiological tremor, the one model of the simulated users (the trials' hand and the reaches of
    :mod:`byogg.sim.approach`): three sinusoids per axis,
    ``tremor(t) = amp / sqrt(3) * sum_k sin(2 pi f_k t + phi_k)``.

    Args:
        amp_m: amplitude (metres; radians for a rotation tremor).
        freqs_hz: (3, 3) frequencies, one row per sinusoid k, one column per axis.
        phases_rad: (3, 3) phases, the same layout.
    """

    def __init__(self, amp_m: float, freqs_hz: F64, phases_rad: F64) -> None:
        self.amp = float(amp_m)
        self.f = np.asarray(freqs_hz, dtype=np.float64).reshape(3, 3)
        self.ph = np.asarray(phases_rad, dtype=np.float64).reshape(3, 3)

    @classmethod
    def draw(cls, amp_m: float, rng: np.random.Generator, hz: tuple[float, float] = (6.0, 11.0)) -> Tremor:
        """A tremor with frequencies uniform in ``hz`` and uniform phases (the frequencies drawn first)."""
        return cls(amp_m, rng.uniform(*hz, size=(3, 3)), rng.uniform(0, 2 * np.pi, size=(3, 3)))

    def _sines(self, t_s: float | F64) -> F64:
        """(3, *t.shape, 3): ``sin(2 pi f_k t + phi_k)`` per sinusoid k, time and axis."""
        t = np.asarray(t_s, dtype=np.float64)
        k = (3,) + (1,) * t.ndim + (3,)
        return np.sin(2 * np.pi * self.f.reshape(k) * t[None, ..., None] + self.ph.reshape(k))

    def __call__(self, t_s: float | F64) -> F64:
        """(3,) offset at time ``t_s`` (seconds), or (N, 3) at (N,) times."""
        return (self.amp / math.sqrt(3)) * self._sines(t_s).sum(axis=0)

    def terms(self, t_s: float | F64) -> F64:
        """(3, *t.shape, 3): the three sinusoids ``amp / sqrt(3) sin(2 pi f_k t + phi_k)``; their sum is the
        tremor (in the last bit it may differ from :meth:`__call__`, which factors the amplitude out)."""
        return (self.amp / math.sqrt(3)) * self._sines(t_s)


def session_order(objects: tuple[str, ...], trials_per_object: int, rng: np.random.Generator) -> list[str]:
    """A random order of ``trials_per_object`` trials of each object, never the same object twice in a row
    when avoidable (as in the paper's protocol)."""
    pool = {o: trials_per_object for o in objects}
    out: list[str] = []
    while any(pool.values()):
        cand = [o for o, n in pool.items() if n > 0 and (not out or o != out[-1])]
        if not cand:
            cand = [o for o, n in pool.items() if n > 0]
        left = sum(pool.values())
        forced = [o for o in cand if 2 * pool[o] > left]  # it must go now or it would repeat later
        cand = forced or cand
        w = np.array([pool[o] for o in cand], dtype=np.float64)
        o = cand[int(rng.choice(len(cand), p=w / w.sum()))]
        out.append(o)
        pool[o] -= 1
    return out
