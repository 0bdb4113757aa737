"""byogg.eval.odometry: the odometry driven over a sequence, its figures against brute-force values."""

import numpy as np
import pytest

from byogg.depth.sensor import SensorDepth
from byogg.errors import InputError
from byogg.eval.odometry import (
    OdometryTrack,
    check_ground_truth,
    evaluate_track,
    summarise_odometry,
    table_lines,
    track_sequence,
    write_tum_pair,
)
from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import se3_exp
from byogg.io.sequence import SequenceWriter, open_sequence
from byogg.io.trajectory import read_tum
from byogg.types import OdometryResult

K = Intrinsics(fx=60.0, fy=60.0, cx=32.0, cy=24.0, width_px=64, height_px=48)


class ReplayOdometry:
    """Gives fixed poses (world = F0) and loses the frames in ``lost`` (their pose: garbage)."""

    def __init__(self, poses, lost=()):
        self.poses, self.lost, self.started = poses, set(lost), 0

    def start(self, frame0, depth0):
        self.started += 1
        assert depth0.depth_m.shape == (48, 64)
        return OdometryResult(T_world_cam=np.eye(4), tracking_ok=True, timestamp_s=frame0.timestamp_s)

    def update(self, frame):
        i = frame.index
        T = self.poses[i].copy()
        if i in self.lost:
            T[:3, 3] = [9.0, 9.0, 9.0]  # a lost frame's pose is not evaluated
        return OdometryResult(T_world_cam=T, tracking_ok=i not in self.lost, timestamp_s=frame.timestamp_s, index=i)

    def reset(self):
        pass


def _walk(rng, n, T0=None):
    T = [np.eye(4) if T0 is None else T0]
    for _ in range(n - 1):
        T.append(T[-1] @ se3_exp(np.concatenate([[0.01, 0.0, 0.02] + rng.normal(size=3) * 0.003, rng.normal(size=3) * 0.01])))
    return np.stack(T)


@pytest.fixture
def seq_dir(tmp_path):
    """A 45-frame sequence at 15 fps whose poses.txt is NOT in frame 0's camera (frame 0 at T0)."""
    rng = np.random.default_rng(0)
    T0 = se3_exp([0.3, -0.2, 0.5, 0.2, 0.1, -0.3])
    gt = _walk(rng, 45, T0)
    with SequenceWriter(tmp_path / "s1", K, fps=15.0) as w:
        for T in gt:
            w.add(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8), depth_m=np.full((48, 64), 0.8), T_world_cam=T)
    return tmp_path / "s1", gt


def _rebased(gt):
    return np.einsum("ij,njk->nik", np.linalg.inv(gt[0]), gt)


def test_track_and_figures_against_brute_force(seq_dir, tmp_path):
    root, gt = seq_dir
    G = _rebased(gt)
    rng = np.random.default_rng(1)
    est = np.stack([T @ se3_exp(np.concatenate([rng.normal(size=3) * 0.004, rng.normal(size=3) * 0.002])) for T in G])
    est[0] = np.eye(4)
    lost = {10, 11, 12, 30}
    odo = ReplayOdometry(est, lost)
    seq = open_sequence(root)
    track = track_sequence(seq, odo, SensorDepth())
    assert odo.started == 1
    np.testing.assert_allclose(track.T_gt, G, atol=1e-7)  # re-expressed in frame 0's camera
    G = track.T_gt  # poses.txt holds 9 decimals
    rep = evaluate_track(track, rpe_delta_s=1.0)
    keep = [i for i in range(45) if i not in lost]
    assert rep.n_tracked == 41 and rep.tracked_fraction == pytest.approx(41 / 45) and rep.first_lost_frame == 10
    err = [np.linalg.norm(est[i, :3, 3] - G[i, :3, 3]) for i in keep]
    assert rep.ate["none"].rmse == pytest.approx(np.sqrt(np.mean(np.square(err))), rel=1e-9)
    assert rep.ate["none"].median == pytest.approx(np.median(err), rel=1e-9)
    assert rep.ate["se3"].rmse <= rep.ate["none"].rmse and rep.ate["sim3"].rmse <= rep.ate["se3"].rmse + 1e-12
    # RPE per second: every tracked frame with the tracked frame 15 frames (1 s) later
    want = []
    for i in keep:
        j = i + 15
        if j in keep:
            E = np.linalg.inv(np.linalg.inv(G[i]) @ G[j]) @ (np.linalg.inv(est[i]) @ est[j])
            want.append((np.linalg.norm(E[:3, 3]), np.degrees(np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2, -1, 1)))))
    want = np.array(want)
    assert rep.rpe_trans_m.n == len(want) == 26
    assert rep.rpe_trans_m.rmse == pytest.approx(np.sqrt(np.mean(want[:, 0] ** 2)), rel=1e-9)
    assert rep.rpe_rot_deg.rmse == pytest.approx(np.sqrt(np.mean(want[:, 1] ** 2)), rel=1e-6)
    assert rep.path_length_m == pytest.approx(sum(np.linalg.norm(G[i + 1, :3, 3] - G[i, :3, 3]) for i in range(44)))
    assert rep.update_ms_median is not None and len(track.update_ms) == 44
    # the TUM files: tracked frames only in the estimate, every frame of the truth, at the frame times
    write_tum_pair(tmp_path, track)
    t_e, P = read_tum(tmp_path / "estimate.tum")
    t_g, Q = read_tum(tmp_path / "groundtruth.tum")
    np.testing.assert_allclose(t_e, np.array(keep) / 15.0, atol=1e-6)
    assert len(t_g) == 45
    np.testing.assert_allclose(P, est[keep], atol=1e-7)
    overall = summarise_odometry([rep], [track.update_ms])
    assert overall["tracked_fraction"] == pytest.approx(41 / 45) and overall["sequences_fully_tracked"] == 0
    lines = table_lines([rep], overall)
    assert lines[2].split()[0] == "s1" and f"{1e3 * rep.ate['none'].rmse:.1f}" in lines[2]


def test_ground_truth_is_required_and_one_per_frame(tmp_path):
    with SequenceWriter(tmp_path / "nogt", K) as w:
        for _ in range(3):
            w.add(np.zeros((48, 64, 3), np.uint8))
    with pytest.raises(InputError, match="needs ground-truth poses.txt"):
        check_ground_truth(open_sequence(tmp_path / "nogt"))
    lines = ["0 0 0 0 0 0 0 1", "0.1 0 0 0 0 0 0 1"]
    (tmp_path / "nogt" / "poses.txt").write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match="2 poses for 3 frames"):
        check_ground_truth(open_sequence(tmp_path / "nogt"))


def test_a_sequence_tracked_on_frame_0_only_has_figures_not_an_error():
    n = 6
    T = np.tile(np.eye(4), (n, 1, 1))
    ok = np.zeros(n, dtype=bool)
    ok[0] = True  # every update lost
    track = OdometryTrack(name="seq", timestamps_s=np.arange(n) / 30.0, T_est=T, tracking_ok=ok, T_gt=T,
                          update_ms=np.ones(n - 1), start_ms=1.0)
    rep = evaluate_track(track)
    assert rep.n_tracked == 1 and rep.tracked_fraction == pytest.approx(1 / n)
    assert rep.first_lost_frame == 1
    assert rep.rpe_trans_m.n == 0
