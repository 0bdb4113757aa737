"""Output folders written atomically (the run contract: docs/design.md).

Everything is written into a temporary sibling directory and renamed to OUT at the end, so a
failed run leaves OUT as it was (absent, or the previous complete run).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from byogg.errors import InputError

__all__ = ["AtomicDir", "check_out_dir", "write_json", "to_jsonable"]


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
    Path(path).write_text(json.dumps(to_jsonable(obj), indent=2) + "\n")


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
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.final.name}.partial-", dir=parent))
        return self.tmp

    def __exit__(self, exc_type: Any, *_: Any) -> None:
        assert self.tmp is not None
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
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
