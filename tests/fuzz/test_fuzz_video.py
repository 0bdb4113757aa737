"""Fuzzed video sources (``byogg run VIDEO --intrinsics K.txt``): a short MJPG AVI (and an MP4 where the
OpenCV build writes one) with its bytes mutated or cut, or its intrinsics off its size. Opening it and
reading every frame gives frames of the intrinsics' size, or one SequenceError / CalibrationError line
naming the file; never another exception, a hang or a frame of another size."""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np
from fuzz_harness import FUZZ, Files, check_reader, mutated_bytes
from hypothesis import given
from hypothesis import strategies as st

from byogg.io.sequence import open_sequence

W, H, N = 32, 24, 6


def _video(suffix: str, fourcc: str) -> bytes | None:
    path = Path(tempfile.mkdtemp(prefix="byogg-fuzz-video-")) / f"v{suffix}"
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 30.0, (W, H))
    if not wr.isOpened():
        return None
    rng = np.random.default_rng(3)
    for _ in range(N):
        wr.write(rng.integers(0, 256, (H, W, 3), dtype=np.uint8))
    wr.release()
    return path.read_bytes() if path.stat().st_size else None


VIDEOS = {s: d for s, d in ((".avi", _video(".avi", "MJPG")), (".mp4", _video(".mp4", "mp4v"))) if d}


@st.composite
def damaged_video(draw) -> tuple[str, Files]:
    suffix = draw(st.sampled_from(sorted(VIDEOS)))
    data = VIDEOS[suffix]
    k = f"12 12 {W / 2} {H / 2}\n{W} {H}\n"
    how = draw(st.sampled_from(["bytes", "bytes", "bytes", "intrinsics_size", "empty"]))
    if how == "bytes":
        data = draw(mutated_bytes(data, keep_header=64))
    elif how == "intrinsics_size":
        k = f"12 12 8 6\n{draw(st.integers(1, 64))} {draw(st.integers(1, 64))}\n"
    else:
        data = b""
    return suffix, Files({f"v{suffix}": data, "intrinsics.txt": k.encode()})


def _open_and_read(path: Path):
    seq = open_sequence(path)
    return seq, list(seq.frames())


def test_the_undamaged_videos_read_whole(tmp_path):
    assert ".avi" in VIDEOS
    for suffix, data in VIDEOS.items():
        (tmp_path / f"v{suffix}").write_bytes(data)
        (tmp_path / "intrinsics.txt").write_text(f"12 12 {W / 2} {H / 2}\n{W} {H}\n")
        seq, frames = _open_and_read(tmp_path / f"v{suffix}")
        assert len(frames) == N and frames[0].image_rgb_u8.shape == (H, W, 3)


@FUZZ
@given(case=damaged_video())
def test_a_damaged_video_reads_frames_of_its_size_or_fails_in_one_line(tmp_path_factory, case):
    suffix, files = case
    root = tmp_path_factory.mktemp("video")
    for name, data in files.items():
        (root / name).write_bytes(data)
    outcome, value = check_reader("video", lambda: _open_and_read(root / f"v{suffix}"), names=[root])
    if outcome == "ok":
        seq, frames = value
        k = seq.intrinsics
        assert all(f.image_rgb_u8.shape == (k.height_px, k.width_px, 3) for f in frames)
