"""open_image_folder / open_depth_dataset / Sequence.read: the one reader of rgb/, depth/, intrinsics.txt."""

import json

import numpy as np
import pytest

from byogg.errors import CalibrationError, InputError, SequenceError
from byogg.geometry.camera import Intrinsics
from byogg.io.calibration import write_intrinsics
from byogg.io.images import read_depth_png, read_rgb, write_depth_png, write_rgb
from byogg.io.sequence import open_depth_dataset, open_image_folder

K = Intrinsics(fx=50.0, fy=51.0, cx=15.5, cy=11.5, width_px=32, height_px=24)


def make_dataset(root, n=3):
    rng = np.random.default_rng(2)
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    for i in range(n):
        write_rgb(root / "rgb" / f"{i:06d}.png", rng.integers(0, 255, (24, 32, 3), dtype=np.uint8))
        write_depth_png(root / "depth" / f"{i:06d}.png", np.full((24, 32), 0.4 + 0.1 * i))
    write_intrinsics(root / "intrinsics.txt", K)
    (root / "meta.json").write_text(json.dumps({"generator": "test", "split": "known", "seed": 9}))
    return root


def test_depth_dataset_reads_like_the_files(tmp_path):
    root = make_dataset(tmp_path / "d")
    seq = open_depth_dataset(root)
    assert len(seq) == 3 and seq.intrinsics == K and seq.meta["split"] == "known"
    assert [p.name for p in seq.rgb_paths] == ["000000.png", "000001.png", "000002.png"]
    rgb, depth = seq.read(2)
    np.testing.assert_array_equal(rgb, read_rgb(root / "rgb" / "000002.png"))
    np.testing.assert_array_equal(depth, read_depth_png(root / "depth" / "000002.png"))
    assert depth.dtype == np.float32 and float(depth[0, 0]) == pytest.approx(0.6)


def test_image_folder_plain_and_with_depth(tmp_path):
    root = make_dataset(tmp_path / "d")
    seq = open_image_folder(root / "rgb", root / "intrinsics.txt")
    assert len(seq) == 3 and seq.intrinsics == K and not seq.has_depth
    rgb, depth = seq.read(0)
    assert rgb.shape == (24, 32, 3) and depth is None
    seq2 = open_image_folder(root / "rgb", root / "intrinsics.txt", depth_dir=root / "depth")
    assert seq2.read(1)[1] is not None and float(seq2.read(1)[1].mean()) == pytest.approx(0.5)


def test_depth_dataset_errors_name_the_file(tmp_path):
    with pytest.raises(SequenceError, match="not a depth dataset"):
        open_depth_dataset(tmp_path)
    root = make_dataset(tmp_path / "d")
    (root / "depth" / "000001.png").unlink()
    (root / "intrinsics.txt").unlink()
    # the missing depth file is reported before the missing camera file (listing comes first)
    with pytest.raises(SequenceError, match=r"000001\.png: missing depth") as e:
        open_depth_dataset(root)
    assert len(str(e.value).splitlines()) == 1
    write_depth_png(root / "depth" / "000001.png", np.zeros((24, 32)))
    with pytest.raises(CalibrationError, match="intrinsics.txt"):
        open_depth_dataset(root)
    write_intrinsics(root / "intrinsics.txt", K)
    write_depth_png(root / "depth" / "000001.png", np.zeros((20, 32)))  # wrong size: found when read
    seq = open_depth_dataset(root)
    with pytest.raises(SequenceError, match=r"depth/000001\.png: depth is 32x20"):
        seq.read(1)
    write_rgb(root / "rgb" / "000002.png", np.zeros((24, 30, 3), np.uint8))
    with pytest.raises(SequenceError, match=r"000002\.png: frame is 30x24 but 000000\.png is 32x24"):
        open_depth_dataset(root)


def test_image_folder_errors(tmp_path):
    with pytest.raises(InputError, match="not a folder of images"):
        open_image_folder(tmp_path / "none", tmp_path / "K.txt")
    (tmp_path / "empty").mkdir()
    with pytest.raises(SequenceError, match="no images") as e:
        open_image_folder(tmp_path / "empty", tmp_path / "K.txt")
    assert "no frames" in str(e.value)  # the wording open_sequence always used
    root = make_dataset(tmp_path / "d")
    with pytest.raises(SequenceError, match="not a folder of depth"):
        open_image_folder(root / "rgb", root / "intrinsics.txt", depth_dir=root / "nodepth")
