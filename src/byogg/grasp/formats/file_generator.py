"""The ``file`` grasp generator: grasps another program wrote, one file per reference frame.

Any tool can be brought without writing Python: it writes, for each reference frame, a file with grasps in
that frame's camera (OpenCV: x right, y down, z forward, metres), and byogg reads the k-th file (sorted
names in ``path``, or ``path`` itself when it is a file) at the k-th ``generate`` call, i.e. for the
k-th reference frame of a run (``cycle`` starts again after the last; otherwise one more call is an
error). The cloud byogg passes is not used.

Formats (``format = "auto"`` tells them apart by extension and keys):

* ``byogg``: ``.npz`` with ``contacts_m`` (N, 3), ``approaches`` (N, 3), ``baselines`` (N, 3), ``widths_m``
  (N,), ``scores`` (N,) (:func:`save_grasps` writes it);
* ``cgn``: ``.npz`` from Contact-GraspNet's ``inference.py``: ``pred_grasps_cam`` (N, 4, 4), ``scores``,
  ``contact_pts`` [, ``gripper_openings``], as arrays or as the per-segment dicts that script saves
  (those are pickled: set ``allow_pickle = true`` for files you trust; ``segment`` picks one segment,
  otherwise all are used) (:mod:`byogg.grasp.formats.cgn`);
* ``graspnet``: ``.npy`` (N, 17) GraspNet-1Billion ``GraspGroup`` rows, or ``.npz`` with ``grasp_group``
  (:mod:`byogg.grasp.formats.graspnet`);
* ``base_pose``: ``.npz`` with ``poses`` (N, 4, 4) gripper-base poses, ``scores`` [, ``widths_m``], e.g.
  GraspGen's output; ``gripper`` describes the gripper (:mod:`byogg.grasp.formats.base_pose`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from byogg.errors import ConfigError, InputError
from byogg.grasp.base import GRASP
from byogg.grasp.formats.base_pose import BaseGripper, from_base_poses
from byogg.grasp.formats.cgn import from_cgn
from byogg.grasp.formats.graspnet import from_graspnet
from byogg.types import GraspSet, PointCloud

__all__ = ["FileGraspsConfig", "FileGraspGenerator", "read_grasps_file", "save_grasps", "FORMATS"]

FORMATS = ("auto", "byogg", "cgn", "graspnet", "base_pose")
_BYOGG_KEYS = ("contacts_m", "approaches", "baselines", "widths_m", "scores")


@dataclass(frozen=True, slots=True, kw_only=True)
class FileGraspsConfig:
    """Parameters of the ``file`` generator.

    Attributes:
        path: a grasps file, or a folder of them (one per reference frame, read in sorted order).
        pattern: glob of the files in a folder.
        format: one of ``FORMATS``.
        cycle: after the last file, start again at the first (otherwise an error).
        allow_pickle: read pickled object arrays (the per-segment dicts of Contact-GraspNet's inference.py).
        segment: with per-segment dicts, the segment id to use (None: all segments).
        extra_opening_m: ``cgn`` files without openings: opening = offset + this (Contact-GraspNet: 0.005).
        gripper: the gripper of ``base_pose`` files.
    """

    path: str = ""
    pattern: str = "*"
    format: str = "auto"
    cycle: bool = False
    allow_pickle: bool = False
    segment: float | None = None
    extra_opening_m: float = 0.005
    gripper: BaseGripper = field(default_factory=BaseGripper)

    def __post_init__(self) -> None:
        if self.format not in FORMATS:
            raise ConfigError(f"grasps.file.format: expected one of {list(FORMATS)}, got {self.format!r}")
        if not (0 <= self.extra_opening_m < 0.1):
            raise ConfigError(f"grasps.file.extra_opening_m: expected in [0, 0.1) m, got {self.extra_opening_m!r}")


def save_grasps(path: str | Path, grasps: GraspSet) -> None:
    """Write a GraspSet as a ``byogg`` grasps file (``.npz``)."""
    np.savez(path, **{k: getattr(grasps, k) for k in _BYOGG_KEYS})


def _merge(obj: Any, segment: float | None, what: str) -> np.ndarray:
    """A Contact-GraspNet value: an array, or a {segment: array} dict (0-d object array) merged or picked."""
    if isinstance(obj, np.ndarray) and obj.dtype == object and obj.ndim == 0:
        obj = obj.item()
    if isinstance(obj, dict):
        if segment is not None:
            hits = [v for k, v in obj.items() if float(k) == float(segment)]
            if not hits:
                raise InputError(f"{what}: no segment {segment!r} (segments: {sorted(float(k) for k in obj)})")
            return np.asarray(hits[0])
        vals = [np.asarray(v) for v in obj.values() if np.asarray(v).size]
        return np.concatenate([v.reshape(-1, *v.shape[1:]) if v.ndim else v.reshape(1) for v in vals]) if vals else np.zeros(0)
    return np.asarray(obj)


def read_grasps_file(path: str | Path, cfg: FileGraspsConfig | None = None) -> GraspSet:
    """One grasps file -> GraspSet (camera frame).

    Raises:
        InputError: unreadable file, unknown layout, missing keys, or pickled data without ``allow_pickle``.
    """
    cfg = cfg or FileGraspsConfig()
    p = Path(path)
    fmt = cfg.format
    try:
        with open(p, "rb") as fh:
            magic = fh.read(6)
        if magic[:2] != b"PK" and magic != b"\x93NUMPY":
            raise InputError(f"{p}: cannot be read as .npy/.npz (not a NumPy file)")
        data = np.load(p, allow_pickle=cfg.allow_pickle)
    except (OSError, ValueError) as exc:
        raise InputError(f"{p}: cannot be read as .npy/.npz ({str(exc).splitlines()[0]})") from exc
    keys = set(data.files) if isinstance(data, np.lib.npyio.NpzFile) else set()
    if fmt == "auto":
        if not keys:
            fmt = "graspnet"
        elif set(_BYOGG_KEYS) <= keys:
            fmt = "byogg"
        elif {"pred_grasps_cam", "scores", "contact_pts"} <= keys:
            fmt = "cgn"
        elif "grasp_group" in keys:
            fmt = "graspnet"
        elif {"poses", "scores"} <= keys:
            fmt = "base_pose"
        else:
            raise InputError(f"{p}: unknown grasps layout (keys {sorted(keys)}); formats: {list(FORMATS[1:])}")
    try:
        if fmt == "graspnet":
            return from_graspnet(data["grasp_group"] if keys else data)
        if fmt == "byogg":
            return GraspSet(**{k: np.asarray(data[k], dtype=np.float64) for k in _BYOGG_KEYS})
        if fmt == "cgn":
            seg = cfg.segment
            ops = _merge(data["gripper_openings"], seg, str(p)) if "gripper_openings" in keys else None
            return from_cgn(
                _merge(data["pred_grasps_cam"], seg, str(p)).reshape(-1, 4, 4), _merge(data["scores"], seg, str(p)).reshape(-1),
                _merge(data["contact_pts"], seg, str(p)).reshape(-1, 3), None if ops is None else ops.reshape(-1),
                extra_opening_m=cfg.extra_opening_m,
            )
        widths = np.asarray(data["widths_m"]) if "widths_m" in keys else None
        return from_base_poses(np.asarray(data["poses"]), np.asarray(data["scores"]), widths, gripper=cfg.gripper)
    except KeyError as exc:
        raise InputError(f"{p}: format {fmt!r} needs key {exc}") from exc
    except ValueError as exc:
        if "allow_pickle" in str(exc):
            raise InputError(
                f"{p}: holds pickled objects (Contact-GraspNet's per-segment dicts); set allow_pickle = true for files you trust"
            ) from exc
        raise InputError(f"{p}: {str(exc).splitlines()[0]}") from exc


class FileGraspGenerator:
    """Reads the k-th grasps file at the k-th call (see the module docstring)."""

    def __init__(self, cfg: FileGraspsConfig) -> None:
        self.cfg = cfg
        p = Path(cfg.path)
        if not cfg.path or not p.exists():
            raise ConfigError(f"grasps.file.path: no such file or folder: {cfg.path or '(none given)'}")
        self.files = sorted(f for f in p.glob(cfg.pattern) if f.is_file()) if p.is_dir() else [p]
        if not self.files:
            raise ConfigError(f"grasps.file.path: no file matches {cfg.pattern!r} in {p}")
        self.calls = 0

    def reset(self) -> None:
        """Start again at the first file."""
        self.calls = 0

    def generate(self, cloud: PointCloud, *, rng: np.random.Generator) -> GraspSet:
        """The grasps of the next reference frame (``cloud`` and ``rng`` are not used)."""
        k = self.calls
        if k >= len(self.files) and not self.cfg.cycle:
            raise InputError(f"grasps.file: no grasps file for reference frame {k + 1} (only {len(self.files)} in {self.cfg.path})")
        self.calls += 1
        return read_grasps_file(self.files[k % len(self.files)], self.cfg)


@GRASP.register("file", config=FileGraspsConfig, summary="grasps another program wrote, one file per reference frame (byogg, CGN, GraspNet-1B, base poses)")
def _make_file(cfg: FileGraspsConfig) -> FileGraspGenerator:
    return FileGraspGenerator(cfg)
