"""``byogg up LAUNCH.toml``: the nodes of one machine, started together; a crashed perception node restarted.

A launch file (TOML; paths relative to it)::

    [net]
    hand = "hannes"                     # the key prefix byogg/<hand>/
    endpoint = "tcp/127.0.0.1:7447"     # the perception node listens here, the control node connects to it
    view_endpoint = "tcp/127.0.0.1:7448"  # with a [view]: the control node listens here, the view connects
    zenoh_config = ""                   # a zenoh configuration file for both (TLS, access control)

    [perception]                        # byogg node perception
    config = "perception.toml"          # its --config (optional)
    args = ["--grasps", "antipodal"]    # more options
    restart = true                      # start it again when it exits (a crash, kill -9) while control runs
    max_restarts = 10
    ready_timeout_s = 120.0             # how long it may take to print its ready line

    [control]                           # byogg node control (required)
    config = "lab.toml"
    args = ["--camera", "sim", "--emg", "sim", "--hand", "sim", "--trials", "10"]

    [view]                              # byogg node view (optional)
    args = ["--rrd", "view.rrd"]

The perception node starts first; once it prints its ready line the control node (and the view) start. The
session is the control node's: when it exits, the others are stopped (SIGINT, then SIGKILL after 5 s) and
``byogg up`` exits with its exit code. SIGINT or SIGTERM to ``byogg up`` goes to the control node first (the
hand goes home), then to the others.
"""

from __future__ import annotations

import logging
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from byogg.errors import ConfigError
from byogg.io.toml import read_toml
from byogg.net.session import DEFAULT_PORT, NetConfig, check_endpoint
from byogg.validate import check_bool, check_int, check_positive, fail

__all__ = ["Launch", "NodeSpec", "Supervisor", "load_launch"]

logger = logging.getLogger(__name__)

_READY = "perception node ready"


@dataclass(frozen=True)
class NodeSpec:
    """One node of a launch file: its ``byogg node`` command line."""

    argv: tuple[str, ...]
    restart: bool = False
    max_restarts: int = 10
    ready_timeout_s: float = 120.0


@dataclass(frozen=True)
class Launch:
    """The nodes of a launch file (``perception`` and ``view`` optional)."""

    control: NodeSpec
    perception: NodeSpec | None = None
    view: NodeSpec | None = None
    net: NetConfig = field(default_factory=NetConfig)


def _byogg(*args: str) -> tuple[str, ...]:
    return (sys.executable, "-m", "byogg.cli.main", *args)


def _table(doc: dict[str, Any], name: str, keys: tuple[str, ...]) -> dict[str, Any] | None:
    t = doc.get(name)
    if t is None:
        return None
    if not isinstance(t, dict):
        fail(f"[{name}]", "a table", t)
    unknown = sorted(set(t) - set(keys))
    if unknown:
        raise ConfigError(f"[{name}]: unknown key(s) {unknown}; valid: {sorted(keys)}")
    return t


def _common(t: dict[str, Any], name: str, base: Path) -> list[str]:
    args = t.get("args", [])
    if not isinstance(args, list) or not all(isinstance(a, str) for a in args):
        fail(f"{name}.args", "a list of strings", args)
    out = []
    if "config" in t:
        if not isinstance(t["config"], str) or not t["config"]:
            fail(f"{name}.config", "a file path", t["config"])
        out += ["--config", str(base / t["config"])]
    return out + list(args)


def load_launch(path: str | Path) -> Launch:
    """The launch file at ``path`` (see the module docstring).

    Raises:
        ConfigError: a missing file, an unknown table or key, a bad value (one line naming it).
    """
    path = Path(path)
    doc = read_toml(path)
    unknown = sorted(set(doc) - {"net", "perception", "control", "view"})
    if unknown:
        raise ConfigError(f"{path}: unknown table(s) {unknown}; valid: [net], [perception], [control], [view]")
    base = path.parent
    try:
        net_t = _table(doc, "net", ("hand", "endpoint", "view_endpoint", "zenoh_config")) or {}
        endpoint = check_endpoint("net.endpoint", net_t.get("endpoint", f"tcp/127.0.0.1:{DEFAULT_PORT}"))
        view_ep = check_endpoint("net.view_endpoint", net_t.get("view_endpoint", f"tcp/127.0.0.1:{DEFAULT_PORT + 1}"))
        zc = net_t.get("zenoh_config", "")
        net = NetConfig(hand=net_t.get("hand", "hannes"), listen=(endpoint,),
                        zenoh_config=str(base / zc) if isinstance(zc, str) and zc else zc)
        shared = ["--hand-name", net.hand] + (["--zenoh-config", net.zenoh_config] if net.zenoh_config else [])
        control_t = _table(doc, "control", ("config", "args"))
        if control_t is None:
            raise ConfigError(f"{path}: [control]: missing (the session the nodes serve)")
        vt = _table(doc, "view", ("args",))
        listen = ("--listen", view_ep) if vt is not None else ()
        control = NodeSpec(_byogg("node", "control", "--connect", endpoint, *listen, *shared,
                                  *_common(control_t, "control", base)))
        perception = None
        pt = _table(doc, "perception", ("config", "args", "restart", "max_restarts", "ready_timeout_s"))
        if pt is not None:
            check_bool("perception.restart", pt.get("restart", True))
            check_int("perception.max_restarts", pt.get("max_restarts", 10), min_value=0)
            check_positive("perception.ready_timeout_s", pt.get("ready_timeout_s", 120.0))
            perception = NodeSpec(_byogg("node", "perception", "--listen", endpoint, *shared,
                                         *_common(pt, "perception", base)),
                                  restart=pt.get("restart", True), max_restarts=pt.get("max_restarts", 10),
                                  ready_timeout_s=float(pt.get("ready_timeout_s", 120.0)))
        view = None if vt is None else NodeSpec(_byogg("node", "view", "--connect", view_ep, *shared,
                                                       *_common(vt, "view", base)))
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    return Launch(control=control, perception=perception, view=view, net=net)


class Supervisor:
    """Runs a launch's nodes (see the module docstring); :meth:`run` returns the control node's exit code.

    Args:
        launch: the nodes.
        out: where the perception node's output lines go (prefixed ``[perception]``).
        popen: starts a process (tests give their own).
    """

    def __init__(self, launch: Launch, *, out: Callable[[str], None] | None = None,
                 popen: Callable[..., subprocess.Popen] = subprocess.Popen) -> None:
        self.launch, self.popen = launch, popen
        self.out = out or (lambda line: print(line, flush=True))
        self.restarts = 0
        self.perception: subprocess.Popen | None = None
        self.control: subprocess.Popen | None = None
        self.view: subprocess.Popen | None = None
        self._stopping = threading.Event()

    def _start_perception(self) -> subprocess.Popen:
        spec = self.launch.perception
        assert spec is not None
        p = self.popen(list(spec.argv), stdout=subprocess.PIPE, text=True, bufsize=1)
        ready = threading.Event()

        def pump() -> None:
            for line in p.stdout:
                if _READY in line:
                    ready.set()
                self.out(f"[perception] {line.rstrip()}")

        threading.Thread(target=pump, name="byogg-up-perception-out", daemon=True).start()
        end = time.monotonic() + spec.ready_timeout_s
        while not ready.wait(0.05):
            if p.poll() is not None or time.monotonic() > end:
                self._end(p)
                raise ConfigError(f"perception node: not ready (exit code {p.poll()}) within "
                                  f"{spec.ready_timeout_s} s: {' '.join(spec.argv[3:])}")
        return p

    def run(self) -> int:
        """Start, supervise and stop the nodes; the control node's exit code."""
        main = threading.current_thread() is threading.main_thread()  # only there can handlers be installed
        prev = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)} if main else {}
        try:
            if self.launch.perception is not None:
                self.perception = self._start_perception()
            self.control = self.popen(list(self.launch.control.argv))
            if self.launch.view is not None:
                self.view = self.popen(list(self.launch.view.argv))
            while self.control.poll() is None:
                self._watch_perception()
                time.sleep(0.05)
            return int(self.control.returncode)
        finally:
            for p in (self.control, self.view, self.perception):
                self._end(p)
            for s, h in prev.items():
                signal.signal(s, h)

    def _watch_perception(self) -> None:
        spec, p = self.launch.perception, self.perception
        if spec is None or p is None or p.poll() is None or self._stopping.is_set():
            return
        if not spec.restart or self.restarts >= spec.max_restarts:
            if self.restarts >= spec.max_restarts and spec.restart:
                logger.error("perception node: exited (%s) %d times; not restarted again", p.returncode, self.restarts)
            self.perception = None
            return
        self.restarts += 1
        logger.warning("perception node: exited with %s; restart %d of %d", p.returncode, self.restarts,
                       spec.max_restarts)
        self.out(f"[up] perception node exited ({p.returncode}); restart {self.restarts}")
        try:
            self.perception = self._start_perception()
        except ConfigError as exc:  # tried again at the next look (counted), the session goes on meanwhile
            logger.error("perception node: the restart failed: %s", exc)

    def _on_signal(self, signum: int, _frame: Any) -> None:
        """Stop: the control node first (its hand goes home), the others once it has ended (:meth:`run`)."""
        self._stopping.set()
        if self.control is not None and self.control.poll() is None:
            self.control.send_signal(signum)

    @staticmethod
    def _end(p: subprocess.Popen | None, grace_s: float = 5.0) -> None:
        if p is None or p.poll() is not None:
            return
        p.send_signal(signal.SIGINT)
        try:
            p.wait(grace_s)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(grace_s)

