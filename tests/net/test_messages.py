"""byogg's own messages: round trips, and every way a received message is refused (with its reason)."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from byogg.geometry.camera import Intrinsics
from byogg.net import wire
from byogg.net.messages import (
    CommandMessage,
    DepthReply,
    DepthRequest,
    GraspReply,
    GraspRequest,
    Heartbeat,
    StateMessage,
    rng_from_state,
    rng_state,
)
from byogg.net.wire import Limits, MessageError
from byogg.types import DepthMap, GraspSet, PointCloud, RgbFrame

K = Intrinsics(fx=300.0, fy=301.0, cx=80.0, cy=60.0, width_px=160, height_px=120)
L = Limits()


def _frame(depth: bool = True) -> RgbFrame:
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[:120, :160]
    img = np.stack([xx % 256, yy % 256, (xx + yy) % 256], axis=-1).astype(np.uint8)  # smooth: png/jpeg-friendly
    d = np.round(rng.uniform(0.2, 1.5, (120, 160)) * 1000) / 1000 if depth else None
    return RgbFrame(image_rgb_u8=img, intrinsics=K, timestamp_s=1.25, index=7,
                    depth_sensor_m=None if d is None else (d.astype(np.float32)))


def _grasps(n: int = 5) -> GraspSet:
    rng = np.random.default_rng(1)
    a = rng.normal(size=(n, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = np.cross(a, rng.normal(size=(n, 3)))
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    return GraspSet(contacts_m=rng.uniform(-0.2, 0.6, (n, 3)), approaches=a, baselines=b,
                    widths_m=rng.uniform(0, 0.08, n), scores=rng.uniform(0, 1, n))


@pytest.mark.parametrize("ienc, denc", [("raw", "raw"), ("raw", "mm"), ("png", "png"), ("jpeg", "raw")])
def test_depth_request_round_trip(ienc, denc):
    f = _frame()
    back = DepthRequest.from_bytes(DepthRequest(3, f, ienc, denc).to_bytes(), L)
    assert back.request_id == 3 and back.frame.intrinsics == K
    assert back.frame.timestamp_s == 1.25 and back.frame.index == 7
    if ienc == "jpeg":  # lossy: close
        assert np.abs(back.frame.image_rgb_u8.astype(int) - f.image_rgb_u8).mean() < 3
    else:
        np.testing.assert_array_equal(back.frame.image_rgb_u8, f.image_rgb_u8)
    # millimetre depth: the png carries it bit for bit (as a depth PNG reads back)
    np.testing.assert_array_equal(back.frame.depth_sensor_m, f.depth_sensor_m)


def test_depth_request_without_sensor_depth():
    back = DepthRequest.from_bytes(DepthRequest(1, _frame(depth=False)).to_bytes(), L)
    assert back.frame.depth_sensor_m is None


@pytest.mark.parametrize("enc", ["raw", "mm", "png"])
def test_depth_reply_round_trip(enc):
    d = DepthMap.from_raw(_frame().depth_sensor_m, K, max_m=1.0)
    back = DepthReply.from_bytes(DepthReply(9, "ok", d, component="sensor", timings_ms={"compute": 2.5},
                                            encoding=enc).to_bytes(), L)
    assert back.status == "ok" and back.component == "sensor" and back.timings_ms == {"compute": 2.5}
    np.testing.assert_array_equal(back.depth.depth_m, d.depth_m)
    np.testing.assert_array_equal(back.depth.valid_mask, d.valid_mask)
    err = DepthReply.from_bytes(DepthReply(9, "error", detail="InputError: no depth").to_bytes(), L)
    assert err.depth is None and err.detail == "InputError: no depth"


def test_grasp_messages_round_trip_and_the_generator_state():
    rng = np.random.default_rng(5)
    rng.random(3)
    pts = np.random.default_rng(2).uniform(-0.3, 0.8, (50, 3)).astype(np.float32)
    cloud = PointCloud(points_cam_m=pts, colors_u8=np.zeros((50, 3), np.uint8),
                       pixels_uv=np.arange(100, dtype=np.int32).reshape(50, 2))
    req = GraspRequest.from_bytes(GraspRequest(4, cloud, rng_state(rng)).to_bytes(), L)
    np.testing.assert_array_equal(req.cloud.points_cam_m, pts)
    np.testing.assert_array_equal(req.cloud.pixels_uv, cloud.pixels_uv)
    assert req.cloud.pixels_uv.dtype == np.int32
    assert rng_from_state(req.rng).random(4).tolist() == rng.random(4).tolist()  # the same stream goes on
    g = _grasps()
    back = GraspReply.from_bytes(GraspReply(4, "ok", g, rng_state(rng), component="antipodal").to_bytes(), L)
    for name in ("contacts_m", "approaches", "baselines", "widths_m", "scores"):
        np.testing.assert_array_equal(getattr(back.grasps, name), getattr(g, name))
    assert back.grasps.convention == g.convention and back.grasps.frame == "cam"
    empty = GraspReply.from_bytes(GraspReply(5, "ok", GraspSet.empty(), rng_state(rng)).to_bytes(), L)
    assert len(empty.grasps) == 0


def test_a_generator_other_than_pcg64_travels_as_a_seed():
    rng = np.random.Generator(np.random.MT19937(3))
    state = rng_state(rng)
    assert set(state) == {"seed"}
    assert isinstance(rng_from_state(state), np.random.Generator)


def test_stream_messages_round_trip():
    hb = Heartbeat("perception", "host-1", 12, 3.5, 0.05, {"served_grasps": 3.0})
    assert Heartbeat.from_bytes(hb.to_bytes(), L) == hb
    st = StateMessage(2.0, "approach", 3, "trigger", "")
    assert StateMessage.from_bytes(st.to_bytes(), L) == st
    cmd = CommandMessage(2.5, "send", 10, 50, None)
    assert CommandMessage.from_bytes(cmd.to_bytes(), L) == cmd


# -- refusals: each with its reason ----------------------------------------------------------------------------
def _reason(fn) -> str:
    with pytest.raises(MessageError) as info:
        fn()
    return info.value.reason


def test_envelope_refusals():
    good = Heartbeat("control", "x", 0, 0.0, 0.05).to_bytes()
    dec = lambda b, **kw: wire.decode(b, limits=kw.pop("limits", L), **kw)  # noqa: E731
    assert _reason(lambda: dec(good[:8])) == "truncated"
    assert _reason(lambda: dec(good[:-3])) == "truncated"
    assert _reason(lambda: dec(b"XXXX" + good[4:])) == "magic"
    assert _reason(lambda: dec(good[:4] + struct.pack("<H", 2) + good[6:])) == "schema"
    assert _reason(lambda: dec(good, kinds=(5,))) == "kind"
    assert _reason(lambda: dec(good, limits=Limits(max_bytes=20))) == "oversized"
    assert _reason(lambda: dec(good, limits=Limits(max_meta_bytes=10))) == "oversized"
    bad_json = good[:12] + b"[" + good[13:]
    assert _reason(lambda: dec(bad_json)) == "malformed"
    nan = wire.encode(1, {"x": 1}).replace(b'"x":1', b'"x":NaN')
    nan = nan[:8] + struct.pack("<I", len(nan) - 12) + nan[12:]
    assert _reason(lambda: dec(nan)) == "malformed"


def test_array_refusals():
    a = wire.encode(1, {}, {"p": np.zeros((4, 3), np.float32)})
    assert wire.decode(a, limits=L).arrays["p"].shape == (4, 3)
    with pytest.raises(ValueError, match="dtype"):
        wire.encode(1, {}, {"p": np.zeros(3, np.complex64)})
    # a spec claiming more bytes than the message has
    lied = a.replace(b"[4,3]", b"[8,3]").replace(b",48]", b",96]")
    assert _reason(lambda: wire.decode(lied, limits=L)) == "truncated"
    # a shape that does not match its byte count
    wrong = a.replace(b"[4,3]", b"[5,3]")
    assert _reason(lambda: wire.decode(wrong, limits=L)) == "malformed"
    assert _reason(lambda: wire.decode(a, limits=Limits(max_arrays=0))) == "oversized"


def test_message_field_refusals():
    g = _grasps()
    ok = GraspReply(1, "ok", g, rng_state(np.random.default_rng(0))).to_bytes()
    assert _reason(lambda: DepthReply.from_bytes(ok, L)) == "kind"
    nan = wire.encode(5, {"request_id": 1, "status": "ok", "frame": "cam", "rng": {"seed": 1}, "convention": {
        "base_to_contact_m": 0.1034, "base_to_centre_m": 0.0584, "max_width_m": 0.08}},
        {"contacts_m": np.full((1, 3), np.nan), "approaches": np.array([[0, 0, 1.0]]),
         "baselines": np.array([[1.0, 0, 0]]), "widths_m": np.array([0.02]), "scores": np.array([0.5])})
    assert _reason(lambda: GraspReply.from_bytes(nan, L)) == "invalid"
    # not unit vectors: the GraspSet's own check
    bad = nan.replace(np.full((1, 3), np.nan).tobytes(), np.zeros((1, 3)).tobytes()).replace(
        np.array([[0, 0, 1.0]]).tobytes(), np.array([[0, 0, 2.0]]).tobytes())
    assert _reason(lambda: GraspReply.from_bytes(bad, L)) == "invalid"
    g_far = GraspSet(contacts_m=g.contacts_m + [150.0, 0.0, 0.0], approaches=g.approaches, baselines=g.baselines,
                     widths_m=g.widths_m, scores=g.scores)
    far = GraspReply(1, "ok", g_far, rng_state(np.random.default_rng(0))).to_bytes()
    with pytest.raises(MessageError, match="farther than 100.0 m"):
        GraspReply.from_bytes(far, L)
    too_many = GraspReply(1, "ok", _grasps(20), rng_state(np.random.default_rng(0))).to_bytes()
    assert _reason(lambda: GraspReply.from_bytes(too_many, Limits(max_grasps=10))) == "oversized"
    wrong_type = wire.encode(2, {"request_id": "one"})
    assert _reason(lambda: DepthRequest.from_bytes(wrong_type, L)) == "invalid"
    huge = wire.encode(2, {"request_id": 1, "intrinsics": {"fx": 1.0, "fy": 1.0, "cx": 0.0, "cy": 0.0,
                                                          "width_px": 100_000, "height_px": 100_000}})
    assert _reason(lambda: DepthRequest.from_bytes(huge, L)) == "oversized"


def test_an_image_file_of_another_size_is_refused_before_decoding():
    f = _frame(depth=False)
    data = DepthRequest(1, f, "png").to_bytes()
    env = wire.decode(data, limits=L)
    fields = dict(env.fields)
    fields["intrinsics"] = dict(fields["intrinsics"], width_px=80)  # the file says 160
    lied = wire.encode(2, fields, {"image": env.arrays["image"]})
    with pytest.raises(MessageError, match="expected a PNG of 80x120"):
        DepthRequest.from_bytes(lied, L)
    garbage = wire.encode(2, env.fields, {"image": np.frombuffer(b"\x89PNG garbage" * 10, np.uint8)})
    assert _reason(lambda: DepthRequest.from_bytes(garbage, L)) == "invalid"


def test_the_drop_counter_counts_by_reason():
    c = wire.DropCounter()
    for r in ("schema", "schema", "truncated"):
        c.count(r)
    assert c.snapshot() == {"schema": 2, "truncated": 1} and c.total == 3
