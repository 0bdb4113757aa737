"""The view's targets: one parser for the config check and the view; streaming to a viewer at a URL and spawning a
viewer, each against a real rerun server on loopback (the ``rerun`` program with ``--save``: no window), read
back with rerun's reader; the clear errors when a viewer cannot be spawned."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest

from byogg.errors import ConfigError, InputError
from byogg.live.config import LiveSettings
from byogg.live.view_target import ViewTarget, open_view, parse_view

rr = pytest.importorskip("rerun")
rerun_cli = pytest.importorskip("rerun_cli")

from test_view_rerun import EXPECTED, _read, _session  # noqa: E402

from byogg.live.view_rerun import RerunView  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore:RRD file has no footer")

VALID = {
    "none": ViewTarget("none"),
    "rerun": ViewTarget("spawn"),
    "rerun:v.rrd": ViewTarget("file", path=Path("v.rrd")),
    "rerun:out/s 1/view.rrd": ViewTarget("file", path=Path("out/s 1/view.rrd")),
    "rerun+http://127.0.0.1:9876/proxy": ViewTarget("connect", url="rerun+http://127.0.0.1:9876/proxy"),
    "rerun+https://viewer.lab:443/relay": ViewTarget("connect", url="rerun+https://viewer.lab:443/relay"),
    "rerun://localhost:9877/proxy": ViewTarget("connect", url="rerun://localhost:9877/proxy"),
}
INVALID = ["viewer", "rerun:", "rerun:foo", "rerun:view.txt", "rerun:.rrd", "rerun:dir/.rrd", "rerun-view.rrd",
           "rerun+http://127.0.0.1/proxy", "rerun+http://127.0.0.1:x/proxy", "rerun+http://127.0.0.1:9876/other",
           "rerun+ftp://h:1/proxy", "rerun+http://:9876/proxy", "rerun+http://h:1/proxy?x=1", "", 3, None]


@pytest.mark.parametrize("spec", list(VALID))
def test_valid_specs_parse_the_same_for_the_config_and_the_view(spec):
    assert parse_view(spec) == VALID[spec]
    assert LiveSettings(view=spec).view == spec


@pytest.mark.parametrize("spec", INVALID)
def test_invalid_specs_fail_the_config_check_and_the_view_alike(spec):
    with pytest.raises(ConfigError, match="live.view: expected 'none', 'rerun', 'rerun:FILE.rrd' or"):
        LiveSettings(view=spec)
    with pytest.raises(ConfigError, match="--view: expected"):
        RerunView(spec)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _real_rerun() -> str:
    binary = Path(rerun_cli.__file__).parent / "rerun"
    return str(binary) if binary.is_file() else shutil.which("rerun") or pytest.skip("no rerun program")


def _wait_listening(port: int, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)
    raise AssertionError(f"nothing listens on 127.0.0.1:{port}")


def _missing_entities(path: Path) -> list[str]:
    """The expected entities without their column in ``path`` (all of them while it cannot be read yet)."""
    try:
        data = _read(path)
    except (OSError, ValueError):  # not written yet, or a chunk still being written
        return list(EXPECTED)
    return [e for e, column in EXPECTED.items() if not [r for r in data.get(e, []) if r.get(column) is not None]]


def _wait_then_stop(pid: int, path: Path, timeout_s: float = 30.0) -> list[str]:
    """Wait until the server wrote every entity (it writes as it receives; a loaded machine is slower), stop it
    (SIGINT), and return what is missing."""
    deadline = time.monotonic() + timeout_s
    while (missing := _missing_entities(path)) and time.monotonic() < deadline:
        time.sleep(0.2)
    try:
        os.kill(pid, signal.SIGINT)
    except ProcessLookupError:
        pass
    return missing


def _log_session(view: RerunView) -> None:
    events, _ = _session()
    for e in events:
        view.handle(e)
    view.close()
    assert view.logged == len(events) and view.dropped == 0


def test_streams_to_a_viewer_at_a_url(tmp_path):
    port, out = _free_port(), tmp_path / "served.rrd"
    server = subprocess.Popen([_real_rerun(), "--bind", "127.0.0.1", "--port", str(port), "--save", str(out)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    missing = list(EXPECTED)
    try:
        _wait_listening(port)
        _log_session(RerunView(f"rerun+http://127.0.0.1:{port}/proxy"))
    finally:
        missing = _wait_then_stop(server.pid, out)
        server.wait(10)
    assert not missing, f"entities that did not arrive: {missing}"


def _fake_rerun_on_path(tmp_path: Path, monkeypatch, body: str) -> Path:
    """A ``rerun`` program first on PATH: ``--version`` is the real one's, any other call runs ``body`` (sh)."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    script = bin_dir / "rerun"
    script.write_text(f'#!/bin/sh\nREAL="{_real_rerun()}"\nif [ "$1" = "--version" ]; then exec "$REAL" --version; fi\n'
                      f'port=9876\nfor a in "$@"; do case "$a" in --port=*) port="${{a#--port=}}";; esac; done\n'
                      f"{body}\n")
    script.chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    return script


def test_spawns_a_viewer_and_streams_to_it(tmp_path, monkeypatch):
    """rerun's own spawn runs the ``rerun`` on PATH with the port; here that program is a headless server that
    saves what it gets (a display is said to exist: the check passes, nothing opens one)."""
    out, pidfile, port = tmp_path / "spawned.rrd", tmp_path / "pid", _free_port()
    _fake_rerun_on_path(tmp_path, monkeypatch, f'echo $$ > "{pidfile}"\n'
                        f'exec "$REAL" --bind 127.0.0.1 --port "$port" --save "{out}" >/dev/null 2>&1')
    monkeypatch.setenv("DISPLAY", ":byogg-test")
    missing = list(EXPECTED)
    try:
        view = RerunView("rerun", spawn_port=port)
        assert view.target.kind == "spawn"
        _log_session(view)
    finally:
        if pidfile.exists():  # the viewer is detached: stop it by its pid
            missing = _wait_then_stop(int(pidfile.read_text()), out)
    assert not missing, f"entities that did not arrive: {missing}"


def test_spawn_without_a_display_is_a_clear_error(tmp_path, monkeypatch):
    _fake_rerun_on_path(tmp_path, monkeypatch, "exit 1")
    for key in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(key, raising=False)
    with pytest.raises(InputError, match="no display to open the rerun viewer on .* rerun:FILE.rrd"):
        RerunView("rerun", spawn_port=_free_port())


def test_spawn_without_the_rerun_program_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setenv("DISPLAY", ":byogg-test")
    with pytest.raises(InputError, match=r"no `rerun` program on PATH .*byogg\[viz\]"):
        RerunView("rerun", spawn_port=_free_port())


def test_a_viewer_that_does_not_come_up_is_a_clear_error(monkeypatch):
    """A display variable set but no window possible: rerun's spawn returns with a warning only (after about 15 s,
    here at once) and nothing listens; the view says so."""
    monkeypatch.setenv("DISPLAY", ":byogg-test")
    spawned = []

    class SpawnOnlyWarns:
        def spawn(self, *, port, default_blueprint):
            spawned.append(port)

    port = _free_port()
    with pytest.raises(InputError, match=f"the rerun viewer did not start .*port {port}"):
        open_view(SpawnOnlyWarns(), parse_view("rerun"), None, spawn_port=port)
    assert spawned == [port]
