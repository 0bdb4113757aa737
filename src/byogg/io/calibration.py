"""Camera intrinsics files (the authors' calib format).

``intrinsics.txt``: line 1 ``fx fy cx cy`` (pixels); optional line 2 ``width height``.
"""

from __future__ import annotations

from pathlib import Path

from byogg.errors import CalibrationError
from byogg.geometry.camera import Intrinsics, parse_intrinsics_text
from byogg.io.atomic import write_text_atomic

__all__ = ["read_intrinsics", "write_intrinsics"]


def read_intrinsics(path: str | Path, size_wh: tuple[int, int] | None = None) -> Intrinsics:
    """Parse an intrinsics file.

    Args:
        path: the file.
        size_wh: image size to use when the file has no second line (e.g. from the first frame).
            If both are given they must agree.

    Raises:
        CalibrationError: missing file, wrong number of values, non-numbers, non-positive focal
            lengths, or a size that disagrees with ``size_wh``.
    """
    path = Path(path)
    if not path.is_file():
        raise CalibrationError(f"{path}: intrinsics file not found (expected 'fx fy cx cy' on line 1)")
    (fx, fy, cx, cy), file_size = parse_intrinsics_text(path.read_text(errors="replace"), str(path))
    if file_size and size_wh and tuple(file_size) != tuple(size_wh):
        raise CalibrationError(
            f"{path}: intrinsics are for {file_size[0]}x{file_size[1]} images but the frames are {size_wh[0]}x{size_wh[1]}"
        )
    size = file_size or size_wh
    if size is None:
        raise CalibrationError(f"{path}: image size unknown (add 'width height' on line 2)")
    try:
        return Intrinsics(fx=fx, fy=fy, cx=cx, cy=cy, width_px=int(size[0]), height_px=int(size[1]))
    except CalibrationError as exc:
        raise CalibrationError(f"{path}: {exc}") from None


def write_intrinsics(path: str | Path, intrinsics: Intrinsics) -> None:
    """Write ``fx fy cx cy`` and ``width height``."""
    k = intrinsics
    write_text_atomic(path, f"{k.fx:.6f} {k.fy:.6f} {k.cx:.6f} {k.cy:.6f}\n{k.width_px} {k.height_px}\n")
