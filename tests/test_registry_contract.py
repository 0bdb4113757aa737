"""Every registered component of every registry keeps the registry's contract.

For each one: its default config round-trips through a TOML table (what ``OUT/config.toml`` holds);
``create`` with the defaults gives an object of the registry's Protocol (or names the weights file it
needs); a component that needs an extra declares the modules, and without them ``create`` names the
extra; the cheap ones run on a synthetic input with outputs of the right types, shapes and finite values.
"""

from __future__ import annotations

import ast
import contextlib
import dataclasses
import io
import os
import socket
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
import tomllib

import byogg.live.sim  # noqa: F401  (registers the sim camera, EMG source and hand)
import byogg.live.sources  # noqa: F401  (registers the folder camera and the csv EMG)
from byogg.cogload.ivt import IVTFilter, IVTResult
from byogg.components import all_registries, component_params
from byogg.control import TriggerDetector
from byogg.depth.base import DepthEstimator
from byogg.errors import ConfigError, MissingDependencyError, WeightsError
from byogg.grasp.base import GraspGenerator
from byogg.hand.base import HandModel
from byogg.hw.base import Prosthesis
from byogg.hw.sources import CameraSource, EmgSample, EmgSource
from byogg.hw.tobii_glasses import GazeRecorder
from byogg.io.sequence import open_sequence, write_emg_csv
from byogg.io.toml import to_table, toml_text
from byogg.odometry.base import Odometry
from byogg.pipeline import StageSpec
from byogg.pointcloud import depth_to_cloud
from byogg.registry import Registry
from byogg.types import DepthMap, GraspSet, HandCommand, OdometryResult, RgbFrame

ROOT = Path(__file__).resolve().parents[1]
REGISTRIES = all_registries()
PROTOCOLS = {
    "depth": DepthEstimator,
    "grasps": GraspGenerator,
    "odometry": Odometry,
    "hand": HandModel,
    "trigger": TriggerDetector,
    "prosthesis": Prosthesis,
    "camera": CameraSource,
    "emg": EmgSource,
    "gaze_recorder": GazeRecorder,
    "fixation_filter": IVTFilter,
}
# The components there are, per registry: a new one must be added here (and so gets checked).
EXPECTED = {
    "depth": ["constant", "depth_anything_v2", "dinov2_dpt", "remote", "sensor", "tiny"],
    "grasps": ["antipodal", "contact_graspnet", "file", "remote"],
    "odometry": ["anchored", "dpvo"],
    "hand": ["hannes"],
    "trigger": ["cocontraction", "double_peak", "manual", "open_hold"],
    "prosthesis": ["serial", "sim", "simulated"],
    "camera": ["folder", "realsense", "sim", "uvc", "video"],
    "emg": ["csv", "keyboard", "lsl", "serial", "sim"],
    "gaze_recorder": ["simulated", "tobii_glasses3"],
    "fixation_filter": ["ivt"],
}
CASES = [(stage, name) for stage, reg in REGISTRIES.items() for name in reg.names()]
NEEDS_WEIGHTS = {("depth", "depth_anything_v2"), ("depth", "dinov2_dpt"),
                 ("grasps", "contact_graspnet"), ("odometry", "dpvo")}  # no default weights file
FILE_GRASPS = ROOT / "tests" / "fixtures" / "cgn_file_grasps.npz"  # five grasps in the byogg format
NEEDS_PARAMS = {("gaze_recorder", "tobii_glasses3"): {"host": "192.168.75.51"},  # no default device address
                ("grasps", "file"): {"path": str(FILE_GRASPS)}}  # no default file
EXTRAS = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]


def _ids(cases):
    return [f"{s}-{n}" for s, n in cases]


def test_every_registry_and_component_is_covered():
    assert {s: REGISTRIES[s].names() for s in REGISTRIES} == EXPECTED
    assert len(CASES) == 33
    assert set(PROTOCOLS) == set(REGISTRIES)
    assert all(reg.stage == s for s, reg in REGISTRIES.items())
    # every Registry(...) made in src/byogg is one of all_registries()
    made = set()
    for path in (ROOT / "src" / "byogg").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "Registry" and node.args:
                arg = node.args[0]
                if isinstance(arg, ast.Constant) and path.name != "registry.py":
                    made.add(arg.value)
    assert made == set(REGISTRIES)


@pytest.mark.parametrize("stage, name", CASES, ids=_ids(CASES))
def test_default_config_round_trips_through_toml(stage, name):
    reg = REGISTRIES[stage]
    cfg = reg.make_config(name, NEEDS_PARAMS.get((stage, name)))
    if cfg is None:
        assert reg.get_config_cls(name) is None
        return
    table = to_table(cfg)
    assert set(table) == {f.name for f in dataclasses.fields(cfg) if getattr(cfg, f.name) is not None}
    parsed = tomllib.loads(toml_text(table))
    assert parsed == table
    again = reg.make_config(name, component_params(reg, name, parsed))
    assert again == cfg
    assert to_table(again) == table


@pytest.mark.parametrize("stage, name", CASES, ids=_ids(CASES))
def test_extras_are_declared_and_used(stage, name):
    e = REGISTRIES[stage].entry(name)
    if e.extra is None:
        assert not e.requires, f"{stage}.{name} needs {e.requires} without an extra that installs them"
    else:
        assert e.extra in EXTRAS, f"{stage}.{name}: extra {e.extra!r} is not in pyproject.toml ({sorted(EXTRAS)})"
        assert e.requires, f"{stage}.{name} declares the extra {e.extra!r} but needs no module of it"


@pytest.mark.parametrize("stage, name", [c for c in CASES if REGISTRIES[c[0]].entry(c[1]).requires],
                         ids=_ids([c for c in CASES if REGISTRIES[c[0]].entry(c[1]).requires]))
def test_a_missing_extra_names_the_extra(stage, name, monkeypatch):
    reg = REGISTRIES[stage]
    e = reg.entry(name)
    for module in e.requires:
        monkeypatch.setitem(sys.modules, module, None)  # `import module` raises ImportError
    assert not reg.available(name)
    with pytest.raises(MissingDependencyError, match=rf"pip install 'byogg\[{e.extra}\]'"):
        reg.create(name)


@pytest.mark.parametrize("stage, name", sorted(NEEDS_WEIGHTS), ids=_ids(sorted(NEEDS_WEIGHTS)))
def test_a_missing_weights_file_is_named(stage, name, tmp_path):
    reg = REGISTRIES[stage]
    if not reg.available(name):
        pytest.skip(f"needs the {reg.entry(name).extra} extra")
    with pytest.raises(WeightsError, match="weights file not found"):
        reg.create(name)
    missing = tmp_path / "no_such_weights.pth"
    with pytest.raises(WeightsError, match=str(missing)):
        reg.create(name, weights=str(missing))


@pytest.mark.slow
@pytest.mark.parametrize("stage, name", sorted(NEEDS_WEIGHTS), ids=_ids(sorted(NEEDS_WEIGHTS)))
def test_with_random_weights_it_is_the_protocol(stage, name):
    reg = REGISTRIES[stage]
    if not reg.available(name):
        pytest.skip(f"needs the {reg.entry(name).extra} extra")
    assert isinstance(reg.create(name, random_weights=True), PROTOCOLS[stage])


@pytest.mark.parametrize("stage, name", [c for c in CASES if c not in NEEDS_WEIGHTS],
                         ids=_ids([c for c in CASES if c not in NEEDS_WEIGHTS]))
def test_create_with_the_defaults_gives_the_protocol(stage, name):
    reg = REGISTRIES[stage]
    if not reg.available(name):
        pytest.skip(f"needs the {reg.entry(name).extra} extra")
    params = NEEDS_PARAMS.get((stage, name), {})
    if params:  # without them, a one-line error naming the first
        with pytest.raises(ConfigError, match=next(iter(params))):
            reg.create(name)
    assert isinstance(reg.create(name, **params), PROTOCOLS[stage])


# -- the cheap components on a synthetic input --------------------------------------------------------


@pytest.fixture(scope="module")
def frames(analytic_seq):
    """Frames 0 and 3 of the analytic approach (320x240, recorded depth) and frame 0's depth."""
    seq = open_sequence(analytic_seq[0])
    it = seq.frames()
    f0 = next(it)
    f3 = next(f for f in it if f.index == 3)
    depth0 = REGISTRIES["depth"].create("sensor").predict(f0)
    return f0, f3, depth0, analytic_seq[0]


def _finite(*arrays):
    return all(np.isfinite(np.asarray(a, dtype=np.float64)).all() for a in arrays)


def _run_depth(obj, frames):
    f0 = frames[0]
    d = obj.predict(f0)
    assert isinstance(d, DepthMap) and d.depth_m.shape == f0.image_rgb_u8.shape[:2] and d.depth_m.dtype == np.float32
    assert _finite(d.depth_m) and 0.3 < d.valid_fraction <= 1.0
    v = d.depth_m[d.depth_m > 0]
    assert 0.05 < np.median(v) < 2.0  # the analytic scene is 0.2-1 m away


def _grasps(frames):
    cloud = depth_to_cloud(frames[2], frames[0].image_rgb_u8, rng=np.random.default_rng(0))
    return REGISTRIES["grasps"].create("antipodal").generate(cloud, rng=np.random.default_rng(0))


def _run_grasps(obj, frames):
    g = _grasps(frames)
    assert isinstance(g, GraspSet) and len(g) > 0
    n = len(g)
    assert g.contacts_m.shape == g.approaches.shape == g.baselines.shape == (n, 3)
    assert g.widths_m.shape == g.scores.shape == (n,) and g.poses().shape == (n, 4, 4)
    assert _finite(g.contacts_m, g.approaches, g.baselines, g.widths_m, g.scores)
    np.testing.assert_allclose(np.linalg.norm(g.approaches, axis=1), 1.0, atol=1e-6)


def _run_odometry(obj, frames):
    f0, f3, d0, _ = frames
    r0 = obj.start(f0, d0)
    r3 = obj.update(f3)
    for r in (r0, r3):
        assert isinstance(r, OdometryResult) and np.asarray(r.T_world_cam).shape == (4, 4)
        assert _finite(r.T_world_cam)
    np.testing.assert_allclose(r0.T_world_cam, np.eye(4), atol=1e-12)
    assert r3.tracking_ok and np.linalg.norm(np.asarray(r3.T_world_cam)[:3, 3]) < 0.1  # 3 frames at 30 fps
    obj.reset()


def _run_hand(obj, frames):
    g = _grasps(frames)
    for cmd in (obj.home(), obj.map_grasp(g[0], np.eye(4))):
        assert isinstance(cmd, HandCommand)
        assert -100 <= cmd.wps_cmd <= 100 and 0 <= cmd.wfe_cmd <= 100 and 0 <= cmd.fingers_cmd <= 70
        assert _finite(cmd.wps_deg, cmd.wfe_deg, cmd.fingers)


def _run_trigger(obj, frames):
    t = np.arange(0.0, 3.0, 0.01)
    fired = [obj.update(float(ti), 0.1, 0.1) for ti in t]  # rest: nothing fires
    assert all(isinstance(x, bool) for x in fired) and not any(fired)
    obj.reset()


def _run_prosthesis(obj, frames):
    with obj:
        assert obj.is_connected
        obj.send(HandCommand(wps_deg=10.0, wfe_deg=0.0, fingers=0.5, wps_cmd=10, wfe_cmd=50, fingers_cmd=30))
        obj.close_fingers(40)
        obj.go_home()
    assert not obj.is_connected


def _run_gaze(obj, frames):
    with obj:
        t0 = obj.start_recording()
        assert obj.recording_folder() is not None and obj.send_event("grasp")
        assert obj.stop_recording() >= t0 and obj.recording_folder() is None


def _run_fixation(obj, frames):
    n = 200
    t = np.arange(n) / 100.0
    gaze = np.tile([0.0, 0.0, 1.0], (n, 1))
    gaze[100:, 0] = 0.2  # one saccade between two fixations
    r = obj.classify(t, gaze, gaze)
    assert isinstance(r, IVTResult) and r.label.shape == (n,) and r.gaze_dir.shape == (n, 3)
    assert (r.label[5:90] == 1).all() and (r.label[110:-5] == 1).all() and len(r.fixations) == 2


def _read_all(cam):
    ticks = iter(range(10**6))
    clock = lambda: 0.01 * next(ticks)  # noqa: E731  (a session clock that moves on at every look)
    out = []
    cam.open(clock)
    try:
        while (f := cam.read(0.5)) is not None:
            out.append(f)
        assert cam.exhausted
    finally:
        cam.close()
    return out


def _check_frames(got, n, size_wh):
    assert len(got) == n and all(isinstance(f, RgbFrame) and f.size_wh == size_wh for f in got)
    assert [f.index for f in got] == list(range(n)) and np.all(np.diff([f.timestamp_s for f in got]) > 0)


def _run_video(obj, frames):
    f0 = frames[0]
    w, h = f0.size_wh
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "v.avi")
        vw = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (w, h))
        for _ in range(5):
            vw.write(np.ascontiguousarray(f0.image_rgb_u8[:, :, ::-1]))
        vw.release()
        k = f0.intrinsics
        with open(os.path.join(d, "intrinsics.txt"), "w") as fh:
            fh.write(f"{k.fx} {k.fy} {k.cx} {k.cy}\n{w} {h}\n")
        cam = REGISTRIES["camera"].create("video", path=path, realtime=False)
        _check_frames(_read_all(cam), 5, (w, h))


def _run_folder(obj, frames):
    seq_dir = frames[3]
    cam = REGISTRIES["camera"].create("folder", path=str(seq_dir), realtime=False)
    got = _read_all(cam)
    _check_frames(got, len(open_sequence(seq_dir)), frames[0].size_wh)
    assert got[0].depth_sensor_m is not None and np.array_equal(got[0].image_rgb_u8, frames[0].image_rgb_u8)


def _read_until(src, n, timeout_s=5.0):
    got, t_end = [], time.monotonic() + timeout_s
    while len(got) < n and time.monotonic() < t_end:
        got += src.read()
        time.sleep(0.005)
    assert len(got) == n and all(isinstance(x, EmgSample) for x in got)
    assert all(a.t_s <= b.t_s for a, b in zip(got, got[1:], strict=False))
    return got


def _run_csv(obj, frames):
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "emg.csv")
        write_emg_csv(path, np.array([[0.0, 0.1, 0.2], [0.01, 0.3, 0.4], [0.02, 0.5, 0.6]]))
        src = REGISTRIES["emg"].create("csv", path=path, time_origin="clock")
        src.open(lambda: 10.0)  # session time 10 s: every sample is due
        try:
            got = _read_until(src, 3)
        finally:
            src.close()
    assert [(x.open, x.close) for x in got] == [(0.1, 0.2), (0.3, 0.4), (0.5, 0.6)]


def _run_keyboard(obj, frames):
    t = [0.0]
    src = type(obj)(obj.config, stream=io.BytesIO(b"\n"))  # one key press, at session time 0
    src.open(lambda: t[0])
    try:
        t_end = time.monotonic() + 5.0
        while src.presses < 1 and time.monotonic() < t_end:
            time.sleep(0.005)
        t[0] = 1.0
        got = src.read()
    finally:
        src.close()
    assert got and all(isinstance(x, EmgSample) for x in got)
    assert max(x.open for x in got) > 2.5 and max(x.close for x in got) > 2.5  # a co-contraction


def _run_serial_emg(obj, frames):
    master, slave = os.openpty()
    try:
        src = REGISTRIES["emg"].create("serial", port=os.ttyname(slave))
        src.open(time.monotonic)
        try:
            os.write(master, b"E 0 0.1 0.2\nE 10 0.3 0.4\n")
            got = _read_until(src, 2)
        finally:
            src.close()
        assert [(x.open, x.close) for x in got] == [(0.1, 0.2), (0.3, 0.4)]
    finally:
        os.close(master)
        os.close(slave)


def _run_sim_camera(obj, frames):
    t = [0.0]
    obj.open(lambda: t[0])
    try:
        t[0] = 1.0 / 30.0
        f = obj.read(1.0)
        assert isinstance(f, RgbFrame) and f.image_rgb_u8.shape == (240, 320, 3)
        assert f.intrinsics == obj.intrinsics and 0.0 <= f.timestamp_s <= t[0]
    finally:
        obj.close()


def _run_sim_emg(obj, frames):
    obj.open(lambda: 0.0)
    try:
        assert obj.read() == []
    finally:
        obj.close()


@contextlib.contextmanager
def _perception_node():
    """An in-process perception node (sensor depth, antipodal grasps) on a free loopback port; yields its endpoint."""
    from byogg.net.session import NetConfig, open_session  # the net extra
    from byogg.nodes.perception import PerceptionServer, build_components

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    ep = f"tcp/127.0.0.1:{port}"
    session = open_session(NetConfig(listen=(ep,)))
    depth, grasps = build_components(StageSpec("sensor"), StageSpec("antipodal"))
    server = PerceptionServer(session, "hannes", depth=depth, grasps=grasps)
    try:
        yield ep
    finally:
        server.close()
        session.close()


def _run_remote_depth(obj, frames):
    with _perception_node() as ep:
        remote = type(obj)(dataclasses.replace(obj.cfg, connect=(ep,)))
        _run_depth(remote, frames)
        assert remote.status == "ok"


def _run_remote_grasps(obj, frames):
    cloud = depth_to_cloud(frames[2], frames[0].image_rgb_u8, rng=np.random.default_rng(0))
    with _perception_node() as ep:
        remote = type(obj)(dataclasses.replace(obj.cfg, connect=(ep,)))
        g = remote.generate(cloud, rng=np.random.default_rng(0))
    assert remote.status == "ok" and len(g) > 0
    np.testing.assert_array_equal(g.contacts_m, _grasps(frames).contacts_m)  # the node's antipodal, the same rng


def _run_file_grasps(obj, frames):
    cloud = depth_to_cloud(frames[2], frames[0].image_rgb_u8, rng=np.random.default_rng(0))
    g = obj.generate(cloud, rng=np.random.default_rng(0))
    want = np.load(FILE_GRASPS)
    np.testing.assert_array_equal(g.contacts_m, want["contacts_m"])  # the file's grasps, the cloud unused
    np.testing.assert_array_equal(g.scores, want["scores"])


RUN = {
    ("grasps", "file"): _run_file_grasps,
    ("depth", "remote"): _run_remote_depth,
    ("grasps", "remote"): _run_remote_grasps,
    ("camera", "folder"): _run_folder,
    ("camera", "sim"): _run_sim_camera,
    ("emg", "sim"): _run_sim_emg,
    ("prosthesis", "sim"): _run_prosthesis,
    ("camera", "video"): _run_video,
    ("emg", "csv"): _run_csv,
    ("emg", "keyboard"): _run_keyboard,
    ("emg", "serial"): _run_serial_emg,
    ("depth", "sensor"): _run_depth,
    ("depth", "tiny"): _run_depth,
    ("depth", "constant"): _run_depth,
    ("grasps", "antipodal"): _run_grasps,
    ("odometry", "anchored"): _run_odometry,
    ("hand", "hannes"): _run_hand,
    ("trigger", "cocontraction"): _run_trigger,
    ("trigger", "double_peak"): _run_trigger,
    ("trigger", "manual"): _run_trigger,
    ("trigger", "open_hold"): _run_trigger,
    ("prosthesis", "simulated"): _run_prosthesis,
    ("gaze_recorder", "simulated"): _run_gaze,
    ("fixation_filter", "ivt"): _run_fixation,
}
# Not run here: the learned depth models take 10-20 s a frame on a CPU with random weights (their parity
# tests in tests/depth check their outputs), contact_graspnet needs converted weights (its parity test in
# tests/grasp/contact_graspnet runs the committed random-weight fixture); the Glasses 3 recorder needs
# the device on the network; the
# uvc and realsense cameras need a device (tests/hw/test_cameras_* drive them against fakes of the
# cv2.VideoCapture and pyrealsense2 APIs); LSL finds streams by multicast (tests/hw/test_emg_lsl.py runs a
# real outlet restricted to loopback); the serial hand needs a firmware that answers (tests/hw/test_serial_hand.py).
NOT_RUN = NEEDS_WEIGHTS | {
    ("gaze_recorder", "tobii_glasses3"),
    ("camera", "uvc"),
    ("camera", "realsense"),
    ("emg", "lsl"),
    ("prosthesis", "serial"),
}


def test_every_component_is_run_or_says_why_not():
    assert set(RUN) | NOT_RUN == set(CASES) and not set(RUN) & NOT_RUN


@pytest.mark.parametrize("stage, name", sorted(RUN), ids=_ids(sorted(RUN)))
def test_cheap_components_run_on_a_synthetic_input(stage, name, frames):
    RUN[(stage, name)](REGISTRIES[stage].create(name, **NEEDS_PARAMS.get((stage, name), {})), frames)


def test_component_params_types_toml_values_like_the_config():
    @dataclasses.dataclass(frozen=True)
    class Inner:
        a: float = 1.0
        b: float = 2.0

    @dataclasses.dataclass(frozen=True)
    class Outer:
        inner: Inner = dataclasses.field(default_factory=lambda: Inner(b=5.0))
        xs: tuple = (1, 2)

    reg = Registry("toy")
    reg.register("t", config=Outer)(lambda cfg: cfg)
    params = component_params(reg, "t", {"inner": {"a": 3.0}, "xs": [[4, 5], [6]]})
    assert params == {"inner": Inner(a=3.0, b=5.0), "xs": ((4, 5), (6,))}  # the field's default, with a set
    with pytest.raises(ConfigError, match=r"Inner: unknown key\(s\) \['c'\]"):
        component_params(reg, "t", {"inner": {"c": 1}})
    with pytest.raises(ConfigError, match=r"toy.t: unknown parameter\(s\) \['ys'\]"):
        component_params(reg, "t", {"ys": 1})
