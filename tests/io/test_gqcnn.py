"""byogg.io.datasets.gqcnn: a generated folder in the gqcnn example layout -> a depth data set folder."""

import json

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from byogg.cli.main import cli, main
from byogg.errors import InputError
from byogg.io.datasets import convert_gqcnn
from byogg.io.images import read_depth_png
from byogg.io.sequence import open_depth_dataset

W, H = 64, 48


def _write_frame(d, i, z_m, mask=True):
    d.mkdir(parents=True, exist_ok=True)
    img = np.zeros((H, W, 3), np.uint8)
    img[..., 0] = 10 * i
    img[5:9, 7:20] = (200, 30, 90)
    cv2.imwrite(str(d / f"color_{i}.png"), img)
    depth = np.full((H, W, 1), z_m, np.float32)
    depth[0, 0, 0] = np.nan  # no value
    depth[1, 1, 0] = 0.73449  # -> 734 mm
    np.save(d / f"depth_{i}.npy", depth)
    if mask:
        m = np.zeros((H, W), np.uint8)
        m[5:9, 7:20] = 255
        cv2.imwrite(str(d / f"segmask_{i}.png"), m)


@pytest.fixture
def gq(tmp_path):
    src = tmp_path / "gqcnn"
    for i in (1, 0):
        _write_frame(src / "single_object", i, 0.70 + 0.01 * i)
    _write_frame(src / "clutter" / "primesense", 0, 0.65, mask=False)  # the repository's own nesting
    (src / "calib").mkdir()
    (src / "calib" / "primesense.intr").write_text(json.dumps(
        {"_cy": 23.5, "_cx": 31.5, "_fy": 52.5, "_height": H, "_fx": 52.0, "_width": W, "_frame": "primesense"}))
    return src


def test_convert_layout_values_and_order(gq, tmp_path):
    out = tmp_path / "out"
    meta = convert_gqcnn(gq, out)
    assert meta["n_images"] == 3
    assert [(f["group"], f["source"].rsplit("/", 1)[1]) for f in meta["frames"]] == [
        ("single_object", "color_0.png"), ("single_object", "color_1.png"), ("clutter", "color_0.png")]
    seq = open_depth_dataset(out)
    assert len(seq) == 3
    K = seq.intrinsics
    assert (K.fx, K.fy, K.cx, K.cy, K.width_px, K.height_px) == (52.0, 52.5, 31.5, 23.5, W, H)
    assert (out / "rgb" / "000001.png").read_bytes() == (gq / "single_object" / "color_1.png").read_bytes()
    d = read_depth_png(out / "depth" / "000001.png")
    assert d[0, 0] == 0.0 and d[1, 1] == pytest.approx(0.734) and d[10, 10] == pytest.approx(0.71)
    assert read_depth_png(out / "depth" / "000002.png")[10, 10] == pytest.approx(0.65)
    assert sorted(p.name for p in (out / "masks").iterdir()) == ["000000.png", "000001.png"]
    assert json.loads((out / "meta.json").read_text())["source"]["licence"].startswith("gqcnn")


def test_bad_input_names_the_file_and_writes_nothing(gq, tmp_path):
    out = tmp_path / "out"
    (gq / "single_object" / "depth_1.npy").unlink()
    with pytest.raises(InputError, match="depth_1.npy: missing"):
        convert_gqcnn(gq, out)
    assert not out.exists()
    np.save(gq / "single_object" / "depth_1.npy", np.ones((H, W + 1), np.float32))
    with pytest.raises(InputError, match="depth_1.npy: expected float depth"):
        convert_gqcnn(gq, out)
    (gq / "calib" / "primesense.intr").write_text("{}")
    with pytest.raises(InputError, match="primesense.intr"):
        convert_gqcnn(gq, out)
    with pytest.raises(InputError, match="no gqcnn frames"):
        convert_gqcnn(tmp_path / "empty", out)
    assert not out.exists()


def test_cli(gq, tmp_path, capsys):
    r = CliRunner().invoke(cli, ["convert", "gqcnn", str(gq), "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    assert "3 images" in r.output
    assert main(["convert", "gqcnn", str(tmp_path / "nothing"), "--out", str(tmp_path / "o2")]) == 2
    assert "no gqcnn frames" in capsys.readouterr().err
