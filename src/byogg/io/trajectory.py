"""TUM trajectory files: one line ``t tx ty tz qx qy qz qw`` per pose (``T_world_cam``)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from byogg.errors import InputError
from byogg.geometry.se3 import make_T, matrix_from_quat_xyzw, quat_xyzw_from_matrix
from byogg.io.atomic import write_text_atomic

__all__ = ["read_tum", "write_tum", "format_tum"]


def format_tum(timestamps_s: Sequence[float], T_world_cams: Sequence[NDArray[np.float64]]) -> str:
    """TUM text for poses (N, 4, 4) at ``timestamps_s`` (N,)."""
    if len(timestamps_s) != len(T_world_cams):
        raise InputError(f"trajectory: {len(timestamps_s)} timestamps for {len(T_world_cams)} poses")
    out = []
    for t, T in zip(timestamps_s, T_world_cams, strict=True):
        T = np.asarray(T, dtype=np.float64)
        q = quat_xyzw_from_matrix(T[:3, :3])
        x, y, z = T[:3, 3]
        out.append(f"{t:.6f} {x:.9f} {y:.9f} {z:.9f} {q[0]:.9f} {q[1]:.9f} {q[2]:.9f} {q[3]:.9f}")
    return "\n".join(out) + ("\n" if out else "")


def write_tum(path: str | Path, timestamps_s: Sequence[float], T_world_cams: Sequence[NDArray[np.float64]]) -> None:
    write_text_atomic(path, format_tum(timestamps_s, T_world_cams))


def read_tum(path: str | Path) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Read a TUM file -> (timestamps_s (N,), T_world_cam (N, 4, 4)).

    Raises:
        InputError: missing file or a line that is not 8 numbers (names the line).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: trajectory file not found")
    ts, Ts = [], []
    for i, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        try:
            v = [float(x) for x in line.split()]
        except ValueError:
            raise InputError(f"{path}:{i}: expected 't tx ty tz qx qy qz qw', got {line!r}") from None
        q = np.asarray(v[4:] if len(v) == 8 else [0.0], dtype=np.float64)
        if len(v) != 8 or not np.all(np.isfinite(v)) or np.abs(q).max() < 1e-9:
            raise InputError(f"{path}:{i}: expected 8 finite numbers 't tx ty tz qx qy qz qw' with a non-zero quaternion")
        ts.append(v[0])
        Ts.append(make_T(matrix_from_quat_xyzw(q / np.abs(q).max()), v[1:4]))  # scaled: |q|^2 cannot overflow
    return np.asarray(ts), np.asarray(Ts).reshape(-1, 4, 4)
