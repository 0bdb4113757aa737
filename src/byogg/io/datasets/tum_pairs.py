"""Frame pairs from TUM RGB-D in the layout of LucasSheng/dense-rgbd-visual-odometry's ``examples/`` -> sequences.

The layout::

    kinect_params.txt          3x3 camera matrix (the TUM "ROS default" 525/525/319.5/239.5)
    case_1/img_prev.png        640x480 colour of the first frame, img_curr.png of the second
    case_1/dep_prev.png        uint16 depth, value / 5000 = metres (TUM's scale), dep_curr.png
    case_1/pose_prev.txt       one line "tx ty tz qx qy qz qw": TUM ground truth (motion capture)
    case_2/...

Each ``case_*`` becomes a two-frame sequence ``OUT/case_*`` (world = the ``prev`` camera). The
pairs carry no timestamps: the two frames are written 1/30 s apart, so an RPE per second is not
defined on them (``byogg eval odometry`` reports none) while the ATE of the second frame is. The
camera is the folder's ``kinect_params.txt`` (``camera="file"``) or one of
:data:`byogg.io.datasets.tum_rgbd.TUM_CAMERAS` (fr1/fr2 undistort colour and depth). Depth becomes
``round(value / 5)`` millimetres.

TUM RGB-D data is CC BY 4.0; the repository it comes from has no licence file. Neither is part of
byogg or redistributed with it.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from byogg.errors import InputError
from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import make_T, matrix_from_quat_xyzw
from byogg.io.datasets.common import ConvertedFrame, write_converted
from byogg.io.datasets.tum_rgbd import LICENCE as TUM_LICENCE
from byogg.io.datasets.tum_rgbd import TUM_CAMERAS, tum_camera, tum_depth_reader
from byogg.io.images import read_rgb

__all__ = ["convert_tum_pairs"]


def _read_pose_line(path: Path) -> NDArray[np.float64]:
    if not path.is_file():
        raise InputError(f"{path}: missing (a case has pose_prev.txt and pose_curr.txt)")
    try:
        v = [float(x) for x in path.read_text().split()]
    except ValueError:
        raise InputError(f"{path}: expected 'tx ty tz qx qy qz qw'") from None
    if len(v) != 7 or not np.all(np.isfinite(v)) or np.linalg.norm(v[3:]) < 1e-9:
        raise InputError(f"{path}: expected 7 finite numbers 'tx ty tz qx qy qz qw'")
    return make_T(matrix_from_quat_xyzw(v[3:]), v[:3])


def _file_camera(src: Path, size_wh: tuple[int, int]) -> Intrinsics:
    path = src / "kinect_params.txt"
    if not path.is_file():
        raise InputError(f"{path}: missing (the layout's 3x3 camera matrix); or choose --camera")
    try:
        K = np.loadtxt(path, dtype=np.float64)
    except ValueError:
        raise InputError(f"{path}: expected a 3x3 camera matrix") from None
    if K.shape != (3, 3):
        raise InputError(f"{path}: expected a 3x3 camera matrix, got shape {K.shape}")
    return Intrinsics(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2], width_px=size_wh[0], height_px=size_wh[1])


def convert_tum_pairs(
    src: str | Path,
    out: str | Path,
    *,
    camera: str = "file",
    progress: Callable[[int, int], None] | None = None,
) -> list[Path]:
    """Convert every ``case_*`` of ``src`` into ``out/case_*`` (see the module docstring); returns them.

    Raises:
        InputError: no ``case_*`` folder, a missing or malformed file, an unknown ``camera``.
    """
    src, out = Path(src), Path(out)
    cases = sorted(p for p in src.iterdir() if p.is_dir() and p.name.startswith("case")) if src.is_dir() else []
    if not cases:
        raise InputError(f"{src}: no case_* folders (img_prev.png, dep_prev.png, pose_prev.txt, ... in each)")
    if camera != "file" and camera not in TUM_CAMERAS:
        raise InputError(f"--camera: expected file or one of {', '.join(TUM_CAMERAS)}, got {camera!r}")
    jobs = []
    for c in cases:  # read and check everything before writing anything
        for f in ("img_prev.png", "img_curr.png", "dep_prev.png", "dep_curr.png"):
            if not (c / f).is_file():
                raise InputError(f"{c / f}: missing")
        jobs.append((c, _read_pose_line(c / "pose_prev.txt"), _read_pose_line(c / "pose_curr.txt")))
    written = []
    for c, T_prev, T_curr in jobs:
        first = read_rgb(c / "img_prev.png")
        size = (first.shape[1], first.shape[0])
        if camera == "file":
            K, undistort = _file_camera(src, size), None
        else:
            K, undistort = tum_camera(camera, size)
        frames = []
        for k, (tag, T) in enumerate((("prev", T_prev), ("curr", T_curr))):
            img = c / f"img_{tag}.png"
            rgb_fn = (lambda p=img, u=undistort: u(read_rgb(p), False)) if undistort else None
            frames.append(ConvertedFrame(rgb_path=img, depth_mm=tum_depth_reader(c / f"dep_{tag}.png", undistort),
                                         T_world_cam=T, timestamp_s=k / 30.0, rgb_u8=rgb_fn))
        meta: dict[str, Any] = {
            "source": {
                "dataset": "TUM RGB-D frame pair (LucasSheng/dense-rgbd-visual-odometry examples)",
                "path": str(c.resolve()),
                "sequence": c.name,
                "licence": TUM_LICENCE + "; the pair's repository has no licence file",
            },
            "converter": "byogg convert tum-pairs",
            "camera": camera if camera != "file" else "kinect_params.txt",
            "undistorted": undistort is not None,
            "assumptions": {
                "timing": "unknown; the two frames are written 1/30 s apart (no RPE per second)",
                "depth_scale": "value / 5000 = metres (written as round(value / 5) mm)",
                "poses": "TUM ground truth of the colour camera (motion capture)",
            },
        }
        write_converted(out / c.name, frames, K, fps=30.0, meta=meta, progress=progress)
        written.append(out / c.name)
    return written
