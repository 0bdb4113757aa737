"""Large inputs stream: a folder of 100 000 frames opens without decoding them, and an image whose header
claims a huge size is refused by its header, before any pixel is allocated."""

from __future__ import annotations

import os
import resource
import shutil
import struct

import cv2
import numpy as np
import pytest
from test_fuzz_sequence import png_claiming

from byogg.errors import InputError, SequenceError
from byogg.io import images
from byogg.io.images import read_depth_png, read_rgb
from byogg.io.sequence import open_sequence


def _maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def jpeg_claiming(width: int, height: int) -> bytes:
    """A baseline JPEG of 16x16 with its frame header (SOF0) rewritten to claim ``width`` x ``height``."""
    data = bytearray(cv2.imencode(".jpg", np.zeros((16, 16, 3), np.uint8))[1].tobytes())
    i = data.index(b"\xff\xc0")
    data[i + 5:i + 9] = struct.pack(">HH", height, width)
    return bytes(data)


@pytest.mark.slow
def test_a_folder_of_100000_frames_opens_reading_headers_only_and_decodes_only_the_frames_asked_for(
        tmp_path, monkeypatch):
    rgb = tmp_path / "rgb"
    rgb.mkdir()
    bases = []
    for b in range(2):  # hard links share an inode, whose link count is capped (65 000 on ext4)
        p = tmp_path / f"base{b}.png"
        cv2.imwrite(str(p), np.full((12, 16, 3), 40 * b, np.uint8))
        bases.append(p)
    for i in range(100_000):
        os.link(bases[i % 2], rgb / f"{i:06d}.png")
    (tmp_path / "intrinsics.txt").write_text("12 12 8 6\n16 12\n")
    decoded = []
    real = cv2.imread
    monkeypatch.setattr(images.cv2, "imread", lambda *a: (decoded.append(a[0]), real(*a))[1])
    before = _maxrss_mb()
    seq = open_sequence(tmp_path)
    assert len(seq) == 100_000 and decoded == []  # opened from headers: nothing decoded
    frames = seq.frames(start=99_998)
    assert [f.index for f in frames] == [99_998, 99_999]
    assert len(decoded) == 2 and decoded[-1].endswith("099999.png")
    assert _maxrss_mb() - before < 150  # the frame list and a few frames, not 100 000 images (115 MB of pixels)
    shutil.rmtree(rgb)  # 100 000 directory entries need not outlive the test (pytest keeps its last tmp folders)


@pytest.mark.parametrize("reader", [read_rgb, read_depth_png])
@pytest.mark.parametrize("data", [png_claiming(60000, 60000), png_claiming(30000, 30000, bit_depth=16, colour=0),
                                  png_claiming(2**31 - 1, 1), jpeg_claiming(60000, 60000), jpeg_claiming(20000, 20000)],
                         ids=["png-60k", "png16-30k", "png-2^31", "jpeg-60k", "jpeg-20k"])
def test_an_image_claiming_a_huge_size_is_refused_by_its_header_before_decoding(tmp_path, monkeypatch, reader, data):
    path = tmp_path / "bomb.png"
    path.write_bytes(data)
    monkeypatch.setattr(images.cv2, "imread", lambda *a: pytest.fail("decoded a bomb"))
    before = _maxrss_mb()
    with pytest.raises(InputError, match=r"bomb\.png: image header claims"):
        reader(path)
    assert _maxrss_mb() - before < 50


def test_a_sequence_whose_frame_claims_a_huge_size_fails_in_one_line_at_open(tmp_path):
    (tmp_path / "rgb").mkdir()
    (tmp_path / "rgb" / "000000.png").write_bytes(png_claiming(60000, 60000))
    (tmp_path / "intrinsics.txt").write_text("12 12 8 6\n")
    with pytest.raises(SequenceError, match=r"000000\.png: image header claims 60000x60000 pixels"):
        open_sequence(tmp_path)
