"""Image files: 8-bit RGB frames and uint16 millimetre depth PNGs.

A reader checks an image's size in its header before decoding it: a header claiming more than
:data:`MAX_IMAGE_PIXELS` pixels (a damaged file, or a decompression bomb) is refused in one line,
never allocated.
"""

from __future__ import annotations

import os
import struct
import warnings
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from PIL import Image

from byogg.errors import InputError

__all__ = [
    "IMAGE_SUFFIXES",
    "MAX_IMAGE_PIXELS",
    "image_size",
    "depth_from_mm_u16",
    "depth_to_mm_u16",
    "quantize_depth_mm",
    "read_depth_png",
    "read_rgb",
    "write_depth_png",
    "write_rgb",
]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
MAX_IMAGE_PIXELS = 100_000_000
"""The most pixels (width x height) an image file may claim; 12 times a 4K frame."""

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def image_size(path: str | Path) -> tuple[int, int]:
    """(width, height) in pixels from an image file's header, without decoding the pixels.

    A PNG's size is read from its IHDR chunk (24 bytes); other formats through Pillow's lazy open.

    Raises:
        InputError: not a readable image header, a zero size, or more than :data:`MAX_IMAGE_PIXELS` pixels.
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY)
        try:
            head = os.read(fd, 24)
        finally:
            os.close(fd)
    except OSError as exc:
        raise InputError(f"{path}: cannot read the image ({exc.strerror})") from None
    if len(head) == 24 and head[:8] == _PNG_MAGIC and head[12:16] == b"IHDR":
        w, h = struct.unpack(">II", head[16:24])
    else:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", Image.DecompressionBombWarning)
                with Image.open(path) as im:
                    w, h = im.size
        except Image.DecompressionBombError:
            raise InputError(f"{path}: image header claims more than {2 * Image.MAX_IMAGE_PIXELS} pixels; expected "
                             f"at most {MAX_IMAGE_PIXELS} (a damaged file?)") from None
        except Exception:  # Pillow's format plugins raise errors of many types on a damaged header
            raise InputError(f"{path}: not a readable image (corrupt or unsupported format)") from None
    if w <= 0 or h <= 0 or w * h > MAX_IMAGE_PIXELS:
        raise InputError(
            f"{path}: image header claims {w}x{h} pixels; expected a non-empty image of at most "
            f"{MAX_IMAGE_PIXELS} pixels (a damaged file?)"
        )
    return int(w), int(h)


def read_rgb(path: str | Path) -> NDArray[np.uint8]:
    """Read an 8-bit image as (H, W, 3) uint8 RGB.

    Raises:
        InputError: if the file is missing, not an image, not 8-bit, or claims too many pixels
            (:func:`image_size`).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: image file not found")
    image_size(path)
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError(f"{path}: not a readable image (corrupt or unsupported format)")
    if img.dtype != np.uint8:
        raise InputError(f"{path}: expected an 8-bit RGB image, got dtype {img.dtype}")
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
    elif img.shape[2] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    else:
        raise InputError(f"{path}: expected 1, 3 or 4 channels, got {img.shape[2]}")
    return np.ascontiguousarray(img)


def write_rgb(path: str | Path, image_rgb_u8: NDArray[np.uint8]) -> None:
    """Write (H, W, 3) uint8 RGB as PNG or JPEG (by suffix)."""
    img = np.asarray(image_rgb_u8)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"{path}: expected (H, W, 3) uint8 RGB, got {img.shape} {img.dtype}")
    if not cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR)):
        raise InputError(f"{path}: could not write image")


def read_depth_png(path: str | Path) -> NDArray[np.float32]:
    """Read a uint16 millimetre depth PNG as (H, W) float32 metres (0 = no value).

    Raises:
        InputError: if the file is missing, unreadable, not single-channel uint16, or claims too many
            pixels (:func:`image_size`).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: depth file not found")
    image_size(path)
    d = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if d is None:
        raise InputError(f"{path}: not a readable depth image")
    if d.dtype != np.uint16 or d.ndim != 2:
        raise InputError(f"{path}: expected a single-channel uint16 PNG (depth in mm), got {d.shape} {d.dtype}")
    return depth_from_mm_u16(d)


def depth_to_mm_u16(depth_m: NDArray[np.floating]) -> NDArray[np.uint16]:
    """(H, W) depth in metres -> uint16 millimetres as a depth PNG stores it (invalid/NaN/<=0 -> 0, clipped at 65.535 m)."""
    d = np.asarray(depth_m, dtype=np.float64)
    mm = np.where(np.isfinite(d) & (d > 0), np.round(d * 1000.0), 0.0)
    return np.clip(mm, 0, 65535).astype(np.uint16)


def depth_from_mm_u16(depth_mm: NDArray[np.integer]) -> NDArray[np.float32]:
    """uint16 millimetres -> (H, W) float32 metres (0 = no value), as :func:`read_depth_png` returns them."""
    return np.asarray(depth_mm).astype(np.float32) / 1000.0


def quantize_depth_mm(depth_m: NDArray[np.floating]) -> NDArray[np.float32]:
    """Depth in metres as a millimetre depth sensor (and a depth PNG) gives it back: the recording of a
    frame with this depth reads back bit for bit."""
    return depth_from_mm_u16(depth_to_mm_u16(depth_m))


def write_depth_png(path: str | Path, depth_m: NDArray[np.floating]) -> None:
    """Write (H, W) depth in metres as a uint16 millimetre PNG; invalid/NaN/<=0 -> 0, clipped at 65.535 m."""
    d = np.asarray(depth_m, dtype=np.float64)
    if d.ndim != 2:
        raise InputError(f"{path}: expected (H, W) depth, got {d.shape}")
    mm = depth_to_mm_u16(d)
    if not cv2.imwrite(str(path), mm):
        raise InputError(f"{path}: could not write depth PNG")
