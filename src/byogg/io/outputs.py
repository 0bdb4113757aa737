"""Output folders written atomically (the run contract: docs/design.md).

Everything is written into a temporary sibling directory (``.OUT.partial-PID-XXXX``) and renamed to
OUT at the end, so a failed run leaves OUT as it was (absent, or the previous complete run). A previous
OUT is swapped with the new one in one ``renameat2(RENAME_EXCHANGE)`` (Linux): at every instant OUT is
the old folder or the new one, even if the process is killed (kill -9) between the two. Where the
exchange is not available the old folder is first moved to ``.OUT.old-PID`` and a later
:class:`AtomicDir` of the same OUT puts it back if the process died before the new one took its place.
Temporary siblings left by a killed process (its PID no longer running) are removed by the next
:class:`AtomicDir` of the same OUT.
"""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from byogg.errors import InputError
from byogg.io.atomic import write_text_atomic

__all__ = ["AtomicDir", "check_out_dir", "recover_out_dir", "write_json", "to_jsonable"]


def to_jsonable(o: Any) -> Any:
    """Convert numpy values (recursively) to plain JSON types; non-finite floats -> None."""
    if isinstance(o, dict):
        return {str(k): to_jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [to_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return to_jsonable(o.tolist())
    if isinstance(o, (np.floating, float)):
        f = float(o)
        return f if np.isfinite(f) else None
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    return o


def write_json(path: str | Path, obj: Any) -> None:
    """Write ``obj`` (see :func:`to_jsonable`) as indented JSON, atomically."""
    write_text_atomic(path, json.dumps(to_jsonable(obj), indent=2) + "\n")


def check_out_dir(out: str | Path, *, what: str = "--out") -> Path:
    """Check, before any work, that the output folder ``out`` can be written; returns it.

    ``out`` may exist (a folder, replaced when the work is done) or not; its nearest existing
    ancestor must be a writable folder, so that the folder and a temporary sibling can be made.

    Raises:
        InputError: ``out`` is an existing file, or its nearest existing ancestor is not a writable folder.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{what} {out}: expected a folder (or a path to create), got an existing file")
    anc = out.resolve().parent
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise InputError(f"{what} {out}: cannot create it, {anc} is a file")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise InputError(f"{what} {out}: cannot create it, {anc} is not writable")
    return out


_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def _exchange(a: Path, b: Path) -> bool:
    """Swap the paths ``a`` and ``b`` in one atomic step (Linux ``renameat2``); False where not available."""
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    return fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0


def _pid_running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def recover_out_dir(final: str | Path) -> None:
    """Undo what a killed :class:`AtomicDir` of ``final`` left: put back ``.NAME.old-PID`` when ``final`` is
    missing, and remove the temporary siblings (``.NAME.partial-PID-*``, ``.NAME.old-PID``) of processes
    that no longer run."""
    final = Path(final)
    parent, name = final.resolve().parent, final.name
    if not parent.is_dir():
        return
    for p in sorted(parent.glob(f".{name}.old-*")):
        pid = p.name.rsplit("-", 1)[-1]
        if pid.isdigit() and not _pid_running(int(pid)):
            if not final.exists():
                os.replace(p, final)
            else:
                shutil.rmtree(p, ignore_errors=True)
    for p in parent.glob(f".{name}.partial-*"):
        pid = p.name[len(f".{name}.partial-"):].split("-", 1)[0]
        if pid.isdigit() and not _pid_running(int(pid)):
            shutil.rmtree(p, ignore_errors=True)


class AtomicDir:
    """Context manager giving a temporary directory that replaces ``final`` on success.

    Example:
        >>> # with AtomicDir("OUT") as tmp:
        >>> #     (tmp / "result.json").write_text("{}")
    """

    def __init__(self, final: str | Path) -> None:
        self.final = Path(final)
        self.tmp: Path | None = None

    def __enter__(self) -> Path:
        parent = self.final.resolve().parent
        parent.mkdir(parents=True, exist_ok=True)
        recover_out_dir(self.final)
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.final.name}.partial-{os.getpid()}-", dir=parent))
        return self.tmp

    def __exit__(self, exc_type: Any, *_: Any) -> None:
        assert self.tmp is not None
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            return
        if self.final.exists() and _exchange(self.tmp, self.final):
            shutil.rmtree(self.tmp, ignore_errors=True)  # now the old folder
            return
        old = None
        if self.final.exists():
            old = self.final.with_name(f".{self.final.name}.old-{os.getpid()}")
            if old.exists():
                shutil.rmtree(old)
            os.replace(self.final, old)
        os.replace(self.tmp, self.final)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
