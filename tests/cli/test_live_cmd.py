"""``byogg live`` on the command line: the configuration (file, options, --set, errors in one line), a whole
session from a recorded sequence (folder camera, csv EMG) with its recording and view, SIGTERM in a real
process, and ``byogg list`` of every registry."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import tomllib

from byogg.cli.main import main
from byogg.components import all_registries
from byogg.io.sequence import write_emg_csv
from byogg.live.config import build_live_config, live_config_from_dict, live_config_table

FAST = ["--set", "controller.t_grasp_s=0.2", "--set", "controller.hold_s=0.2", "--set", "controller.release_s=0.1"]


@pytest.fixture()
def seq_with_emg(analytic_seq, tmp_path):
    root, _, _ = analytic_seq
    seq = tmp_path / "seq"
    shutil.copytree(root, seq)
    t = np.arange(0.0, 3.0, 0.01)
    on = np.where((t >= 0.1) & (t < 0.3), 3.0, 0.2)
    write_emg_csv(seq / "emg.csv", np.stack([t, on, on], 1))
    return seq


def _sources(seq: Path) -> list[str]:
    return ["--camera", "folder", "--emg", "csv", "--set", f"live.camera.params.path={seq}",
            "--set", f"live.emg.params.path={seq / 'emg.csv'}"]


def test_print_config_is_complete_and_reads_back(tmp_path, capsys):
    lab = tmp_path / "lab.toml"
    lab.write_text('[live]\ncommand_hz = 20\n[live.camera]\nname = "folder"\nparams = { path = "S" }\n'
                   '[live.emg]\nname = "keyboard"\n[pipeline]\nseed = 3\n')
    assert main(["live", "--config", str(lab), "--seed", "5", "--set", "live.camera_stall_s=1.5", "--print-config"]) == 0
    table = tomllib.loads(capsys.readouterr().out)
    assert table["live"]["camera"]["params"]["path"] == "S" and table["live"]["command_hz"] == 20.0
    assert table["live"]["camera_stall_s"] == 1.5 and table["pipeline"]["seed"] == 5
    assert table["trigger"]["source"] == "emg" and table["live"]["hand"]["name"] == "simulated"
    cfg = live_config_from_dict(table)
    assert live_config_table(cfg) == table  # the complete document comes back the same
    # an option naming another component drops the file's params (they belong to the other one)
    cfg2 = build_live_config(lab, camera="uvc")
    assert cfg2.live.camera.name == "uvc" and "path" not in cfg2.live.camera.params


@pytest.mark.parametrize(("args", "message"), [
    (["--set", "live.frobnicate=1"], "unknown key(s) ['frobnicate']"),
    (["--set", "live.command_hz=-1"], "command_hz"),
    (["--set", "trigger.source=frame"], "a live session starts from the EMG trigger"),
    (["--set", "live.view=imax"], "live.view"),
    (["--set", "live.camera.params.no_such=1"], "no_such"),
    (["--set", "wat=1"], "[live]"),
])
def test_bad_configuration_is_one_line(args, message, capsys):
    code = main(["live", "--camera", "folder", "--emg", "keyboard", *args, "--print-config"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and message in err and len(err.splitlines()) == 1, err


def test_a_session_needs_a_camera_and_an_emg_source(capsys):
    assert main(["live", "--emg", "keyboard"]) == 2
    err = capsys.readouterr().err
    assert "live.camera" in err and "--camera" in err and "byogg list camera" in err


def test_unknown_component_lists_the_names(capsys):
    assert main(["live", "--camera", "webcam9000", "--emg", "keyboard", "--print-config"]) == 2
    assert "folder" in capsys.readouterr().err


def test_a_whole_session_recorded_and_viewed(seq_with_emg, tmp_path, capsys):
    rec = tmp_path / "R"
    code = main(["live", *_sources(seq_with_emg), *FAST, "--record", str(rec), "--view", f"rerun:{rec}/view.rrd",
                 "--no-status"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "attempts: 1 (grasped 1)" in out and "safe state" in out
    summary = json.loads((rec / "session.json").read_text())
    assert summary["attempts"][0]["status"] == "grasped" and summary["end"]["exit_code"] == 0
    frames = summary["frames"]  # dropped: by the camera, or left out by the worker while catching up
    # how many frames the loop takes depends on the machine's load; every one is counted either way
    assert frames["received"] == frames["processed"] + frames["dropped"] <= 40 and frames["processed"] >= 10
    assert summary["components"]["hand"] == "simulated"
    assert (rec / "attempts" / "001" / "result.json").is_file() and (rec / "view.rrd").stat().st_size > 0
    # the recording replays with `byogg run` to the same selected grasp
    res = json.loads((rec / "attempts" / "001" / "result.json").read_text())
    assert main(["run", str(rec), "--config", str(rec / "attempts" / "001" / "config.toml"),
                 "--out", str(tmp_path / "replay")]) == 0
    again = json.loads((tmp_path / "replay" / "result.json").read_text())
    assert again["selected"]["index"] == res["selected"]["index"] and again["grasp_frame"] == res["grasp_frame"]


def test_record_folder_checked_before_anything_opens(seq_with_emg, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["live", *_sources(seq_with_emg), "--record", str(blocker / "R")]) == 2
    assert "--record" in capsys.readouterr().err


def test_sigterm_sends_the_hand_home_and_exits_143(seq_with_emg, tmp_path):
    """A real process: SIGTERM while the session runs ends it in the safe state, the recording finalised."""
    rec = tmp_path / "R"
    env = {**os.environ, "MUJOCO_GL": "egl", "MPLBACKEND": "Agg"}
    # a long, slow camera: the sequence played at 5 fps (8 s), so the session is running when the signal comes
    cmd = [sys.executable, "-m", "byogg.cli.main", "live", *_sources(seq_with_emg), "--record", str(rec),
           "--no-status", "--set", "live.camera_stall_s=2.0"]
    (seq_with_emg / "meta.json").write_text(json.dumps({"fps": 5}))
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.monotonic() + 30.0
        while not (rec / "rgb" / "000002.png").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    summary = json.loads((rec / "session.json").read_text())
    assert summary["end"] == {"reason": "signal", "detail": "SIGTERM", "exit_code": 143}
    assert summary["safe_states"][-1]["reason"] == "signal" and summary["commands"]["go_home"] >= 1


def test_list_shows_every_registry(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in all_registries():
        assert f"{name}:" in out
    assert main(["list", "camera"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("camera:") and "folder" in out and "depth:" not in out
    assert main(["list", "prosthesis", "--params"]) == 0
    assert "limit_policy" in capsys.readouterr().out


def test_trials_is_for_the_sim_components(capsys):
    assert main(["live", "--camera", "folder", "--emg", "keyboard", "--trials", "3", "--print-config"]) == 2
    assert "--trials: expected the sim camera" in capsys.readouterr().err


def test_trials_print_the_studys_settings_and_explicit_ones_win(tmp_path, capsys):
    """--trials with the sim components: --print-config shows the study's trigger distance, hold and trigger;
    an option or --set is kept; the rows go to the recording."""
    rec = tmp_path / "R"
    sim = ["--camera", "sim", "--emg", "sim", "--hand", "sim", "--trials", "2"]
    assert main(["live", *sim, "--record", str(rec), "--print-config"]) == 0
    table = tomllib.loads(capsys.readouterr().out)
    assert table["pipeline"]["selection"]["trigger_distance_m"] == 0.08
    assert table["controller"]["hold_s"] == pytest.approx(5.3) and table["controller"]["thumb_preshape"] == "pinch"
    assert table["trigger"]["name"] == "cocontraction" and table["pipeline"]["hand"]["params"]["right_hand_fold_wps"]
    for key in ("camera", "emg", "hand"):
        assert table["live"][key]["params"]["trials"] == 2
        assert table["live"][key]["params"]["trials_csv"] == str(rec / "trials.csv")
    assert main(["live", *sim, "--seed", "7", "--set", "controller.hold_s=8.0", "--print-config"]) == 0
    table = tomllib.loads(capsys.readouterr().out)
    assert table["controller"]["hold_s"] == 8.0 and table["pipeline"]["seed"] == 7
    assert table["pipeline"]["selection"]["trigger_distance_m"] == 0.08
