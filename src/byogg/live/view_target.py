"""Where the live view goes (``--view`` / ``[live] view``): the one parser of the spec, and opening it in rerun.

Specs:

* ``"none"``: no view;
* ``"rerun"``: spawn a rerun viewer (the ``rerun`` program on PATH, which rerun-sdk installs) on this machine and
  stream to it; with a viewer already listening on the port (9876), stream to that one. A viewer needs a display:
  without one (no ``DISPLAY``/``WAYLAND_DISPLAY`` on Linux), without the program, or when the viewer does not
  come up (rerun's spawn only warns), it is a one-line error before the session starts;
* ``"rerun:FILE.rrd"``: write the view to FILE (``rerun FILE.rrd`` opens it later);
* ``"rerun+http://HOST:PORT/proxy"`` (also ``rerun+https://``, ``rerun://``, ``/relay``): stream to a rerun
  viewer or relay already running there (e.g. ``rerun --serve-relay`` on a machine with or without a screen).
"""

from __future__ import annotations

import os
import shutil
import socket
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from byogg.errors import InputError
from byogg.validate import fail

__all__ = ["SPAWN_PORT", "ViewTarget", "open_view", "parse_view"]

#: the port a spawned viewer listens on (rerun's default).
SPAWN_PORT = 9876
_EXPECTED = "'none', 'rerun', 'rerun:FILE.rrd' or 'rerun+http://HOST:PORT/proxy'"
_URL_SCHEMES = ("rerun", "rerun+http", "rerun+https")
_URL_PATHS = ("/proxy", "/relay")


@dataclass(frozen=True)
class ViewTarget:
    """A parsed view spec.

    Attributes:
        kind: ``"none"``, ``"spawn"``, ``"file"`` or ``"connect"``.
        path: the .rrd file (``file``).
        url: the viewer's gRPC URL (``connect``).
    """

    kind: str
    path: Path | None = None
    url: str | None = None


def parse_view(spec: Any, where: str = "live.view") -> ViewTarget:
    """The target of a view spec (module docstring).

    Raises:
        ConfigError: not one of the forms ("what: expected ..., got ...", ``where`` naming the key).
    """
    target = _target(spec) if isinstance(spec, str) else None
    if target is None:
        fail(where, _EXPECTED, spec)
    return target


def _target(spec: str) -> ViewTarget | None:
    if spec == "none":
        return ViewTarget("none")
    if spec == "rerun":
        return ViewTarget("spawn")
    if spec.startswith("rerun:") and not spec.startswith("rerun://"):
        path = spec[len("rerun:"):]
        ok = path.endswith(".rrd") and Path(path).name != ".rrd"
        return ViewTarget("file", path=Path(path)) if ok else None
    if not spec.startswith(tuple(f"{s}://" for s in _URL_SCHEMES)):
        return None
    url = urlsplit(spec)
    try:
        port = url.port
    except ValueError:  # not a number, or out of range
        return None
    ok = bool(url.hostname) and bool(port) and url.path in _URL_PATHS and not url.query and not url.fragment
    return ViewTarget("connect", url=spec) if ok else None


def _listening(port: int) -> bool:
    """Something accepts connections on 127.0.0.1:``port`` (a viewer already running)."""
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.2):
            return True
    except OSError:
        return False


def _check_can_spawn(port: int) -> None:
    """A viewer can be spawned: the ``rerun`` program is on PATH and, on Linux, there is a display to open it on
    (rerun's spawn does not report either failure: the data would go nowhere).

    Raises:
        InputError: naming what is missing and what to use instead.
    """
    if _listening(port):
        return  # rerun's spawn connects to the viewer already there
    if shutil.which("rerun") is None:
        raise InputError("--view rerun: no `rerun` program on PATH to spawn the viewer (pip install 'byogg[viz]' "
                         "installs it); or use --view rerun:FILE.rrd")
    if sys.platform.startswith("linux") and not any(
        os.environ.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")
    ):
        raise InputError("--view rerun: no display to open the rerun viewer on (DISPLAY and WAYLAND_DISPLAY are "
                         "unset) and no viewer listening on port "
                         f"{port}; use --view rerun:FILE.rrd, or run a viewer or `rerun --serve-relay` where "
                         "there is one and use --view rerun+http://HOST:PORT/proxy")


def open_view(rec: Any, target: ViewTarget, blueprint: Any, *, spawn_port: int = SPAWN_PORT) -> None:
    """Point the rerun recording stream ``rec`` at ``target`` (not ``none``), with the default ``blueprint``.

    Raises:
        InputError: the viewer cannot be spawned, or the file cannot be written.
    """
    if target.kind == "spawn":
        _check_can_spawn(spawn_port)
        try:
            rec.spawn(port=spawn_port, default_blueprint=blueprint)
        except (OSError, RuntimeError) as exc:
            raise InputError(f"--view rerun: cannot start the rerun viewer ({exc})") from exc
        if not _listening(spawn_port):  # rerun only warns: a viewer that could not open a window
            raise InputError(f"--view rerun: the rerun viewer did not start (nothing listens on port {spawn_port}; "
                             "its own messages are above); use --view rerun:FILE.rrd, or "
                             "--view rerun+http://HOST:PORT/proxy for a viewer elsewhere")
    elif target.kind == "connect":
        try:
            rec.connect_grpc(target.url, default_blueprint=blueprint)
        except (OSError, RuntimeError, ValueError) as exc:
            raise InputError(f"--view {target.url}: cannot connect ({exc})") from exc
    elif target.kind == "file" and target.path is not None:
        try:
            target.path.parent.mkdir(parents=True, exist_ok=True)
            rec.save(target.path, default_blueprint=blueprint)
        except (OSError, RuntimeError) as exc:
            raise InputError(f"--view rerun:{target.path}: cannot write it ({exc})") from exc
    else:
        raise ValueError(f"open_view: nothing to open for {target.kind!r}")
