"""``byogg node perception|control`` on the command line: the configuration each node runs with, and the errors
(one line, exit code 2) before anything opens."""

from __future__ import annotations

import pytest
import tomllib

from byogg.cli.main import main


def _print_config(capsys, *args):
    assert main(["node", "control", "--camera", "sim", "--emg", "sim", "--print-config", *args]) == 0
    return tomllib.loads(capsys.readouterr().out)


def test_control_makes_depth_and_grasps_remote_with_the_nodes_options(capsys):
    cfg = _print_config(capsys, "--connect", "tcp/127.0.0.1:17999", "--budget", "1.5", "--heartbeat-timeout", "0.2",
                        "--image-encoding", "png", "--hand-name", "left")
    d, g = cfg["pipeline"]["depth"], cfg["pipeline"]["grasps"]
    assert d["name"] == g["name"] == "remote"
    for t in (d["params"], g["params"]):
        assert t["connect"] == ["tcp/127.0.0.1:17999"] and t["timeout_s"] == 1.5
        assert t["heartbeat_timeout_s"] == 0.2 and t["hand"] == "left"
    assert d["params"]["image_encoding"] == "png" and "image_encoding" not in g["params"]


def test_control_keeps_a_local_component_named_on_the_command_line_or_in_the_file(capsys, tmp_path):
    cfg = _print_config(capsys, "--depth", "sensor")
    assert cfg["pipeline"]["depth"]["name"] == "sensor" and cfg["pipeline"]["grasps"]["name"] == "remote"
    assert cfg["pipeline"]["grasps"]["params"]["connect"] == ["tcp/127.0.0.1:7447"]  # the default
    f = tmp_path / "lab.toml"
    f.write_text('[pipeline.grasps]\nname = "remote"\nparams = { connect = ["tcp/127.0.0.1:17001"] }\n'
                 '[pipeline.depth]\nname = "sensor"\n')
    cfg = _print_config(capsys, "--config", str(f))
    assert cfg["pipeline"]["depth"]["name"] == "sensor"
    assert cfg["pipeline"]["grasps"]["params"]["connect"] == ["tcp/127.0.0.1:17001"]  # the file's, none given
    cfg = _print_config(capsys, "--config", str(f), "--connect", "tcp/127.0.0.1:17002")
    assert cfg["pipeline"]["grasps"]["params"]["connect"] == ["tcp/127.0.0.1:17002"]  # the option wins


@pytest.mark.parametrize("args, message", [
    (["node", "perception", "--grasps", "remote"], "a node serves its own components"),
    (["node", "perception", "--depth", "none", "--grasps", "none"], "expected a depth estimator or a grasp generator"),
    (["node", "perception", "--grasps", "nope"], "unknown grasps component 'nope'"),
    (["node", "perception", "--listen", "127.0.0.1:7447"], "net.listen: expected an endpoint"),
    (["node", "control", "--camera", "sim", "--emg", "sim", "--connect", "localhost", "--print-config"],
     "expected an endpoint"),
    (["node", "control", "--camera", "sim", "--emg", "sim", "--budget", "-1", "--print-config"], "timeout_s"),
])
def test_bad_options_are_one_line_errors(capsys, args, message):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
