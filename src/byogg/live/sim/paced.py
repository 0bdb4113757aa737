"""The simulated user's time: a script that runs only while a caller waits for it, up to the session clock.

The user's behaviour is the imperative code of ``byogg sim trials`` (reach, wrap, judge: functions that step
the physics many times). :class:`Script` runs it in a thread of its own as a coroutine: the thread runs
only inside :meth:`Script.resume`, called by a live component (camera, EMG, hand) with the session time
now, and pauses itself (:meth:`Script.pause`) as soon as its world reaches that time. So the simulated
world never runs ahead of the session clock, never runs at the same time as its callers (nothing is shared
between two running threads), and catches up in one go when a caller comes late: a slow loop sees fewer
frames, never a slower user.

:class:`PacedWorld` is the trial world of ``byogg sim trials`` (:class:`byogg.sim.trials.world.World`)
whose per-physics-step hook (``record``, called after every physics step by every move of the user) is the
script's pause point. It maps its physics time onto the session clock: ``session_t = session_origin_s +
(data.time - phys_origin_s)``.

A script may also :meth:`Script.ask` its caller for work the script's thread must not do itself: building a
world makes a GL context current, which only the thread that renders may do.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from typing import Any

from byogg.sim.trials import StudyConfig, TrialSpec
from byogg.sim.trials.world import World

__all__ = ["PacedWorld", "Script", "ScriptStopped"]

log = logging.getLogger(__name__)


class ScriptStopped(BaseException):
    """Raised inside the script's thread when the script is stopped (it unwinds the user's code)."""


class Script:
    """``body()`` in a thread that runs only while a caller waits in :meth:`resume`.

    Args:
        body: the script; it calls :meth:`pause` whenever its time has reached :attr:`target_s`.
        name: the thread's name.
    """

    def __init__(self, body: Callable[[], None], name: str) -> None:
        self._body = body
        self._cv = threading.Condition()
        self._running = False  # the script has the turn
        self._target_s = -math.inf
        self._request: Any = None  # what the script asked for (ask), until answered
        self._reply: Any = None
        self._answered = False
        self._stopping = False
        self._finished = False
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._main, name=name, daemon=True)
        self._thread.start()

    # ---- the caller's side
    @property
    def finished(self) -> bool:
        """The script's body returned (or raised)."""
        return self._finished

    @property
    def target_s(self) -> float:
        """The session time the script may run up to."""
        return self._target_s

    def resume(self, target_s: float) -> Any:
        """Let the script run until its time reaches ``target_s`` (session seconds) or it asks for something.

        Returns:
            The script's pending request (:meth:`ask`) to :meth:`answer`, or None.

        Raises:
            Exception: what the script's body raised (a bug in the simulation).
        """
        with self._cv:
            if self._error is not None:
                raise self._error
            if self._request is not None and not self._answered:
                return self._request
            if self._finished:
                return None
            self._target_s = max(self._target_s, float(target_s))
            self._running = True
            self._cv.notify_all()
            self._cv.wait_for(lambda: not self._running)
            if self._error is not None:
                raise self._error
            return self._request if not self._answered else None

    def answer(self, reply: Any) -> None:
        """The reply to the pending request; the script gets it when it next runs."""
        with self._cv:
            self._reply, self._answered = reply, True

    def stop(self, timeout_s: float = 2.0) -> None:
        """End the script (it unwinds with :class:`ScriptStopped` at its pause point) and wait for its thread."""
        with self._cv:
            self._stopping = True
            self._cv.notify_all()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout_s)
        if self._thread.is_alive():
            log.warning("%s: the script did not stop within %.1f s", self._thread.name, timeout_s)

    # ---- the script's side
    def pause(self) -> None:
        """Give the turn back to the caller; returns when resumed.

        Raises:
            ScriptStopped: the script is being stopped.
        """
        with self._cv:
            self._running = False
            self._cv.notify_all()
            self._cv.wait_for(lambda: self._running or self._stopping)
            if self._stopping:
                raise ScriptStopped

    def ask(self, request: Any) -> Any:
        """Ask the caller for ``request`` (it is served in the caller's thread); returns the reply."""
        with self._cv:
            self._request, self._answered = request, False
        while True:
            self.pause()
            with self._cv:
                if self._answered:
                    reply, self._reply, self._request, self._answered = self._reply, None, None, False
                    return reply

    def _main(self) -> None:
        with self._cv:
            self._cv.wait_for(lambda: self._running or self._stopping)
            if self._stopping:
                self._finished = True
                return
        try:
            self._body()
        except ScriptStopped:
            pass
        except BaseException as exc:  # handed to the caller, who raises it (a bug is not swallowed)
            log.error("%s: the simulated world failed: %s", self._thread.name, exc)
            with self._cv:
                self._error = exc
        with self._cv:
            self._finished = True
            self._running = False
            self._cv.notify_all()


class PacedWorld(World):
    """A trial world of ``byogg sim trials`` whose physics is paced by the session clock.

    Args:
        spec, cfg: the trial and its study (as :class:`~byogg.sim.trials.world.World`).
        session_origin_s: the session time of the world's physics time now.
        on_step: called with the world after every physics step (the script's pause point).
        on_heavy: called before heavy work of the user (:meth:`heavy`; planning a reach, a wrap).

    Raises:
        ConfigError: no valid scene or reach (the trial is void).
    """

    def __init__(
        self,
        spec: TrialSpec,
        cfg: StudyConfig,
        *,
        session_origin_s: float,
        on_step: Callable[[PacedWorld], None],
        on_heavy: Callable[[], None] | None = None,
    ) -> None:
        self._on_step: Callable[[PacedWorld], None] | None = None  # no pausing while the world is built
        self._on_heavy: Callable[[], None] | None = None
        super().__init__(spec, cfg, record=False)
        self.session_origin_s = float(session_origin_s)
        self.phys_origin_s = float(self.scene.data.time)
        self._on_step, self._on_heavy = on_step, on_heavy

    def heavy(self) -> None:
        """The user's next step is heavy computation (no physics): the caller decides where it runs."""
        if self._on_heavy is not None:
            self._on_heavy()

    def draw_reach(self):
        """:meth:`World.draw_reach`, announced as heavy work (a new reach's planning)."""
        self.heavy()
        return super().draw_reach()

    @property
    def session_t(self) -> float:
        """The session time of the world's state (seconds)."""
        return self.session_origin_s + float(self.scene.data.time) - self.phys_origin_s

    @property
    def dt(self) -> float:
        """The physics time step (seconds)."""
        return float(self.scene.model.opt.timestep)

    def restart_clock(self) -> None:
        """The trial's clock (:attr:`t`) starts again at 0 now (the trial begins after a wait)."""
        self.t0_phys = float(self.scene.data.time)

    def record(self, *_: Any) -> None:
        """After every physics step: the script's pause point."""
        if self._on_step is not None:
            self._on_step(self)
