"""Intrinsics files for the camera sources, checked against the size of the frames the camera delivers.

The format is the one of the sequence contract's ``intrinsics.txt``, parsed by
:func:`byogg.geometry.camera.parse_intrinsics_text` (as ``byogg.io.calibration`` does): line 1 ``fx fy cx cy`` in pixels, optional
line 2 ``width height``; ``#`` starts a comment, commas count as spaces. Reading happens in two
steps, so a bad file fails before a device is opened: :func:`read_intrinsics_file` parses it, and
:meth:`IntrinsicsFile.for_frames` gives the :class:`~byogg.geometry.camera.Intrinsics` for the
frame size seen on the device, or a :class:`~byogg.errors.CalibrationError` naming both sizes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from byogg.errors import CalibrationError
from byogg.geometry.camera import Intrinsics, parse_intrinsics_text

__all__ = ["IntrinsicsFile", "read_intrinsics_file"]


@dataclass(frozen=True, slots=True)
class IntrinsicsFile:
    """A parsed intrinsics file.

    Attributes:
        path: where it was read.
        fx, fy, cx, cy: pinhole parameters in pixels.
        size_wh: the image size on line 2, or None when the file has no second line.
    """

    path: Path
    fx: float
    fy: float
    cx: float
    cy: float
    size_wh: tuple[int, int] | None

    def for_frames(self, frame_wh: tuple[int, int], source: str) -> Intrinsics:
        """The intrinsics of frames of size ``frame_wh`` (width, height) in pixels.

        Args:
            frame_wh: the size of the frames the camera delivers.
            source: what delivers them, for the message (e.g. ``"uvc camera 0"``).

        Raises:
            CalibrationError: the file gives another size, or its values are not a valid camera.
        """
        fw, fh = int(frame_wh[0]), int(frame_wh[1])
        if self.size_wh is not None and self.size_wh != (fw, fh):
            w, h = self.size_wh
            raise CalibrationError(
                f"{self.path}: intrinsics are for {w}x{h} images but {source} delivers {fw}x{fh} frames"
            )
        try:
            return Intrinsics(fx=self.fx, fy=self.fy, cx=self.cx, cy=self.cy, width_px=fw, height_px=fh)
        except CalibrationError as exc:
            raise CalibrationError(f"{self.path}: {exc}") from None


def read_intrinsics_file(path: str | Path) -> IntrinsicsFile:
    """Parse an intrinsics file (``fx fy cx cy`` on line 1, optional ``width height`` on line 2).

    Raises:
        CalibrationError: the file is missing or unreadable, or a line does not hold the numbers it must.
    """
    path = Path(path)
    if not path.is_file():
        raise CalibrationError(f"{path}: intrinsics file not found (expected 'fx fy cx cy' on line 1)")
    try:
        text = path.read_text(errors="replace")
    except OSError as exc:
        raise CalibrationError(f"{path}: cannot read the intrinsics file ({exc.strerror})") from None
    (fx, fy, cx, cy), size = parse_intrinsics_text(text, str(path))
    return IntrinsicsFile(path=path, fx=fx, fy=fy, cx=cx, cy=cy, size_wh=size)
