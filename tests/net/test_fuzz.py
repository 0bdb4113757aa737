"""Fuzzed messages (hypothesis): truncated, wrong schema version, oversized, NaN arrays, wrong field types, flipped
bytes. Whatever comes, a receiver drops and counts it or takes a valid message; nothing else escapes, a node
goes on serving, and no grasp that passes the checks leads to a hand command outside the limits."""

from __future__ import annotations

import json
import os
import struct
import threading
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from byogg.geometry.camera import Intrinsics
from byogg.hand.hannes import HannesHand
from byogg.live.safety import CommandLimits
from byogg.net import wire
from byogg.net.link import PerceptionLink, _Pending
from byogg.net.messages import (
    DepthReply,
    DepthRequest,
    GraspReply,
    GraspRequest,
    Heartbeat,
    rng_state,
)
from byogg.net.wire import Limits, MessageError
from byogg.nodes.perception import PerceptionServer
from byogg.types import DepthMap, GraspSet, PointCloud, RgbFrame

K = Intrinsics(fx=100.0, fy=100.0, cx=16.0, cy=12.0, width_px=32, height_px=24)
LIMITS = Limits(max_bytes=2**20, max_points=5000, max_grasps=200)
FUZZ_N = int(os.environ.get("BYOGG_FUZZ_EXAMPLES", "0"))  # the measurement of scripts/fuzz_readers.py (0: the CI's)
RNG = rng_state(np.random.default_rng(0))


def _unit(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _grasp_set(rng, n, scale=0.5):
    a = _unit(rng, n)
    b = np.cross(a, _unit(rng, n))
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    return GraspSet(contacts_m=rng.uniform(-scale, scale, (n, 3)), approaches=a, baselines=b,
                    widths_m=rng.uniform(0, 0.08, n), scores=rng.uniform(0, 1, n))


def _samples() -> list[tuple[type, bytes]]:
    rng = np.random.default_rng(4)
    frame = RgbFrame(image_rgb_u8=rng.integers(0, 256, (24, 32, 3), dtype=np.uint8), intrinsics=K, timestamp_s=1.0,
                     depth_sensor_m=rng.uniform(0.2, 1.0, (24, 32)).astype(np.float32))
    cloud = PointCloud(points_cam_m=rng.uniform(-0.5, 0.5, (40, 3)).astype(np.float32))
    return [
        (DepthRequest, DepthRequest(1, frame).to_bytes()),
        (DepthRequest, DepthRequest(1, frame, "png", "png").to_bytes()),
        (DepthReply, DepthReply(1, "ok", DepthMap.from_raw(frame.depth_sensor_m, K)).to_bytes()),
        (GraspRequest, GraspRequest(1, cloud, RNG).to_bytes()),
        (GraspReply, GraspReply(1, "ok", _grasp_set(rng, 6), RNG).to_bytes()),
        (Heartbeat, Heartbeat("perception", "n", 1, 0.0, 0.05, {"a": 1.0}).to_bytes()),
    ]


SAMPLES = _samples()


@st.composite
def mutated(draw):
    """A valid message of some kind, then damaged in one of the ways a network or a peer damages it."""
    cls, data = draw(st.sampled_from(SAMPLES))
    how = draw(st.sampled_from(["truncate", "flip", "schema", "oversize", "nan", "field_type", "shape", "garbage"]))
    if how == "truncate":
        data = data[:draw(st.integers(0, len(data) - 1))]
    elif how == "flip":
        b = bytearray(data)
        for _ in range(draw(st.integers(1, 8))):
            b[draw(st.integers(0, len(b) - 1))] ^= draw(st.integers(1, 255))
        data = bytes(b)
    elif how == "schema":
        data = data[:4] + struct.pack("<H", draw(st.integers(0, 65535).filter(lambda v: v != 1))) + data[6:]
    elif how == "oversize":
        data = data + b"\0" * (LIMITS.max_bytes + 1 - len(data) + draw(st.integers(0, 100)))
    else:
        env = wire.decode(data, limits=Limits())
        fields, arrays = dict(env.fields), {k: np.array(v) for k, v in env.arrays.items()}
        if how == "nan" and any(a.dtype.kind == "f" for a in arrays.values()):
            name = draw(st.sampled_from(sorted(k for k, a in arrays.items() if a.dtype.kind == "f")))
            a = arrays[name].reshape(-1)
            a[draw(st.integers(0, a.size - 1))] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
        elif how == "field_type":
            name = draw(st.sampled_from(sorted(fields)))
            fields[name] = draw(st.one_of(st.none(), st.booleans(), st.integers(-2**70, 2**70), st.text(max_size=5),
                                          st.lists(st.integers(), max_size=3), st.floats(allow_nan=False, allow_infinity=False),
                                          st.dictionaries(st.text(max_size=3), st.integers(), max_size=2)))
        elif how == "shape" and arrays:
            name = draw(st.sampled_from(sorted(arrays)))
            arrays[name] = arrays[name].reshape(-1)[: max(0, arrays[name].size - draw(st.integers(1, 3)))]
        elif how == "garbage":
            return cls, draw(st.binary(max_size=300))
        data = wire.encode(env.kind, fields, arrays)
    return cls, data


@settings(max_examples=FUZZ_N or 80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_a_damaged_message_is_refused_with_a_reason_or_is_a_valid_message(case):
    cls, data = case
    try:
        msg = cls.from_bytes(data, LIMITS)
    except MessageError as exc:
        assert exc.reason in {"truncated", "magic", "schema", "kind", "oversized", "malformed", "invalid"}
        return
    assert isinstance(msg, cls)  # a change the checks accept (e.g. a flipped pixel) is still a whole message
    if cls is GraspReply and msg.grasps is not None:
        g = msg.grasps
        assert np.isfinite(g.contacts_m).all() and np.abs(g.contacts_m).max(initial=0) <= 100.0


class _Few:
    """A generator that returns a few grasps at once (the server's checks are what is tested)."""

    def generate(self, cloud, *, rng):
        return _grasp_set(rng, 3)


class _Depth:
    def predict(self, frame):
        from byogg.depth.sensor import SensorDepth

        return SensorDepth().predict(frame)


class _FakeSession:
    def declare_queryable(self, *a, **k):
        return type("Q", (), {"undeclare": lambda self: None})()

    def declare_subscriber(self, *a, **k):
        return type("S", (), {"undeclare": lambda self: None})()

    def declare_publisher(self, *a, **k):
        return type("P", (), {"put": lambda self, d: None, "undeclare": lambda self: None})()

    def liveliness(self):
        return type("L", (), {"declare_token": lambda s, k: type("T", (), {"undeclare": lambda t: None})(),
                              "declare_subscriber": lambda s, *a, **k: type("S", (), {"undeclare": lambda t: None})()})()


@pytest.fixture(scope="module")
def server():
    pytest.importorskip("zenoh")
    s = PerceptionServer(_FakeSession(), "hannes", depth=_Depth(), grasps=_Few(), names={"grasps": "slow"})
    s.settings = type(s.settings)(s.settings.net, limits=LIMITS)
    yield s
    s.close()


@settings(max_examples=FUZZ_N or 60, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(mutated())
def test_the_perception_node_drops_and_counts_bad_requests_and_goes_on_serving(server, case):
    cls, data = case
    service = "depth" if cls in (DepthRequest, DepthReply) else "grasps"
    before = server.drops.total
    reply = server.handle(service, data)
    if reply is None:
        assert server.drops.total == before + 1  # dropped, and counted
    else:  # a request the checks accept is answered with a reply that decodes
        (DepthReply if service == "depth" else GraspReply).from_bytes(reply, LIMITS)
    good = server.handle("grasps", SAMPLES[3][1])
    assert GraspReply.from_bytes(good, LIMITS).status == "ok"  # still serving


class _Reply:
    def __init__(self, data):
        self.ok = type("Sample", (), {"payload": type("P", (), {"to_bytes": lambda s: data})()})()


@settings(max_examples=FUZZ_N or 60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_the_control_side_drops_and_counts_bad_replies(case):
    pytest.importorskip("zenoh")
    _, data = case
    link = PerceptionLink.__new__(PerceptionLink)  # the receipt path only: no session
    link.drops, link._lock, link.counters = wire.DropCounter(), threading.Lock(), __import__("collections").Counter()
    pending = _Pending(1, time.monotonic() + 10)
    link._on_reply(pending, _Reply(data), lambda b: GraspReply.from_bytes(b, LIMITS))  # never raises
    if pending.event.is_set():
        assert isinstance(pending.result, GraspReply) and pending.result.request_id == 1
    else:
        assert link.drops.total == 1


@settings(max_examples=FUZZ_N or 60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 20), scale=st.sampled_from([0.05, 0.5, 5.0, 99.0]))
def test_no_grasp_a_reply_may_carry_moves_the_hand_outside_its_limits(seed, n, scale):
    """Any grasp set that passes the checks (anywhere within 100 m, any orientation, any width), seen from any
    camera pose: the hand model's command is inside the limits the live loop's guard and the driver check."""
    rng = np.random.default_rng(seed)
    reply = GraspReply.from_bytes(GraspReply(1, "ok", _grasp_set(rng, n, scale), RNG).to_bytes(), LIMITS)
    hand = HannesHand()
    limits = CommandLimits.of_hand_model(hand)
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    T[:3, 3] = rng.uniform(-scale, scale, 3)
    for i in range(len(reply.grasps)):
        cmd = hand.map_grasp(reply.grasps[i], T)
        for name in ("wps_cmd", "wfe_cmd", "fingers_cmd"):
            assert limits.violation(name, getattr(cmd, name)) is None


def test_a_fuzzing_peer_on_the_network_is_dropped_and_counted(endpoint):
    """Through zenoh: a peer that sends bad heartbeats and bad replies; the link counts them, and the call ends on
    its budget with no grasps (the good heartbeats keep the peer alive)."""
    pytest.importorskip("zenoh")
    from byogg.grasp.remote import RemoteGraspGenerator, RemoteGraspsConfig
    from byogg.net.heartbeat import HeartbeatPublisher
    from byogg.net.keys import HEARTBEAT, PERCEPTION_GRASPS, key
    from byogg.net.session import NetConfig, callback, open_session

    reply = SAMPLES[4][1]
    nan = wire.decode(reply, limits=Limits())
    arrays = {k: np.array(v) for k, v in nan.arrays.items()}
    arrays["contacts_m"][0, 0] = np.nan
    bad = [reply[:40], reply[:4] + struct.pack("<H", 9) + reply[6:], wire.encode(nan.kind, nan.fields, arrays),
           reply + b"\0" * (LIMITS.max_bytes + 1), b"garbage", wire.encode(nan.kind, {**nan.fields, "status": 3})]
    bad_heartbeats = [SAMPLES[5][1][:20], SAMPLES[4][1], b"", wire.encode(1, {"node": "perception", "seq": -1})]
    session = open_session(NetConfig(listen=(endpoint,)))
    q = session.declare_queryable(key("hannes", PERCEPTION_GRASPS),
                                  callback(lambda query: [query.reply(query.key_expr, b) for b in bad]))
    hb = HeartbeatPublisher(session, "hannes", "perception")
    pub = session.declare_publisher(key("hannes", HEARTBEAT, "perception"))
    try:
        link = PerceptionLink(NetConfig(connect=(endpoint,)), limits=LIMITS)
        assert link.watch.wait_alive(0.25, 5.0)
        for b in bad_heartbeats:
            pub.put(b)
        gen = RemoteGraspGenerator(RemoteGraspsConfig(connect=(endpoint,), timeout_s=0.5), link=link, limits=LIMITS)
        cloud = PointCloud(points_cam_m=np.zeros((5, 3), np.float32) + 0.3)
        g = gen.generate(cloud, rng=np.random.default_rng(0))
        assert len(g) == 0 and gen.status.startswith("timeout")
        time.sleep(0.2)
        # replies: cut, schema 9, NaN, oversized, 7 bytes, status 3; heartbeats: cut, a reply, empty, seq -1
        assert link.drops.snapshot() == {"truncated": 4, "schema": 1, "invalid": 3, "oversized": 1, "kind": 1}
        assert json.dumps(link.stats())  # the counters are plain numbers
        link.close()
    finally:
        hb.close()
        pub.undeclare()
        q.undeclare()
        session.close()
