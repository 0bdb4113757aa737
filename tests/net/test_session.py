"""zenoh sessions with byogg's defaults: peer, explicit endpoints only, no multicast scouting, no gossip."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("zenoh")

from byogg.errors import ConfigError  # noqa: E402
from byogg.net.session import NetConfig, open_session, zenoh_config  # noqa: E402


def _get(cfg, key):
    return json.loads(cfg.get_json(key))


def test_the_defaults_reach_only_the_endpoints_given(endpoint):
    cfg = zenoh_config(NetConfig(listen=(endpoint,)))
    assert _get(cfg, "mode") == "peer"
    assert _get(cfg, "scouting/multicast/enabled") is False
    assert _get(cfg, "scouting/gossip/enabled") is False
    assert _get(cfg, "listen/endpoints") == [endpoint]
    assert _get(cfg, "connect/endpoints") == []
    only_connect = zenoh_config(NetConfig(connect=(endpoint,)))
    assert _get(only_connect, "listen/endpoints") == []  # not zenoh's default tcp/[::]:0 (every interface)


def test_a_zenoh_config_file_comes_first_and_the_endpoints_replace_its_own(tmp_path, endpoint):
    f = tmp_path / "zenoh.json5"
    f.write_text('{ // a lab\'s file\n  listen: { endpoints: ["tcp/127.0.0.1:1"] },\n'
                 '  transport: { link: { tx: { lease: 3000 } } },\n}\n')
    from_file = zenoh_config(NetConfig(zenoh_config=str(f)))
    assert _get(from_file, "listen/endpoints") == ["tcp/127.0.0.1:1"]
    assert _get(from_file, "transport/link/tx/lease") == 3000
    assert _get(from_file, "scouting/multicast/enabled") is False  # unset in the file: byogg's default
    cfg = zenoh_config(NetConfig(listen=(endpoint,), zenoh_config=str(f)))
    assert _get(cfg, "listen/endpoints") == [endpoint]


def test_bad_settings_are_one_line_errors(tmp_path):
    with pytest.raises(ConfigError, match="net.connect: expected an endpoint PROTO/HOST:PORT"):
        NetConfig(connect=("127.0.0.1:7447",))
    with pytest.raises(ConfigError, match="net.listen: expected a list"):
        NetConfig(listen="tcp/127.0.0.1:7447")
    with pytest.raises(ConfigError, match="net.hand"):
        NetConfig(hand="Hannes-1")
    with pytest.raises(ConfigError, match="file not found"):
        NetConfig(zenoh_config=str(tmp_path / "none.json5"))
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: peer")
    with pytest.raises(ConfigError, match="net.zenoh_config") as info:
        zenoh_config(NetConfig(zenoh_config=str(bad)))
    assert ".rs:" not in str(info.value)  # zenoh's source locations are left out


def test_a_port_in_use_is_a_config_error(endpoint):
    s = open_session(NetConfig(listen=(endpoint,)))
    try:
        with pytest.raises(ConfigError, match="Address already in use"):
            open_session(NetConfig(listen=(endpoint,)))
    finally:
        s.close()


def test_open_to_network_names_plain_tcp_on_other_interfaces():
    n = NetConfig(listen=("tcp/127.0.0.1:7447", "tcp/192.168.1.20:7447", "tls/192.168.1.20:7448", "tcp/[::1]:7447"))
    assert n.open_to_network == ["tcp/192.168.1.20:7447"]
