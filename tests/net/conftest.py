"""Helpers of the net and node tests: free loopback ports, an in-process perception node."""

from __future__ import annotations

import contextlib
import socket

import pytest

from byogg.net.link import close_shared_links
from byogg.net.session import NetConfig, open_session
from byogg.nodes.perception import PerceptionServer, PerceptionSettings, build_components
from byogg.pipeline import StageSpec


def free_endpoint() -> str:
    """``tcp/127.0.0.1:PORT`` with a port nobody listens on (loopback only)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


@contextlib.contextmanager
def _perception_node(endpoint: str, *, depth: str | None = "sensor", grasps: str | None = "antipodal", wrap=None,
                    hand: str = "hannes", **settings):
    """A perception node in this process listening on ``endpoint``; yields the server."""
    net = NetConfig(hand=hand, listen=(endpoint,))
    s = PerceptionSettings(net, StageSpec(depth) if depth else None, StageSpec(grasps) if grasps else None,
                           **settings)
    d, g = build_components(s.depth, s.grasps)
    session = open_session(net)
    server = PerceptionServer(session, hand, depth=d, grasps=g, names={"depth": depth or "", "grasps": grasps or ""},
                              settings=s, wrap=wrap)
    try:
        yield server
    finally:
        server.close()
        session.close()


@pytest.fixture()
def endpoint():
    return free_endpoint()


@pytest.fixture()
def perception_node():
    """``perception_node(endpoint, depth=..., grasps=..., wrap=...)``: a context manager yielding an in-process
    perception node's server (:class:`byogg.nodes.perception.PerceptionServer`)."""
    return _perception_node


@pytest.fixture(autouse=True)
def _no_shared_links_left():
    yield
    close_shared_links()
