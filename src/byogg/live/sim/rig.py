"""A simulated rig (:class:`SimRig`): one MuJoCo world of ``byogg sim trials`` that a ``sim`` camera, EMG source
and hand share, with a simulated user who does the study's trials in real time.

The rig runs the user's script (:mod:`byogg.live.sim.user`) as a coroutine (:class:`~byogg.live.sim.paced.Script`)
that advances only inside the components' calls, up to the session clock's time of the call: the camera's
``read`` renders the palm camera then (newest frame: the world at the time of the read), the EMG source's
``read`` returns the samples the user made until then, a hand command acts on the simulated hand then. Every
GL call (building a trial's scene and its renderer, rendering, freeing it) is made in the thread that calls
the camera's ``open``, ``read`` and ``close``; the other components may be called from any thread (one call
at a time: the rig has one lock).

Trial after trial (the first ``trials`` of the study's plan): the rig builds the trial's world, the user does
the trial, waits for the controller to release the hand, and the row is written to ``trials_csv``; then the
next trial's world replaces it. After the last trial (the controller idle again) :attr:`SimRig.exhausted` is
True: the camera gives no more frames and the EMG no more samples (the end of a recording); the hand still takes
commands (the user rests) until the components are closed.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from byogg.errors import ByoggError, ConfigError
from byogg.hand.hannes import HannesConfig, HannesHand
from byogg.hw.sources import Clock, EmgSample
from byogg.io.images import quantize_depth_mm
from byogg.io.trials_csv import write_trials_csv
from byogg.live.sim.config import SimWorldConfig, live_study, live_trials
from byogg.live.sim.paced import PacedWorld, Script
from byogg.live.sim.senses import EmgStream, FrameLog, HandEntry, HandLog, SimObserver
from byogg.live.sim.user import LiveTrial, UserSenses
from byogg.sim.trials import TrialResult, TrialSpec
from byogg.sim.trials.result import subject_name
from byogg.sim.users import EmgSynth
from byogg.types import HandCommand, RgbFrame

__all__ = ["ROLES", "SimRig"]

_CAMERA_TURN = "camera turn"  # the user's request for the camera's next read (heavy work)

log = logging.getLogger(__name__)

ROLES = ("camera", "emg", "hand")
"""The components that share a rig."""

_CLOCK_TOLERANCE_S = 0.05
_FRESH_S = 0.005  # a read whose advance took longer than this advances again before it renders
_COMPONENT_COLUMNS = ("depth", "grasps", "odometry")


class SimRig:
    """The shared world of a simulated live session (see the module docstring).

    Args:
        config: the rig (the study, the trials, the camera's size); None: the defaults.

    Attributes:
        config: the rig's config.
        study: the study it simulates (:func:`~byogg.live.sim.config.live_study`).
        specs: its trials, in order.
        observer: the :class:`~byogg.live.events.SessionObserver` the live session should add, through which the
            user follows the session (which grasp is selected, when the controller is idle).
        hand_model: the Hannes model of the simulated hand (its command limits).

    Raises:
        ConfigError: a bad study or trial count; ``trials_csv`` exists already (a session never overwrites
            another's rows).
    """

    def __init__(self, config: SimWorldConfig | None = None) -> None:
        self.config = config or SimWorldConfig()
        self.study = live_study(self.config)
        self.specs: list[TrialSpec] = live_trials(self.config, self.study)
        if self.config.trials_csv and Path(self.config.trials_csv).exists():
            raise ConfigError(f"sim.trials_csv: expected a new file, got {self.config.trials_csv!r}, which exists")
        self.observer = SimObserver()
        self.hand_model = HannesHand(HannesConfig(right_hand_fold_wps=self.study.trial.right_hand_fold_wps))
        self._lock = threading.RLock()
        self._senses = UserSenses(HandLog(), EmgStream(), FrameLog(), self.observer, self.config)
        self._rows: list[tuple[TrialResult, set[str]]] = []
        self._clock: Clock | None = None
        self._now = -math.inf  # the clock's time at the latest call
        self._attached = dict.fromkeys(ROLES, 0)
        self._used = dict.fromkeys(ROLES, False)  # read (camera, emg) or connected (hand) at least once
        self._world: PacedWorld | None = None
        self._script: Script | None = None
        self._rendering = True  # until the camera closed
        self._exhausted = False
        self._closed = False

    # ---- what the session and the tests see
    @property
    def intrinsics(self):
        """The palm camera's intrinsics (the study's, scaled to ``size_wh``)."""
        return self.study.trial.camera

    @property
    def exhausted(self) -> bool:
        """Every trial is done (its row written); the session should end."""
        return self._exhausted

    @property
    def closed(self) -> bool:
        """Every component detached after use; the rig cannot be opened again."""
        return self._closed

    @property
    def in_use(self) -> bool:
        """Some component is open on the rig."""
        return any(self._attached.values())

    @property
    def world(self) -> PacedWorld | None:
        """The current trial's world (None before the camera opened)."""
        return self._world

    @property
    def clock(self) -> Clock | None:
        """The session clock (from the first source opened)."""
        return self._clock

    @property
    def rows(self) -> list[TrialResult]:
        """The finished trials' rows, in order."""
        return [r for r, _ in self._rows]

    def table(self) -> list[dict[str, Any]]:
        """The rows as ``trials.csv`` holds them: columns the session did not let the user know are empty."""
        out = []
        comps = self.observer.components
        for res, unknown in self._rows:
            row = res.row()
            for c in _COMPONENT_COLUMNS:
                row[c] = comps.get(c, "")
            row.update(dict.fromkeys(unknown, ""))
            out.append(row)
        return out

    # ---- the components' side
    def attach(self, role: str, clock: Clock | None = None) -> None:
        """A component opens (``role`` in :data:`ROLES`; the sources pass the session clock).

        The camera's first open builds the first trial's world (in its thread) and starts the user.

        Raises:
            ConfigError: the rig was closed, or ``clock`` is not the clock another source opened with.
        """
        with self._lock:
            if self._closed:
                raise ConfigError(f"sim world {self.config.world!r}: closed; make a new rig")
            if role == "camera" and self._script is not None:
                raise ConfigError(
                    f"sim world {self.config.world!r}: its camera opens once (it owns the world's GL resources)"
                )
            if clock is not None:
                self._set_clock(clock)
            if role == "camera":
                self._script = Script(self._session, name=f"sim-world-{self.config.world}")
                self._advance(gl=True)  # a bug in the first trial's scene raises here
            self._attached[role] += 1
            if role == "hand":
                self._used["hand"] = True
            if role == "emg":
                self._senses.emg.drop()  # samples made before the source opened are not its samples

    def detach(self, role: str) -> None:
        """A component closes; the camera's close frees the GL resources (in its thread); the last one stops the
        user and closes the rig."""
        with self._lock:
            if self._attached[role] <= 0:
                return
            self._attached[role] -= 1
            if role == "camera" and self._world is not None:
                self._world.close()
                self._rendering = False
            if not any(self._attached.values()):
                if self._script is not None:
                    self._script.stop()
                self._closed = True

    def frame(self, index: int) -> RgbFrame | None:
        """The palm camera's frame now (the world advanced to the session clock's time); None without a world."""
        with self._lock:
            self._used["camera"] = True
            t_call = self._clock() if self._clock is not None else 0.0
            w = self._advance(gl=True)
            if self._clock is not None and float(self._clock()) - t_call > _FRESH_S:  # the user's work took time
                w = self._advance(gl=True)  # render the world as it is now, not as it was at the call
            if w is None or not self._rendering:
                return None
            f = w.render_frame(index)
            t_s = min(w.session_t, self._now)  # the world's time (never past the clock by a rounding)
            self._senses.frames.add(t_s, w.sim.T_mj_cam())
            return RgbFrame(
                image_rgb_u8=f.image_rgb_u8,
                intrinsics=f.intrinsics,
                timestamp_s=t_s,
                index=index,
                depth_sensor_m=(
                    quantize_depth_mm(f.depth_sensor_m)
                    if self.config.depth_mm and f.depth_sensor_m is not None
                    else f.depth_sensor_m
                ),
            )

    def emg_samples(self) -> list[EmgSample]:
        """Every EMG sample the user made since the last call (the world advanced to the clock's time)."""
        with self._lock:
            self._used["emg"] = True
            w = self._advance(gl=False)
            samples = self._senses.emg.take(w.session_t if w is not None else math.inf)
            return [] if self._exhausted else samples

    def command(self, entry_op: str, *, cmd: HandCommand | None = None, fingers: bool = False,
                fingers_cmd: int | None = None, thumb: str | None = None) -> float:
        """A hand command now: the world advanced to the clock's time, the simulated hand moved (its servos take
        the targets, clamped into the joint limits, at their speeds), the user told. Returns the command's time
        (session clock; the wall clock before any source opened, when no world exists yet)."""
        with self._lock:
            w = self._advance(gl=False)
            t_s = w.session_t if w is not None else (self._clock() if self._clock else time.monotonic())
            if w is not None:
                if entry_op == "send":
                    assert cmd is not None
                    w.sim.send(cmd, fingers=fingers)
                elif entry_op == "close_fingers":
                    assert fingers_cmd is not None
                    w.sim.close_fingers(fingers_cmd, thumb=thumb)
                else:
                    w.sim.go_home()
                self._senses.hand.add(HandEntry(t_s, entry_op, cmd, fingers_cmd, thumb))
            return float(t_s)

    # ---- internals (the caller's thread)
    def _set_clock(self, clock: Clock) -> None:
        if self._clock is None:
            self._clock = clock
        elif clock is not self._clock and abs(float(clock()) - float(self._clock())) > _CLOCK_TOLERANCE_S:
            raise ConfigError(
                f"sim world {self.config.world!r}: its sources must share the session clock "
                f"(this one reads {clock():.3f} s, the first one {self._clock():.3f} s)"
            )

    def _advance(self, *, gl: bool) -> PacedWorld | None:
        """Run the user up to the clock's time now; serve the user's requests for a new world when ``gl``."""
        s = self._script
        if s is None or self._clock is None:
            return self._world
        now = self._now = float(self._clock())
        while (request := s.resume(now)) is not None and gl:
            s.answer(self._build(request, now) if isinstance(request, TrialSpec) else None)
        return self._world

    def _build(self, spec: TrialSpec, now: float) -> PacedWorld | ConfigError:
        try:
            w = PacedWorld(spec, self.study, session_origin_s=now, on_step=self._on_step, on_heavy=self._camera_turn)
        except ConfigError as exc:  # a void trial: the old world stays on screen
            return exc
        if self._world is not None:
            self._world.close()
        self._world = w
        return w

    # ---- the user's thread
    def _on_step(self, w: PacedWorld) -> None:
        """After every physics step: rest EMG up to now; pause once the world is at the session's time."""
        assert self._script is not None
        t = w.session_t
        self._senses.emg.rest_until(t)
        while t + w.dt > self._script.target_s + 1e-9:
            self._script.pause()

    def _session(self) -> None:
        """The user's script: every trial, then rest."""
        assert self._script is not None
        for spec in self.specs:
            t_wall = time.perf_counter()
            res = _new_row(spec)
            w = self._script.ask(spec)
            if isinstance(w, ConfigError):
                res.failure_reason = f"world: {w}"
                self._add_row(res, set(), t_wall)
                continue
            rng_rest = np.random.default_rng(np.random.SeedSequence([spec.seed, spec.subject, spec.trial, 4093]))
            self._senses.emg.set_rest(EmgSynth(w.subject, rng_rest, spec.session_index))
            self._wait_ready(w)
            w.restart_clock()
            trial = LiveTrial(w, spec, res, self._senses)
            res = trial.run()
            self._wait_release(trial, w, spec)
            self._add_row(res, trial.unknown, t_wall)
        self._exhausted = True
        log.info("sim world %r: all %d trials done", self.config.world, len(self.specs))
        while True:  # the user rests until the session closes
            if self._world is None:
                self._script.pause()
            else:
                self._world.step_time(0.05)

    def _camera_turn(self) -> None:
        """The user's next step is heavy (planning a wrap or a reach): it runs in the camera's next read, where
        the loop waits for a frame anyway, not in the loop's EMG read or hand command (the user's time stands
        still until then: a frame at most)."""
        assert self._script is not None
        self._script.ask(_CAMERA_TURN)

    def _wait_ready(self, w: PacedWorld) -> None:
        """The user rests at the start of the first reach until the session runs (frames and EMG read, the hand
        connected); the world runs meanwhile (the hand takes commands)."""
        while not all(self._used.values()):
            w.step_time(0.01)

    def _wait_release(self, trial: LiveTrial, w: PacedWorld, spec: TrialSpec) -> None:
        """After the trial the user holds on until the controller released the hand and is idle."""
        t_end = w.session_t
        if not trial.wait_controller(lambda: w.session_t > t_end + self.config.release_timeout_s):
            log.warning("trial %d: the controller did not release the hand; the next trial begins", spec.trial)

    def _add_row(self, res: TrialResult, unknown: set[str], t_wall: float) -> None:
        res.wall_s = time.perf_counter() - t_wall
        self._rows.append((res, set(unknown)))
        log.info("trial %d %s %s: %s %s", res.trial, res.subject, res.object, res.outcome, res.failure_reason)
        if self.config.trials_csv:
            try:
                write_trials_csv(Path(self.config.trials_csv), self.table())
            except (OSError, ByoggError) as exc:  # the rows stay in memory; the next trial writes them all again
                log.error("sim world %r: cannot write %s: %s", self.config.world, self.config.trials_csv, exc)


def _new_row(spec: TrialSpec) -> TrialResult:
    return TrialResult(
        trial=spec.trial,
        subject=subject_name(spec.subject),
        object=spec.object,
        method="byogg",
        outcome="fail",
        total_time_s=float("nan"),
        start_s=float("nan"),
        stop_s=float("nan"),
        seed=spec.seed,
        session_index=spec.session_index,
    )
