"""Image and depth encodings for messages: raw arrays, PNG (lossless; depth as uint16 millimetres) or JPEG.

Depth: ``raw`` (float32 metres), ``mm`` (uint16 millimetres, uncompressed: half the bytes, as exact as a depth
sensor's millimetre steps) or ``png`` (the same millimetres, compressed). 0 is "no value" in ``mm`` and ``png``.

A received image is checked before it is decoded: its header's size must be the size the message declares
(read with Pillow, which parses the header only), so a small file cannot unpack into a huge image.
"""

from __future__ import annotations

import io

import cv2
import numpy as np
from numpy.typing import NDArray
from PIL import Image

from byogg.net.wire import MessageError

__all__ = ["IMAGE_ENCODINGS", "DEPTH_ENCODINGS", "decode_depth", "decode_image", "encode_depth", "encode_image"]

IMAGE_ENCODINGS = ("raw", "png", "jpeg")
DEPTH_ENCODINGS = ("raw", "mm", "png")  # mm, png: uint16 millimetres, 0 = no value (rounded to the millimetre)
_MAX_MM = 65535


def encode_image(rgb_u8: NDArray[np.uint8], encoding: str, *, jpeg_quality: int = 90) -> NDArray[np.uint8]:
    """(H, W, 3) RGB as the array a message carries: itself (``raw``) or the bytes of a PNG or JPEG file."""
    if encoding == "raw":
        return rgb_u8
    bgr = cv2.cvtColor(np.ascontiguousarray(rgb_u8), cv2.COLOR_RGB2BGR)
    params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)] if encoding == "jpeg" else [cv2.IMWRITE_PNG_COMPRESSION, 1]
    ok, buf = cv2.imencode(".jpg" if encoding == "jpeg" else ".png", bgr, params)
    if not ok:
        raise ValueError(f"image: {encoding} encoding failed")
    return buf.reshape(-1)


def _check_header(data: NDArray[np.uint8], fmt: str, size_wh: tuple[int, int], modes: tuple[str, ...], what: str) -> None:
    try:
        with Image.open(io.BytesIO(data.tobytes())) as im:
            found, mode, size = im.format, im.mode, im.size
    except Exception as exc:  # Pillow raises many kinds on garbage
        raise MessageError("invalid", f"{what}: not a {fmt} file ({type(exc).__name__})") from None
    if found != fmt or mode not in modes or size != tuple(size_wh):
        raise MessageError("invalid", f"{what}: expected a {fmt} of {size_wh[0]}x{size_wh[1]} in {modes}, got "
                           f"{found} {size[0]}x{size[1]} {mode}")


def decode_image(data: NDArray[np.uint8], encoding: str, size_wh: tuple[int, int]) -> NDArray[np.uint8]:
    """The (H, W, 3) uint8 RGB image of a message's array (``size_wh`` as the message declares it).

    Raises:
        MessageError: ``invalid``: the array is not an image of that size in that encoding.
    """
    w, h = size_wh
    if encoding == "raw":
        if data.dtype != np.uint8 or data.shape != (h, w, 3):
            raise MessageError("invalid", f"image: expected uint8 ({h}, {w}, 3), got {data.dtype} {data.shape}")
        return data
    if data.dtype != np.uint8 or data.ndim != 1:
        raise MessageError("invalid", f"image: expected the bytes of a {encoding} file, got {data.dtype} {data.shape}")
    fmt = "JPEG" if encoding == "jpeg" else "PNG"
    _check_header(data, fmt, size_wh, ("RGB",), "image")
    bgr = cv2.imdecode(data, cv2.IMREAD_COLOR)
    if bgr is None or bgr.shape != (h, w, 3):
        raise MessageError("invalid", f"image: the {fmt} file does not decode to {w}x{h}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def encode_depth(depth_m: NDArray[np.float32], encoding: str) -> NDArray:
    """(H, W) float32 metres (0 or NaN: no value) as a message's array: itself, uint16 millimetres, or their PNG."""
    if encoding == "raw":
        return np.ascontiguousarray(depth_m, dtype=np.float32)
    d = np.asarray(depth_m, dtype=np.float64)
    mm = np.clip(np.where(np.isfinite(d) & (d > 0), np.round(d * 1000.0), 0.0), 0, _MAX_MM).astype(np.uint16)
    if encoding == "mm":
        return mm
    ok, buf = cv2.imencode(".png", mm, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise ValueError("depth: png encoding failed")
    return buf.reshape(-1)


def decode_depth(data: NDArray, encoding: str, size_wh: tuple[int, int]) -> NDArray[np.float32]:
    """The (H, W) float32 depth in metres of a message's array (``mm``, ``png``: millimetres, 0 = no value).

    Raises:
        MessageError: ``invalid``: not a depth of that size in that encoding, or non-finite values.
    """
    w, h = size_wh
    if encoding == "raw":
        if data.dtype != np.float32 or data.shape != (h, w):
            raise MessageError("invalid", f"depth: expected float32 ({h}, {w}), got {data.dtype} {data.shape}")
        return data
    if encoding == "mm":
        if data.dtype != np.uint16 or data.shape != (h, w):
            raise MessageError("invalid", f"depth: expected uint16 ({h}, {w}) millimetres, got {data.dtype} {data.shape}")
        return data.astype(np.float32) / 1000.0
    if data.dtype != np.uint8 or data.ndim != 1:
        raise MessageError("invalid", f"depth: expected the bytes of a png file, got {data.dtype} {data.shape}")
    _check_header(data, "PNG", size_wh, ("I;16", "I;16B", "I"), "depth")
    mm = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if mm is None or mm.shape != (h, w) or mm.dtype != np.uint16:
        raise MessageError("invalid", f"depth: the png file does not decode to {w}x{h} uint16")
    return mm.astype(np.float32) / 1000.0  # as a depth PNG reads back: millimetre steps, bit for bit
