"""What every converter shares: one converted frame, the writer of a sequence folder, small readers.

A converted sequence is the sequence contract (``byogg.io.sequence``): ``rgb/NNNNNN.<png|jpg>``
(the dataset's own file, copied byte for byte unless the converter changes the pixels),
``depth/NNNNNN.png`` (uint16 millimetres, 0 = no value), ``intrinsics.txt``, ``poses.txt``
(``T_world_cam``, world = the camera of frame 0 of the converted sequence, TUM lines at the
frames' times) and ``meta.json`` (``fps``, ``timestamps``, ``source`` with the dataset, its path and
its licence, and what the converter assumed).
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.errors import InputError
from byogg.geometry.camera import Intrinsics
from byogg.io.calibration import write_intrinsics
from byogg.io.outputs import AtomicDir, to_jsonable
from byogg.io.trajectory import write_tum

__all__ = ["ConvertedFrame", "read_depth_u16", "rebase_poses", "write_converted"]


@dataclass(frozen=True)
class ConvertedFrame:
    """One frame of a dataset, as it goes into the sequence.

    Attributes:
        rgb_path: the dataset's colour image (8-bit png or jpg).
        depth_mm: a callable returning the (H, W) uint16 depth in millimetres (0 = no value), read
            lazily so that a conversion holds one frame at a time.
        T_world_cam: (4, 4) the dataset's pose of the colour camera (any world frame).
        timestamp_s: the frame's time in seconds (any origin).
        rgb_u8: a callable returning a changed (H, W, 3) uint8 RGB image (e.g. undistorted) to write
            instead of copying ``rgb_path``; None: the file is copied.
    """

    rgb_path: Path
    depth_mm: Callable[[], NDArray[np.uint16]]
    T_world_cam: NDArray[np.float64]
    timestamp_s: float
    rgb_u8: Callable[[], NDArray[np.uint8]] | None = None


def read_depth_u16(path: Path) -> NDArray[np.uint16]:
    """A dataset's 16-bit depth PNG as stored (no scaling).

    Raises:
        InputError: a missing or unreadable file, or one that is not single-channel uint16.
    """
    if not path.is_file():
        raise InputError(f"{path}: depth image not found")
    d = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if d is None or d.dtype != np.uint16 or d.ndim != 2:
        got = "unreadable" if d is None else f"{d.shape} {d.dtype}"
        raise InputError(f"{path}: expected a single-channel 16-bit depth PNG, got {got}")
    return d


def rebase_poses(T_world_cams: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, 4, 4) poses re-expressed with world = the camera of the first: ``inv(T_0) @ T_i``."""
    T = np.asarray(T_world_cams, dtype=np.float64)
    return np.einsum("ij,njk->nik", np.linalg.inv(T[0]), T)


def _check_rotation(T: NDArray[np.float64], where: str) -> None:
    R = T[:3, :3]
    if not np.all(np.isfinite(T)) or abs(np.linalg.det(R) - 1.0) > 1e-3 or np.abs(R @ R.T - np.eye(3)).max() > 1e-3:
        raise InputError(f"{where}: not a rigid camera pose (rotation not orthonormal)")


def write_converted(
    out: Path,
    frames: Sequence[ConvertedFrame],
    intrinsics: Intrinsics,
    *,
    fps: float,
    meta: dict[str, Any],
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Write ``frames`` as the sequence folder ``out``, atomically (a failed conversion leaves ``out`` as it was).

    Frame times become seconds since the first frame (``meta.json`` ``timestamps``); poses are
    re-expressed in the first frame's camera (:func:`rebase_poses`).

    Args:
        out: the sequence folder to write (replaced when it exists).
        frames: the frames in time order (at least one).
        intrinsics: the camera of every written image.
        fps: the nominal frame rate.
        meta: more ``meta.json`` fields (``source`` and the converter's assumptions).
        progress: called with (frames written, total).

    Raises:
        InputError: no frames, times not increasing, a bad pose or image, an image of another size.
    """
    if not frames:
        raise InputError(f"{out}: no frames to write (nothing in the source had colour, depth and a pose)")
    t = np.array([f.timestamp_s for f in frames], dtype=np.float64)
    if np.any(np.diff(t) <= 0):
        raise InputError(f"{out}: frame times must be strictly increasing")
    for f in frames:
        _check_rotation(np.asarray(f.T_world_cam), str(f.rgb_path))
    poses = rebase_poses(np.stack([f.T_world_cam for f in frames]))
    times = t - t[0]
    size = (intrinsics.height_px, intrinsics.width_px)
    with AtomicDir(out) as tmp:
        (tmp / "rgb").mkdir()
        (tmp / "depth").mkdir()
        for i, f in enumerate(frames):
            name = f"{i:06d}"
            if f.rgb_u8 is None:
                suffix = f.rgb_path.suffix.lower().replace(".jpeg", ".jpg")
                dst = tmp / "rgb" / (name + suffix)
                shutil.copyfile(f.rgb_path, dst)
                shape = _image_shape(dst)
            else:
                img = f.rgb_u8()
                shape = img.shape[:2]
                cv2.imwrite(str(tmp / "rgb" / (name + ".png")), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
            depth = f.depth_mm()
            if shape != size or depth.shape != size:
                raise InputError(
                    f"{f.rgb_path}: colour {shape[::-1]} and depth {depth.shape[::-1]} must both be "
                    f"{size[1]}x{size[0]} (the intrinsics' size)"
                )
            if not cv2.imwrite(str(tmp / "depth" / (name + ".png")), depth.astype(np.uint16)):
                raise InputError(f"{out}: could not write depth PNG {name}.png")
            if progress:
                progress(i + 1, len(frames))
        write_intrinsics(tmp / "intrinsics.txt", intrinsics)
        write_tum(tmp / "poses.txt", list(times), list(poses))
        m = {"fps": float(fps), "n_frames": len(frames), **meta, "timestamps": times}
        (tmp / "meta.json").write_text(json.dumps(to_jsonable(m), indent=2) + "\n")
    return out


def _image_shape(path: Path) -> tuple[int, int]:
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None or img.dtype != np.uint8:
        raise InputError(f"{path}: not a readable 8-bit colour image")
    return img.shape[:2]
