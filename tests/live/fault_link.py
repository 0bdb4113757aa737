"""The fault matrix's link cells: perception node death and link loss, in real time, through the ``remote`` depth
and grasps against a perception node on loopback zenoh (scouting off, tcp/127.0.0.1), the control side's link
passing through a :class:`~faults.Relay` that can be cut; the control node's link watchdog
(:class:`byogg.nodes.control.LinkWatchdog`) in the loop, as ``byogg node control`` installs it.

Death closes the node's session (its liveliness token goes with its connection, as when the process dies; the
``kill -9`` of a node process is ``tests/nodes``'); link loss cuts the relay (the connection stays open and
silent: only the heartbeat's absence tells).
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
from fakes import FAST_CONTROLLER, FakeCamera, FakeEmg, FakeOdometry, cocontraction_at, make_loop
from fault_matrix import (
    STATES,
    TICK_S,
    Fault,
    Outcome,
    Run,
    _Arm,
    _outcome,
)
from faults import CloudGrasps, Cue, RealClock, Relay

from byogg.depth.remote import RemoteDepthConfig, RemoteDepthEstimator
from byogg.grasp.remote import RemoteGraspGenerator, RemoteGraspsConfig
from byogg.hand.hannes import HannesHand
from byogg.hw.simulated import SimulatedProsthesis
from byogg.live.config import LiveSettings
from byogg.net.link import close_shared_links
from byogg.net.session import NetConfig, open_session
from byogg.nodes.control import LinkWatchdog
from byogg.nodes.perception import PerceptionServer, PerceptionSettings
from byogg.pipeline import Pipeline
from byogg.pointcloud import CloudConfig
from byogg.types import DepthMap

HEARTBEAT_TIMEOUT_S = 0.25
REFERENCE_S = 0.3  # the node's D0 takes this long: the reference cell's fault comes while it is computed
HORIZON_S = 1.2
SETTINGS = LiveSettings(camera_stall_s=0.5, emg_lost_s=0.5, worker_timeout_s=3.0, hand_timeout_s=0.3)
C = FAST_CONTROLLER
_LOST = {"APPROACH (reference)": "worker_error|perception_lost", "APPROACH (tracking)": "perception_lost",
         "IDLE": "perception_lost|worker_error"}  # IDLE: the next attempt's (its trigger 0.3 s after the fault)
_BOUNDS = {
    "IDLE": 0.3 + HEARTBEAT_TIMEOUT_S + TICK_S,  # the trigger comes 0.3 s after the fault, then as in APPROACH
    "APPROACH (reference)": HEARTBEAT_TIMEOUT_S + TICK_S,
    "APPROACH (tracking)": HEARTBEAT_TIMEOUT_S + TICK_S,
    "GRASPING": C.t_grasp_s + C.hold_s + 2 * TICK_S,  # nothing uses perception: the attempt as planned
    "RELEASE": TICK_S,
}


def link_fault(name: str) -> Fault:
    """The fault's row spec (the reason per state, its bound)."""
    what = ("the node's session closes (its process died)" if name == "perception node death"
            else "the link goes silent (the relay cut; no connection closes)")
    return Fault(name, what, STATES, lambda s: _LOST.get(s), 0.0,
                 status=lambda s: {"GRASPING": "grasped"}.get(s),
                 bound_in=tuple(_BOUNDS.items()))


LINK_FAULTS = (link_fault("perception node death"), link_fault("link loss"))


class _SlowDepth:
    """The node's depth: a constant 0.5 m after ``REFERENCE_S`` (real time)."""

    def predict(self, frame):  # noqa: ANN001
        time.sleep(REFERENCE_S)
        h, w = frame.intrinsics.height_px, frame.intrinsics.width_px
        return DepthMap.from_raw(np.full((h, w), 0.5), frame.intrinsics)


def run_link_cell(fault: Fault, state: str, endpoint: str, work_dir: Path) -> Outcome:
    """One link cell in real time (``endpoint``: a free loopback port for the node)."""
    clock = RealClock()
    t0 = clock()
    cue = Cue(clock)
    net = NetConfig(listen=(endpoint,))
    node_session = open_session(net)
    server = PerceptionServer(node_session, "hannes", depth=_SlowDepth(), grasps=CloudGrasps(),
                              names={"depth": "fake", "grasps": "fake"}, settings=PerceptionSettings(net))
    relay = Relay(int(endpoint.rsplit(":", 1)[1]))
    remote = {"connect": (relay.endpoint,), "heartbeat_timeout_s": HEARTBEAT_TIMEOUT_S, "timeout_s": 2.0}
    depth = RemoteDepthEstimator(RemoteDepthConfig(**remote))
    grasps = RemoteGraspGenerator(RemoteGraspsConfig(**remote))
    link = depth.link
    if not link.watch.wait_alive(HEARTBEAT_TIMEOUT_S, 10.0):
        raise AssertionError("the loopback perception node was not heard from")
    closed = []

    def fail() -> None:
        if fault.name == "perception node death":
            server.close()
            node_session.close()
            closed.append(True)
        else:
            relay.cut()

    def inject() -> None:  # the fault comes from outside the loop (closing a session takes a while)
        threading.Thread(target=fail, name="inject-fault", daemon=True).start()

    pipeline = Pipeline(depth=depth, grasps=grasps, odometry=FakeOdometry(0.01), hand=HannesHand(),
                        cloud=CloudConfig(n_points=200),
                        names={"depth": "remote", "grasps": "remote", "odometry": "fake", "hand": "hannes"})
    hand = SimulatedProsthesis(clock=clock)
    arm = _Arm(cue, state, t0 + 0.2, inject, hand)
    loop, rec = make_loop(clock, camera=FakeCamera(clock), emg=FakeEmg(clock, cocontraction_at(t0 + 0.5)),
                          hand=hand, pipeline=pipeline, settings=SETTINGS, observers=[arm])
    loop.watchdogs = (LinkWatchdog(link.watch, HEARTBEAT_TIMEOUT_S),)
    snaps = []
    try:
        while clock() < t0 + 15.0:
            if cue.armed and clock() >= cue.armed_s + HORIZON_S + (fault.bound(state) or 0.0):
                break
            going = loop.tick()
            snaps.append((clock(), loop.ctl.state, hand.is_home))
            if not going:
                break
        loop.finish()
        snaps.append((clock(), loop.ctl.state, hand.is_home))
    finally:
        relay.close()
        close_shared_links()
        if not closed:
            server.close()
            node_session.close()
    out = _outcome(fault, state, Run(loop, rec, hand, cue, snaps), None)
    out.real_time = True
    return out
