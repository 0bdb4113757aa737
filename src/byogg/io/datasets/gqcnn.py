"""The gqcnn example RGB-D images (Dex-Net, Primesense Carmine) -> a depth data set folder.

The layout (BerkeleyAutomation/gqcnn ``data/examples/``, each group optionally with a ``primesense/`` subfolder)::

    single_object/color_0.png     640x480 8-bit RGB
    single_object/depth_0.npy     float32 (480, 640) or (480, 640, 1), metres (0 / NaN = no value)
    single_object/segmask_0.png   uint8 0/255, the object's pixels (optional)
    clutter/...                   the same names
    calib/primesense.intr         JSON: _fx _fy _cx _cy _width _height (or primesense.intr beside the groups)

The frames are unrelated still views (not a sequence), so they become the depth data set layout of
``byogg synth depth-dataset`` that ``byogg eval depth`` reads: ``rgb/NNNNNN.png`` (the file copied byte for
byte), ``depth/NNNNNN.png`` (uint16 millimetres, ``round(1000 d)``, 0 = no value), ``masks/NNNNNN.png``
(the segmask, when there is one), ``intrinsics.txt`` and ``meta.json`` (the source of every frame, the
licence, what was assumed). Groups in the order ``single_object``, ``clutter``; frames by index.

The gqcnn data are the University of California's (educational, research and not-for-profit use); they are
not part of byogg or redistributed with it.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.errors import InputError
from byogg.geometry.camera import Intrinsics
from byogg.io.calibration import write_intrinsics
from byogg.io.outputs import AtomicDir, to_jsonable

__all__ = ["GQCNN_GROUPS", "convert_gqcnn", "read_gqcnn_intrinsics"]

GQCNN_GROUPS = ("single_object", "clutter")
LICENCE = "gqcnn (UC Regents): educational, research and not-for-profit use only (its LICENSE)"
_FRAME = re.compile(r"^color_(\d+)\.png$")


def read_gqcnn_intrinsics(path: Path) -> Intrinsics:
    """The camera of a gqcnn ``.intr`` file (JSON with ``_fx _fy _cx _cy _width _height``).

    Raises:
        InputError: missing file, not JSON, or a missing / non-positive value.
    """
    if not path.is_file():
        raise InputError(f"{path}: missing (the gqcnn camera file, JSON with _fx _fy _cx _cy _width _height)")
    try:
        d = json.loads(path.read_text())
        v = {k: float(d[f"_{k}"]) for k in ("fx", "fy", "cx", "cy", "width", "height")}
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: expected JSON with _fx _fy _cx _cy _width _height ({exc})") from None
    if min(v["fx"], v["fy"], v["width"], v["height"]) <= 0:
        raise InputError(f"{path}: focal lengths and size must be positive, got {v}")
    return Intrinsics(fx=v["fx"], fy=v["fy"], cx=v["cx"], cy=v["cy"], width_px=int(v["width"]),
                      height_px=int(v["height"]))


def _group_dir(src: Path, group: str) -> Path | None:
    for d in (src / group / "primesense", src / group):
        if d.is_dir() and any(_FRAME.match(p.name) for p in d.iterdir()):
            return d
    return None


def _intrinsics_path(src: Path) -> Path:
    for p in (src / "calib" / "primesense.intr", src / "primesense.intr"):
        if p.is_file():
            return p
    return src / "calib" / "primesense.intr"


def _depth_mm(path: Path, size_hw: tuple[int, int]) -> NDArray[np.uint16]:
    if not path.is_file():
        raise InputError(f"{path}: missing (every color_i.png needs its depth_i.npy)")
    try:
        d = np.load(path, allow_pickle=False)
    except ValueError as exc:
        raise InputError(f"{path}: not a numpy array file ({exc})") from None
    if d.ndim == 3 and d.shape[2] == 1:
        d = d[..., 0]
    if d.shape != size_hw or not np.issubdtype(d.dtype, np.floating):
        raise InputError(f"{path}: expected float depth in metres of shape {size_hw}, got {d.dtype} {d.shape}")
    d = np.where(np.isfinite(d) & (d > 0), d, 0.0)
    if d.max() * 1000.0 >= 65535:
        raise InputError(f"{path}: depth up to {d.max():.1f} m does not fit uint16 millimetres")
    return np.round(d * 1000.0).astype(np.uint16)


def convert_gqcnn(src: str | Path, out: str | Path) -> dict[str, Any]:
    """Convert the gqcnn example images under ``src`` into the depth data set ``out`` (module docstring).

    Returns:
        The ``meta.json`` written.

    Raises:
        InputError: no group with frames, a missing or malformed depth, image or camera file, an image of
            another size than the camera's.
    """
    src, out = Path(src), Path(out)
    jobs: list[tuple[str, int, Path]] = []
    for g in GQCNN_GROUPS:
        d = _group_dir(src, g)
        if d is None:
            continue
        idx = sorted(int(m.group(1)) for p in d.iterdir() if (m := _FRAME.match(p.name)))
        jobs += [(g, i, d) for i in idx]
    if not jobs:
        raise InputError(f"{src}: no gqcnn frames (single_object/ or clutter/ with color_i.png and depth_i.npy)")
    K = read_gqcnn_intrinsics(_intrinsics_path(src))
    size_hw = (K.height_px, K.width_px)
    frames = []
    with AtomicDir(out) as tmp:
        for sub in ("rgb", "depth", "masks"):
            (tmp / sub).mkdir()
        for k, (g, i, d) in enumerate(jobs):
            name = f"{k:06d}.png"
            img = cv2.imread(str(d / f"color_{i}.png"), cv2.IMREAD_UNCHANGED)
            if img is None or img.dtype != np.uint8 or img.ndim != 3 or img.shape[:2] != size_hw:
                got = "unreadable" if img is None else f"{img.dtype} {img.shape}"
                raise InputError(f"{d / f'color_{i}.png'}: expected 8-bit colour of {size_hw[1]}x{size_hw[0]}, got {got}")
            shutil.copyfile(d / f"color_{i}.png", tmp / "rgb" / name)
            cv2.imwrite(str(tmp / "depth" / name), _depth_mm(d / f"depth_{i}.npy", size_hw))
            mask = d / f"segmask_{i}.png"
            if mask.is_file():
                shutil.copyfile(mask, tmp / "masks" / name)
            frames.append({"image": name, "group": g, "source": str((d / f"color_{i}.png").resolve()),
                           "mask": mask.is_file()})
        write_intrinsics(tmp / "intrinsics.txt", K)
        meta = {
            "source": {"dataset": "gqcnn example images (Dex-Net, Primesense Carmine)", "path": str(src.resolve()),
                       "licence": LICENCE},
            "converter": "byogg convert gqcnn",
            "n_images": len(frames),
            "frames": frames,
            "assumptions": {
                "depth": "float metres, registered to the colour image (as the example images are)",
                "intrinsics": "the .intr file's (the generic Primesense values, not a per-device calibration)",
            },
        }
        (tmp / "meta.json").write_text(json.dumps(to_jsonable(meta), indent=2) + "\n")
    return meta
