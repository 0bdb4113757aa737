"""scripts/eval_approaches.py on hand-made sequence and run folders: the ATE, the trigger and the contact figures
are the ones computed here by hand (the intended contact moved into the trigger frame F0's camera)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from byogg.geometry.se3 import make_T, rot_z
from byogg.io.trajectory import write_tum


@pytest.fixture(scope="module")
def script(load_script):
    return load_script("eval_approaches")


def _seq(root, name, contact_world):
    seq = root / "seqs" / name
    (seq / "truth").mkdir(parents=True)
    gt = [make_T(rot_z(0.1 * i), [0.0, 0.0, 0.05 * i]) for i in range(4)]  # frame 0 is the world
    write_tum(seq / "poses.txt", [i / 30 for i in range(4)], gt)
    (seq / "meta.json").write_text(json.dumps({"fps": 30, "target": "duck"}))
    (seq / "truth" / "objects.json").write_text(json.dumps({"target_id": 1, "grasp": {"contact_point_m": contact_world}}))
    return seq, gt


def _run(root, name, gt, f0, offset_m, selected, grasp_frame):
    run = root / "runs" / name
    run.mkdir(parents=True)
    G = [np.linalg.inv(gt[f0]) @ T for T in gt[f0:]]
    est = [make_T(T[:3, :3], T[:3, 3] + offset_m) for T in G]  # every position off by offset_m
    write_tum(run / "trajectory.txt", [i / 30 for i in range(f0, len(gt))], est)
    res = {"status": "grasped" if grasp_frame is not None else "no_trigger", "trigger_frame": f0,
           "grasp_frame": grasp_frame, "n_frames": len(gt), "n_processed": len(est), "tracking_lost_frames": [],
           "selected": None if selected is None else {"contact_m": list(selected)}}
    (run / "result.json").write_text(json.dumps(res))
    (run / "grasps.json").write_text(json.dumps({"grasps": []}))


def test_figures_by_hand(script, tmp_path, capsys):
    contact_w = [0.02, -0.01, 0.4]
    seq_a, gt = _seq(tmp_path, "seq_a", contact_w)
    # run a: F0 = frame 1, positions 3 mm off; the selected contact 1 cm from the intended one (in F0's frame)
    c_f0 = (np.linalg.inv(gt[1]) @ np.r_[contact_w, 1.0])[:3]
    _run(tmp_path, "seq_a", gt, 1, np.array([0.003, 0.0, 0.0]), c_f0 + [0.0, 0.01, 0.0], grasp_frame=3)
    # run b: F0 = frame 0, 1 cm off; the contact 2 cm away (off target), the trigger did not fire
    _seq(tmp_path, "seq_b", contact_w)
    _run(tmp_path, "seq_b", gt, 0, np.array([0.0, 0.01, 0.0]), np.array(contact_w) + [0.02, 0.0, 0.0], None)
    # run c: nothing selected
    _seq(tmp_path, "seq_c", contact_w)
    _run(tmp_path, "seq_c", gt, 0, np.array([0.0, 0.0, 0.002]), None, None)
    out = tmp_path / "summary.json"
    assert script.main([str(tmp_path / "seqs"), str(tmp_path / "runs"), "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    runs = {r["sequence"]: r for r in data["runs"]}
    assert runs["seq_a"]["ate_m"] == pytest.approx(0.003, abs=1e-9)
    assert runs["seq_a"]["contact_error_m"] == pytest.approx(0.01, abs=1e-9) and runs["seq_a"]["on_target"]
    assert runs["seq_b"]["contact_error_m"] == pytest.approx(0.02, abs=1e-9) and not runs["seq_b"]["on_target"]
    assert runs["seq_a"]["triggered"] and not runs["seq_b"]["triggered"]
    assert np.isnan(runs["seq_c"]["contact_error_m"]) and not runs["seq_c"]["on_target"]
    s = data["summary"]
    assert s["ate_median_m"] == pytest.approx(0.003, abs=1e-9)  # median of 3, 10 and 2 mm
    assert s["trigger_fraction"] == pytest.approx(1 / 3) and s["contact_within_tol_fraction"] == pytest.approx(1 / 3)
    assert "distance trigger fired in 1/3" in capsys.readouterr().out


def test_bad_folders(script, tmp_path, capsys):
    assert script.main([str(tmp_path / "nope"), str(tmp_path)]) == 2
    assert "not a folder" in capsys.readouterr().err
    (tmp_path / "seqs").mkdir()
    (tmp_path / "runs").mkdir()
    assert script.main([str(tmp_path / "seqs"), str(tmp_path / "runs")]) == 2
