"""What passes between the live session and the simulated user: the hand's commands, the user's EMG, the
frames the camera gave, and (when the session reports them) the session's events.

Times are on the session clock (seconds). The hand log and the EMG stream are written and read inside the
rig's calls (under its lock); the observer is called by the live loop between them and has its own lock.
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass

import numpy as np

from byogg.hw.sources import EmgSample
from byogg.live.events import FrameProcessed, LiveEvent, ReferenceReady, SessionStarted, Transition
from byogg.pipeline import Reference
from byogg.sim.users import EMG_RATE_HZ, EmgSynth
from byogg.types import ControllerState, HandCommand

__all__ = ["EmgStream", "FrameLog", "HandEntry", "HandLog", "SimObserver"]


@dataclass(frozen=True)
class HandEntry:
    """One command the hand received.

    Attributes:
        t_s: when (session clock).
        op: ``send``, ``close_fingers`` or ``go_home``.
        command: the wrist command (``send``).
        fingers_cmd, thumb: the closing command (``close_fingers``).
    """

    t_s: float
    op: str
    command: HandCommand | None = None
    fingers_cmd: int | None = None
    thumb: str | None = None


class HandLog:
    """The commands the simulated hand received, in order."""

    def __init__(self, maxlen: int = 10000) -> None:
        self._entries: deque[HandEntry] = deque(maxlen=maxlen)

    def add(self, entry: HandEntry) -> None:
        self._entries.append(entry)

    def first(self, op: str, since_s: float) -> HandEntry | None:
        """The first ``op`` command at or after ``since_s``, or None."""
        return next((e for e in self._entries if e.t_s >= since_s and e.op == op), None)

    def last(self) -> HandEntry | None:
        """The latest command, or None."""
        return self._entries[-1] if self._entries else None

    def since(self, since_s: float) -> list[HandEntry]:
        """Every command at or after ``since_s``."""
        return [e for e in self._entries if e.t_s >= since_s]


class EmgStream:
    """The user's two envelope channels at :data:`byogg.sim.users.EMG_RATE_HZ`, waiting to be read.

    At rest the stream makes its own samples (:meth:`rest_until`, from a rest synthesiser that draws from its
    own generator, so the user's random stream is the one ``byogg sim trials`` draws); while the user
    co-contracts (``manual``), the user's code pushes every sample itself (:meth:`push`), as the study does.
    """

    def __init__(self) -> None:
        self.dt_s = 1.0 / EMG_RATE_HZ
        self.manual = False
        self._synth: EmgSynth | None = None
        self._next_s: float | None = None
        self._samples: deque[EmgSample] = deque()
        self.produced = 0

    def set_rest(self, synth: EmgSynth) -> None:
        """The rest synthesiser of the current subject."""
        self._synth = synth

    def rest_until(self, t_s: float) -> None:
        """Rest samples up to session time ``t_s`` (none while ``manual`` or without a rest synthesiser)."""
        if self.manual or self._synth is None:
            return
        if self._next_s is None:
            self._next_s = t_s
        while self._next_s <= t_s + 1e-9:
            e_o, e_c = self._synth.sample(0.0, 0.0)
            self._append(EmgSample(self._next_s, e_o, e_c))

    def push(self, t_s: float, open: float, close: float) -> None:
        """A sample the user's code made (session time ``t_s``)."""
        last = self._samples[-1].t_s if self._samples else -np.inf
        self._append(EmgSample(max(float(t_s), last), float(open), float(close)))

    def _append(self, s: EmgSample) -> None:
        self._samples.append(s)
        self._next_s = s.t_s + self.dt_s
        self.produced += 1

    def take(self, until_s: float) -> list[EmgSample]:
        """Every sample up to ``until_s`` not taken yet, in time order."""
        out = []
        while self._samples and self._samples[0].t_s <= until_s + 1e-9:
            out.append(self._samples.popleft())
        return out

    def drop(self) -> None:
        """Forget the samples not taken (made before the EMG source was opened)."""
        self._samples.clear()


class FrameLog:
    """Where the palm camera was for every frame it gave (the simulation's truth, by frame time stamp)."""

    def __init__(self, maxlen: int = 1800) -> None:
        self._poses: dict[float, np.ndarray] = {}
        self._order: deque[float] = deque()
        self._maxlen = maxlen
        self.count = 0

    def add(self, timestamp_s: float, T_mj_cam: np.ndarray) -> None:
        self._poses[timestamp_s] = np.asarray(T_mj_cam, dtype=np.float64).copy()
        self._order.append(timestamp_s)
        self.count += 1
        while len(self._order) > self._maxlen:
            self._poses.pop(self._order.popleft(), None)

    def pose_at(self, timestamp_s: float) -> np.ndarray | None:
        """(4, 4) the camera pose (MuJoCo world) of the frame stamped ``timestamp_s`` (the nearest within 1 ms)."""
        T = self._poses.get(timestamp_s)
        if T is not None or not self._order:
            return T
        near = min(self._order, key=lambda t: abs(t - timestamp_s))
        return self._poses[near] if abs(near - timestamp_s) < 1e-3 else None


class SimObserver:
    """A :class:`byogg.live.events.SessionObserver` through which the simulated user follows the session.

    The user learns from it what a person sees on the screen and on the hand: the grasps of the reference
    (``ReferenceReady``), the candidate the selection shows on each frame (``FrameProcessed``) and the
    controller's state (``Transition``). With it, the user wraps the hand onto the selected grasp as the users
    of ``byogg sim trials`` do; without it (:attr:`attached` False), onto their own grasp of the object.
    """

    def __init__(self, maxlen: int = 2000) -> None:
        self._lock = threading.Lock()
        self.attached = False
        self.components: dict[str, str] = {}
        # the newest reference only: :meth:`reference_since` returns the newest one at or after a time, and
        # references come in time order (each holds its frame, depth map and cloud: 64 of them were ~50 MB)
        self._refs: deque[tuple[float, Reference]] = deque(maxlen=1)
        self._cands: deque[tuple[float, int]] = deque(maxlen=maxlen)
        self._states: deque[tuple[float, ControllerState]] = deque(maxlen=maxlen)

    def handle(self, event: LiveEvent) -> None:
        """Take one event of the session (returns at once)."""
        with self._lock:
            self.attached = True
            if isinstance(event, SessionStarted):
                self.components = dict(event.components)
            elif isinstance(event, ReferenceReady):
                self._refs.append((event.t_s, event.reference))
            elif isinstance(event, FrameProcessed) and event.candidate is not None:
                self._cands.append((event.frame.timestamp_s, int(event.candidate)))
            elif isinstance(event, Transition):
                self._states.append((event.t_s, event.to_state))

    def close(self) -> None:
        """The session is over (nothing to flush)."""

    def reference_since(self, since_s: float) -> Reference | None:
        """The newest reference received at or after ``since_s``."""
        with self._lock:
            return next((r for t, r in reversed(self._refs) if t >= since_s), None)

    def candidate(self, since_s: float, until_s: float) -> int | None:
        """The candidate of the newest frame captured in ``[since_s, until_s]`` that had one."""
        with self._lock:
            return next((c for t, c in reversed(self._cands) if since_s <= t <= until_s), None)

    def state(self) -> ControllerState:
        """The controller's state after its latest transition (IDLE before any)."""
        with self._lock:
            return self._states[-1][1] if self._states else ControllerState.IDLE

    def changed_since(self, since_s: float) -> bool:
        """Whether the controller made a transition at or after ``since_s``."""
        with self._lock:
            return any(t >= since_s for t, _ in self._states)
