"""`byogg eval odometry` and `byogg convert`: outputs, figures from the written files, one-line errors."""

import json
from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from byogg.cli.main import main
from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import se3_exp
from byogg.io.sequence import SequenceWriter
from byogg.io.trajectory import read_tum
from byogg.odometry.base import ODOMETRY
from byogg.types import OdometryResult

K = Intrinsics(fx=60.0, fy=60.0, cx=32.0, cy=24.0, width_px=64, height_px=48)


@dataclass(frozen=True)
class StillConfig:
    lose_every: int = 7


class StillOdometry:
    """Reports the camera at F0 on every frame, and frame i lost when i % lose_every == 3."""

    def __init__(self, cfg):
        self.cfg = cfg

    def start(self, frame0, depth0):
        return OdometryResult(T_world_cam=np.eye(4), tracking_ok=True, timestamp_s=frame0.timestamp_s)

    def update(self, frame):
        ok = frame.index % self.cfg.lose_every != 3
        return OdometryResult(T_world_cam=np.eye(4), tracking_ok=ok, timestamp_s=frame.timestamp_s, index=frame.index)

    def reset(self):
        pass


@pytest.fixture
def still_odometry():
    ODOMETRY.register("test_still", config=StillConfig)(StillOdometry)
    try:
        yield
    finally:
        ODOMETRY.unregister("test_still")


def _write_seq(root, n, seed, depth=True):
    rng = np.random.default_rng(seed)
    poses = [np.eye(4)]
    for _ in range(n - 1):
        poses.append(poses[-1] @ se3_exp(np.concatenate([[0.0, 0.0, 0.01], rng.normal(size=3) * 0.005])))
    with SequenceWriter(root, K, fps=10.0) as w:
        for T in poses:
            img = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
            w.add(img, depth_m=np.full((48, 64), 0.7) if depth else None, T_world_cam=T)
    return np.stack(poses)


@pytest.fixture
def seqs(tmp_path):
    gts = {name: _write_seq(tmp_path / "seqs" / name, n, seed) for name, n, seed in (("a", 25, 0), ("b", 12, 1))}
    return tmp_path / "seqs", gts


def test_eval_odometry_outputs(still_odometry, seqs, tmp_path, capsys):
    root, gts = seqs
    out = tmp_path / "out"
    assert main(["eval", "odometry", str(root), "--odometry", "test_still", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.splitlines()[2].split()[:3] == ["a", "25", "84.0"]  # frames 3, 10, 17, 24 lost and "overall" in printed
    res = json.loads((out / "results.json").read_text())
    assert res["odometry"] == {"name": "test_still", "params": {"lose_every": 7}} and res["depth"]["name"] == "sensor"
    by = {s["sequence"]: s for s in res["sequences"]}
    for name, gt in gts.items():
        keep = [i for i in range(len(gt)) if i % 7 != 3 or i == 0]
        s = by[name]
        assert s["n_tracked"] == len(keep) and s["first_lost_frame"] == 3
        # the estimate is F0 everywhere: the error of frame i is the true distance from F0
        d = np.linalg.norm(gt[keep, :3, 3], axis=1)
        assert s["ate"]["none"]["rmse"] == pytest.approx(np.sqrt(np.mean(d**2)), abs=1e-8)
        t_e, P = read_tum(out / name / "estimate.tum")
        t_g, _ = read_tum(out / name / "groundtruth.tum")
        assert len(t_e) == len(keep) and len(t_g) == len(gt)
        np.testing.assert_allclose(t_e, np.array(keep) / 10.0, atol=1e-6)
        img = cv2.imread(str(out / name / "plot.png"))
        assert img is not None and img.shape[0] > 300
    # sequence b: 12 frames at 10 fps, pairs 1 s apart among frames 0..11 with both tracked
    # sequence b: 12 frames at 10 fps; of the pairs 1 s apart, (0, 10) ends on a lost frame: only (1, 11)
    assert by["b"]["rpe_trans_m"]["n"] == 1
    assert res["overall"]["n_sequences"] == 2 and res["overall"]["n_frames"] == 37
    assert (out / "config.toml").is_file()


def test_eval_odometry_params_from_set(still_odometry, seqs, tmp_path):
    root, _ = seqs
    out = tmp_path / "out"
    assert main(["eval", "odometry", str(root / "a"), "--odometry", "test_still", "--out", str(out),
                 "--set", "pipeline.odometry.params.lose_every=4"]) == 0
    s = json.loads((out / "results.json").read_text())["sequences"][0]
    assert s["n_tracked"] == 25 - len([i for i in range(25) if i % 4 == 3])


@pytest.mark.parametrize(
    "make, args, message",
    [
        (lambda r: (r / "a" / "poses.txt").unlink(), [], "needs ground-truth poses.txt"),
        (lambda r: None, ["--odometry", "no_such"], "no_such"),
        (lambda r: _write_seq(r / "c", 5, 2, depth=False), [], "'sensor' depth needs depth/"),
        (lambda r: (r / "a" / "meta.json").write_text("{"), [], "invalid JSON"),
    ],
)
def test_eval_odometry_bad_input_is_one_line_and_writes_nothing(still_odometry, seqs, tmp_path, capsys,
                                                                make, args, message):
    root, _ = seqs
    make(root)
    out = tmp_path / "out"
    argv = ["eval", "odometry", str(root), "--out", str(out)] + (args or ["--odometry", "test_still"])
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err
    assert not out.exists() and not any(p.name.startswith(".out") for p in tmp_path.iterdir())


def test_convert_then_evaluate(still_odometry, tmp_path, capsys):
    src = tmp_path / "seq-01"
    src.mkdir()
    rng = np.random.default_rng(3)
    T = np.eye(4)
    for k in range(6):
        cv2.imwrite(str(src / f"frame-{k:06d}.color.png"), rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
        cv2.imwrite(str(src / f"frame-{k:06d}.depth.png"), np.full((48, 64), 900, np.uint16))
        np.savetxt(src / f"frame-{k:06d}.pose.txt", T)
        T = T @ se3_exp([0.0, 0.0, 0.01, 0.0, 0.01, 0.0])
    assert main(["convert", "7scenes", str(src), "--out", str(tmp_path / "conv")]) == 0
    assert main(["eval", "odometry", str(tmp_path / "conv"), "--odometry", "test_still"]) == 0
    assert "conv" in capsys.readouterr().out
    assert main(["convert", "tum-rgbd", str(tmp_path / "nothing"), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not a TUM RGB-D sequence folder" in err and not (tmp_path / "x").exists()


def test_sequences_sharing_a_name_take_their_parent_folder(still_odometry, seqs, tmp_path):
    root, _ = seqs
    _write_seq(tmp_path / "other" / "a", 6, 4)
    out = tmp_path / "out"
    assert main(["eval", "odometry", str(root), str(tmp_path / "other"), "--odometry", "test_still",
                 "--out", str(out)]) == 0
    names = [s["sequence"] for s in json.loads((out / "results.json").read_text())["sequences"]]
    assert names == ["seqs-a", "b", "other-a"]
    assert (out / "seqs-a" / "estimate.tum").is_file() and (out / "other-a" / "plot.png").is_file()
