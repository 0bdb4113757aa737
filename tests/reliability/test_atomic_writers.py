"""The atomic writers' recovery paths, with the process' death simulated at the worst moment: an output
folder swapped in one step (or put back by the next writer), temporary siblings of dead processes
removed, a torn last line of an appended CSV and frames past a recording's last checkpoint left out."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest

from byogg.cli.analyze_cmd import run_pupil_study
from byogg.errors import InputError
from byogg.io import outputs
from byogg.io.outputs import AtomicDir, recover_out_dir
from byogg.io.sequence import open_sequence, read_emg_csv, write_emg_csv


def _fill(folder, text):
    with AtomicDir(folder) as tmp:
        (tmp / "a.txt").write_text(text)
        (tmp / "b.txt").write_text(text)


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_an_output_folder_is_swapped_for_the_new_one_in_one_step(tmp_path, monkeypatch):
    _fill(tmp_path / "out", "old")
    seen = []
    real = os.replace
    monkeypatch.setattr(outputs.os, "replace", lambda a, b: (seen.append((a, b)), real(a, b))[1])
    _fill(tmp_path / "out", "new")
    assert seen == []  # renameat2(RENAME_EXCHANGE): no moment without out/
    assert (tmp_path / "out" / "a.txt").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_writer_killed_between_the_two_renames_of_the_fallback_leaves_the_old_folder_to_the_next(
        tmp_path, monkeypatch):
    _fill(tmp_path / "out", "old")
    monkeypatch.setattr(outputs, "_exchange", lambda a, b: False)  # a file system without the exchange
    real = os.replace

    def die_after_first(a, b):
        real(a, b)
        raise SystemExit("killed")  # the process dies with out/ moved aside and the new one not in place

    monkeypatch.setattr(outputs.os, "replace", die_after_first)
    monkeypatch.setattr(outputs.os, "getpid", _dead_pid)
    with pytest.raises(SystemExit):
        _fill(tmp_path / "out", "new")
    monkeypatch.setattr(outputs.os, "replace", real)
    assert not (tmp_path / "out").exists() and any(p.name.startswith(".out.old-") for p in tmp_path.iterdir())
    recover_out_dir(tmp_path / "out")  # what the next AtomicDir of out/ does first
    assert (tmp_path / "out" / "a.txt").read_text() == "old"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.old-")]


def test_temporary_folders_of_dead_processes_are_removed_by_the_next_writer(tmp_path):
    (tmp_path / f".out.partial-{_dead_pid()}-abc").mkdir()
    live = tmp_path / f".out.partial-{os.getpid()}-xyz"
    live.mkdir()
    _fill(tmp_path / "out", "new")
    assert sorted(p.name for p in tmp_path.iterdir()) == [live.name, "out"]  # a running writer's is kept


def test_a_torn_last_emg_line_is_left_out_and_a_whole_one_is_kept(tmp_path):
    p = tmp_path / "emg.csv"
    write_emg_csv(p, np.array([[0.0, 0.1, 0.2], [0.01, 0.3, 0.4]]))
    p.write_text(p.read_text() + "0.02,0.5")  # an append cut off by kill -9
    assert read_emg_csv(p).shape == (2, 3)
    p.write_text(p.read_text() + ",0.6")  # whole, only its line break missing
    assert read_emg_csv(p).shape == (3, 3)
    p.write_text("t_s,open,close\n0.0,0.1,x\n0.01,0.3,0.4\n")  # damage inside the file is still an error
    with pytest.raises(InputError, match=r"emg\.csv:2"):
        read_emg_csv(p)


def test_frames_written_after_a_recordings_last_checkpoint_are_kept_at_the_nominal_rate(tmp_path):
    (tmp_path / "rgb").mkdir()
    for i in range(5):
        cv2.imwrite(str(tmp_path / "rgb" / f"{i:06d}.png"), np.zeros((12, 16, 3), np.uint8))
    (tmp_path / "intrinsics.txt").write_text("12 12 8 6\n16 12\n")
    (tmp_path / "meta.json").write_text(json.dumps({"fps": 30, "n_frames": 3, "timestamps": [0.0, 0.03, 0.07]}))
    seq = open_sequence(tmp_path)
    assert len(seq) == 5 and seq.meta["frames_without_times"] == 2
    np.testing.assert_allclose([seq.timestamp_s(i) for i in range(5)], [0.0, 0.03, 0.07, 0.07 + 1 / 30, 0.07 + 2 / 30])
    (tmp_path / "meta.json").write_text(json.dumps({"fps": 10, "n_frames": 0, "timestamps": []}))  # none yet
    np.testing.assert_allclose([open_sequence(tmp_path).timestamp_s(i) for i in range(5)], [0.0, 0.1, 0.2, 0.3, 0.4])
    (tmp_path / "meta.json").write_text(json.dumps({"fps": 30, "timestamps": [0.0, 0.03, 0.07]}))
    with pytest.raises(InputError, match="one time per frame"):  # not a checkpoint: still the contract's error
        open_sequence(tmp_path)


def test_analyze_pupil_refuses_an_out_folder_holding_other_files(tmp_path):
    (tmp_path / "data.csv").write_text("precious\n")
    with pytest.raises(InputError, match=r"holds files other than a pupil analysis' \(data\.csv\)"):
        run_pupil_study([tmp_path / "t.csv"], tmp_path)
    assert (tmp_path / "data.csv").read_text() == "precious\n"
