"""zenoh sessions with byogg's defaults: peer mode, explicit endpoints, no multicast scouting, no gossip.

A node reaches only the endpoints it is given: it listens on ``listen`` (nothing else is opened) and connects to
``connect``; it never announces itself to the network (multicast scouting off) nor learns peers from its peers
(gossip off). TLS, user/password authentication and access control come from a zenoh configuration file
(``zenoh_config``; JSON5, zenoh's own format, ``docs/nodes.md`` has an example): the file is read first, then
``listen``/``connect`` replace its endpoints when given, and the defaults above fill only what the file leaves
unset (a file that turns multicast scouting on is obeyed: that is the file's author's choice).

zenoh is the ``net`` extra; it is imported when a session opens (:func:`open_session`).
"""

from __future__ import annotations

import ipaddress
import json
import logging
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from byogg.errors import ConfigError, require_package
from byogg.net.wire import Limits
from byogg.validate import fail

__all__ = ["DEFAULT_PORT", "NetConfig", "callback", "check_endpoint", "open_session", "zenoh_config", "zenoh_error"]

logger = logging.getLogger(__name__)

DEFAULT_PORT = 7447  # zenoh's own default port
_ENDPOINT = re.compile(r"^(tcp|tls|quic|udp)/(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.\-]+):(\d{1,5})$")
_HAND = re.compile(r"^[a-z][a-z0-9_]{0,63}$")  # a ROS 2 name part too (the bridge maps keys to topics)
_RETRY = {"period_init_ms": 50, "period_max_ms": 1000, "period_increase_factor": 2.0}


def check_endpoint(what: str, endpoint: Any) -> str:
    """A zenoh endpoint ``PROTO/HOST:PORT`` (``tcp``, ``tls``, ``quic``, ``udp``).

    Raises:
        ConfigError: naming ``what`` and the value.
    """
    m = _ENDPOINT.match(endpoint) if isinstance(endpoint, str) else None
    if m is None or not 0 <= int(m.group(3)) <= 65535:
        fail(what, "an endpoint PROTO/HOST:PORT such as tcp/127.0.0.1:7447 (PROTO: tcp, tls, quic, udp)", endpoint)
    return endpoint


def _is_loopback(endpoint: str) -> bool:
    host = endpoint.split("/", 1)[1].rsplit(":", 1)[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class NetConfig:
    """Where a node listens and connects, and the hand its keys are under (``byogg/<hand>/...``).

    Attributes:
        hand: the key prefix's hand name (lowercase letters, digits, ``_``: also a ROS 2 name).
        listen: endpoints this node listens on (none: it only connects).
        connect: endpoints this node connects to (retried every second at most while they are down).
        zenoh_config: a zenoh configuration file (TLS, authentication, access control); ``""`` for none.
    """

    hand: str = "hannes"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    zenoh_config: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.hand, str) or not _HAND.match(self.hand):
            fail("net.hand", "a name of lowercase letters, digits and _ (starting with a letter)", self.hand)
        for name in ("listen", "connect"):
            value = getattr(self, name)
            if isinstance(value, str) or not isinstance(value, (tuple, list)):
                fail(f"net.{name}", "a list of endpoints", value)
            object.__setattr__(self, name, tuple(check_endpoint(f"net.{name}", e) for e in value))
        if not isinstance(self.zenoh_config, str):
            fail("net.zenoh_config", "a file path or ''", self.zenoh_config)
        if self.zenoh_config and not Path(self.zenoh_config).is_file():
            raise ConfigError(f"net.zenoh_config: {self.zenoh_config}: file not found")

    @property
    def open_to_network(self) -> list[str]:
        """The plain-TCP/UDP listen endpoints that are not loopback (anyone on that network may connect)."""
        return [e for e in self.listen if not _is_loopback(e) and not e.startswith(("tls/", "quic/"))]


def zenoh_error(exc: BaseException) -> str:
    """A zenoh error's first line without the Rust source locations it carries."""
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return re.sub(r" at /\S+\.rs:\d+\.?", "", text).strip()


def _unset(cfg: Any, default: Any, key: str) -> bool:
    return cfg.get_json(key) == default.get_json(key)


def zenoh_config(net: NetConfig, limits: Limits | None = None) -> Any:
    """The ``zenoh.Config`` of ``net`` (the file's, then the endpoints, then byogg's defaults where unset).

    Raises:
        MissingDependencyError: zenoh is not installed (the ``net`` extra).
        ConfigError: the zenoh configuration file does not parse.
    """
    zenoh = require_package("zenoh", "net")
    limits = limits or Limits()
    default = zenoh.Config()
    if net.zenoh_config:
        try:
            cfg = zenoh.Config.from_file(net.zenoh_config)
        except zenoh.ZError as exc:
            raise ConfigError(f"net.zenoh_config: {net.zenoh_config}: {zenoh_error(exc)}") from None
    else:
        cfg = zenoh.Config()
    fill = {
        "mode": "peer",
        "scouting/multicast/enabled": False,
        "scouting/gossip/enabled": False,
        "connect/retry": _RETRY,
        "transport/link/rx/max_message_size": limits.max_bytes + 2**20,
    }
    for key, value in fill.items():
        if _unset(cfg, default, key):
            cfg.insert_json5(key, json.dumps(value))
    if net.listen or _unset(cfg, default, "listen/endpoints"):
        cfg.insert_json5("listen/endpoints", json.dumps(list(net.listen)))
    if net.connect or _unset(cfg, default, "connect/endpoints"):
        cfg.insert_json5("connect/endpoints", json.dumps(list(net.connect)))
    return cfg


def callback(fn: Callable[[Any], Any]) -> Any:
    """A zenoh handler calling ``fn`` on zenoh's own thread.

    zenoh-python runs a plain Python callback on a Python thread of its own (one per subscriber, queryable or
    query), which is not a daemon: an interpreter with one left cannot exit. byogg's callbacks only check a
    message and hand it over, so they run where zenoh receives (``indirect=False``), and a process that ends
    without closing its session still exits.
    """
    zenoh = require_package("zenoh", "net")
    return zenoh.handlers.Callback(fn, indirect=False)


def open_session(net: NetConfig, limits: Limits | None = None) -> Any:
    """Open a zenoh session for ``net`` (:func:`zenoh_config`); an endpoint to connect to that is not up yet is
    retried in the background (the session opens anyway, within about half a second).

    Raises:
        MissingDependencyError: zenoh is not installed (the ``net`` extra).
        ConfigError: a bad configuration file, or a listen endpoint that cannot be opened (in use, not local).
    """
    zenoh = require_package("zenoh", "net")
    zenoh.try_init_log_from_env()  # RUST_LOG=zenoh=debug shows zenoh's own log (connections, scouting)
    cfg = zenoh_config(net, limits)
    for e in net.open_to_network:
        logger.warning("listening on %s without TLS: anyone who reaches that address can connect (a zenoh "
                       "configuration file with TLS and access control closes it; docs/nodes.md)", e)
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        raise ConfigError(f"zenoh session (listen {list(net.listen)}, connect {list(net.connect)}): "
                          f"{zenoh_error(exc)}") from None
