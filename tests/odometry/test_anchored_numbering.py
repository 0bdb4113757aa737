"""``anchored`` decides by the frames it is given, not by the camera's frame numbers: a live camera's numbers
skip the frames the loop dropped, while a recording of the session numbers its frames consecutively, and
both must give the same poses (a recorded session replays to the same decisions)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from byogg.odometry import AnchoredConfig, AnchoredOdometry


def _poses(frames, depth0, cfg):
    vo = AnchoredOdometry(cfg)
    out = [vo.start(frames[0], depth0).T_world_cam]
    out += [vo.update(f).T_world_cam for f in frames[1:]]
    return np.array(out), vo.last_stats.n_keyframes


def test_gaps_in_the_frame_numbers_do_not_change_the_poses(seq_qvga):
    cfg = AnchoredConfig()
    frames = seq_qvga.frames
    gapped = [replace(f, index=3 * k + (k > 4) * 7) for k, f in enumerate(frames)]  # drops, as a live camera's
    consecutive, n_kf = _poses(frames, seq_qvga.depth0, cfg)
    renumbered, n_kf_gapped = _poses(gapped, seq_qvga.depth0, cfg)
    assert n_kf > 0 and n_kf == n_kf_gapped  # keyframes were taken, at the same frames
    np.testing.assert_array_equal(consecutive, renumbered)
