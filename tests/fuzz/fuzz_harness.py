"""The reader contract the fuzz tests check, and byte-level mutations of valid files.

A reader given a damaged input either returns (a value, possibly with skipped-and-counted parts) or
raises one of the project's errors (:class:`byogg.errors.ByoggError`) whose message is one line
naming the file. Any other exception, a case that runs past its time bound (a hang) or a process
that grows past a memory bound fails the test. ``BYOGG_FUZZ_EXAMPLES`` sets the cases per test;
``BYOGG_FUZZ_REPORT=FILE`` appends one JSON line of outcome counts per test (the measurement of
``scripts/fuzz_readers.py``).
"""

from __future__ import annotations

import atexit
import collections
import faulthandler
import json
import os
import resource
import signal
import time
from collections.abc import Callable, Iterable
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from hypothesis import settings
from hypothesis import strategies as st

from byogg.errors import ByoggError

_N = os.environ.get("BYOGG_FUZZ_EXAMPLES")
FUZZ = settings(settings.get_profile("fuzz-soak" if _N else "fuzz-ci"), **({"max_examples": int(_N)} if _N else {}))
"""The settings of every fuzz test (profile ``fuzz-ci``, or ``fuzz-soak`` with ``BYOGG_FUZZ_EXAMPLES`` cases)."""

CASE_TIMEOUT_S = float(os.environ.get("BYOGG_FUZZ_CASE_TIMEOUT_S", "10"))
"""Time bound of one case: past it the case is a hang (SIGALRM; a hang inside C code: faulthandler exits)."""
MEMORY_BOUND_MB = 1500.0
"""Growth of the process' peak resident memory over the first case allowed to any case."""


class Hang(BaseException):
    """A case ran past :data:`CASE_TIMEOUT_S` (BaseException, so no reader's ``except Exception`` hides it)."""


_tally: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
_rss0: list[float] = []


def _maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


@contextmanager
def time_bound(seconds: float = CASE_TIMEOUT_S):
    """Raise :class:`Hang` in the block after ``seconds``; exit the process (with every thread's traceback)
    after twice that, for a hang in C code that never returns to Python."""
    def _alarm(*_: Any) -> None:
        raise Hang(f"case ran past {seconds} s")

    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    faulthandler.dump_traceback_later(2 * seconds + 5, exit=True)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        faulthandler.cancel_dump_traceback_later()
        signal.signal(signal.SIGALRM, old)


def check_reader(reader: str, call: Callable[[], Any], *, names: Iterable[str | Path] = (),
                 errors: tuple[type[BaseException], ...] = (ByoggError,),
                 timeout_s: float = CASE_TIMEOUT_S) -> tuple[str, Any]:
    """Run one case of ``reader``: ``call()`` must return or raise one of ``errors`` with a one-line message
    that names one of ``names`` (the file, or its folder), within ``timeout_s``. Returns ``("ok", value)`` or
    ``("error", exc)``; the outcome is tallied for the measurement."""
    if not _rss0:
        _rss0.append(_maxrss_mb())
    t0 = time.perf_counter()
    try:
        with time_bound(timeout_s):
            value = call()
    except errors as exc:
        msg = str(exc)
        assert msg and "\n" not in msg, f"{reader}: error message is not one line: {msg!r}"
        wanted = [str(n) for n in names]
        assert not wanted or any(w in msg for w in wanted), f"{reader}: message names none of {wanted}: {msg!r}"
        _count(reader, f"error:{type(exc).__name__}", t0)
        return "error", exc
    _count(reader, "ok", t0)
    return "ok", value


def _count(reader: str, outcome: str, t0: float) -> None:
    c = _tally[reader]
    c["cases"] += 1
    c[outcome] += 1
    c["time_ms"] += int(1000 * (time.perf_counter() - t0))
    grown = _maxrss_mb() - _rss0[0]
    assert grown < MEMORY_BOUND_MB, f"{reader}: peak resident memory grew by {grown:.0f} MB"


def count(reader: str, outcome: str) -> None:
    """Tally a documented skip-and-count (e.g. ``skipped_rows``) next to the case's outcome."""
    _tally[reader][outcome] += 1


@atexit.register
def _report() -> None:
    out = os.environ.get("BYOGG_FUZZ_REPORT")
    if out and _tally:
        with open(out, "a") as fh:
            for reader, c in sorted(_tally.items()):
                fh.write(json.dumps({"reader": reader, "pid": os.getpid(), **c}) + "\n")


class Files(dict):
    """Files of a case, ``{name: bytes or None}``, shown by name and size (a failing case's report stays short)."""

    def __repr__(self) -> str:
        return "Files(" + ", ".join(f"{k}: {'absent' if v is None else f'{len(v)} B {v[:40]!r}'}"
                                    for k, v in self.items()) + ")"


# --------------------------------------------------------------------------------------------------
# byte-level mutation

@st.composite
def mutated_bytes(draw: Any, data: bytes, *, keep_header: int = 0) -> bytes:
    """``data`` damaged the ways a disk, a copy or a hand edit damages a file: truncated, bytes flipped,
    a chunk deleted, duplicated or inserted, zeroed, or a number spliced in. ``keep_header`` bytes at
    the start are kept for some cases (so a damage reaches past a format's magic)."""
    b = bytearray(data)
    for _ in range(draw(st.integers(1, 4))):
        how = draw(st.sampled_from(["truncate", "flip", "delete", "duplicate", "insert", "zero", "number"]))
        lo = keep_header if keep_header < len(b) and draw(st.booleans()) else 0
        n = len(b)
        if n == 0:
            b += draw(st.binary(min_size=1, max_size=16))
            continue
        i = draw(st.integers(lo, n - 1))
        j = draw(st.integers(i, min(n, i + 64)))
        if how == "truncate":
            del b[i:]
        elif how == "flip":
            b[i] ^= draw(st.integers(1, 255))
        elif how == "delete":
            del b[i:j]
        elif how == "duplicate":
            b[i:i] = b[i:j] * draw(st.integers(1, 3))
        elif how == "insert":
            b[i:i] = draw(st.binary(min_size=1, max_size=32))
        elif how == "zero":
            b[i:j] = bytes(j - i)
        else:
            b[i:i] = draw(st.sampled_from([b"nan", b"inf", b"-1", b"1e308", b"-0", b"99999999999999999999",
                                           b"\xff\xfe", b"\x00", b"\n", b",", b"\t", b'"', b"{", b"]"]))
    return bytes(b)


def weird_number() -> st.SearchStrategy[Any]:
    """A value where a number is expected: NaN, infinities, huge, negative, zero, of the wrong type."""
    return st.one_of(
        st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 0, -1, 0.0, 2**63, -(2**63),
                         10**30, True, False, None, "", "abc", "1e999", [], {}, [1, 2]]),
        st.floats(), st.integers(-10**20, 10**20), st.text(max_size=8))


