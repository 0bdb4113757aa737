"""Sequence input contract (``docs/design.md``, "File contracts"): a folder, or a video file plus intrinsics.

```
SEQ/
  rgb/000000.png ...    8-bit RGB frames (png or jpg), sorted by name, all one size
  depth/000000.png ...  optional: uint16 PNG, depth along z in millimetres, 0 = no value
  intrinsics.txt        line 1: "fx fy cx cy"; optional line 2: "width height"
  poses.txt             optional ground truth, TUM lines, T_world_cam, world = camera of frame 0
  emg.csv               optional: header "t_s,open,close", EMG envelopes
  meta.json             optional: {"fps": 30, "timestamps": [t0, t1, ...], ...}
```

Frame i has timestamp i / fps (fps from meta.json, default 30), unless meta.json has ``timestamps``: then
frame i has ``timestamps[i]`` (seconds, one per frame, strictly increasing; a recorded live session writes
its real capture times there), and ``fps`` is the nominal rate.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.errors import InputError, SequenceError
from byogg.geometry.camera import Intrinsics
from byogg.io.atomic import write_text_atomic
from byogg.io.calibration import read_intrinsics, write_intrinsics
from byogg.io.images import IMAGE_SUFFIXES, image_size, read_depth_png, read_rgb, write_depth_png, write_rgb
from byogg.io.trajectory import read_tum, write_tum
from byogg.types import RgbFrame

__all__ = [
    "Sequence",
    "open_sequence",
    "open_image_folder",
    "open_depth_dataset",
    "read_emg_csv",
    "write_emg_csv",
    "SequenceWriter",
    "VIDEO_SUFFIXES",
]

log = logging.getLogger(__name__)

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm")
DEFAULT_FPS = 30.0


def _image_size(path: Path) -> tuple[int, int]:
    try:
        return image_size(path)
    except InputError as exc:
        raise SequenceError(str(exc)) from None


def read_emg_csv(path: str | Path) -> NDArray[np.float64]:
    """Read ``emg.csv`` (header ``t_s,open,close``) -> (N, 3) float64 [t_s, open, close].

    A last line without its line break that is not three numbers is an append a crash cut off: it is
    left out (logged), the rows before it are read.

    Raises:
        SequenceError: wrong header, non-numeric or non-finite values, or times not increasing.
    """
    path = Path(path)
    if not path.is_file():
        raise SequenceError(f"{path}: EMG file not found")
    text = path.read_text(errors="replace")
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if not lines or [h.strip() for h in lines[0].split(",")] != ["t_s", "open", "close"]:
        raise SequenceError(f"{path}: expected the header 't_s,open,close'")
    torn = len(lines) > 1 and not text.endswith("\n") and _emg_row(lines[-1]) is None
    if torn:  # an append cut off by a crash (the writers end every line with a line break)
        log.warning("%s: its last line %r is cut off (an interrupted append); left out", path, lines[-1][:40])
        lines = lines[:-1]
    rows = []
    for i, ln in enumerate(lines[1:], 2):
        v = _emg_row(ln)
        if v is None:
            raise SequenceError(f"{path}:{i}: expected three finite numbers 't_s,open,close', got {ln[:80]!r}")
        rows.append(v)
    arr = np.asarray(rows, dtype=np.float64).reshape(-1, 3)
    if len(arr) > 1 and np.any(np.diff(arr[:, 0]) <= 0):
        raise SequenceError(f"{path}: t_s must be strictly increasing")
    return arr


def _emg_row(line: str) -> list[float] | None:
    """``t_s,open,close`` of one line, or None when it is not three finite numbers."""
    try:
        v = [float(x) for x in line.split(",")]
    except ValueError:
        return None
    return v if len(v) == 3 and all(np.isfinite(v)) else None


def write_emg_csv(path: str | Path, emg: NDArray[np.float64]) -> None:
    emg = np.asarray(emg, dtype=np.float64).reshape(-1, 3)
    text = "t_s,open,close\n" + "".join(f"{t:.6f},{o:.6f},{c:.6f}\n" for t, o, c in emg)
    write_text_atomic(path, text)


@dataclass
class Sequence:
    """A validated sequence source. Frames are read lazily.

    Attributes:
        root: the sequence folder (or the video file).
        intrinsics: camera of every frame.
        fps: frames per second (timestamps are ``i / fps``).
        rgb_paths: frame files (empty for a video source).
        depth_paths: per-frame depth files, or None when the sequence has no depth.
        poses_gt: optional (N, 4, 4) ground-truth ``T_world_cam``.
        emg: optional (M, 3) EMG envelopes [t_s, open, close].
        meta: contents of meta.json.
        timestamps_s: optional (N,) capture time of each frame in seconds (meta.json ``timestamps``);
            None: frame ``i`` is at ``i / fps``.
    """

    root: Path
    intrinsics: Intrinsics
    fps: float
    rgb_paths: list[Path] = field(default_factory=list)
    depth_paths: list[Path] | None = None
    poses_gt: NDArray[np.float64] | None = None
    emg: NDArray[np.float64] | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    _video_frames: int = 0
    timestamps_s: NDArray[np.float64] | None = None

    def __len__(self) -> int:
        return len(self.rgb_paths) if self.rgb_paths else self._video_frames

    @property
    def has_depth(self) -> bool:
        return self.depth_paths is not None

    def timestamp_s(self, i: int) -> float:
        """Capture time of frame ``i`` in seconds: ``timestamps_s[i]`` when the sequence has them, else ``i / fps``."""
        if self.timestamps_s is not None:
            return float(self.timestamps_s[i])
        return i / self.fps

    def frame(self, i: int) -> RgbFrame:
        """Frame ``i`` as an :class:`RgbFrame` (with sensor depth when the sequence has it).

        Raises:
            SequenceError: unreadable image, or a frame whose size differs from the intrinsics.
        """
        return self._make_frame(i, *self.read(i))

    def read(self, i: int) -> tuple[NDArray[np.uint8], NDArray[np.float32] | None]:
        """Frame ``i`` as arrays: image (H, W, 3) uint8 RGB and depth (H, W) float32 metres (None without depth).

        Raises:
            SequenceError: a video source, or an image or depth file whose size differs from the intrinsics.
            InputError: an unreadable file (naming it).
        """
        if not self.rgb_paths:
            raise SequenceError(
                f"{self.root}: random access is not available for video sources; use frames()"
            )
        return self._checked(i, read_rgb(self.rgb_paths[i]))

    def _checked(
        self, i: int, rgb: NDArray[np.uint8]
    ) -> tuple[NDArray[np.uint8], NDArray[np.float32] | None]:
        k = self.intrinsics
        if rgb.shape[:2] != (k.height_px, k.width_px):
            where = self.rgb_paths[i] if self.rgb_paths else f"{self.root} frame {i}"
            raise SequenceError(
                f"{where}: frame is {rgb.shape[1]}x{rgb.shape[0]} but the sequence is {k.width_px}x{k.height_px}"
            )
        depth = None
        if self.depth_paths is not None:
            depth = read_depth_png(self.depth_paths[i])
            if depth.shape != (k.height_px, k.width_px):
                raise SequenceError(
                    f"{self.depth_paths[i]}: depth is {depth.shape[1]}x{depth.shape[0]}, frames are {k.width_px}x{k.height_px}"
                )
        return rgb, depth

    def _make_frame(self, i: int, rgb: NDArray[np.uint8], depth: NDArray[np.float32] | None) -> RgbFrame:
        return RgbFrame(
            image_rgb_u8=rgb,
            intrinsics=self.intrinsics,
            timestamp_s=self.timestamp_s(i),
            index=i,
            depth_sensor_m=depth,
        )

    def frames(self, start: int = 0) -> Iterator[RgbFrame]:
        """Iterate frames from ``start`` on."""
        if self.rgb_paths:
            for i in range(start, len(self.rgb_paths)):
                yield self.frame(i)
            return
        cap = cv2.VideoCapture(str(self.root))
        try:
            i = 0
            while True:
                ok, bgr = cap.read()
                if not ok:
                    break
                if i >= start:
                    yield self._make_frame(i, *self._checked(i, np.ascontiguousarray(bgr[..., ::-1])))
                i += 1
        finally:
            cap.release()


def _meta_timestamps(meta: dict[str, Any], n_frames: int, where: Path) -> NDArray[np.float64] | None:
    """meta.json's optional ``timestamps``: one finite time per frame in seconds, strictly increasing."""
    if "timestamps" not in meta:
        return None
    ts = meta["timestamps"]
    if not isinstance(ts, list) or not all(isinstance(t, (int, float)) and not isinstance(t, bool) for t in ts):
        raise SequenceError(f"{where}: field 'timestamps' must be a list of numbers (seconds, one per frame)")
    if any(abs(t) > 1e12 for t in ts):
        raise SequenceError(f"{where}: field 'timestamps' must be times in seconds, got a value beyond 1e12")
    arr = np.asarray(ts, dtype=np.float64)
    if len(arr) != n_frames:
        raise SequenceError(f"{where}: field 'timestamps' must have one time per frame ({n_frames}), got {len(arr)}")
    if not np.all(np.isfinite(arr)) or np.any(np.diff(arr) <= 0):
        raise SequenceError(f"{where}: field 'timestamps' must be finite and strictly increasing")
    return arr


def _checkpointed_meta(meta: dict[str, Any], n_files: int, fps: float, where: Path) -> dict[str, Any]:
    """meta.json of a recording whose writer stopped between two checkpoints (``n_frames`` equal to the number
    of ``timestamps``, fewer than the frame files): the later frames are kept, at the nominal rate after the
    last recorded time (``frames_without_times`` counts them; logged). Any other meta.json as it is."""
    n, ts = meta.get("n_frames"), meta.get("timestamps")
    ok = isinstance(n, int) and not isinstance(n, bool) and isinstance(ts, list) and n == len(ts) < n_files
    if not ok or not all(isinstance(t, (int, float)) and not isinstance(t, bool) and abs(t) <= 1e12 for t in ts):
        return meta  # _meta_timestamps names what is wrong
    last = float(ts[-1]) if ts else -1.0 / fps
    extra = [last + (k + 1) / fps for k in range(n_files - n)]
    log.warning("%s: indexes %d of the %d frames (the recording stopped after its last checkpoint); the %d later "
                "frames are kept at the nominal %g fps after the last recorded time", where, n, n_files, len(extra), fps)
    return {**meta, "timestamps": [*ts, *extra], "n_frames": n_files, "frames_without_times": len(extra)}


def _read_meta(path: Path) -> dict[str, Any]:
    """meta.json as a dict ({} when there is none); a damaged file is a one-line :class:`SequenceError`."""
    if not path.is_file():
        return {}
    try:
        meta = json.loads(path.read_bytes())
    except json.JSONDecodeError as exc:
        raise SequenceError(f"{path}: invalid JSON ({exc.msg} at line {exc.lineno})") from None
    except UnicodeDecodeError:
        raise SequenceError(f"{path}: not UTF-8 text (expected a JSON object)") from None
    except RecursionError:
        raise SequenceError(f"{path}: JSON nested too deeply (expected a JSON object of fields)") from None
    if not isinstance(meta, dict):
        raise SequenceError(f"{path}: expected a JSON object")
    return meta


def _meta_fps(meta: dict[str, Any], where: Path) -> float:
    """meta.json's ``fps`` (default 30): a finite positive number."""
    v = meta.get("fps", DEFAULT_FPS)
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v < 1e9 and np.isfinite(v)
    if not ok:
        raise SequenceError(f"{where}: field 'fps' must be a positive number, got {v!r}"[:200])
    return float(v)


def _list_images(folder: Path) -> list[Path]:
    """The image files of ``folder`` sorted by name (one directory scan: no stat per file where the file
    system gives the entry's type)."""
    with os.scandir(folder) as it:
        names = sorted(e.name for e in it if os.path.splitext(e.name)[1].lower() in IMAGE_SUFFIXES and e.is_file())
    return [folder / n for n in names]


def _read_frame_files(
    rgb_dir: Path, intrinsics_path: Path, depth_dir: Path | None
) -> tuple[list[Path], list[Path] | None, Intrinsics]:
    """List and check the frames of ``rgb_dir`` (and their depth PNGs in ``depth_dir``); read the camera file.

    Checks, in order: there are frames; each has ``depth_dir/<stem>.png`` (when ``depth_dir`` is given);
    they are readable images of one size; the intrinsics fit that size.
    """
    rgb = _list_images(rgb_dir)
    if not rgb:
        raise SequenceError(f"{rgb_dir}: no frames (no images with suffix {', '.join(IMAGE_SUFFIXES)})")
    depth_paths = None
    if depth_dir is not None:
        depth_paths = []
        for p in rgb:
            d = depth_dir / (p.stem + ".png")
            if not d.is_file():
                raise SequenceError(
                    f"{d}: missing depth for frame {p.name} (depth/ must have one PNG per frame)"
                )
            depth_paths.append(d)
    sizes = {p: _image_size(p) for p in rgb}
    first = sizes[rgb[0]]
    for p, s in sizes.items():
        if s != first:
            raise SequenceError(
                f"{p}: frame is {s[0]}x{s[1]} but {rgb[0].name} is {first[0]}x{first[1]} (all frames must be one size)"
            )
    K = read_intrinsics(intrinsics_path, size_wh=first)
    return rgb, depth_paths, K


def open_image_folder(
    rgb_dir: str | Path,
    intrinsics_path: str | Path,
    *,
    depth_dir: str | Path | None = None,
    fps: float | None = None,
) -> Sequence:
    """A plain folder of frames (all one size, one camera), optionally with depth PNGs, as a :class:`Sequence`.

    The frames are the ``.png``/``.jpg`` files of ``rgb_dir`` sorted by name; ``depth_dir`` (when given)
    holds ``<stem>.png`` (uint16 mm) for each. ``open_sequence`` reads a sequence folder's ``rgb/`` and
    ``depth/`` with the same checks.

    Raises:
        SequenceError: not a folder, no images, a missing depth PNG, or frames of different sizes
            (one line, naming the file).
        CalibrationError: missing or bad intrinsics file, or intrinsics for another size.
    """
    rgb_dir = Path(rgb_dir)
    if not rgb_dir.is_dir():
        raise SequenceError(f"{rgb_dir}: not a folder of images")
    ddir = Path(depth_dir) if depth_dir is not None else None
    if ddir is not None and not ddir.is_dir():
        raise SequenceError(f"{ddir}: not a folder of depth PNGs")
    rgb, depth_paths, K = _read_frame_files(rgb_dir, Path(intrinsics_path), ddir)
    fps_val = float(fps if fps is not None else DEFAULT_FPS)
    return Sequence(root=rgb_dir, intrinsics=K, fps=fps_val, rgb_paths=rgb, depth_paths=depth_paths)


def open_depth_dataset(root: str | Path) -> Sequence:
    """A depth dataset (``rgb/``, ``depth/`` with one PNG per frame, ``intrinsics.txt``), through :func:`open_sequence`.

    That is the layout ``byogg synth depth-dataset`` writes (its ``scenes/`` folder is ignored) and any
    sequence folder with depth.

    Raises:
        SequenceError: no ``rgb/`` or ``depth/`` folder, or the checks of :func:`open_sequence`.
        CalibrationError: missing or bad ``intrinsics.txt``.
    """
    root = Path(root)
    if not (root / "rgb").is_dir() or not (root / "depth").is_dir():
        raise SequenceError(f"{root}: not a depth dataset (expected rgb/ and depth/ folders)")
    return open_sequence(root)


def open_sequence(
    path: str | Path, *, intrinsics_path: str | Path | None = None, fps: float | None = None
) -> Sequence:
    """Open and validate a sequence folder or a video file.

    Args:
        path: a sequence folder (``docs/design.md``, "File contracts") or a video file.
        intrinsics_path: intrinsics file (required for a video unless ``intrinsics.txt`` sits beside it;
            overrides the folder's own file).
        fps: override the frame rate (frame ``i`` is then at ``i / fps``, meta.json's ``timestamps`` unused).

    Raises:
        SequenceError: on any violation of the contract, naming the file or field.
        CalibrationError: on bad intrinsics.
    """
    path = Path(path)
    if not path.exists():
        raise SequenceError(f"{path}: no such sequence folder or video file")
    if path.is_file():
        return _open_video(path, intrinsics_path, fps)
    rgb_dir = path / "rgb"
    if not rgb_dir.is_dir():
        raise SequenceError(f"{path}: not a sequence folder (missing rgb/ with the frames)")
    kpath = Path(intrinsics_path) if intrinsics_path else path / "intrinsics.txt"
    ddir = path / "depth"
    rgb, depth_paths, K = _read_frame_files(rgb_dir, kpath, ddir if ddir.is_dir() else None)
    meta = _read_meta(path / "meta.json")
    fps_val = float(fps) if fps is not None else _meta_fps(meta, path / "meta.json")
    meta = _checkpointed_meta(meta, len(rgb), fps_val, path / "meta.json")
    poses = None
    if (path / "poses.txt").is_file():
        try:
            _, poses = read_tum(path / "poses.txt")
        except InputError as exc:
            raise SequenceError(str(exc)) from None
    emg = read_emg_csv(path / "emg.csv") if (path / "emg.csv").is_file() else None
    timestamps = _meta_timestamps(meta, len(rgb), path / "meta.json") if fps is None else None
    return Sequence(
        root=path,
        intrinsics=K,
        fps=fps_val,
        rgb_paths=rgb,
        depth_paths=depth_paths,
        poses_gt=poses,
        emg=emg,
        meta=meta,
        timestamps_s=timestamps,
    )


def _open_video(path: Path, intrinsics_path: str | Path | None, fps: float | None) -> Sequence:
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise SequenceError(f"{path}: not a sequence folder or a video file ({', '.join(VIDEO_SUFFIXES)})")
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise SequenceError(f"{path}: video cannot be opened")
        ok, bgr = cap.read()
        if not ok:
            raise SequenceError(f"{path}: video has no readable frames")
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        vfps = cap.get(cv2.CAP_PROP_FPS)
    finally:
        cap.release()
    kpath = Path(intrinsics_path) if intrinsics_path else path.with_name("intrinsics.txt")
    if not kpath.is_file():
        raise SequenceError(f"{path}: a video needs an intrinsics file (--intrinsics K.txt)")
    K = read_intrinsics(kpath, size_wh=(bgr.shape[1], bgr.shape[0]))
    fps_val = float(fps or (vfps if vfps and vfps > 0 else DEFAULT_FPS))
    return Sequence(root=path, intrinsics=K, fps=fps_val, _video_frames=max(n, 1))


class SequenceWriter:
    """Write a sequence in the input contract, atomically.

    Frames go to ``<root>.partial/``; :meth:`finish` writes intrinsics, poses, EMG and meta and
    renames the folder to ``root``. A writer that is not finished (an exception) removes its
    partial folder, so ``root`` either is complete or does not exist.

    Example:
        >>> # with SequenceWriter(out, K, fps=30) as w:
        >>> #     w.add(rgb, depth_m=depth, T_world_cam=T)
    """

    def __init__(
        self, root: str | Path, intrinsics: Intrinsics, *, fps: float = DEFAULT_FPS, image_format: str = "png"
    ) -> None:
        self.root = Path(root)
        self.intrinsics = intrinsics
        self.fps = float(fps)
        self.ext = "." + image_format.lstrip(".")
        self.tmp = self.root.with_name(self.root.name + ".partial")
        if self.tmp.exists():
            shutil.rmtree(self.tmp)
        (self.tmp / "rgb").mkdir(parents=True)
        self.n = 0
        self._poses: list[NDArray[np.float64]] = []
        self._has_depth: bool | None = None
        self.extra_dir = self.tmp  # for truth/ or other side files

    def add(
        self,
        image_rgb_u8: NDArray[np.uint8],
        *,
        depth_m: NDArray[np.floating] | None = None,
        T_world_cam: NDArray[np.float64] | None = None,
    ) -> int:
        """Append one frame; returns its index."""
        k = self.intrinsics
        if image_rgb_u8.shape != (k.height_px, k.width_px, 3):
            raise SequenceError(
                f"frame {self.n}: expected {(k.height_px, k.width_px, 3)}, got {image_rgb_u8.shape}"
            )
        has_depth = depth_m is not None
        if self._has_depth is None:
            self._has_depth = has_depth
            if has_depth:
                (self.tmp / "depth").mkdir()
        elif self._has_depth != has_depth:
            raise SequenceError(f"frame {self.n}: depth must be given for every frame or for none")
        name = f"{self.n:06d}"
        write_rgb(self.tmp / "rgb" / (name + self.ext), image_rgb_u8)
        if has_depth:
            write_depth_png(self.tmp / "depth" / (name + ".png"), depth_m)
        if T_world_cam is not None:
            self._poses.append(np.asarray(T_world_cam, dtype=np.float64))
        self.n += 1
        return self.n - 1

    def finish(self, *, emg: NDArray[np.float64] | None = None, meta: dict[str, Any] | None = None) -> Path:
        """Write the side files and move the sequence into place; returns ``root``."""
        write_intrinsics(self.tmp / "intrinsics.txt", self.intrinsics)
        if self._poses:
            if len(self._poses) != self.n:
                raise SequenceError(f"poses given for {len(self._poses)} of {self.n} frames")
            write_tum(self.tmp / "poses.txt", [i / self.fps for i in range(self.n)], self._poses)
        if emg is not None:
            write_emg_csv(self.tmp / "emg.csv", emg)
        m = {"fps": self.fps, "n_frames": self.n}
        m.update(meta or {})
        (self.tmp / "meta.json").write_text(json.dumps(m, indent=2, default=_json_default))
        if self.root.exists():
            shutil.rmtree(self.root)
        os.replace(self.tmp, self.root)
        return self.root

    def abort(self) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)

    def __enter__(self) -> SequenceWriter:
        return self

    def __exit__(self, exc_type: Any, *_: Any) -> None:
        if exc_type is not None:
            self.abort()
        elif self.tmp.exists():
            self.finish()


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
