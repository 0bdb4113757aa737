"""byogg.viz.trials.write_trial_video: an mp4 and a PNG strip, written atomically (no partial files left)."""

from __future__ import annotations

import cv2
import numpy as np

from byogg.viz.trials import write_trial_video


def test_trial_video_and_strip_are_written_whole(tmp_path):
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (48, 64, 3), dtype=np.uint8) for _ in range(10)]
    palm = [rng.integers(0, 255, (24, 32, 3), dtype=np.uint8) for _ in range(5)]
    mp4, strip = write_trial_video(tmp_path, 7, frames, palm, title="trial 7")
    assert mp4 == tmp_path / "trial_0007.mp4" and strip == tmp_path / "trial_0007_strip.png"
    cap = cv2.VideoCapture(str(mp4))
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    assert n == len(frames)
    img = cv2.imread(str(strip))
    assert img is not None and img.shape == (48, 64 * 8 // 2, 3)  # two rows of 8 frames, halved
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trial_0007.mp4", "trial_0007_strip.png"]
