"""``dpvo`` through the Odometry protocol: a random-weight checkpoint in the official layout, a rendered sequence."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from byogg.geometry import se3 as G  # noqa: E402
from byogg.odometry.base import ODOMETRY, Odometry  # noqa: E402
from byogg.odometry.dpvo.net import DPVONet  # noqa: E402
from byogg.odometry.dpvo.weights import official_state_dict, seeded_state_dict  # noqa: E402

# A small DPVO: 8 patches, initialised after 6 frames with 2 updates; random weights propose tiny flows,
# so the motion probe is off (with trained weights it keeps frames that moved >= 2 px).
SMALL = dict(patches_per_frame=8, init_frames=6, init_iterations=2, patch_lifetime=4, removal_window=6,
             optimization_window=4, keyframe_index=4, buffer_size=20, motion_probe_px=0.0, threads=2)


@pytest.fixture(scope="module")
def run(tmp_path_factory, sequence_factory):
    seq = sequence_factory(128, seed=9, n_frames=10)
    net = DPVONet()
    net.load_state_dict(seeded_state_dict(1))
    path = tmp_path_factory.mktemp("dpvo") / "dpvo.pth"
    torch.save(official_state_dict(net), path)
    odo = ODOMETRY.create("dpvo", weights=str(path), **SMALL)
    first = odo.start(seq.frames[0], seq.depth0)
    results, at_init = [], None
    for f in seq.frames[1:]:
        results.append(odo.update(f))
        if at_init is None and odo.stats.initialized:  # F0's patches when the scale is taken
            at_init = tuple(a.numpy().astype(np.float64) for a in odo.tracker.frame0_patches())
    return seq, odo, first, results, at_init


def test_it_is_the_protocol_and_f0_is_the_world(run):
    _, odo, first, _, _ = run
    assert isinstance(odo, Odometry)
    assert first.tracking_ok and np.array_equal(first.T_world_cam, np.eye(4))


def test_no_pose_before_dpvo_initialises(run):
    _, odo, _, results, _ = run
    early = results[: SMALL["init_frames"] - 2]  # frames 1..4: DPVO holds 2..5 frames
    assert all(not r.tracking_ok and np.array_equal(r.T_world_cam, np.eye(4)) for r in early)
    assert all(r.tracking_ok for r in results[SMALL["init_frames"] - 2:])
    assert odo.stats.initialized and odo.stats.kept == 10


def test_the_pose_is_dpvos_made_metric_by_d0_at_f0(run):
    seq, odo, _, results, at_init = run
    tr = odo.tracker
    uv, rho = at_init
    d0 = np.asarray(seq.depth0.depth_m, dtype=np.float64)[:96, :128]
    pooled = d0.reshape(24, 4, 32, 4).mean(axis=(1, 3))
    dk = pooled[uv[:, 1].astype(int), uv[:, 0].astype(int)]
    keep = (dk >= 0.2) & (dk <= 1.2)
    assert keep.sum() >= 3
    scale = np.median(dk[keep] * rho[keep])
    assert odo.stats.scale_m_per_unit == pytest.approx(scale, rel=1e-6)
    T_cam_world = np.eye(4)
    p = tr.current_pose().numpy().astype(np.float64)
    T_cam_world[:3, :3], T_cam_world[:3, 3] = G.matrix_from_quat_xyzw(p[3:]), p[:3]
    want = G.inverse(T_cam_world)
    want[:3, 3] *= scale
    np.testing.assert_allclose(results[-1].T_world_cam, want, atol=1e-5)
    assert np.isfinite(results[-1].T_world_cam).all()


def test_reset_then_update_is_an_error(run):
    seq, odo, _, _, _ = run
    odo.reset()
    with pytest.raises(RuntimeError, match="before start"):
        odo.update(seq.frames[1])
