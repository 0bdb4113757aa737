"""byogg's own message envelope: a fixed header, a JSON document of fields, then raw little-endian arrays.

Layout (all little-endian)::

    offset 0   4 bytes  magic b"BYOG"
           4   u16      schema version (:data:`SCHEMA_VERSION`)
           6   u16      message kind (:mod:`byogg.net.messages` numbers them)
           8   u32      length M of the JSON document
          12   M bytes  UTF-8 JSON: {"f": {field: value}, "a": [[name, dtype, shape, offset, nbytes], ...]}
        12+M   ...      the arrays' bytes (each at its offset from here, C order)

Written here rather than with a serialisation library because the receiver must bound everything before it
allocates: the header and the JSON length are checked against :class:`Limits` first, each array's dtype is
one of a short list, its byte count is its shape's and lies inside the payload, and the arrays are read
zero-copy (``numpy.frombuffer``) as read-only views. Nothing is unpickled or evaluated. ``json`` keeps
integers of any size (a random generator's 128-bit state travels as it is).
"""

from __future__ import annotations

import json
import math
import struct
import threading
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from byogg.errors import ByoggError

__all__ = [
    "SCHEMA_VERSION",
    "DTYPES",
    "DropCounter",
    "Envelope",
    "Limits",
    "FieldReader",
    "MessageError",
    "decode",
    "encode",
]

MAGIC = b"BYOG"
SCHEMA_VERSION = 1
_HEAD = struct.Struct("<4sHHI")
DTYPES = ("|u1", "|b1", "<u2", "<i4", "<f4", "<f8")  # the only array dtypes a message may carry


class MessageError(ByoggError):
    """A received message is not one byogg accepts; ``reason`` is the drop counter's key.

    Reasons: ``truncated``, ``magic``, ``schema``, ``kind``, ``oversized``, ``malformed`` (the envelope) and
    ``invalid`` (a field's type or value).
    """

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


@dataclass(frozen=True)
class Limits:
    """Size limits checked on receipt, before anything is allocated.

    Attributes:
        max_bytes: the largest message (a 640x480 frame with raw float depth is 2.2 MB).
        max_meta_bytes: the largest JSON document.
        max_arrays: arrays in one message.
        max_pixels: pixels of an image or a depth map (width x height).
        max_points: points of a cloud.
        max_grasps: grasps of a grasp set.
    """

    max_bytes: int = 64 * 2**20
    max_meta_bytes: int = 64 * 2**10
    max_arrays: int = 16
    max_pixels: int = 4096 * 4096
    max_points: int = 2_000_000
    max_grasps: int = 100_000


@dataclass(frozen=True)
class Envelope:
    """A decoded envelope: its kind, its JSON fields and its arrays (read-only views of the payload)."""

    kind: int
    fields: dict[str, Any]
    arrays: dict[str, NDArray[Any]]


class DropCounter:
    """Messages dropped on receipt, by reason (thread-safe: zenoh calls back on its own threads)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._counts: Counter[str] = Counter()

    def count(self, reason: str) -> None:
        with self._lock:
            self._counts[reason] += 1

    def snapshot(self) -> dict[str, int]:
        """Reason -> count."""
        with self._lock:
            return dict(self._counts)

    @property
    def total(self) -> int:
        with self._lock:
            return sum(self._counts.values())


def _finite_json(value: Any) -> Any:
    """Floats in the JSON document must be finite (``json`` would write NaN, which is not JSON)."""
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"message field: expected a finite number, got {value}")
    if isinstance(value, Mapping):
        return {str(k): _finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_json(v) for v in value]
    return value


def encode(kind: int, fields: Mapping[str, Any], arrays: Mapping[str, NDArray[Any]] | None = None) -> bytes:
    """One message: ``fields`` (JSON values, finite numbers) and ``arrays`` (dtypes of :data:`DTYPES`)."""
    specs, blobs, offset = [], [], 0
    for name, arr in (arrays or {}).items():
        a = np.ascontiguousarray(arr)
        dt = a.dtype.newbyteorder("<") if a.dtype.byteorder == ">" else a.dtype
        a = a.astype(dt, copy=False)
        if dt.str not in DTYPES:
            raise ValueError(f"message array {name!r}: dtype {a.dtype} is not one of {DTYPES}")
        specs.append([name, dt.str, list(a.shape), offset, a.nbytes])
        blobs.append(a.tobytes())
        offset += a.nbytes
    meta = json.dumps({"f": _finite_json(dict(fields)), "a": specs}, separators=(",", ":"),
                      allow_nan=False).encode()
    return b"".join([_HEAD.pack(MAGIC, SCHEMA_VERSION, int(kind), len(meta)), meta, *blobs])


def _array(payload: memoryview, base: int, spec: Any, limits: Limits) -> tuple[str, NDArray[Any]]:
    if not (isinstance(spec, list) and len(spec) == 5):
        raise MessageError("malformed", f"array spec: expected [name, dtype, shape, offset, nbytes], got {spec!r}")
    name, dtype, shape, offset, nbytes = spec
    if not isinstance(name, str) or dtype not in DTYPES:
        raise MessageError("malformed", f"array {name!r}: dtype {dtype!r} is not one of {DTYPES}")
    if not (isinstance(shape, list) and len(shape) <= 4
            and all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s <= limits.max_bytes for s in shape)):
        raise MessageError("malformed", f"array {name!r}: bad shape {shape!r}")
    if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in (offset, nbytes)):
        raise MessageError("malformed", f"array {name!r}: bad offset or size")
    dt = np.dtype(dtype)
    if math.prod(shape) * dt.itemsize != nbytes:
        raise MessageError("malformed", f"array {name!r}: {nbytes} bytes for shape {shape} of {dtype}")
    if base + offset + nbytes > len(payload):
        raise MessageError("truncated", f"array {name!r} ends at {base + offset + nbytes}, the message at "
                           f"{len(payload)}")
    arr = np.frombuffer(payload, dtype=dt, count=math.prod(shape), offset=base + offset).reshape(shape)
    return name, arr


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def decode(payload: bytes | bytearray | memoryview, *, limits: Limits, kinds: tuple[int, ...] | None = None) -> Envelope:
    """Check and unpack one message (arrays are read-only views of ``payload``).

    Args:
        payload: the received bytes.
        limits: the size limits.
        kinds: the message kinds accepted here (None: any).

    Raises:
        MessageError: the reason (the drop counter's key) and what is wrong.
    """
    view = memoryview(payload).cast("B")
    n = len(view)
    if n > limits.max_bytes:
        raise MessageError("oversized", f"{n} bytes, the limit is {limits.max_bytes}")
    if n < _HEAD.size:
        raise MessageError("truncated", f"{n} bytes, shorter than the {_HEAD.size}-byte header")
    magic, schema, kind, meta_len = _HEAD.unpack_from(view, 0)
    if magic != MAGIC:
        raise MessageError("magic", f"expected {MAGIC!r}, got {bytes(magic)!r}")
    if schema != SCHEMA_VERSION:
        raise MessageError("schema", f"expected schema version {SCHEMA_VERSION}, got {schema}")
    if kinds is not None and kind not in kinds:
        raise MessageError("kind", f"expected a message of kind {kinds}, got {kind}")
    if meta_len > limits.max_meta_bytes:
        raise MessageError("oversized", f"a {meta_len}-byte field document, the limit is {limits.max_meta_bytes}")
    base = _HEAD.size + meta_len
    if base > n:
        raise MessageError("truncated", f"the field document ends at {base}, the message at {n}")
    try:
        meta = json.loads(bytes(view[_HEAD.size:base]).decode("utf-8"), parse_constant=_no_constant)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise MessageError("malformed", f"the field document is not JSON: {exc}") from None
    if not (isinstance(meta, dict) and isinstance(meta.get("f"), dict) and isinstance(meta.get("a"), list)):
        raise MessageError("malformed", "the field document lacks its fields or arrays")
    if len(meta["a"]) > limits.max_arrays:
        raise MessageError("oversized", f"{len(meta['a'])} arrays, the limit is {limits.max_arrays}")
    arrays = dict(_array(view, base, spec, limits) for spec in meta["a"])
    return Envelope(kind=int(kind), fields=meta["f"], arrays=arrays)


@dataclass
class FieldReader:
    """Typed access to an envelope's fields and arrays; every failure is a :class:`MessageError` ``invalid``."""

    env: Envelope
    where: str

    def _bad(self, name: str, expected: str, got: Any) -> MessageError:
        shown = repr(got)
        return MessageError("invalid", f"{self.where}.{name}: expected {expected}, got "
                            f"{shown[:60] + '...' if len(shown) > 60 else shown}")

    def get(self, name: str, default: Any = ...) -> Any:
        if name not in self.env.fields:
            if default is ...:
                raise MessageError("invalid", f"{self.where}.{name}: missing")
            return default
        return self.env.fields[name]

    def int(self, name: str, *, lo: int | None = None, hi: int | None = None, default: Any = ...) -> int:
        v = self.get(name, default)
        if not isinstance(v, int) or isinstance(v, bool) or (lo is not None and v < lo) or (hi is not None and v > hi):
            raise self._bad(name, f"an integer in [{lo}, {hi}]", v)
        return v

    def float(self, name: str, *, lo: float = -math.inf, hi: float = math.inf, default: Any = ...) -> float:
        v = self.get(name, default)
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or not lo <= v <= hi:
            raise self._bad(name, f"a finite number in [{lo}, {hi}]", v)
        return float(v)

    def str(self, name: str, *, max_len: int = 256, choices: tuple[str, ...] | None = None, default: Any = ...) -> str:
        v = self.get(name, default)
        if not isinstance(v, str) or len(v) > max_len or (choices is not None and v not in choices):
            raise self._bad(name, f"a string{f' in {choices}' if choices else ''} of at most {max_len} characters", v)
        return v

    def dict(self, name: str, default: Any = ...) -> dict[str, Any]:
        v = self.get(name, default)
        if not isinstance(v, dict):
            raise self._bad(name, "an object", v)
        return v

    def array(self, name: str, dtype: str, shape: tuple[int | None, ...], *, finite: bool = False,
              optional: bool = False) -> NDArray[Any] | None:
        """The array ``name`` of ``dtype`` (a :data:`DTYPES` entry) and ``shape`` (None: any size)."""
        a = self.env.arrays.get(name)
        if a is None:
            if optional:
                return None
            raise MessageError("invalid", f"{self.where}.{name}: missing array")
        if a.dtype.str != dtype or a.ndim != len(shape) or any(
                s is not None and s != d for s, d in zip(shape, a.shape, strict=True)):
            raise self._bad(name, f"{dtype} of shape {tuple('*' if s is None else s for s in shape)}",
                            f"{a.dtype.str} {a.shape}")
        if finite and a.dtype.kind == "f" and not np.isfinite(a).all():
            raise MessageError("invalid", f"{self.where}.{name}: NaN or inf values")
        return a
