"""DPVO's per-frame bookkeeping (keyframe removal, edge window, pose prediction) against the reference's rules, by hand."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from byogg.geometry import se3 as G  # noqa: E402
from byogg.odometry.dpvo import lie  # noqa: E402
from byogg.odometry.dpvo.config import DPVOConfig  # noqa: E402
from byogg.odometry.dpvo.net import DPVONet  # noqa: E402
from byogg.odometry.dpvo.runtime import MEMORY, DPVOTracker  # noqa: E402

M = 2


@pytest.fixture
def tracker():
    cfg = DPVOConfig(patches_per_frame=M, buffer_size=20, removal_window=6, patch_lifetime=3, keyframe_index=4)
    tr = DPVOTracker(DPVONet(), cfg, 64, 64, torch.device("cpu"))
    tr.n, tr.m = 8, 8 * M
    for i in range(8):  # frame i's buffers carry the value i
        tr.tstamps[i] = 10 + i
        tr.patches_[i, :, 0] = 4.0 + i
        tr.patches_[i, :, 1] = 5.0
        tr.patches_[i, :, 2] = 1.0
        tr.intrinsics[i] = torch.tensor([20.0, 20.0, 8.0, 8.0]) + i
        tr.imap_[i % MEMORY] = i
        tr.fmap1_[i % MEMORY] = i
    kk, jj = zip(*[(k, j) for k in range(8 * M) for j in range(8) if abs(j - k // M) <= 3], strict=True)
    tr._append_edges(torch.tensor(kk), torch.tensor(jj))
    return tr


def _edges(tr):
    return sorted(zip(tr.ii.tolist(), tr.jj.tolist(), tr.kk.tolist(), strict=True))


def test_a_still_frame_is_removed_and_the_buffers_shift(tracker):
    tr = tracker
    before = _edges(tr)
    tr.keyframe()  # all poses equal: no flow, so frame n - 4 = 4 goes
    assert (tr.n, tr.m) == (7, 7 * M)
    want = []
    for i, j, k in before:
        if i == 4 or j == 4:
            continue
        i2, k2 = (i - 1, k - M) if i > 4 else (i, k)
        j2 = j - 1 if j > 4 else j
        if k2 // M >= 7 - 6:  # the removal window drops frame 0's patches
            want.append((i2, j2, k2))
    assert _edges(tr) == sorted(want)
    assert tr.tstamps[:7].tolist() == [10, 11, 12, 13, 15, 16, 17]
    assert tr.patches_[:7, 0, 0, 1, 1].tolist() == [4.0, 5.0, 6.0, 7.0, 9.0, 10.0, 11.0]
    assert tr.intrinsics[4, 0].item() == 25.0 and tr.imap_[4, 0, 0].item() == 5.0 and tr.fmap1_[4, 0, 0, 0].item() == 5.0
    t0, dP = tr.delta[14]
    assert t0 == 13 and torch.allclose(dP, lie.se3_identity())
    assert tr.hidden.shape[1] == len(want)


def test_a_moving_frame_is_kept(tracker):
    tr = tracker
    tr.poses[5] = lie.se3_exp(torch.tensor([2.0, 0.0, 0.0, 0.0, 0.0, 0.0]))  # frame 5 moved: ~45 px flow 3 <-> 5
    tr.keyframe()
    assert tr.n == 8
    assert all(k // M >= 8 - 6 for k in tr.kk.tolist())


def test_damped_linear_prediction(tracker):
    tr = tracker
    rng = np.random.default_rng(2)
    T2, T1 = G.se3_exp(rng.normal(0, 0.1, 6)), G.se3_exp(rng.normal(0, 0.1, 6))
    to7 = lambda T: torch.tensor(np.r_[T[:3, 3], G.quat_xyzw_from_matrix(T[:3, :3])], dtype=torch.float32)  # noqa: E731
    tr.poses[6], tr.poses[7] = to7(T2), to7(T1)
    tr.tlist = [0.0, 0.1, 0.3]  # the last interval is twice the one before
    tr._predict_pose()
    want = G.se3_exp(0.5 * 2.0 * G.se3_log(T1 @ G.inverse(T2))) @ T1
    np.testing.assert_allclose(lie.se3_matrix(tr.poses[8].double()).numpy(), want, atol=1e-5)


def test_the_threshold_is_on_the_mean_of_both_directions(tracker):
    tr = tracker
    tr.poses[5] = lie.se3_exp(torch.tensor([0.45, 0.0, 0.0, 0.0, 0.0, 0.0]))  # about 13 px 3 -> 5, 12 px 5 -> 3
    tr.keyframe()
    assert tr.n == 7  # (13 + 12) / 2 < 15: removed
