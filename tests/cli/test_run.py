"""`byogg run` end to end: outputs in the contract, quality on an analytic scene, bad input."""

import json

import cv2
import numpy as np
import pytest

from byogg.cli.main import main
from byogg.eval.trajectory import ate
from byogg.io.images import write_depth_png, write_rgb
from byogg.io.sequence import write_emg_csv
from byogg.io.trajectory import read_tum

RESULT_KEYS = {"trigger_frame", "grasp_frame", "selected", "hand", "timings_ms", "components", "status", "version"}


def test_run_writes_the_contract(analytic_seq, tmp_path, capsys):
    root, demo, poses = analytic_seq
    out = tmp_path / "out"
    assert main(["run", str(root), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "status: grasped" in printed and "Hannes: WPS" in printed
    res = json.loads((out / "result.json").read_text())
    assert RESULT_KEYS <= set(res)
    assert res["status"] == "grasped" and res["trigger_frame"] == 0 and res["grasp_frame"] is not None
    assert set(res["timings_ms"]) >= {"depth", "pointcloud", "grasps", "odometry_median", "odometry_p95", "mapping"}
    assert res["components"] == {"depth": "sensor", "grasps": "antipodal", "odometry": "anchored", "hand": "hannes"}
    sel = res["selected"]
    assert set(sel) >= {"index", "T_world_grasp", "contact_m", "centre_m", "width_m", "score"}
    hand = res["hand"]
    assert -100 <= hand["wps_cmd"] <= 100 and 0 <= hand["wfe_cmd"] <= 100 and 0 <= hand["fingers_cmd"] <= 70
    assert all(isinstance(hand[k], int) for k in ("wps_cmd", "wfe_cmd", "fingers_cmd"))
    # The hand really executed: wrist, then fingers 2 s later, then home.
    ops = [r["op"] for r in res["hand_log"]]
    assert ops.index("send") < ops.index("close_fingers") < len(ops) - 1 - ops[::-1].index("go_home")

    grasps = json.loads((out / "grasps.json").read_text())["grasps"]
    assert len(grasps) >= 10
    g = grasps[sel["index"]]
    T = np.array(g["T_world_grasp"])
    a, b, c, w = np.array(g["approach"]), np.array(g["baseline"]), np.array(g["contact_m"]), g["width_m"]
    np.testing.assert_allclose(T[:3, 0], b, atol=1e-9)
    np.testing.assert_allclose(T[:3, 2], a, atol=1e-9)
    np.testing.assert_allclose(T[:3, 3], c + 0.5 * w * b - 0.1034 * a, atol=1e-9)
    np.testing.assert_allclose(np.array(g["centre_m"]), T[:3, 3] + 0.0584 * a, atol=1e-9)

    ts, Ts = read_tum(out / "trajectory.txt")
    assert len(ts) == res["grasp_frame"] + 1 and ts[0] == 0.0
    np.testing.assert_allclose(Ts[0], np.eye(4), atol=1e-9)
    err = ate(Ts, np.asarray(poses)[: len(Ts)])
    assert err.rmse < 0.01, err

    d0 = cv2.imread(str(out / "depth0.png"), cv2.IMREAD_UNCHANGED)
    assert d0.dtype == np.uint16 and d0.shape == (240, 320)
    png = (out / "summary.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 50_000


def test_selected_grasp_is_on_the_target(analytic_seq, tmp_path):
    root, demo, _ = analytic_seq
    out = tmp_path / "out"
    assert main(["run", str(root), "--out", str(out)]) == 0
    res = json.loads((out / "result.json").read_text())
    # Distance from the contact point to the target's surface, from F0's depth and segmentation.
    from byogg.io.calibration import read_intrinsics
    from byogg.io.images import read_depth_png

    depth = read_depth_png(root / "depth" / "000000.png")
    seg = cv2.imread(str(root / "truth" / "seg" / "000000.png"), cv2.IMREAD_UNCHANGED)
    K = read_intrinsics(root / "intrinsics.txt")
    v, u = np.nonzero((seg == demo.target.index) & (depth > 0))
    pts = K.unproject(np.stack([u, v], 1).astype(float), depth[v, u])
    dist = np.min(np.linalg.norm(pts - np.array(res["selected"]["contact_m"]), axis=1))
    assert dist < 0.015


def test_trigger_frame_and_emg(analytic_seq, tmp_path):
    root, _, _ = analytic_seq
    out = tmp_path / "o1"
    assert main(["run", str(root), "--out", str(out), "--trigger-frame", "5"]) == 0
    res = json.loads((out / "result.json").read_text())
    assert res["trigger_frame"] == 5
    ts, Ts = read_tum(out / "trajectory.txt")
    assert ts[0] == pytest.approx(5 / 30, abs=1e-6) and np.allclose(Ts[0], np.eye(4))

    # EMG: no emg.csv -> exit 2; then a co-contraction at 0.3 s starts the run at frame 9.
    assert main(["run", str(root), "--out", str(tmp_path / "o2"), "--trigger", "emg"]) == 2
    import shutil

    seq2 = tmp_path / "withemg"
    shutil.copytree(root, seq2)
    t = np.arange(0, 1.5, 0.01)
    both = ((t > 0.29) & (t < 0.5)) * 3.5
    write_emg_csv(seq2 / "emg.csv", np.stack([t, 0.2 + both, 0.1 + both], 1))
    out3 = tmp_path / "o3"
    assert main(["run", str(seq2), "--out", str(out3), "--trigger", "emg"]) == 0
    res3 = json.loads((out3 / "result.json").read_text())
    assert res3["trigger_frame"] == 9  # first frame at or after the 0.30 s sample


def _run_err(args, capsys):
    code = main(args)
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


@pytest.mark.parametrize(
    "breakage, message",
    [
        ("no_intrinsics", "intrinsics.txt: intrinsics file not found"),
        ("bad_intrinsics", "intrinsics.txt: line 1 must be four numbers"),
        ("sizes", "000003.png: frame is 32x48"),
        ("empty", "rgb: no frames"),
        ("corrupt", "000002.png: not a readable image"),
        ("depth_zero", "recorded depth has no usable values"),
        ("unknown", "unknown grasps component 'nope'; valid names: antipodal"),
    ],
)
def test_bad_input_one_line_exit_2_no_output(small_seq, tmp_path, capsys, breakage, message):
    root = small_seq
    args = ["run", str(root), "--out", str(tmp_path / "out")]
    if breakage == "no_intrinsics":
        (root / "intrinsics.txt").unlink()
    elif breakage == "bad_intrinsics":
        (root / "intrinsics.txt").write_text("609.6 608.7 323.7\n")
    elif breakage == "sizes":
        write_rgb(root / "rgb" / "000003.png", np.zeros((48, 32, 3), np.uint8))
    elif breakage == "empty":
        for p in (root / "rgb").iterdir():
            p.unlink()
    elif breakage == "corrupt":
        (root / "rgb" / "000002.png").write_bytes(b"\x89PNG garbage")
    elif breakage == "depth_zero":
        write_depth_png(root / "depth" / "000000.png", np.zeros((48, 64)))
    elif breakage == "unknown":
        args += ["--grasps", "nope"]
    code, err = _run_err(args, capsys)
    assert code == 2
    assert len(err) == 1 and err[0].startswith("byogg: error:") and message in err[0], err
    assert not (tmp_path / "out").exists()
    assert not any(p.name.startswith(".out.partial") for p in tmp_path.iterdir())


def test_failed_run_keeps_previous_output(small_seq, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.json").write_text('{"previous": true}')
    write_depth_png(small_seq / "depth" / "000000.png", np.zeros((48, 64)))
    assert main(["run", str(small_seq), "--out", str(out)]) == 2
    assert json.loads((out / "result.json").read_text()) == {"previous": True}


def test_no_grasps_ends_safely(small_seq, tmp_path):
    # A flat wall at 0.5 m: nothing to grasp -> status no_grasps, hand home, outputs still written.
    out = tmp_path / "out"
    assert main(["run", str(small_seq), "--out", str(out)]) == 0
    res = json.loads((out / "result.json").read_text())
    assert res["status"] == "no_grasps" and res["selected"] is None and res["hand"] is None
    assert res["hand_log"][-1]["op"] == "go_home"
    assert json.loads((out / "grasps.json").read_text())["grasps"] == []


def test_list_shows_components(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("sensor", "antipodal", "anchored", "hannes"):
        assert name in out
    assert "[core]" in out
