"""Microsoft 7-Scenes (Shotton et al., CVPR 2013) -> byogg sequence folders.

The dataset's layout: a scene folder (``redkitchen/``) holds ``seq-01/``, ``seq-02/``, ... and each
sequence folder holds, per frame::

    frame-000000.color.png   640x480 8-bit colour (copies such as andyzeng/tsdf-fusion's data/ use .jpg)
    frame-000000.depth.png   640x480 uint16 depth in millimetres, 65535 (and 0) = no value
    frame-000000.pose.txt    4x4 camera-to-world matrix (KinectFusion's track), metres

A folder of ``frame-*`` files is one sequence; a folder of ``seq-*`` folders is a scene, converted
into one sequence per ``seq-*``. An optional ``camera-intrinsics.txt`` (a 3x3 matrix, as the
tsdf-fusion copy has) gives the camera; without it the dataset's published 585/585/320/240.

What the conversion assumes (recorded in ``meta.json`` ``assumptions``):

* Frames are at 30 Hz (the dataset has no timestamps).
* The pose is that of the colour camera. 7-Scenes' poses come from KinectFusion on the depth
  stream, and colour and depth are **not registered** (the two Kinect cameras sit a few
  centimetres apart and the colour camera has no published calibration): the depth is written as
  if it were the colour camera's, pixel for pixel, so D0 carries an offset of a few pixels
  (about fx * baseline / depth) against the colour image.
* Depth 65535 becomes 0 (no value); other values are millimetres already.

The data is Microsoft Research's (non-commercial use); it is not part of byogg and is never
redistributed with it.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from byogg.errors import InputError
from byogg.geometry.camera import Intrinsics
from byogg.io.datasets.common import ConvertedFrame, read_depth_u16, write_converted
from byogg.io.images import read_rgb

__all__ = ["DEFAULT_K", "convert_7scenes", "list_7scenes_frames"]

DEFAULT_K = (585.0, 585.0, 320.0, 240.0)
FPS = 30.0
INVALID_MM = 65535
LICENCE = ("Microsoft Research 7-Scenes: non-commercial research use under Microsoft's licence terms; "
           "not redistributed with byogg")
_FRAME = re.compile(r"^frame-(\d+)\.color\.(png|jpg|jpeg)$", re.IGNORECASE)


def list_7scenes_frames(folder: Path) -> list[tuple[int, Path, Path, Path]]:
    """``(index, colour, depth, pose)`` of every ``frame-NNNNNN`` in ``folder``, by index.

    Raises:
        InputError: a frame whose depth or pose file is missing.
    """
    out = []
    for p in folder.iterdir():
        m = _FRAME.match(p.name)
        if not m:
            continue
        stem = p.name[: p.name.lower().index(".color.")]
        d, t = folder / f"{stem}.depth.png", folder / f"{stem}.pose.txt"
        for f in (d, t):
            if not f.is_file():
                raise InputError(f"{f}: missing (a 7-Scenes frame has .color, .depth.png and .pose.txt)")
        out.append((int(m.group(1)), p, d, t))
    return sorted(out)


def _read_pose(path: Path) -> NDArray[np.float64]:
    try:
        T = np.loadtxt(path, dtype=np.float64)
    except ValueError:
        raise InputError(f"{path}: expected a 4x4 matrix of numbers") from None
    if T.shape != (4, 4) or not np.all(np.isfinite(T)) or not np.allclose(T[3], [0, 0, 0, 1], atol=1e-6):
        raise InputError(f"{path}: expected a 4x4 camera-to-world matrix with last row 0 0 0 1, got shape {T.shape}")
    return T


def _read_intrinsics(folder: Path, size_wh: tuple[int, int]) -> tuple[Intrinsics, str]:
    """The sequence's ``camera-intrinsics.txt``, else its scene folder's, else the published default."""
    for path in (folder / "camera-intrinsics.txt", folder.parent / "camera-intrinsics.txt"):
        if not path.is_file():
            continue
        try:
            K = np.loadtxt(path, dtype=np.float64)
        except ValueError:
            raise InputError(f"{path}: expected a 3x3 camera matrix") from None
        if K.shape != (3, 3):
            raise InputError(f"{path}: expected a 3x3 camera matrix, got shape {K.shape}")
        fx, fy, cx, cy, src = K[0, 0], K[1, 1], K[0, 2], K[1, 2], str(path.resolve())
        break
    else:
        fx, fy, cx, cy = DEFAULT_K
        src = "the dataset's published default (585, 585, 320, 240)"
    return Intrinsics(fx=fx, fy=fy, cx=cx, cy=cy, width_px=size_wh[0], height_px=size_wh[1]), src


def _depth_mm(path: Path) -> Callable[[], NDArray[np.uint16]]:
    def read() -> NDArray[np.uint16]:
        d = read_depth_u16(path).copy()
        d[d == INVALID_MM] = 0
        return d

    return read


def _convert_one(folder: Path, out: Path, start: int, max_frames: int,
                 progress: Callable[[int, int], None] | None) -> dict[str, Any]:
    listed = list_7scenes_frames(folder)[start:]
    if max_frames:
        listed = listed[:max_frames]
    if not listed:
        raise InputError(f"{folder}: no 7-Scenes frames (frame-NNNNNN.color.png/jpg)")
    first = read_rgb(listed[0][1])
    K, k_src = _read_intrinsics(folder, (first.shape[1], first.shape[0]))
    frames = [ConvertedFrame(rgb_path=c, depth_mm=_depth_mm(d), T_world_cam=_read_pose(t), timestamp_s=idx / FPS)
              for idx, c, d, t in listed]
    meta = {
        "source": {
            "dataset": "Microsoft 7-Scenes",
            "path": str(folder.resolve()),
            "sequence": folder.resolve().name,
            "first_frame": listed[0][0],
            "licence": LICENCE,
        },
        "converter": "byogg convert 7scenes",
        "frames": {"written": len(frames), "start": start},
        "assumptions": {
            "timing": "30 Hz, frame index / 30 s (the dataset has no timestamps)",
            "intrinsics": k_src,
            "depth": "millimetres; 65535 and 0 = no value (written as 0)",
            "poses": "camera-to-world 4x4 per frame (KinectFusion), taken as the colour camera's",
            "registration": "colour and depth are not registered in 7-Scenes; the depth is used as if it "
                            "were the colour camera's (an offset of a few pixels in D0)",
        },
    }
    write_converted(out, frames, K, fps=FPS, meta=meta, progress=progress)
    return meta


def convert_7scenes(
    src: str | Path,
    out: str | Path,
    *,
    start: int = 0,
    max_frames: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> list[Path]:
    """Convert a 7-Scenes sequence folder (``frame-*`` files) into ``out``, or a scene folder (``seq-*``)
    into ``out/seq-NN`` each (see the module docstring).

    Args:
        src: a sequence folder or a scene folder.
        out: the sequence folder, or the folder of sequences for a scene (written atomically, each).
        start: first frame (in index order) to keep.
        max_frames: most frames to keep per sequence (0 = all).
        progress: called with (frames written, total) of the sequence being written.

    Returns:
        The sequence folders written.

    Raises:
        InputError: neither layout, or a frame with a missing or malformed file.
    """
    src, out = Path(src), Path(out)
    if not src.is_dir():
        raise InputError(f"{src}: not a 7-Scenes sequence or scene folder")
    seqs = sorted(p for p in src.iterdir() if p.is_dir() and p.name.startswith("seq-"))
    if not seqs:
        _convert_one(src, out, start, max_frames, progress)
        return [out]
    for s in seqs:  # check every sequence's frames before writing any
        if not list_7scenes_frames(s):
            raise InputError(f"{s}: no 7-Scenes frames (frame-NNNNNN.color.png/jpg)")
    written = []
    for s in seqs:
        _convert_one(s, out / s.name, start, max_frames, progress)
        written.append(out / s.name)
    return written
