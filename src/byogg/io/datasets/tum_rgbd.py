"""TUM RGB-D (Sturm et al., IROS 2012) -> a byogg sequence folder.

The dataset's layout (one sequence, e.g. ``rgbd_dataset_freiburg1_xyz/``)::

    rgb.txt, depth.txt      "timestamp filename" lines ('#' comments), unix seconds
    groundtruth.txt         "timestamp tx ty tz qx qy qz qw": the colour camera's optical centre in
                            the motion-capture world, ~100 Hz
    rgb/*.png               640x480 8-bit colour, ~30 Hz
    depth/*.png             640x480 uint16, value / 5000 = metres along z, 0 = no value, already
                            registered to the colour images by the OpenNI driver

What the conversion does (recorded in ``meta.json`` ``assumptions``):

* **Association**: each colour frame takes the depth image nearest in time within
  ``max_dt_s`` (0.02 s), each depth image used once, nearest pairs first (the dataset's own
  ``associate.py``); the depth is used as if taken at the colour frame's time.
* **Ground truth**: the pose at the colour frame's time, interpolated between the two bracketing
  motion-capture poses (linear position, spherical rotation) when they are at most
  ``max_gt_gap_s`` (0.05 s) apart; frames outside the ground truth's span or in a gap are dropped.
* **Depth**: ``round(value / 5)`` millimetres (5000 units per metre), 0 stays 0.
* **Camera**: ``"ros-default"`` (default) is 525/525/319.5/239.5 without undistortion, the
  dataset's own recommendation for its registered images; ``"fr1"``/``"fr2"``/``"fr3"`` are the
  dataset's calibrated colour intrinsics of those Kinects, and for fr1 and fr2 (radial-tangential
  distortion) colour and depth are undistorted with the same map (depth by nearest neighbour) onto a
  pinhole camera with those intrinsics. ``"auto"`` picks fr1/fr2/fr3 from the folder name
  (``freiburgN``), else ``ros-default``.
* Times become seconds since the first kept frame (``meta.json`` ``timestamps``), the poses the
  first kept frame's camera (``poses.txt``).

The data is CC BY 4.0 (TUM); it is not part of byogg and is never redistributed with it.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from byogg.errors import InputError
from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import make_T
from byogg.io.datasets.common import ConvertedFrame, read_depth_u16, write_converted
from byogg.io.images import read_rgb

__all__ = [
    "TUM_CAMERAS",
    "associate",
    "convert_tum_rgbd",
    "interpolate_poses",
    "read_tum_list",
    "tum_camera",
    "tum_depth_reader",
]

DEPTH_UNITS_PER_M = 5000.0
LICENCE = "TUM RGB-D: CC BY 4.0 (cite Sturm et al., IROS 2012); not redistributed with byogg"

# name -> (fx, fy, cx, cy, distortion k1 k2 p1 p2 k3): the dataset's published colour calibrations
TUM_CAMERAS: dict[str, tuple[float, float, float, float, tuple[float, ...]]] = {
    "ros-default": (525.0, 525.0, 319.5, 239.5, (0.0, 0.0, 0.0, 0.0, 0.0)),
    "fr1": (517.306408, 516.469215, 318.643040, 255.313989, (0.262383, -0.953104, -0.005358, 0.002628, 1.163314)),
    "fr2": (520.908620, 521.007327, 325.141442, 249.701764, (0.231222, -0.784899, -0.003257, -0.000105, 0.917205)),
    "fr3": (535.4, 539.2, 320.1, 247.6, (0.0, 0.0, 0.0, 0.0, 0.0)),
}


def read_tum_list(path: Path, n_fields: int) -> tuple[NDArray[np.float64], list[list[str]]]:
    """A TUM list file: (N,) timestamps and the other fields of each line ('#' lines skipped).

    Raises:
        InputError: a missing file, or a line without a number and ``n_fields`` fields after it.
    """
    if not path.is_file():
        raise InputError(f"{path}: not found (a TUM RGB-D sequence has rgb.txt, depth.txt and groundtruth.txt)")
    ts, rest = [], []
    for k, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        try:
            t = float(parts[0])
        except ValueError:
            raise InputError(f"{path}:{k}: expected a timestamp first, got {line!r}") from None
        if len(parts) != n_fields + 1 or not np.isfinite(t):
            raise InputError(f"{path}:{k}: expected a timestamp and {n_fields} fields, got {line!r}")
        ts.append(t)
        rest.append(parts[1:])
    order = np.argsort(ts, kind="stable")
    return np.asarray(ts, dtype=np.float64)[order], [rest[i] for i in order]


def associate(t_a: NDArray[np.float64], t_b: NDArray[np.float64], max_dt_s: float) -> list[tuple[int, int]]:
    """Pairs (i, j) of ``t_a[i]`` and ``t_b[j]`` closer than ``max_dt_s``, nearest first, each index once,
    sorted by i (the TUM benchmark's ``associate.py``, without its offset)."""
    t_b = np.asarray(t_b, dtype=np.float64)
    cand = []
    for i, t in enumerate(np.asarray(t_a, dtype=np.float64)):
        lo, hi = np.searchsorted(t_b, t - max_dt_s), np.searchsorted(t_b, t + max_dt_s, side="right")
        cand.extend((abs(t - t_b[j]), i, j) for j in range(lo, hi) if abs(t - t_b[j]) < max_dt_s)
    cand.sort()
    used_a, used_b, out = set(), set(), []
    for _, i, j in cand:
        if i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            out.append((i, j))
    return sorted(out)


def interpolate_poses(
    t_gt: NDArray[np.float64], T_gt: NDArray[np.float64], t: NDArray[np.float64], max_gap_s: float
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Poses at times ``t`` between the bracketing ground-truth poses (linear position, slerp rotation).

    Args:
        t_gt: (M,) increasing ground-truth times.
        T_gt: (M, 4, 4) ground-truth poses.
        t: (N,) query times.
        max_gap_s: largest accepted time between the two bracketing poses.

    Returns:
        ``(poses (N, 4, 4), ok (N,))``: ``ok`` is False outside the span or across a larger gap
        (those poses are the identity).
    """
    t = np.asarray(t, dtype=np.float64)
    out = np.tile(np.eye(4), (len(t), 1, 1))
    if len(t_gt) < 2:
        return out, np.zeros(len(t), dtype=bool)
    k = np.clip(np.searchsorted(t_gt, t, side="right"), 1, len(t_gt) - 1)
    lo, hi = t_gt[k - 1], t_gt[k]
    ok = (t >= t_gt[0]) & (t <= t_gt[-1]) & (hi - lo <= max_gap_s)
    if not ok.any():
        return out, ok
    slerp = Slerp(t_gt, Rotation.from_matrix(T_gt[:, :3, :3]))
    tq = t[ok]
    w = ((tq - lo[ok]) / np.maximum(hi[ok] - lo[ok], 1e-12))[:, None]
    out[ok, :3, 3] = (1 - w) * T_gt[k[ok] - 1, :3, 3] + w * T_gt[k[ok], :3, 3]
    out[ok, :3, :3] = slerp(tq).as_matrix()
    return out, ok


def _camera_name(src: Path, camera: str) -> str:
    if camera != "auto":
        if camera not in TUM_CAMERAS:
            raise InputError(f"--camera: expected auto or one of {', '.join(TUM_CAMERAS)}, got {camera!r}")
        return camera
    m = re.search(r"freiburg([123])", src.resolve().name)
    return f"fr{m.group(1)}" if m else "ros-default"


def tum_camera(name: str, size_wh: tuple[int, int]) -> tuple[Intrinsics, Callable | None]:
    """The written camera, and a function undistorting an image (or None when the camera has no distortion)."""
    fx, fy, cx, cy, dist = TUM_CAMERAS[name]
    K = Intrinsics(fx=fx, fy=fy, cx=cx, cy=cy, width_px=size_wh[0], height_px=size_wh[1])
    if not any(dist):
        return K, None
    Km = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]], dtype=np.float64)
    mx, my = cv2.initUndistortRectifyMap(Km, np.asarray(dist), None, Km, size_wh, cv2.CV_32FC1)

    def undistort(img: NDArray, nearest: bool) -> NDArray:
        interp = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
        return cv2.remap(img, mx, my, interp, borderMode=cv2.BORDER_CONSTANT, borderValue=0)

    return K, undistort


def tum_depth_reader(path: Path, undistort: Callable | None) -> Callable[[], NDArray[np.uint16]]:
    def read() -> NDArray[np.uint16]:
        raw = read_depth_u16(path)
        mm = np.round(raw.astype(np.float64) * (1000.0 / DEPTH_UNITS_PER_M)).astype(np.uint16)
        return undistort(mm, True) if undistort else mm

    return read


def convert_tum_rgbd(
    src: str | Path,
    out: str | Path,
    *,
    camera: str = "ros-default",
    max_dt_s: float = 0.02,
    max_gt_gap_s: float = 0.05,
    start: int = 0,
    max_frames: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Convert one TUM RGB-D sequence folder ``src`` into the sequence folder ``out`` (see the module docstring).

    Args:
        src: the dataset's sequence folder.
        out: the sequence folder to write (atomically).
        camera: ``"ros-default"``, ``"fr1"``, ``"fr2"``, ``"fr3"`` or ``"auto"``.
        max_dt_s: colour-depth association tolerance, seconds.
        max_gt_gap_s: largest ground-truth gap to interpolate across, seconds.
        start: first associated frame to keep.
        max_frames: most frames to keep (0 = all).
        progress: called with (frames written, total).

    Returns:
        The ``meta.json`` written.

    Raises:
        InputError: a missing or malformed list file, missing images, no frame with depth and pose.
    """
    src, out = Path(src), Path(out)
    if not src.is_dir():
        raise InputError(f"{src}: not a TUM RGB-D sequence folder")
    name = _camera_name(src, camera)
    t_rgb, rgb_files = read_tum_list(src / "rgb.txt", 1)
    t_dep, dep_files = read_tum_list(src / "depth.txt", 1)
    t_gt, gt_rows = read_tum_list(src / "groundtruth.txt", 7)
    T_gt = np.stack([make_T(Rotation.from_quat([float(x) for x in r[3:]]).as_matrix(), [float(x) for x in r[:3]])
                     for r in gt_rows]) if gt_rows else np.zeros((0, 4, 4))
    pairs = associate(t_rgb, t_dep, max_dt_s)
    t_pairs = np.array([t_rgb[i] for i, _ in pairs], dtype=np.float64)
    poses, ok = interpolate_poses(t_gt, T_gt, t_pairs, max_gt_gap_s)
    kept = [(i, j, poses[k]) for k, (i, j) in enumerate(pairs) if ok[k]][start:]
    if max_frames:
        kept = kept[:max_frames]
    if not kept:
        raise InputError(f"{src}: no colour frame has both a depth image and a ground-truth pose")
    first = read_rgb(src / rgb_files[kept[0][0]][0])
    K, undistort = tum_camera(name, (first.shape[1], first.shape[0]))
    frames = []
    for i, j, T in kept:
        rgb_path = src / rgb_files[i][0]
        rgb_fn = (lambda p=rgb_path: undistort(read_rgb(p), False)) if undistort else None
        frames.append(ConvertedFrame(rgb_path=rgb_path, depth_mm=tum_depth_reader(src / dep_files[j][0], undistort),
                                     T_world_cam=T, timestamp_s=float(t_rgb[i]), rgb_u8=rgb_fn))
    dts = [abs(t_rgb[i] - t_dep[j]) for i, j, _ in kept]
    meta = {
        "source": {
            "dataset": "TUM RGB-D",
            "path": str(src.resolve()),
            "sequence": src.resolve().name,
            "licence": LICENCE,
            "first_timestamp_s": float(t_rgb[kept[0][0]]),
        },
        "converter": "byogg convert tum-rgbd",
        "camera": name,
        "undistorted": undistort is not None,
        "frames": {
            "rgb": len(t_rgb),
            "associated_with_depth": len(pairs),
            "with_ground_truth": int(ok.sum()),
            "written": len(frames),
            "start": start,
        },
        "assumptions": {
            "depth_scale": "dataset value / 5000 = metres (written as round(value / 5) mm)",
            "association": f"nearest depth within {max_dt_s} s, each used once (median |dt| "
                           f"{1e3 * float(np.median(dts)):.1f} ms); depth taken at the colour frame's time",
            "ground_truth": f"interpolated at the colour frame's time between mocap poses at most {max_gt_gap_s} s apart",
            "registration": "depth registered to colour by the OpenNI driver (the dataset's statement)",
        },
    }
    write_converted(out, frames, K, fps=30.0, meta=meta, progress=progress)
    return meta
