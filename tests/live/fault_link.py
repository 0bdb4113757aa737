"""The fault matrix's link cells: perception node death and link loss, in real time, through the ``remote`` depth
and grasps against a perception node on loopback zenoh (scouting off, tcp/127.0.0.1), the control side's link
passing through a :class:`~faults.Relay` that can be cut; the control node's link watchdog
(:class:`byogg.nodes.control.LinkWatchdog`) in the loop, as ``byogg node control`` installs it.

Death closes the node's session (its liveliness token goes with its connection, as when the process dies; the
``kill -9`` of a node process is ``tests/nodes``'); link loss cuts the relay (the connection stays open and
silent: only the heartbeat's absence tells).
"""

from __future__ import annotations

import dataclasses
import socket
import threading
import time
from pathlib import Path

import numpy as np
from fakes import FAST_CONTROLLER, FakeCamera, FakeEmg, FakeOdometry, cocontraction_at, make_loop
from fault_matrix import (
    STATES,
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

HEARTBEAT_TIMEOUT_S = 0.5  # the default 0.25 s is measured in tests/nodes; here a loaded machine must not trip it
TICK_RT_S = 0.1  # a tick in real time: the loop's longest wait, min(2 / fps, 0.1 s), on a loaded machine its work too
REFERENCE_S = 0.3  # the node's D0 takes this long: the reference cell's fault comes while it is computed
HORIZON_S = 1.2
APPROACH_STEP_M = 0.004  # per frame: the approach lasts ~2.5 s, longer than the heartbeat timeout and a tick
SETTINGS = LiveSettings(camera_stall_s=0.5, emg_lost_s=0.5, worker_timeout_s=3.0, hand_timeout_s=0.3)
C = FAST_CONTROLLER
_LOST = {"APPROACH (reference)": "worker_error|perception_lost", "APPROACH (tracking)": "perception_lost",
         "IDLE": "perception_lost|worker_error"}  # IDLE: the next attempt's (its trigger 0.3 s after the fault)
_BOUNDS = {
    "IDLE": 0.3 + HEARTBEAT_TIMEOUT_S + TICK_RT_S,  # the trigger comes 0.3 s after the fault, then as in APPROACH
    "APPROACH (reference)": HEARTBEAT_TIMEOUT_S + TICK_RT_S,
    "APPROACH (tracking)": HEARTBEAT_TIMEOUT_S + TICK_RT_S,
    "GRASPING": C.t_grasp_s + C.hold_s + 2 * TICK_RT_S,  # nothing uses perception: the attempt as planned
    "RELEASE": TICK_RT_S,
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


def run_link_cell(fault: Fault, state: str, endpoint: str, work_dir: Path, *, tries: int = 3) -> Outcome:
    """One link cell in real time (``endpoint``: a free loopback port for the node). A run that did not reach the
    cell's state (on a loaded machine a late heartbeat can end the approach before the grasps come: the safe
    state, but not this cell's) is run again, ``tries`` times at most; a run that reached it is the outcome."""
    for i in range(tries):
        out = _run_link_cell(fault, state, endpoint if i == 0 else _free_endpoint(), work_dir)
        if not any("never happened" in p for p in out.problems):
            break
    return out


def _free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def _run_link_cell(fault: Fault, state: str, endpoint: str, work_dir: Path) -> Outcome:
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

    pipeline = Pipeline(depth=depth, grasps=grasps, odometry=FakeOdometry(APPROACH_STEP_M), hand=HannesHand(),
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
    nominal = fault.bound(state)
    allowed = _tick_bound(link.watch, cue, snaps, state, t0)
    cell = dataclasses.replace(fault, bound_in=((state, max(nominal, allowed)),)) if allowed else fault
    out = _outcome(cell, state, Run(loop, rec, hand, cue, snaps), None)
    out.real_time, out.nominal_bound_s = True, nominal
    return out


def _tick_bound(watch, cue: Cue, snaps: list, state: str, t0: float) -> float | None:  # noqa: ANN001
    """The bound as the loop holds it: the node is lost ``HEARTBEAT_TIMEOUT_S`` after its last heartbeat (or when
    its token goes), and the loop checks once a tick: the safe state comes by the end of the tick after the
    one running then (after the trigger, in IDLE; in GRASPING and RELEASE, after the planned home). On a machine that starves the loop a tick is longer than its nominal ``TICK_RT_S``: this is the
    bound then (None: the cell has no such bound)."""
    if cue.armed_s is None:
        return None
    if state == "GRASPING":  # as planned: home when the hold ends (the cue is armed at the wrist command)
        lost = cue.armed_s + C.t_grasp_s + C.hold_s
    elif state == "RELEASE":  # as planned: home already
        lost = cue.armed_s
    else:
        if watch.last_rx_s is None:
            return None
        lost = watch.last_rx_s + HEARTBEAT_TIMEOUT_S
        if watch.gone_s is not None and watch.gone_s >= watch.last_rx_s:
            lost = min(lost, watch.gone_s)
        if state == "IDLE":
            lost = max(lost, t0 + 0.5)  # the trigger
    ends = [t for t, _, _ in snaps if t >= lost][:2]  # the tick running at ``lost`` may have checked before it
    return None if not ends else ends[-1] - cue.armed_s + 1e-3
