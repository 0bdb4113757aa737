"""A unit of work and how its files travel: written in place, or returned as bytes and written by the driver.

A :class:`Unit` is a pure function of its arguments (a seed, a trial, a scene) that writes files under
an output root and returns a small picklable value. ``marker`` is the path (relative to the root) whose
existence means the unit is complete: a file the unit writes last, or a folder it renames into place.
A batch skips units whose marker exists (resumption) and gathers the parts from the files.

With :func:`execute` in ``shared`` mode the unit writes into the root itself (one machine, or a path
every node mounts). In ``driver`` mode it writes into a scratch folder of the worker, whose files come
back as bytes; :func:`store` writes them under the real root atomically, the marker last, so a
resumed batch never takes a half-stored unit for a complete one. Both give the same bytes.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from byogg.io.atomic import atomic_path

__all__ = ["Unit", "execute", "marker_exists", "store"]

MODES = ("shared", "driver")


@dataclass(frozen=True)
class Unit:
    """One unit of work of a batch.

    Attributes:
        key: its name in messages and progress (``"trial 5"``, ``"scene 12"``).
        fn: a module-level function ``fn(args, root) -> value`` (workers import it by name); it writes its
            files under ``root`` (a :class:`pathlib.Path`) and creates the folders it needs.
        args: picklable arguments.
        marker: path relative to the root that exists once the unit is complete (POSIX separators); None for a
            unit that writes no files (its value is its result).
        size: how far the progress bar advances when it ends (trials, images).
    """

    key: str
    fn: Callable[[Any, Path], Any]
    args: Any
    marker: str | None
    size: int = 1


def marker_exists(root: str | Path, unit: Unit) -> bool:
    """Whether ``unit``'s marker exists under ``root`` (the unit is complete; False without a marker)."""
    return unit.marker is not None and (Path(root) / unit.marker).exists()


def execute(unit: Unit, root: str, mode: str) -> tuple[Any, dict[str, bytes] | None]:
    """Run ``unit`` (in a worker) -> ``(its value, None)`` in ``shared`` mode, ``(value, {relative path: bytes})``
    in ``driver`` mode (the files it wrote, which :func:`store` writes on the driver)."""
    logging.getLogger("byogg").setLevel(logging.WARNING)
    os.environ.setdefault("MUJOCO_GL", "egl")
    if mode == "shared":
        return unit.fn(unit.args, Path(root)), None
    if mode != "driver":
        raise ValueError(f"unit mode: expected one of {MODES}, got {mode!r}")
    with tempfile.TemporaryDirectory(prefix="byogg-unit-") as scratch:
        value = unit.fn(unit.args, Path(scratch))
        base = Path(scratch)
        files = {p.relative_to(base).as_posix(): p.read_bytes() for p in sorted(base.rglob("*")) if p.is_file()}
    return value, files


def store(root: str | Path, unit: Unit, files: Mapping[str, bytes]) -> None:
    """Write a unit's returned ``files`` under ``root``: each atomically, the marker last.

    A marker folder is assembled as ``.<name>.partial`` beside it and renamed into place (an older
    folder of that name is replaced); a marker file is written after every other file.
    """
    root = Path(root)
    marker = (unit.marker or "").strip("/")
    if not marker and files:
        raise ValueError(f"{unit.key}: a unit without a marker wrote files ({sorted(files)[:3]})")
    inside = {k: v for k, v in files.items() if k.startswith(marker + "/")}
    rest = {k: v for k, v in files.items() if k not in inside and k != marker}
    for rel, data in sorted(rest.items()):
        _write(root / rel, data)
    if inside:
        target = root / marker
        tmp = target.with_name(f".{target.name}.partial")
        if tmp.exists():
            shutil.rmtree(tmp)
        for rel, data in sorted(inside.items()):
            path = tmp / rel[len(marker) + 1:]
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        if target.exists():
            shutil.rmtree(target)
        os.replace(tmp, target)
    if marker in files:
        _write(root / marker, files[marker])


def _write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
