"""The remote components through a perception node in this process (two zenoh sessions on loopback): the same
results as in process, the time budget, late replies, a lost node, a node's error, bad replies."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

pytest.importorskip("zenoh")

from byogg.depth.remote import RemoteDepthConfig, RemoteDepthEstimator  # noqa: E402
from byogg.depth.sensor import SensorDepth  # noqa: E402
from byogg.errors import InputError  # noqa: E402
from byogg.geometry.camera import Intrinsics  # noqa: E402
from byogg.grasp.remote import RemoteGraspGenerator, RemoteGraspsConfig  # noqa: E402
from byogg.net.heartbeat import HeartbeatPublisher  # noqa: E402
from byogg.net.keys import PERCEPTION_GRASPS, key  # noqa: E402
from byogg.net.link import PerceptionLink, PerceptionLostError, RemoteError  # noqa: E402
from byogg.net.session import NetConfig, open_session  # noqa: E402
from byogg.nodes.perception import PerceptionServer  # noqa: E402
from byogg.pointcloud import depth_to_cloud  # noqa: E402
from byogg.types import GraspSet, PointCloud, RgbFrame  # noqa: E402

K = Intrinsics(fx=300.0, fy=300.0, cx=80.0, cy=60.0, width_px=160, height_px=120)


def _frame() -> RgbFrame:
    yy, xx = np.mgrid[:120, :160]
    d = np.where((xx - 80) ** 2 + (yy - 60) ** 2 < 25**2, 0.45, 0.6).astype(np.float32)  # a disc before a wall
    img = np.full((120, 160, 3), 100, np.uint8)
    return RgbFrame(image_rgb_u8=img, intrinsics=K, timestamp_s=0.0, depth_sensor_m=d)


def _cloud() -> PointCloud:
    f = _frame()
    return depth_to_cloud(SensorDepth().predict(f), f.image_rgb_u8, rng=np.random.default_rng(0))


def _link(endpoint: str) -> PerceptionLink:
    link = PerceptionLink(NetConfig(connect=(endpoint,)))
    assert link.watch.wait_alive(0.25, 5.0), "the in-process node's heartbeat did not come"
    return link


@pytest.mark.parametrize("encoding", ["raw", "mm", "png"])
def test_remote_depth_is_the_nodes_depth(endpoint, perception_node, encoding):
    with perception_node(endpoint, grasps=None) as server:
        link = _link(endpoint)
        remote = RemoteDepthEstimator(RemoteDepthConfig(connect=(endpoint,), image_encoding="png" if encoding == "png"
                                                        else "raw", depth_encoding=encoding), link=link)
        d = remote.predict(_frame())
        local = SensorDepth().predict(_frame())
        np.testing.assert_array_equal(d.depth_m, local.depth_m)
        np.testing.assert_array_equal(d.valid_mask, local.valid_mask)
        assert remote.status == "ok" and remote.component == "sensor" and "round_trip" in remote.timings_ms
        assert server.info()["served_depth"] == 1
        link.close()


def test_remote_grasps_draw_what_a_local_generator_draws(endpoint, perception_node):
    from byogg.grasp import AntipodalGraspGenerator

    with perception_node(endpoint, depth=None):
        link = _link(endpoint)
        remote = RemoteGraspGenerator(RemoteGraspsConfig(connect=(endpoint,)), link=link)
        r_remote, r_local = np.random.default_rng(3), np.random.default_rng(3)
        g = remote.generate(_cloud(), rng=r_remote)
        expected = AntipodalGraspGenerator().generate(_cloud(), rng=r_local)
        assert len(g) == len(expected) > 0
        np.testing.assert_array_equal(g.contacts_m, expected.contacts_m)
        np.testing.assert_array_equal(g.scores, expected.scores)
        assert r_remote.random() == r_local.random()  # the caller's stream moved on as the node's did
        link.close()


def test_no_reply_within_the_budget_is_no_grasps_and_the_late_reply_is_discarded(endpoint, perception_node):
    slow = threading.Event()

    def delay(service, reply):
        if slow.is_set():
            time.sleep(0.6)
        return reply

    with perception_node(endpoint, depth=None, wrap=delay):
        link = _link(endpoint)
        remote = RemoteGraspGenerator(RemoteGraspsConfig(connect=(endpoint,), timeout_s=0.2), link=link)
        slow.set()
        t0 = time.monotonic()
        g = remote.generate(_cloud(), rng=np.random.default_rng(0))
        waited = time.monotonic() - t0
        assert isinstance(g, GraspSet) and len(g) == 0
        assert remote.status.startswith("timeout: no reply from perception/grasps within 0.2 s")
        assert 0.2 <= waited < 0.4, waited  # the budget, never a hang
        deadline = time.monotonic() + 3.0
        while link.counters["late"] < 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert link.counters["late"] == 1 and link.counters["timeouts"] == 1
        slow.clear()
        patient = RemoteGraspGenerator(RemoteGraspsConfig(connect=(endpoint,), timeout_s=10.0), link=link)
        assert len(patient.generate(_cloud(), rng=np.random.default_rng(0))) > 0  # the node is fine: next one ok
        assert patient.status == "ok"
        link.close()


def test_a_node_that_stops_its_heartbeat_mid_request_is_lost_within_the_timeout(endpoint, perception_node):
    hold = threading.Event()
    with perception_node(endpoint, depth=None, wrap=lambda s, r: (hold.wait(5.0), r)[1]) as server:
        link = _link(endpoint)
        remote = RemoteGraspGenerator(RemoteGraspsConfig(connect=(endpoint,), timeout_s=3.0,
                                                         heartbeat_timeout_s=0.2), link=link)
        stopped = []
        threading.Timer(0.3, lambda: (server.heartbeat._stop.set(), stopped.append(time.monotonic()))).start()
        with pytest.raises(PerceptionLostError, match="no perception node alive"):
            remote.generate(_cloud(), rng=np.random.default_rng(0))
        lost_after = time.monotonic() - stopped[0]
        hold.set()
        assert lost_after < 0.2 + 0.1, lost_after  # its last heartbeat was at most a period before the stop
        assert link.counters["lost"] == 1
        link.close()


def test_without_a_node_the_call_is_lost_at_once(endpoint, perception_node):
    link = PerceptionLink(NetConfig(connect=(endpoint,)))
    link.opened_s -= 60.0  # not a young link still connecting
    remote = RemoteGraspGenerator(RemoteGraspsConfig(connect=(endpoint,)), link=link)
    t0 = time.monotonic()
    with pytest.raises(PerceptionLostError, match="last heartbeat never"):
        remote.generate(_cloud(), rng=np.random.default_rng(0))
    assert time.monotonic() - t0 < 0.5
    link.close()


class _Failing:
    def __init__(self):
        self.calls = 0

    def generate(self, cloud, *, rng):
        self.calls += 1
        if self.calls == 1:
            raise InputError("the generator's own error")
        return GraspSet.empty()


def test_a_components_error_is_a_remote_error_and_the_node_goes_on(endpoint, perception_node):
    session = open_session(NetConfig(listen=(endpoint,)))
    server = PerceptionServer(session, "hannes", grasps=_Failing(), names={"grasps": "failing"})
    try:
        link = _link(endpoint)
        remote = RemoteGraspGenerator(RemoteGraspsConfig(connect=(endpoint,)), link=link)
        with pytest.raises(RemoteError, match=r"perception/grasps \(failing\): InputError: the generator's own error"):
            remote.generate(_cloud(), rng=np.random.default_rng(0))
        assert len(remote.generate(_cloud(), rng=np.random.default_rng(0))) == 0 and remote.status == "ok"
        assert server.info()["errors"] == 1
        link.close()
    finally:
        server.close()
        session.close()


def test_bad_replies_are_dropped_and_counted_and_the_budget_ends_the_wait(endpoint, perception_node):
    """A peer that answers garbage (heartbeats fine): every reply dropped under its reason, then no grasps."""
    session = open_session(NetConfig(listen=(endpoint,)))
    replies = iter([b"", b"BYOG\x01\x00", b"BYOG" + b"\x07\x00" + b"\x05\x00" + b"\x00" * 4, b"not a message"])
    q = session.declare_queryable(key("hannes", PERCEPTION_GRASPS),
                                  lambda query: [query.reply(query.key_expr, r) for r in replies])
    hb = HeartbeatPublisher(session, "hannes", "perception")
    try:
        link = _link(endpoint)
        remote = RemoteGraspGenerator(RemoteGraspsConfig(connect=(endpoint,), timeout_s=0.3), link=link)
        assert len(remote.generate(_cloud(), rng=np.random.default_rng(0))) == 0
        assert remote.status.startswith("timeout")
        assert link.drops.snapshot() == {"truncated": 2, "schema": 1, "magic": 1}
        link.close()
    finally:
        hb.close()
        q.undeclare()
        session.close()
