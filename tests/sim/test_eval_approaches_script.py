"""scripts/eval_approaches.py on hand-made sequence and run folders: the ATE, the trigger and the contact figures
are the ones computed here by hand (the intended contact moved into the trigger frame F0's camera)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from byogg.geometry.camera import HANNES_640x480
from byogg.geometry.se3 import make_T, rot_z
from byogg.io.calibration import write_intrinsics
from byogg.io.images import write_depth_png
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
    assert runs["seq_a"]["contact_error_m"] == pytest.approx(0.01, abs=1e-9) and runs["seq_a"]["on_intended"]
    assert runs["seq_b"]["contact_error_m"] == pytest.approx(0.02, abs=1e-9) and not runs["seq_b"]["on_intended"]
    assert runs["seq_a"]["triggered"] and not runs["seq_b"]["triggered"]
    assert np.isnan(runs["seq_c"]["contact_error_m"]) and not runs["seq_c"]["on_intended"]
    s = data["summary"]
    assert s["ate_median_m"] == pytest.approx(0.003, abs=1e-9)  # median of 3, 10 and 2 mm
    assert s["trigger_fraction"] == pytest.approx(1 / 3) and s["on_intended_contact_fraction"] == pytest.approx(1 / 3)
    assert "distance trigger fired in 1/3" in capsys.readouterr().out


def test_on_target_is_the_distance_to_the_targets_visible_surface(script, tmp_path):
    """A target plane at z = 0.5 m filling the left half of F0: a contact 1 cm in front of it is on target, one
    2 cm in front is not (evaluate_run's contact_to_target_m)."""
    K = HANNES_640x480.scaled(64, 48)
    for name, dz in (("near", 0.01), ("far", 0.02)):
        seq, gt = _seq(tmp_path, name, [0.0, 0.0, 0.5])
        write_intrinsics(seq / "intrinsics.txt", K)
        (seq / "depth").mkdir()
        (seq / "truth" / "seg").mkdir()
        seg = np.zeros((48, 64), np.uint16)
        seg[:, :32] = 1
        for i in range(len(gt)):
            write_depth_png(seq / "depth" / f"{i:06d}.png", np.full((48, 64), 0.5))
            cv2.imwrite(str(seq / "truth" / "seg" / f"{i:06d}.png"), seg)
        on_plane = K.unproject(np.array([[10.0, 20.0]]), np.array([0.5]))[0]
        _run(tmp_path, name, gt, 0, np.zeros(3), on_plane - [0.0, 0.0, dz], grasp_frame=3)
    out = tmp_path / "s.json"
    assert script.main([str(tmp_path / "seqs"), str(tmp_path / "runs"), "--json", str(out)]) == 0
    runs = {r["sequence"]: r for r in json.loads(out.read_text())["runs"]}
    assert runs["near"]["contact_to_target_m"] == pytest.approx(0.01, abs=1e-3) and runs["near"]["on_target"]
    assert runs["far"]["contact_to_target_m"] == pytest.approx(0.02, abs=1e-3) and not runs["far"]["on_target"]


def test_bad_folders(script, tmp_path, capsys):
    assert script.main([str(tmp_path / "nope"), str(tmp_path)]) == 2
    assert "not a folder" in capsys.readouterr().err
    (tmp_path / "seqs").mkdir()
    (tmp_path / "runs").mkdir()
    assert script.main([str(tmp_path / "seqs"), str(tmp_path / "runs")]) == 2
