"""byogg's own messages (schema :data:`~byogg.net.wire.SCHEMA_VERSION`): what the nodes say to each other.

Each message is a frozen dataclass with ``to_bytes()`` and a ``from_bytes(payload, limits)`` that checks the
envelope (:func:`byogg.net.wire.decode`), every field's type and range, and builds the :mod:`byogg.types`
values through their own checks (unit vectors, widths, finite arrays): a message that fails any of it raises
:class:`~byogg.net.wire.MessageError` with the reason the receiver counts it under.

=================  ====  =========================================================================
message            kind  what
=================  ====  =========================================================================
Heartbeat          1     a node is alive (every ``period_s``)
DepthRequest       2     a frame, its intrinsics, its sensor depth (optional): D0 asked for
DepthReply         3     D0 (metres, validity mask) or an error, with timings
GraspRequest       4     a point cloud (camera frame) and the random generator's state
GraspReply         5     a grasp set (the cloud's camera frame) and the generator's state after, or an error
StateMessage       6     the controller's state (the control node's stream)
CommandMessage     7     a command the hand driver took (the control node's stream)
=================  ====  =========================================================================
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from byogg.errors import ByoggError
from byogg.geometry.camera import Intrinsics
from byogg.net.codec import (
    DEPTH_ENCODINGS,
    IMAGE_ENCODINGS,
    decode_depth,
    decode_image,
    encode_depth,
    encode_image,
)
from byogg.net.wire import Envelope, FieldReader, Limits, MessageError, decode, encode
from byogg.types import DepthMap, GraspConvention, GraspSet, PointCloud, RgbFrame

__all__ = [
    "CommandMessage",
    "DepthReply",
    "DepthRequest",
    "GraspReply",
    "GraspRequest",
    "Heartbeat",
    "Kind",
    "StateMessage",
    "rng_from_state",
    "rng_state",
]

_MAX_ID = 2**63 - 1
_MAX_RANGE_M = 100.0  # no point or grasp of a palm camera is this far
_STATUSES = ("ok", "error")
_NODES = ("perception", "control", "view")
_STATES = ("idle", "approach", "grasping", "release")
_OPS = ("send", "close_fingers", "go_home")


class Kind(enum.IntEnum):
    """The kind number in a message's header."""

    HEARTBEAT = 1
    DEPTH_REQUEST = 2
    DEPTH_REPLY = 3
    GRASP_REQUEST = 4
    GRASP_REPLY = 5
    STATE = 6
    COMMAND = 7


def _open(payload: bytes, kind: Kind, limits: Limits) -> FieldReader:
    env: Envelope = decode(payload, limits=limits, kinds=(int(kind),))
    return FieldReader(env, kind.name.lower())


def _invalid(where: str, exc: Exception) -> MessageError:
    return MessageError("invalid", f"{where}: {exc}")


# -- random generator state ---------------------------------------------------------------------------------
def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """What a grasp request carries of ``rng``: a PCG64 generator's whole state (the remote side continues the
    same stream, so a remote generator draws what a local one would), else a seed drawn from it."""
    state = rng.bit_generator.state
    if state.get("bit_generator") == "PCG64":
        return {"pcg64": {"state": int(state["state"]["state"]), "inc": int(state["state"]["inc"]),
                          "has_uint32": int(state["has_uint32"]), "uinteger": int(state["uinteger"])}}
    return {"seed": int(rng.integers(0, 2**63 - 1))}


def rng_from_state(data: Any, where: str = "rng") -> np.random.Generator:
    """The generator of :func:`rng_state`'s output (checked: a bad one is :class:`MessageError` ``invalid``)."""
    if not isinstance(data, dict) or len(data) != 1:
        raise MessageError("invalid", f"{where}: expected {{'pcg64': ...}} or {{'seed': ...}}")
    if "seed" in data:
        seed = data["seed"]
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**64:
            raise MessageError("invalid", f"{where}.seed: expected an integer in [0, 2**64)")
        return np.random.default_rng(seed)
    st = data.get("pcg64")
    keys = ("state", "inc", "has_uint32", "uinteger")
    if not isinstance(st, dict) or set(st) != set(keys) or not all(
            isinstance(st[k], int) and not isinstance(st[k], bool) and 0 <= st[k] < 2**128 for k in keys) or (
            st["has_uint32"] not in (0, 1) or st["uinteger"] >= 2**32):
        raise MessageError("invalid", f"{where}.pcg64: expected the four integers of a PCG64 state")
    bg = np.random.PCG64()
    bg.state = {"bit_generator": "PCG64", "state": {"state": st["state"], "inc": st["inc"]},
                "has_uint32": st["has_uint32"], "uinteger": st["uinteger"]}
    return np.random.Generator(bg)


def _timings(r: FieldReader) -> dict[str, float]:
    t = r.dict("timings_ms", {})
    if len(t) > 16:
        raise MessageError("invalid", f"{r.where}.timings_ms: more than 16 entries")
    out = {}
    for k, v in t.items():
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v < 0 or len(k) > 32:
            raise MessageError("invalid", f"{r.where}.timings_ms.{k[:32]}: expected a finite time >= 0")
        out[k] = float(v)
    return out


def _reply_status(r: FieldReader) -> tuple[str, str]:
    return r.str("status", choices=_STATUSES), r.str("detail", max_len=1000, default="")


# -- heartbeat ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Heartbeat:
    """A node is alive: ``node`` its role, ``name`` its instance (a process), ``seq`` counts up from 0, ``t_s`` the
    sender's clock, ``period_s`` the time to the next one, ``info`` a few counters (str -> number)."""

    node: str
    name: str
    seq: int
    t_s: float
    period_s: float
    info: dict[str, float] = field(default_factory=dict)

    def to_bytes(self) -> bytes:
        return encode(Kind.HEARTBEAT, {"node": self.node, "name": self.name, "seq": self.seq, "t_s": self.t_s,
                                       "period_s": self.period_s, "info": dict(self.info)})

    @classmethod
    def from_bytes(cls, payload: bytes, limits: Limits) -> Heartbeat:
        r = _open(payload, Kind.HEARTBEAT, limits)
        info = r.dict("info", {})
        if len(info) > 32 or not all(isinstance(k, str) and len(k) <= 32 and isinstance(v, (int, float))
                                     and not isinstance(v, bool) and math.isfinite(v) for k, v in info.items()):
            raise MessageError("invalid", "heartbeat.info: expected at most 32 finite numbers")
        return cls(node=r.str("node", choices=_NODES), name=r.str("name", max_len=128), seq=r.int("seq", lo=0, hi=_MAX_ID),
                   t_s=r.float("t_s"), period_s=r.float("period_s", lo=1e-3, hi=60.0), info=dict(info))


# -- depth --------------------------------------------------------------------------------------------------
def _intrinsics_fields(K: Intrinsics) -> dict[str, Any]:
    return {"fx": K.fx, "fy": K.fy, "cx": K.cx, "cy": K.cy, "width_px": K.width_px, "height_px": K.height_px}


def _read_intrinsics(r: FieldReader, limits: Limits) -> Intrinsics:
    k = FieldReader(Envelope(0, r.dict("intrinsics"), {}), f"{r.where}.intrinsics")
    w, h = k.int("width_px", lo=1, hi=limits.max_pixels), k.int("height_px", lo=1, hi=limits.max_pixels)
    if w * h > limits.max_pixels:
        raise MessageError("oversized", f"{r.where}: a {w}x{h} image, the limit is {limits.max_pixels} pixels")
    try:
        return Intrinsics(fx=k.float("fx", lo=1e-6), fy=k.float("fy", lo=1e-6), cx=k.float("cx"), cy=k.float("cy"),
                          width_px=w, height_px=h)
    except ByoggError as exc:
        raise _invalid(r.where, exc) from None


_DEPTH_ARRAY = {"raw": ("<f4", 2), "mm": ("<u2", 2), "png": ("|u1", 1)}


def _depth_array(r: FieldReader, encoding: str) -> Any:
    dtype, ndim = _DEPTH_ARRAY[encoding]
    return r.array("depth", dtype, (None,) * ndim)


@dataclass(frozen=True)
class DepthRequest:
    """D0 asked for ``frame`` (its image, intrinsics and sensor depth, if any).

    ``image_encoding`` (``raw``, ``png``, ``jpeg``) and ``depth_encoding`` (``raw``; ``mm``, ``png``: millimetres)
    say how they travel (:mod:`byogg.net.codec`); ``jpeg`` changes the image (a learned depth sees the change; the
    ``sensor`` depth does not). The reply's D0 travels in ``depth_encoding`` too."""

    request_id: int
    frame: RgbFrame
    image_encoding: str = "raw"
    depth_encoding: str = "raw"
    jpeg_quality: int = 90

    def to_bytes(self) -> bytes:
        f = self.frame
        arrays = {"image": encode_image(f.image_rgb_u8, self.image_encoding, jpeg_quality=self.jpeg_quality)}
        if f.depth_sensor_m is not None:
            arrays["depth"] = encode_depth(f.depth_sensor_m, self.depth_encoding)
        return encode(Kind.DEPTH_REQUEST, {
            "request_id": self.request_id, "intrinsics": _intrinsics_fields(f.intrinsics),
            "timestamp_s": f.timestamp_s, "index": f.index, "image_encoding": self.image_encoding,
            "depth_encoding": self.depth_encoding if f.depth_sensor_m is not None else "none"}, arrays)

    @classmethod
    def from_bytes(cls, payload: bytes, limits: Limits) -> DepthRequest:
        r = _open(payload, Kind.DEPTH_REQUEST, limits)
        K = _read_intrinsics(r, limits)
        ienc = r.str("image_encoding", choices=IMAGE_ENCODINGS)
        denc = r.str("depth_encoding", choices=(*DEPTH_ENCODINGS, "none"))
        image = decode_image(r.array("image", "|u1", (None,) * (3 if ienc == "raw" else 1)), ienc, K.size_wh)
        depth = None
        if denc != "none":
            depth = decode_depth(_depth_array(r, denc), denc, K.size_wh)
        try:
            frame = RgbFrame(image_rgb_u8=image, intrinsics=K, timestamp_s=r.float("timestamp_s"),
                             index=r.int("index", lo=-_MAX_ID, hi=_MAX_ID), depth_sensor_m=depth)
        except ByoggError as exc:
            raise _invalid("depth_request", exc) from None
        return cls(request_id=r.int("request_id", lo=0, hi=_MAX_ID), frame=frame, image_encoding=ienc,
                   depth_encoding=denc if denc != "none" else "raw")


@dataclass(frozen=True)
class DepthReply:
    """D0 of a :class:`DepthRequest` (``status`` ``ok``) or why not (``error``, ``detail``); ``component`` the depth
    estimator's name, ``timings_ms`` the node's times (``decode``, ``compute``, ``encode``)."""

    request_id: int
    status: str
    depth: DepthMap | None = None
    detail: str = ""
    component: str = ""
    timings_ms: dict[str, float] = field(default_factory=dict)
    encoding: str = "raw"

    def to_bytes(self) -> bytes:
        fields = {"request_id": self.request_id, "status": self.status, "detail": self.detail[:1000],
                  "component": self.component, "timings_ms": dict(self.timings_ms), "encoding": self.encoding}
        arrays = {}
        if self.depth is not None:
            fields["intrinsics"] = _intrinsics_fields(self.depth.intrinsics)
            d = np.where(self.depth.valid_mask, self.depth.depth_m, 0.0).astype(np.float32)
            arrays["depth"] = encode_depth(d, self.encoding)
            if self.encoding == "raw":  # the mask, a bit a pixel
                arrays["valid"] = np.packbits(self.depth.valid_mask.reshape(-1))
        return encode(Kind.DEPTH_REPLY, fields, arrays)

    @classmethod
    def from_bytes(cls, payload: bytes, limits: Limits) -> DepthReply:
        r = _open(payload, Kind.DEPTH_REPLY, limits)
        status, detail = _reply_status(r)
        enc = r.str("encoding", choices=DEPTH_ENCODINGS)
        depth = None
        if status == "ok":
            K = _read_intrinsics(r, limits)
            h, w = K.height_px, K.width_px
            if enc == "raw":
                d = decode_depth(r.array("depth", "<f4", (h, w), finite=True), "raw", K.size_wh)
                bits = r.array("valid", "|u1", ((h * w + 7) // 8,))
                valid = np.unpackbits(bits, count=h * w).reshape(h, w).astype(bool)
            else:
                d = decode_depth(_depth_array(r, enc), enc, K.size_wh)
                valid = d > 0
            if (d < 0).any():
                raise MessageError("invalid", "depth_reply.depth: negative values")
            try:
                depth = DepthMap(depth_m=np.where(valid, d, np.float32(0.0)).astype(np.float32),
                                 valid_mask=np.array(valid, dtype=bool), intrinsics=K)
            except ByoggError as exc:
                raise _invalid("depth_reply", exc) from None
        return cls(request_id=r.int("request_id", lo=0, hi=_MAX_ID), status=status, depth=depth, detail=detail,
                   component=r.str("component", default=""), timings_ms=_timings(r), encoding=enc)


# -- grasps -------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GraspRequest:
    """Grasps asked for ``cloud`` (camera frame), drawing from the generator state ``rng`` (:func:`rng_state`)."""

    request_id: int
    cloud: PointCloud
    rng: dict[str, Any]

    def to_bytes(self) -> bytes:
        c = self.cloud
        arrays: dict[str, Any] = {"points": c.points_cam_m}
        if c.colors_u8 is not None:
            arrays["colors"] = c.colors_u8
        if c.pixels_uv is not None:  # image coordinates fit 16 bits: half the bytes
            small = len(c) and c.pixels_uv.min() >= 0 and c.pixels_uv.max() < 2**16
            arrays["pixels"] = c.pixels_uv.astype(np.uint16) if small else c.pixels_uv
        return encode(Kind.GRASP_REQUEST, {"request_id": self.request_id, "rng": self.rng}, arrays)

    @classmethod
    def from_bytes(cls, payload: bytes, limits: Limits) -> GraspRequest:
        r = _open(payload, Kind.GRASP_REQUEST, limits)
        pts = r.array("points", "<f4", (None, 3), finite=True)
        n = pts.shape[0]
        if n > limits.max_points:
            raise MessageError("oversized", f"grasp_request: {n} points, the limit is {limits.max_points}")
        if n and np.abs(pts).max() > _MAX_RANGE_M:
            raise MessageError("invalid", f"grasp_request.points: a point farther than {_MAX_RANGE_M} m")
        rng_from_state(r.get("rng"), "grasp_request.rng")
        try:
            px = r.env.arrays.get("pixels")
            px = r.array("pixels", "<u2" if px is not None and px.dtype == np.uint16 else "<i4", (n, 2), optional=True)
            cloud = PointCloud(points_cam_m=pts, colors_u8=r.array("colors", "|u1", (n, 3), optional=True),
                               pixels_uv=None if px is None else px.astype(np.int32))
        except ByoggError as exc:
            raise _invalid("grasp_request", exc) from None
        return cls(request_id=r.int("request_id", lo=0, hi=_MAX_ID), cloud=cloud, rng=dict(r.get("rng")))


_GRASP_ARRAYS = (("contacts_m", (None, 3)), ("approaches", (None, 3)), ("baselines", (None, 3)),
                 ("widths_m", (None,)), ("scores", (None,)))


@dataclass(frozen=True)
class GraspReply:
    """The grasps of a :class:`GraspRequest` (``status`` ``ok``; the cloud's camera frame) and the generator's state
    after them, or why not (``error``); ``component`` the generator's name, ``timings_ms`` the node's times."""

    request_id: int
    status: str
    grasps: GraspSet | None = None
    rng: dict[str, Any] | None = None
    detail: str = ""
    component: str = ""
    timings_ms: dict[str, float] = field(default_factory=dict)

    def to_bytes(self) -> bytes:
        fields: dict[str, Any] = {"request_id": self.request_id, "status": self.status, "detail": self.detail[:1000],
                                  "component": self.component, "timings_ms": dict(self.timings_ms)}
        arrays = {}
        if self.grasps is not None:
            g = self.grasps
            c = g.convention
            fields.update(frame=g.frame, rng=self.rng, convention={
                "base_to_contact_m": c.base_to_contact_m, "base_to_centre_m": c.base_to_centre_m,
                "max_width_m": c.max_width_m})
            arrays = {name: getattr(g, name) for name, _ in _GRASP_ARRAYS}
        return encode(Kind.GRASP_REPLY, fields, arrays)

    @classmethod
    def from_bytes(cls, payload: bytes, limits: Limits) -> GraspReply:
        r = _open(payload, Kind.GRASP_REPLY, limits)
        status, detail = _reply_status(r)
        grasps, rng = None, None
        if status == "ok":
            arr = {name: r.array(name, "<f8", shape, finite=True) for name, shape in _GRASP_ARRAYS}
            n = arr["contacts_m"].shape[0]
            if n > limits.max_grasps:
                raise MessageError("oversized", f"grasp_reply: {n} grasps, the limit is {limits.max_grasps}")
            if n and np.abs(arr["contacts_m"]).max() > _MAX_RANGE_M:
                raise MessageError("invalid", f"grasp_reply.contacts_m: a contact farther than {_MAX_RANGE_M} m")
            cv = FieldReader(Envelope(0, r.dict("convention"), {}), "grasp_reply.convention")
            rng = r.dict("rng")
            rng_from_state(rng, "grasp_reply.rng")
            try:
                conv = GraspConvention(base_to_contact_m=cv.float("base_to_contact_m", lo=0.0, hi=1.0),
                                       base_to_centre_m=cv.float("base_to_centre_m", lo=0.0, hi=1.0),
                                       max_width_m=cv.float("max_width_m", lo=1e-3, hi=1.0))
                grasps = GraspSet(**{k: np.array(v) for k, v in arr.items()},
                                  frame=r.str("frame", max_len=64), convention=conv)
            except (ByoggError, ValueError) as exc:
                raise _invalid("grasp_reply", exc) from None
        return cls(request_id=r.int("request_id", lo=0, hi=_MAX_ID), status=status, grasps=grasps, rng=rng,
                   detail=detail, component=r.str("component", default=""), timings_ms=_timings(r))


# -- the control node's streams -----------------------------------------------------------------------------
@dataclass(frozen=True)
class StateMessage:
    """The controller's state at ``t_s`` (session clock): ``state`` (``idle`` ...), the attempt, a reason (the
    transition's event or a safe state's reason) and its detail."""

    t_s: float
    state: str
    attempt: int | None = None
    reason: str = ""
    detail: str = ""

    def to_bytes(self) -> bytes:
        return encode(Kind.STATE, {"t_s": self.t_s, "state": self.state, "attempt": self.attempt,
                                   "reason": self.reason[:128], "detail": self.detail[:1000]})

    @classmethod
    def from_bytes(cls, payload: bytes, limits: Limits) -> StateMessage:
        r = _open(payload, Kind.STATE, limits)
        att = r.get("attempt", None)
        return cls(t_s=r.float("t_s"), state=r.str("state", choices=_STATES),
                   attempt=None if att is None else r.int("attempt", lo=0, hi=_MAX_ID),
                   reason=r.str("reason", max_len=128, default=""), detail=r.str("detail", max_len=1000, default=""))


@dataclass(frozen=True)
class CommandMessage:
    """A command the hand driver took at ``t_s``: ``op`` (``send``, ``close_fingers``, ``go_home``) and the command
    units (``wps_cmd``, ``wfe_cmd``, ``fingers_cmd``; None where the op has none)."""

    t_s: float
    op: str
    wps_cmd: int | None = None
    wfe_cmd: int | None = None
    fingers_cmd: int | None = None

    def to_bytes(self) -> bytes:
        return encode(Kind.COMMAND, {"t_s": self.t_s, "op": self.op, "wps_cmd": self.wps_cmd,
                                     "wfe_cmd": self.wfe_cmd, "fingers_cmd": self.fingers_cmd})

    @classmethod
    def from_bytes(cls, payload: bytes, limits: Limits) -> CommandMessage:
        r = _open(payload, Kind.COMMAND, limits)
        units = {k: (None if r.get(k, None) is None else r.int(k, lo=-10_000, hi=10_000))
                 for k in ("wps_cmd", "wfe_cmd", "fingers_cmd")}
        return cls(t_s=r.float("t_s"), op=r.str("op", choices=_OPS), **units)
