"""Regression: ``anchored`` keeps tracking to the end of MuJoCo close-range approaches.

The rendered approaches end 1-3 cm from the target, where it fills the image, its texture is soft
and low in contrast and the image moves by tens of pixels per frame under hand tremor. Before the
close-range measures (per-point metric tolerance, per-cell corners, a lower KLT eigenvalue
threshold, no constant-velocity prediction, guided re-tracking, band-aware ray casts) the odometer
lost track in the last centimetres of these sequences (seed 4: 16 lost frames, seed 5: 33).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("mujoco")

from byogg.io.sequence import open_sequence  # noqa: E402
from byogg.odometry import AnchoredOdometry  # noqa: E402
from byogg.sim.approach import ApproachConfig  # noqa: E402
from byogg.sim.sequences import SequenceConfig, generate_sequence  # noqa: E402
from byogg.types import DepthMap  # noqa: E402


def _approach(tmp_path_factory, seed: int):
    cfg = SequenceConfig(
        width_px=320, height_px=240, approach=ApproachConfig(n_frames=(40, 50), hold_frames=(3, 4))
    )
    path = generate_sequence(cfg, seed, tmp_path_factory.mktemp(f"approach{seed}") / "seq")
    seq = open_sequence(path)
    frames = list(seq.frames())
    to_contact = np.asarray(
        json.loads((path / "truth" / "trajectory.json").read_text())["camera_to_contact_m"]
    )
    return seq, frames, to_contact


@pytest.mark.parametrize("seed", [4, 5])
def test_tracks_to_the_end_of_a_mujoco_close_range_approach(tmp_path_factory, seed):
    seq, frames, to_contact = _approach(tmp_path_factory, seed)
    assert to_contact[-1] < 0.03  # it is a close-range approach: the camera ends within 3 cm of the contact
    depth0 = DepthMap.from_raw(frames[0].depth_sensor_m, seq.intrinsics, min_m=0.01, max_m=3.0)
    vo = AnchoredOdometry()
    results = [vo.start(frames[0], depth0)]
    stats = [vo.last_stats]
    for f in frames[1:]:
        results.append(vo.update(f))
        stats.append(vo.last_stats)
    lost = [r.index for r in results if not r.tracking_ok]
    assert lost == [], f"tracking lost at frames {lost}: {[stats[i].reason for i in lost]}"
    err = np.array(
        [np.linalg.norm(r.position_m - T[:3, 3]) for r, T in zip(results, seq.poses_gt, strict=True)]
    )
    assert float(np.sqrt(np.mean(err**2))) <= 0.01
    assert err[-1] < 0.005
    # In the last frames the pose rests on points added at keyframes (F0's points have left the view).
    assert stats[-1].n_from_f0 < stats[-1].n_inliers
    assert stats[-1].n_inliers >= vo.config.min_inliers


@pytest.mark.parametrize("timestamps", ["capture", "renumbered"])
def test_a_dropped_frame_does_not_lose_tracking(tmp_path_factory, timestamps):
    """Sequence 1 of seed 7 from frame 10, frame 14 dropped (a live camera drops frames): the camera turns
    about 9 degrees per frame there, and two frames' motion is more than KLT follows from the last position.
    With the frames' capture times the motion prior predicts the two frames; with renumbered times (the gap
    unseen) the map re-acquires the pose."""
    from dataclasses import replace

    from byogg.odometry import AnchoredConfig

    path = generate_sequence(SequenceConfig(), (7, 1), tmp_path_factory.mktemp("drop") / "seq")
    seq = open_sequence(path)
    keep = [i for i in range(10, len(seq)) if i != 14]
    frames = [seq.frame(i) for i in keep]
    if timestamps == "renumbered":
        frames = [replace(f, timestamp_s=k / 30.0, index=k) for k, f in enumerate(frames)]
    T0_inv = np.linalg.inv(seq.poses_gt[keep[0]])
    gt = [T0_inv @ seq.poses_gt[i] for i in keep]
    depth0 = DepthMap.from_raw(frames[0].depth_sensor_m, seq.intrinsics, min_m=0.01, max_m=3.0)

    def run(cfg):
        vo = AnchoredOdometry(cfg)
        out = [vo.start(frames[0], depth0)] + [vo.update(f) for f in frames[1:]]
        err = np.array([np.linalg.norm(r.position_m - T[:3, 3]) for r, T in zip(out, gt, strict=True)])
        return out, err

    res, err = run(AnchoredConfig())
    assert all(r.tracking_ok for r in res), [r.index for r in res if not r.tracking_ok]
    assert float(np.sqrt(np.mean(err**2))) < 0.005
    # Without the prior and the map, tracking is lost at the dropped frame for good.
    res_old, _ = run(AnchoredConfig(retry_with_motion=False, relocalise=False))
    assert not res_old[4].tracking_ok and not any(r.tracking_ok for r in res_old[4:])
