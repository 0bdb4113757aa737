"""``byogg up``: the launch file, and the supervisor (with stand-in processes: a perception node that crashes is
started again, the session is the control node's, everything stops with it)."""

from __future__ import annotations

import sys
import textwrap
import threading
import time

import pytest

from byogg.cli.main import main
from byogg.errors import ConfigError
from byogg.nodes.up import Launch, NodeSpec, Supervisor, load_launch


def test_a_launch_file_gives_each_node_its_command_line(tmp_path):
    f = tmp_path / "lab" / "up.toml"
    f.parent.mkdir()
    f.write_text(textwrap.dedent("""
        [net]
        hand = "left"
        endpoint = "tcp/127.0.0.1:17601"
        [perception]
        config = "perception.toml"
        args = ["--grasps", "antipodal"]
        max_restarts = 3
        [control]
        args = ["--camera", "sim", "--emg", "sim", "--trials", "2"]
        [view]
        args = ["--rrd", "v.rrd"]
    """))
    launch = load_launch(f)
    assert launch.perception.argv[3:] == ("node", "perception", "--listen", "tcp/127.0.0.1:17601", "--hand-name",
                                          "left", "--config", str(f.parent / "perception.toml"), "--grasps",
                                          "antipodal")
    assert launch.perception.restart and launch.perception.max_restarts == 3
    assert launch.control.argv[3:6] == ("node", "control", "--connect")
    assert launch.control.argv[-6:] == ("--camera", "sim", "--emg", "sim", "--trials", "2")
    assert launch.control.argv[6:9] == ("tcp/127.0.0.1:17601", "--listen", "tcp/127.0.0.1:7448")  # for the view
    assert launch.view.argv[3:6] == ("node", "view", "--connect") and launch.view.argv[6] == "tcp/127.0.0.1:7448"
    assert launch.net.hand == "left"


@pytest.mark.parametrize("text, message", [
    ("[perception]\n", "[control]: missing"),
    ("[control]\n[extra]\n", "unknown table(s) ['extra']"),
    ("[control]\nargs = '--camera sim'\n", "control.args: expected a list of strings"),
    ("[control]\n[net]\nendpoint = 'localhost:7447'\n", "net.endpoint: expected an endpoint"),
    ("[control]\n[perception]\nrestart = 'yes'\n", "perception.restart"),
    ("[control]\n[perception]\nwhen = 1\n", "[perception]: unknown key(s) ['when']"),
])
def test_launch_file_errors_name_the_file_and_the_key(tmp_path, text, message):
    f = tmp_path / "up.toml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=r"up\.toml: ") as info:
        load_launch(f)
    assert message in str(info.value)
    assert main(["up", str(f)]) == 2


_PERCEPTION = """
import signal, sys, time
print("perception node ready: stand-in", flush=True)
signal.signal(signal.SIGINT, lambda *a: sys.exit(0))
while True:
    time.sleep(0.05)
"""

_CONTROL = """
import pathlib, sys, time
flag = pathlib.Path(sys.argv[1])
while not flag.exists():
    time.sleep(0.02)
sys.exit(7)
"""


def test_the_supervisor_restarts_a_crashed_perception_node_and_ends_with_the_session(tmp_path):
    flag = tmp_path / "done"
    launch = Launch(control=NodeSpec((sys.executable, "-c", _CONTROL, str(flag))),
                    perception=NodeSpec((sys.executable, "-c", _PERCEPTION), restart=True, max_restarts=2,
                                        ready_timeout_s=30.0))
    lines = []
    sup = Supervisor(launch, out=lines.append)
    code = {}
    t = threading.Thread(target=lambda: code.setdefault("rc", sup.run()))
    t.start()
    pids = []
    try:
        for _ in range(3):  # kill it three times: restarted twice, then left down (max_restarts)
            deadline = time.monotonic() + 30.0
            while (sup.perception is None or sup.perception.pid in pids) and time.monotonic() < deadline:
                time.sleep(0.01)
            if sup.perception is None:
                break
            pids.append(sup.perception.pid)
            sup.perception.kill()
            time.sleep(0.3)
        time.sleep(0.3)
        assert sup.restarts == 2 and len(pids) == 3
        assert sup.control.poll() is None  # the session goes on meanwhile
    finally:
        flag.write_text("")
        t.join(30.0)
    assert code["rc"] == 7  # the control node's exit code
    assert sum("restart" in line for line in lines) == 2
    assert sum("perception node ready" in line for line in lines) == 3
