"""Units on this machine: in this process, or in spawned worker processes (``concurrent.futures``).

Workers are *spawned* (each makes its own GL context), so a script that runs a batch with more than
one worker needs the usual ``if __name__ == "__main__":`` guard. A worker process that dies (killed,
out of memory) breaks the pool: the pool is started again for the units not yet finished, up to
``max_retries`` times. An exception raised by a unit ends the batch at once and is raised here.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from byogg.parallel.units import Unit, execute

__all__ = ["run_local"]

log = logging.getLogger(__name__)


def _worker_init() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.getLogger("byogg").setLevel(logging.WARNING)


def add_worker_note(exc: BaseException, unit: Unit, where: str) -> BaseException:
    """Name the unit (and the worker's traceback, when the exception carries one) in a note of ``exc``."""
    cause = exc.__cause__
    tb = str(cause) if cause is not None and type(cause).__name__ == "_RemoteTraceback" else ""
    exc.add_note(f"in {unit.key}, in {where}" + (f":\n{tb}" if tb else ""))
    return exc


def run_local(units: Sequence[Unit], root: str, *, workers: int, max_retries: int,
              done: Callable[[Unit, Any], None]) -> None:
    """Run ``units`` (``workers`` processes; in this process when 1), calling ``done(unit, value)`` as each ends."""
    if workers <= 1 or len(units) <= 1:
        for u in units:
            done(u, execute(u, root, "shared")[0])
        return
    todo = list(units)
    for attempt in range(max_retries + 1):
        try:
            _pool(todo, root, min(workers, len(todo)), done)
            return
        except BrokenProcessPool as exc:
            if attempt == max_retries:
                raise RuntimeError(
                    f"a worker process died {max_retries + 1} times; {len(todo)} units not finished "
                    f"(first: {todo[0].key})"
                ) from exc
            log.warning("a worker process died; starting the pool again for %d units", len(todo))


def _pool(todo: list[Unit], root: str, workers: int, done: Callable[[Unit, Any], None]) -> None:
    """One pool over ``todo``; finished units are removed from ``todo`` (what is left is run again)."""
    ctx = mp.get_context("spawn")
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)
    ok = False
    try:
        futs: dict[Future, Unit] = {ex.submit(execute, u, root, "shared"): u for u in todo}
        while futs:
            finished, _ = wait(futs, return_when=FIRST_COMPLETED)
            for f in finished:
                u = futs.pop(f)
                try:
                    value = f.result()[0]
                except BrokenProcessPool:
                    raise
                except BaseException as exc:
                    raise add_worker_note(exc, u, "a worker process") from exc.__cause__
                todo.remove(u)
                done(u, value)
        ok = True
    finally:
        if not ok:  # stop the other workers now, not when their units end
            for p in list(getattr(ex, "_processes", {}).values()):
                if p.is_alive():
                    p.terminate()
        ex.shutdown(wait=True, cancel_futures=True)
