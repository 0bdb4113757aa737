"""Sequential switching and control (SSC): the EMG baselines of the paper (CC-SSC and B-SSC).

One DoF is active at a time (cycle ``hand -> wps -> wfe -> hand``, reference §3); the two EMG
channels drive it proportionally (open channel: positive direction / open the hand; close channel:
negative / close), the firmware turns the envelope above an onset threshold into a joint speed.
A switch to the next DoF is

* ``cc``: a co-contraction recognised by the detector the shared-autonomy user triggers with, with the
  same settings (:class:`byogg.control.emg.CoContractionDetector`, the study's ``trial.cocontraction``; by
  default the authors' rule, both channels above 2.5 in one sample, no hold, 1 s refractory); an
  under-shooting channel (the subject's leak probability) is a missed switch, noticed at the visual
  check and repeated; during strong single-channel use an unintended co-contraction (the subject's
  false-switch rate, drawn directly: the detector does not produce it) moves the active DoF on by one,
  noticed at the next check and undone by cycling on. One attempt moves the DoF at most once (the
  detector is reset before each attempt and fires once per co-contraction), so the refractory period
  does not change what the user does here;
* ``button``: a button held in the other hand: reaction time + press; missed presses at
  ``button_miss_prob`` (a modelling choice: no published figure was found).

Every switch is followed by the visual check of the active DoF (``SubjectModel.check_s``, with the
switch itself about 1.0-1.5 s for CC as in reference §3). The user stops driving a DoF when its
error stayed inside ``wrist_tol_deg`` for ``settle_s``; the proportional control has the subject's
visual-motor delay, so it overshoots and corrects, as people do.

The physics (wrist servo, contacts) is advanced by a callback, so this module knows nothing of MuJoCo.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from byogg.control.emg import CoContractionConfig, CoContractionDetector
from byogg.sim.users import EMG_RATE_HZ, EmgSynth, SubjectModel
from byogg.validate import check_one_of, check_positive, check_range

__all__ = ["SSC_METHODS", "SscConfig", "SscLog", "SscUser", "DOF_CYCLE"]

SSC_METHODS = {"cc-ssc": "cc", "b-ssc": "button"}
DOF_CYCLE = ("hand", "wps", "wfe")


@dataclass(frozen=True)
class SscConfig:
    """The SSC firmware, switch and user parameters.

    Attributes:
        switch: ``"cc"`` (co-contraction) or ``"button"``.
        onset_frac: envelope onset threshold of proportional control, fraction of MVC (clinical 10-20 %).
        wrist_speed_dps: joint speed at full activation (reference §3: assume 60-90 deg/s).
        finger_speed_cmd_s: finger command speed at full activation (authors' firmware: 8 units per tick).
        settle_s: the error must stay inside tolerance this long before the user moves on.
        button_press_s: time to press the button after deciding to.
        button_miss_prob: probability that a press is not registered.
        cc_retry_s: pause before repeating a missed co-contraction.
        max_dof_s: give up adjusting one DoF after this long (counts as done, the error is kept).
        reach_fraction: the user stops the reach at this fraction of the path (the wrist adjustments happen
            clear of the object; used by the trials, :mod:`byogg.sim.trials.ssc_trial`).
    """

    switch: str = "cc"
    onset_frac: float = 0.15
    wrist_speed_dps: float = 75.0
    finger_speed_cmd_s: float = 80.0
    settle_s: float = 0.3
    button_press_s: float = 0.15
    button_miss_prob: float = 0.02
    cc_retry_s: float = 0.4
    max_dof_s: float = 15.0
    reach_fraction: float = 0.7

    def __post_init__(self) -> None:
        check_one_of("ssc.switch", self.switch, ("cc", "button"))
        for name in (
            "onset_frac",
            "wrist_speed_dps",
            "finger_speed_cmd_s",
            "settle_s",
            "button_press_s",
            "cc_retry_s",
            "max_dof_s",
        ):
            check_positive(f"ssc.{name}", getattr(self, name))
        check_range("ssc.button_miss_prob", self.button_miss_prob, 0.0, 1.0, hi_open=True)
        check_range("ssc.reach_fraction", self.reach_fraction, 0.2, 1.0)


@dataclass
class SscLog:
    """What the SSC user did: switch attempts, missed and false switches, when the first EMG activity came."""

    switches: int = 0
    missed_switches: int = 0
    false_switches: int = 0
    first_emg_s: float | None = None


class SscUser:
    """A subject driving the hand with SSC.

    Args:
        subject: the person.
        cfg: firmware and switch parameters.
        rng: random source (noise, misses).
        trials_done: trials already done in the session (fatigue).
        advance: ``advance(dt_s, q_wrist_deg (2,), fingers_cmd)`` steps the world by ``dt_s`` with these
            joint references and returns the measured ``(q_wrist_deg (2,), finger_speed_rad_s)``.
        clock: ``clock() -> t_s``, the trial time.
        cocontraction: the co-contraction detector's settings (default: :class:`CoContractionConfig`'s, those
            of the byogg user's trigger).
    """

    def __init__(
        self,
        subject: SubjectModel,
        cfg: SscConfig,
        rng: np.random.Generator,
        trials_done: int,
        advance: Callable[[float, np.ndarray, float], tuple[np.ndarray, float]],
        clock: Callable[[], float],
        q_wrist_deg: np.ndarray,
        fingers_cmd: float,
        fingers_limits: tuple[int, int],
        wrist_limits_deg: np.ndarray,
        cocontraction: CoContractionConfig | None = None,
    ) -> None:
        self.s, self.cfg, self.rng = subject, cfg, rng
        self.emg = EmgSynth(subject, rng, trials_done)
        self.detector = CoContractionDetector(cocontraction or CoContractionConfig())
        self.advance, self.clock = advance, clock
        self.q_ref = np.array(q_wrist_deg, dtype=np.float64)  # firmware references (what the EMG integrates)
        self.q_meas = self.q_ref.copy()
        self.fingers = float(fingers_cmd)
        self.f_lim = fingers_limits
        self.q_lim = np.asarray(wrist_limits_deg, dtype=np.float64)
        self.active = "hand"
        self.log = SscLog()
        self._dt = 1.0 / EMG_RATE_HZ

    # ------------------------------------------------------------------ time
    def _tick(self, act_open: float, act_close: float) -> tuple[float, float]:
        """One EMG sample: the firmware moves the active DoF; the world advances."""
        e_o, e_c = self.emg.sample(act_open, act_close)
        if self.log.first_emg_s is None and max(act_open, act_close) > 0:
            self.log.first_emg_s = self.clock()
        mvc = self.emg.mvc
        on = self.cfg.onset_frac
        u_o = min(max((e_o / mvc[0] - on) / (1 - on), 0.0), 1.0)
        u_c = min(max((e_c / mvc[1] - on) / (1 - on), 0.0), 1.0)
        cc = self.detector.update(self.clock(), e_o, e_c)
        u = u_o - u_c if not cc else 0.0
        if self.active in ("wps", "wfe"):
            k = 0 if self.active == "wps" else 1
            self.q_ref[k] = float(
                np.clip(self.q_ref[k] + u * self.cfg.wrist_speed_dps * self._dt, *self.q_lim[k])
            )
        else:  # open channel opens (lower command), close channel closes
            self.fingers = float(
                np.clip(self.fingers - u * self.cfg.finger_speed_cmd_s * self._dt, *self.f_lim)
            )
        self.q_meas, self._finger_speed = self.advance(self._dt, self.q_ref.copy(), self.fingers)
        return e_o, e_c

    def wait(self, seconds: float) -> None:
        for _ in range(max(0, int(round(seconds / self._dt)))):
            self._tick(0.0, 0.0)

    def react(self) -> None:
        self.wait(self.s.reaction_s(self.rng))

    # -------------------------------------------------------------- switches
    def _next(self, dof: str) -> str:
        return DOF_CYCLE[(DOF_CYCLE.index(dof) + 1) % len(DOF_CYCLE)]

    def _one_switch(self) -> bool:
        """One switch attempt (co-contraction or button press); True when the active DoF moved on."""
        self.log.switches += 1
        if self.cfg.switch == "button":
            self.wait(self.cfg.button_press_s)
            ok = self.rng.random() >= self.cfg.button_miss_prob
            if self.log.first_emg_s is None:
                self.log.first_emg_s = self.clock()
        else:
            self.detector.reset()
            acts, _leak = self.emg.cocontraction()
            fired = False
            for a in acts:
                e_o, e_c = self.emg.sample(float(a[0]), float(a[1]))
                if self.log.first_emg_s is None:
                    self.log.first_emg_s = self.clock()
                if self.detector.update(self.clock(), e_o, e_c):
                    fired = True
                self.q_meas, self._finger_speed = self.advance(self._dt, self.q_ref.copy(), self.fingers)
            ok = fired
        if ok:
            self.active = self._next(self.active)
        else:
            self.log.missed_switches += 1
        self.wait(self.s.check_s)  # visual check of the active DoF (notices a miss)
        if not ok and self.cfg.switch == "cc":
            self.wait(self.cfg.cc_retry_s)
        return ok

    def switch_to(self, dof: str, max_attempts: int = 12) -> bool:
        """Switch until ``dof`` is active (cycling on; misses are repeated)."""
        attempts = 0
        while self.active != dof and attempts < max_attempts:
            self._one_switch()
            attempts += 1
        return self.active == dof

    # --------------------------------------------------------------- control
    def adjust(self, dof: str, target_deg: float) -> float:
        """Drive the active wrist DoF to ``target_deg`` with delayed proportional control; returns the final error."""
        k = 0 if dof == "wps" else 1
        s = self.s
        delay = max(1, int(round(s.feedback_delay_s / self._dt)))
        seen: list[float] = [self.q_meas[k]] * delay
        t0 = self.clock()
        inside = 0.0
        while self.clock() - t0 < self.cfg.max_dof_s:
            if self.active != dof:  # a false switch moved the active DoF: the user cycles back
                self.wait(s.check_s)
                self.switch_to(dof)
                seen = [self.q_meas[k]] * delay
                continue
            err = target_deg - seen[0]
            if abs(err) < s.wrist_tol_deg:
                inside += self._dt
                if inside >= self.cfg.settle_s:
                    break
                act = 0.0
            else:
                inside = 0.0
                act = min(s.max_activation, self.cfg.onset_frac + s.gain_per_deg * abs(err))
            o, c = (act, 0.0) if err > 0 else (0.0, act)
            if act > 0.4 and self.cfg.switch == "cc" and self.rng.random() < s.false_cc_per_s * self._dt:
                self.log.false_switches += 1
                self.active = self._next(self.active)
            self._tick(o, c)
            seen.append(self.q_meas[k])
            seen.pop(0)
        self.wait(0.1)
        return float(target_deg - self.q_meas[k])

    def open_hand(self, *, max_s: float = 3.0) -> None:
        """Drive the open channel until the fingers are fully open (a second attempt), then relax."""
        t0 = self.clock()
        act = self.s.max_activation
        while self.clock() - t0 < max_s and self.fingers > self.f_lim[0]:
            self._tick(act, 0.0)
        self.wait(0.1)

    def close_hand(self, *, stall_rad_s: float = 0.05, min_s: float = 0.35, max_s: float = 3.0) -> None:
        """Drive the close channel until the fingers stall on the object (or are fully closed), then relax."""
        t0 = self.clock()
        still = 0.0
        act = self.s.max_activation
        while self.clock() - t0 < max_s:
            self._tick(0.0, act)
            moving = abs(getattr(self, "_finger_speed", 1.0)) > stall_rad_s
            still = 0.0 if moving else still + self._dt
            if self.clock() - t0 > min_s and (still > 0.15 or self.fingers >= self.f_lim[1]):
                break
        self.wait(0.1)
