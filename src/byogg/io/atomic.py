"""Atomic file writes: write a temporary sibling, rename it over the target when complete.

A reader (or a resumed run) sees either the previous file or the new one, never a half-written
file. The temporary file is ``.<name>.partial`` next to the target (same folder, so the rename is
atomic); it is removed when the writing fails. Folders: :class:`byogg.io.outputs.AtomicDir`.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_path", "write_text_atomic"]


@contextmanager
def atomic_path(path: str | Path, *, keep_suffix: bool = False) -> Iterator[Path]:
    """A temporary path to write ``path``'s content to; renamed to ``path`` when the block ends without error.

    Args:
        path: the target file (its folder must exist).
        keep_suffix: the temporary name ends with the target's suffix (``.<stem>.partial.png``), for writers
            that pick the format from the file name (matplotlib, OpenCV).

    Example:
        >>> # with atomic_path(out / "last.pt") as tmp:
        >>> #     torch.save(state, tmp)
    """
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}" if keep_suffix else f".{path.name}.partial")
    try:
        yield tmp
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, path)


def write_text_atomic(path: str | Path, text: str, *, encoding: str | None = None) -> Path:
    """Write ``text`` to ``path`` atomically; returns ``path``."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding=encoding)
    return path
