"""The live loop's safety: the fault reasons, the watchdogs, and the guard in front of the hand driver.

The *safe state* is: hand home (``go_home``), the controller out of the attempt (aborted: RELEASE, then IDLE
after ``release_s``, triggers ignored meanwhile), the reason logged and emitted as
:class:`~byogg.live.events.SafeState`. The loop reaches it in the tick that detects a fault (``docs/live.md``
lists each fault and what follows it).

:class:`HandGuard` stands between the controller and the driver (it is the controller's
:class:`~byogg.control.HandActuator`). Before anything reaches the driver it checks the command against the
hand model's limits (:class:`CommandLimits`): a command outside them is refused, never sent, and the
controller aborts the attempt. It spaces commands by ``1 / command_hz`` (``go_home`` never waits), emits a
:class:`~byogg.live.events.CommandSent` for every command the driver accepted, and catches a driver that
raises or does not return within ``call_timeout_s`` (each call runs on the guard's driver thread, so a hung
driver cannot hang the loop): from then on the driver is not trusted, the guard drops every command and the
loop tries :meth:`HandGuard.home_once` once (bounded too). The driver itself checks its limits again
(``byogg.hw``).
"""

from __future__ import annotations

import logging
import math
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from byogg.errors import ByoggError, ConfigError, InputError
from byogg.hw.base import Prosthesis
from byogg.hw.sources import Clock
from byogg.live.events import CommandSent
from byogg.types import ControllerState, HandCommand
from byogg.validate import check_positive

__all__ = [
    "CommandLimits",
    "DriverCalls",
    "ENDS_SESSION",
    "EXIT_CODES",
    "Exhaustible",
    "HandGuard",
    "LoopWatchdog",
    "REASONS",
    "Watchdog",
]

logger = logging.getLogger(__name__)

REASONS: tuple[str, ...] = (
    "camera_stall",  # no frame for camera_stall_s (the session goes on; control resumes with the frames)
    "camera_error",  # the camera source raised: it cannot go on
    "emg_lost",  # no EMG sample for emg_lost_s (goes on; triggers resume with the samples)
    "emg_error",  # the EMG source raised
    "worker_error",  # the perception worker raised (a ByoggError: goes on; anything else: a bug, ends)
    "worker_timeout",  # a perception job ran longer than worker_timeout_s (a new worker; goes on)
    "hand_error",  # the hand driver raised: the hand is not trusted
    "command_refused",  # a command outside the hand's limits reached the guard (never sent; goes on)
    "recording_error",  # the recorder failed (no session runs unrecorded once a recording was asked)
    "perception_lost",  # the control node's link watchdog: the perception node died or the link dropped (goes on)
    "signal",  # SIGINT or SIGTERM
    "stopped",  # the session's end (max_attempts, duration_s, the camera's end)
)
"""Every :attr:`SafeState.reason <byogg.live.events.SafeState>` the loop emits."""

EXIT_CODES: dict[str, int] = {"stopped": 0, "SIGINT": 130, "SIGTERM": 143}
"""Exit codes of a session's end: 0 for a planned end, 128 + the signal's number for a signal, 1 for a fault."""

ENDS_SESSION: frozenset[str] = frozenset(
    {"camera_error", "emg_error", "hand_error", "recording_error", "signal", "stopped"}
)
"""The reasons after which the session ends (after the others it goes on, IDLE)."""


@runtime_checkable
class Exhaustible(Protocol):
    """A recorded source that can come to its end (``folder``, ``video``, ``csv``, the ``sim`` rig's last trial):
    ``exhausted`` is then True, and its silence is the end of the session, not a stall."""

    @property
    def exhausted(self) -> bool: ...


@runtime_checkable
class LoopWatchdog(Protocol):
    """A watchdog the loop checks once per tick while the controller is in one of its ``states``.

    ``check(now_s)`` (``now_s`` on the session clock) returns why the hand must go to the safe state, once per
    fault (the watchdog re-arms itself when its condition clears), or None; a detail is the fault ``reason`` in the
    loop's safe state path, after which the session goes on. A ``check`` that raises is a bug: the safe state,
    then the session ends (exit 1). The control node's link watchdog (``byogg.nodes.control.LinkWatchdog``) is one.
    """

    @property
    def reason(self) -> str: ...

    @property
    def states(self) -> frozenset[ControllerState]: ...

    def check(self, now_s: float) -> str | None: ...


@runtime_checkable
class CommandRanges(Protocol):
    """Inclusive command ranges in the hand's integer units (``byogg.hand.hannes.HannesLimits`` has them)."""

    @property
    def wps_cmd(self) -> tuple[int, int]: ...

    @property
    def wfe_cmd(self) -> tuple[int, int]: ...

    @property
    def fingers_cmd(self) -> tuple[int, int]: ...


@runtime_checkable
class LimitedHandModel(Protocol):
    """A hand model that reports its command limits (``byogg.hand.hannes.HannesHand``)."""

    @property
    def limits(self) -> CommandRanges: ...


def _check_range(name: str, rng: Any) -> tuple[int, int]:
    ok = (
        isinstance(rng, (tuple, list))
        and len(rng) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) for v in rng)
        and rng[0] < rng[1]
    )
    if not ok:
        raise ConfigError(f"{name}: expected (low, high) integers with low < high, got {rng!r}")
    return int(rng[0]), int(rng[1])


@dataclass(frozen=True, slots=True)
class CommandLimits:
    """The ranges every command must be inside before it is sent (inclusive, hand command units).

    Example:
        >>> lim = CommandLimits(wps_cmd=(-100, 100), wfe_cmd=(0, 100), fingers_cmd=(0, 70))
        >>> lim.violation("fingers_cmd", 80)
        'fingers_cmd: expected a command in 0..70, got 80'
    """

    wps_cmd: tuple[int, int]
    wfe_cmd: tuple[int, int]
    fingers_cmd: tuple[int, int]

    def __post_init__(self) -> None:
        for name in ("wps_cmd", "wfe_cmd", "fingers_cmd"):
            object.__setattr__(self, name, _check_range(name, getattr(self, name)))

    @classmethod
    def of_hand_model(cls, model: object, name: str = "") -> CommandLimits:
        """The limits the hand model reports (:class:`LimitedHandModel`).

        Raises:
            ConfigError: the model reports none (the live loop does not drive a hand without them).
        """
        if not isinstance(model, LimitedHandModel) or not isinstance(model.limits, CommandRanges):
            raise ConfigError(
                f"hand model {name or type(model).__name__}: expected a model that reports its command limits "
                "(a 'limits' attribute with wps_cmd, wfe_cmd and fingers_cmd ranges), got one without; "
                "the live loop checks every command against them"
            )
        lim = model.limits
        return cls(wps_cmd=tuple(lim.wps_cmd), wfe_cmd=tuple(lim.wfe_cmd), fingers_cmd=tuple(lim.fingers_cmd))

    def violation(self, name: str, value: Any) -> str | None:
        """Why ``value`` may not be sent as ``name`` (an integer inside its range), or None when it may."""
        lo, hi = getattr(self, name)
        if isinstance(value, bool) or not isinstance(value, int):
            if not (isinstance(value, float) and math.isfinite(value) and value.is_integer()):
                return f"{name}: expected an integer command, got {value!r}"
        if not lo <= value <= hi:
            return f"{name}: expected a command in {lo}..{hi}, got {value!r}"
        return None

    def command_violation(self, cmd: Any) -> str | None:
        """Why the wrist command ``cmd`` may not be sent (its ``wps_cmd``, ``wfe_cmd``), or None."""
        if not isinstance(cmd, HandCommand):
            return f"command: expected a HandCommand, got {type(cmd).__name__}"
        return self.violation("wps_cmd", cmd.wps_cmd) or self.violation("wfe_cmd", cmd.wfe_cmd)


class Watchdog:
    """Trips when nothing was fed for ``limit_s``; re-arms when fed again (``limit_s = 0``: never trips).

    Before the first feed the limit is ``first_limit_s`` (a device's start-up; default ``limit_s``).

    Example:
        >>> w = Watchdog(0.5, t0_s=0.0)
        >>> w.check(0.4), w.check(0.6), w.check(0.7), w.feed(0.8), w.check(0.9)
        (False, True, False, True, False)
    """

    def __init__(self, limit_s: float, *, t0_s: float, first_limit_s: float | None = None) -> None:
        check_positive("watchdog limit_s", limit_s, allow_zero=True)
        self.limit_s = float(limit_s)
        self.first_limit_s = self.limit_s if first_limit_s is None else max(self.limit_s, float(first_limit_s))
        self.last_s = float(t0_s)
        self.fed = False
        self.tripped = False

    def feed(self, t_s: float) -> bool:
        """Something came at ``t_s``; returns True when this re-arms a tripped watchdog."""
        self.last_s = max(self.last_s, float(t_s))
        self.fed = True
        was, self.tripped = self.tripped, False
        return was

    def check(self, t_s: float) -> bool:
        """True on the one call that finds the watchdog expired (it stays tripped until fed)."""
        limit = self.limit_s if self.fed else self.first_limit_s
        if self.tripped or self.limit_s <= 0 or t_s - self.last_s <= limit:
            return False
        self.tripped = True
        return True


_REAL_GRACE_S = 0.5


class DriverCalls:
    """Calls on a hand driver from one thread of their own, each waited for at most ``timeout_s``.

    A thread handoff per call (tens of microseconds; a session sends a few commands per attempt) buys a loop
    that a hung driver cannot stop. After a time-out the thread is left to its call (a thread cannot be killed)
    and :meth:`call` refuses further calls; a new :class:`DriverCalls` is a new thread.

    Args:
        timeout_s: the longest wait for one call.
        name: the thread's name.
        clock, sleep: a test clock and its wait (virtual time): a call that has not returned after 0.5 s of
            real time is then timed on the test clock, polled 1 ms at a time; None (the default) waits in real
            time.
    """

    def __init__(self, timeout_s: float, *, name: str = "byogg-hand", clock: Clock | None = None,
                 sleep: Callable[[float], None] | None = None) -> None:
        check_positive("hand call timeout_s", timeout_s)
        self.timeout_s, self.name, self.clock, self.sleep = float(timeout_s), name, clock, sleep
        self.hung: str | None = None  # the call that did not return
        self._q: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None

    def _run(self) -> None:
        while True:
            item = self._q.get()
            if item is None:
                return
            fn, args, box = item
            try:
                box["value"] = fn(*args)
            except BaseException as exc:  # noqa: BLE001  (handed to the caller, which decides)
                box["error"] = exc
            box["done"].set()

    def call(self, what: str, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)`` on the driver thread; its value, or its exception raised here.

        Raises:
            TimeoutError: it did not return within ``timeout_s`` (or an earlier call had not).
        """
        if self.hung is not None:
            raise TimeoutError(f"the hand driver is still in {self.hung}")
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
            self._thread.start()
        box: dict[str, Any] = {"done": threading.Event()}
        self._q.put((fn, args, box))
        if not self._wait(box["done"]):
            self.hung = what
            raise TimeoutError(f"the hand driver did not return from {what} within {self.timeout_s:g} s")
        if "error" in box:
            raise box["error"]
        return box.get("value")

    def _wait(self, done: threading.Event) -> bool:
        if self.sleep is None or self.clock is None:
            return done.wait(self.timeout_s)
        if done.wait(_REAL_GRACE_S):  # a call that returns is never timed on the test clock (a loaded machine)
            return True
        start = float(self.clock())
        while not done.wait(0.001):
            if float(self.clock()) - start >= self.timeout_s:
                return False
            self.sleep(0.001)
        return True

    def close(self) -> None:
        """Stop the thread (after its current call)."""
        if self._thread is not None and self.hung is None:
            self._q.put(None)


class HandGuard:
    """The controller's hand: checks, spaces, logs and emits every command; catches the driver's faults.

    Args:
        driver: the connected hand driver.
        limits: the ranges a command must be inside.
        clock: the session clock.
        emit: receives each :class:`CommandSent` (the loop's observers).
        command_hz: the most commands per second (a wrist or finger command due sooner waits for
            :meth:`flush`; ``go_home`` never waits and drops a waiting command).
        call_timeout_s: the longest driver call (a driver that has not returned by then failed).
        sleep: a test clock's wait (:class:`DriverCalls`); None: real time.
    """

    def __init__(
        self,
        driver: Prosthesis,
        limits: CommandLimits,
        clock: Clock,
        emit: Callable[[CommandSent], None],
        *,
        command_hz: float = 30.0,
        call_timeout_s: float = 1.0,
        sleep: Callable[[float], None] | None = None,
    ) -> None:
        check_positive("command_hz", command_hz)
        self.driver, self.limits, self.clock, self.emit = driver, limits, clock, emit
        self.calls = DriverCalls(call_timeout_s, clock=clock, sleep=sleep)
        self.min_interval_s = 1.0 / float(command_hz)
        self.capture_s: float | None = None  # set by the loop: the capture time of the frame being applied
        self.fault: BaseException | None = None  # the driver's failure (the driver is no longer trusted)
        self.refused: str | None = None  # the latest refusal not yet handled by the loop
        self.homes = 0  # go_home commands the driver accepted
        self.log: list[dict[str, Any]] = []  # the run contract's hand_log entries
        self._last_sent_s: float | None = None
        self._pending: tuple[str, dict[str, Any], Any, Any, float | None] | None = None
        self._home_tried = False

    # -- the controller's HandActuator -----------------------------------------------------------
    def send(self, cmd: HandCommand, *, fingers: bool = False) -> None:
        """Move the wrist to ``cmd`` (fingers stay; ``fingers`` is refused: the controller never sends it).

        Raises:
            ByoggError: the command is outside the limits (refused) or the driver failed.
        """
        why = self.limits.command_violation(cmd) or (
            "send: fingers=True is not used by the controller" if fingers else None
        )
        req = {"wps_cmd": getattr(cmd, "wps_cmd", None), "wfe_cmd": getattr(cmd, "wfe_cmd", None)}
        self._request("send", req, why, cmd, None)

    def close_fingers(self, fingers_cmd: int, *, thumb: str | None = None) -> None:
        """Thumb pre-shape (if given), then the fingers to ``fingers_cmd``.

        Raises:
            ByoggError: the command is outside the limits (refused) or the driver failed.
        """
        why = self.limits.violation("fingers_cmd", fingers_cmd)
        if why is None and thumb is not None and not isinstance(thumb, str):
            why = f"thumb: expected a pre-shape name, got {thumb!r}"
        req: dict[str, Any] = {"fingers_cmd": fingers_cmd}
        if thumb is not None:
            req["thumb"] = thumb
        self._request("close_fingers", req, why, int(fingers_cmd) if why is None else fingers_cmd, thumb)

    def go_home(self) -> None:
        """Fingers open, wrist home, at once (a waiting command is dropped).

        Raises:
            ByoggError: the driver failed.
        """
        self._pending = None
        if self.fault is not None:
            logger.debug("hand guard: go_home dropped (the driver failed before; the loop homes it once)")
            return
        self._call("go_home", {}, None, None, None)

    # -- the loop's side -------------------------------------------------------------------------
    @property
    def waiting(self) -> bool:
        """A command waits for its slot (the loop ticks sooner)."""
        return self._pending is not None

    def flush(self) -> None:
        """Send the waiting command when its slot has come (called every tick).

        Raises:
            ByoggError: the driver failed.
        """
        if self._pending is None or self.fault is not None:
            return
        if not self._slot_free():
            return
        op, req, a, b, capture_s = self._pending
        self._pending = None
        self._call(op, req, a, b, capture_s)

    def home_once(self) -> bool:
        """The safe state after a driver failure: ``go_home`` tried once on the driver; True if it took it."""
        if self._home_tried:
            return False
        self._home_tried = True
        calls = self.calls if self.calls.hung is None else DriverCalls(  # the first thread is stuck in its call
            self.calls.timeout_s, name="byogg-hand-home", clock=self.calls.clock, sleep=self.calls.sleep)
        try:
            calls.call("go_home", self.driver.go_home)
        except Exception as exc:  # the driver already failed; nothing else can be done from here
            logger.error("hand guard: go_home after the driver's failure failed too: %s", exc)
            return False
        self.homes += 1
        self._record("go_home", {}, refused=False)
        self.emit(CommandSent(t_s=float(self.clock()), op="go_home"))
        return True

    # -- internals -------------------------------------------------------------------------------
    def _slot_free(self) -> bool:
        return self._last_sent_s is None or self.clock() - self._last_sent_s >= self.min_interval_s - 1e-9

    def _request(self, op: str, req: dict[str, Any], why: str | None, a: Any, b: Any) -> None:
        if why is not None:
            self.refused = why
            self._record(op, req, refused=True)
            logger.error("hand guard: %s refused, not sent: %s", op, why)
            raise InputError(f"hand guard: {op} refused ({why})")
        if self.fault is not None:
            logger.debug("hand guard: %s dropped (the driver failed before)", op)
            return
        if self._slot_free():
            self._call(op, req, a, b, self.capture_s)
        else:  # the newest command waits for the next slot, with the capture time it was asked with
            self._pending = (op, req, a, b, self.capture_s)

    def _call(self, op: str, req: dict[str, Any], a: Any, b: Any, capture_s: float | None) -> None:
        d = self.driver
        try:
            if op == "send":
                self.calls.call(op, d.send, a)
            elif op == "close_fingers":
                self.calls.call(op, lambda: d.close_fingers(a, thumb=b))
            else:
                self.calls.call(op, d.go_home)
        except Exception as exc:  # any failure: the driver is no longer trusted (the loop decides)
            self.fault = exc
            self._record(op, req, refused=True)
            logger.error("hand guard: the driver failed on %s: %s: %s", op, type(exc).__name__, exc)
            raise ByoggError(f"hand driver failed on {op}: {exc}") from exc
        t = float(self.clock())
        self._last_sent_s = t
        if op == "go_home":
            self.homes += 1
        self._record(op, req, refused=False, t_s=t)
        self.emit(CommandSent(
            t_s=t,
            op=op,
            command=a if op == "send" else None,
            fingers_cmd=a if op == "close_fingers" else None,
            thumb=b if op == "close_fingers" else None,
            capture_s=capture_s if op != "go_home" else None,
        ))

    def _record(self, op: str, req: dict[str, Any], *, refused: bool, t_s: float | None = None) -> None:
        self.log.append({"t_s": float(self.clock()) if t_s is None else t_s, "op": op, "requested": dict(req),
                         "clamped": False, "refused": refused})
