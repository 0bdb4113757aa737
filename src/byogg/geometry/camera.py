"""Pinhole camera model (no distortion), OpenCV frame: x right, y down, z forward.

Pixel coordinates are ``(u, v) = (column, row)``; the centre of the top-left pixel is
``(0, 0)``. Depth is the z coordinate (along the optical axis), not the ray length.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from byogg.errors import CalibrationError, ShapeError

__all__ = ["Intrinsics", "HANNES_640x480", "D435_640x480", "parse_intrinsics_text"]


@dataclass(frozen=True, slots=True)
class Intrinsics:
    """Pinhole intrinsics in pixels, for images of ``width_px`` x ``height_px``.

    Example:
        >>> K = Intrinsics(fx=500.0, fy=500.0, cx=320.0, cy=240.0, width_px=640, height_px=480)
        >>> K.unproject(np.array([[320.0, 240.0]]), np.array([2.0]))
        array([[0., 0., 2.]])
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width_px: int
    height_px: int

    def __post_init__(self) -> None:
        vals = (self.fx, self.fy, self.cx, self.cy)
        if not all(np.isfinite(v) for v in vals):
            raise CalibrationError(f"intrinsics: expected finite fx fy cx cy, got {vals}")
        if self.fx <= 0 or self.fy <= 0:
            raise CalibrationError(f"intrinsics: expected fx > 0 and fy > 0, got fx={self.fx} fy={self.fy}")
        if self.width_px <= 0 or self.height_px <= 0:
            raise CalibrationError(
                f"intrinsics: expected a positive image size, got {self.width_px}x{self.height_px}"
            )

    @property
    def K_px(self) -> NDArray[np.float64]:
        """The (3, 3) camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def size_wh(self) -> tuple[int, int]:
        return (self.width_px, self.height_px)

    def project(self, points_cam_m: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Project camera-frame points.

        Args:
            points_cam_m: (N, 3) metres, camera frame.

        Returns:
            ``(uv_px (N, 2), z_m (N,))``. Points with ``z <= 0`` get NaN pixel coordinates.
        """
        p = np.asarray(points_cam_m, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ShapeError(f"points_cam_m: expected (N, 3), got {p.shape}", expected="(N, 3)", actual=p.shape)
        z = p[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(z > 0, self.fx * p[:, 0] / z + self.cx, np.nan)
            v = np.where(z > 0, self.fy * p[:, 1] / z + self.cy, np.nan)
        return np.stack([u, v], axis=1), z

    def unproject(self, uv_px: ArrayLike, depth_m: ArrayLike) -> NDArray[np.float64]:
        """Back-project pixels with z-depth to camera-frame points.

        Args:
            uv_px: (N, 2) pixel coordinates (column, row).
            depth_m: (N,) depth along z in metres.

        Returns:
            (N, 3) points in metres, camera frame.
        """
        uv = np.asarray(uv_px, dtype=np.float64)
        d = np.asarray(depth_m, dtype=np.float64)
        if uv.ndim != 2 or uv.shape[1] != 2 or d.shape != (uv.shape[0],):
            raise ShapeError(
                f"unproject: expected uv (N, 2) and depth (N,), got {uv.shape} and {d.shape}",
                expected="(N, 2), (N,)",
                actual=(uv.shape, d.shape),
            )
        x = (uv[:, 0] - self.cx) / self.fx * d
        y = (uv[:, 1] - self.cy) / self.fy * d
        return np.stack([x, y, d], axis=1)

    def unproject_depth(self, depth_m: ArrayLike) -> NDArray[np.float64]:
        """Back-project a whole depth image (H, W) to an organised cloud (H, W, 3) in metres."""
        d = np.asarray(depth_m, dtype=np.float64)
        if d.shape != (self.height_px, self.width_px):
            raise ShapeError(
                f"depth_m: expected ({self.height_px}, {self.width_px}) for these intrinsics, got {d.shape}",
                expected=(self.height_px, self.width_px),
                actual=d.shape,
            )
        v, u = np.mgrid[0 : self.height_px, 0 : self.width_px]
        x = (u - self.cx) / self.fx * d
        y = (v - self.cy) / self.fy * d
        return np.stack([x, y, d], axis=-1)

    def scaled(self, width_px: int, height_px: int) -> Intrinsics:
        """The same camera for images resized to ``width_px`` x ``height_px``."""
        sx, sy = width_px / self.width_px, height_px / self.height_px
        return Intrinsics(
            fx=self.fx * sx,
            fy=self.fy * sy,
            cx=(self.cx + 0.5) * sx - 0.5,
            cy=(self.cy + 0.5) * sy - 0.5,
            width_px=width_px,
            height_px=height_px,
        )


# The authors' calibration files (src/cameras/calib/*.txt), for 640x480 images.
HANNES_640x480 = Intrinsics(fx=609.6371, fy=608.7752, cx=323.7017, cy=247.6216, width_px=640, height_px=480)
D435_640x480 = Intrinsics(fx=614.1330, fy=614.4792, cx=318.9093, cy=249.5451, width_px=640, height_px=480)


def parse_intrinsics_text(text: str, where: str) -> tuple[tuple[float, float, float, float], tuple[int, int] | None]:
    r"""Parse the text of an intrinsics file: line 1 ``fx fy cx cy`` (pixels), optional line 2 ``width height``.

    ``#`` starts a comment and commas count as spaces. ``where`` names the file in the messages.

    Returns:
        ``((fx, fy, cx, cy), (width, height) or None)``.

    Raises:
        CalibrationError: no line 1, or a line that does not hold the numbers it must.

    Example:
        >>> parse_intrinsics_text("609.5 609.5 320 240  # hannes\n640 480\n", "K.txt")
        ((609.5, 609.5, 320.0, 240.0), (640, 480))
    """
    lines = [ln.split("#")[0].replace(",", " ").strip() for ln in text.splitlines()]
    lines = [ln for ln in lines if ln]
    if not lines:
        raise CalibrationError(f"{where}: empty intrinsics file (expected 'fx fy cx cy' on line 1)")
    try:
        vals = [float(x) for x in lines[0].split()]
    except ValueError:
        raise CalibrationError(f"{where}: line 1 must be four numbers 'fx fy cx cy', got {lines[0]!r}") from None
    if len(vals) != 4:
        raise CalibrationError(f"{where}: line 1 must be four numbers 'fx fy cx cy', got {len(vals)} values")
    size: tuple[int, int] | None = None
    if len(lines) > 1:
        try:
            wh = [float(x) for x in lines[1].split()]
        except ValueError:
            wh = []
        if len(wh) != 2 or not all(v > 0 and v.is_integer() for v in wh):
            raise CalibrationError(f"{where}: line 2 must be 'width height' (positive integers), got {lines[1]!r}")
        size = (int(wh[0]), int(wh[1]))
    fx, fy, cx, cy = vals
    return (fx, fy, cx, cy), size
