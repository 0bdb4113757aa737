"""`byogg train depth`: the run folder's config.toml is the complete resolved config and repeats the run;
`--set KEY=VALUE` overrides any key of the TOML config."""

import dataclasses

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

from byogg.cli.main import main  # noqa: E402
from byogg.geometry.camera import HANNES_640x480  # noqa: E402
from byogg.io.calibration import write_intrinsics  # noqa: E402
from byogg.io.images import write_depth_png, write_rgb  # noqa: E402
from byogg.io.toml import read_toml  # noqa: E402
from byogg.training.config import TrainConfig, load_train_config  # noqa: E402

SMALL = (
    "[model.params]\nencoder_channels = [4, 8, 8, 8, 8]\nencoder_blocks = [0, 0, 0, 0, 0]\n"
    "decoder_channels = [4, 4, 4, 4]\n[data]\ninput_size_wh = [64, 48]\n"
    '[train]\nepochs = 1\nbatch_size = 2\ndevice = "cpu"\nnum_threads = 1\n'
)


@pytest.fixture()
def folder(tmp_path):
    """Four 128x96 frames with a plane's depth (rgb/, depth/, intrinsics.txt)."""
    root = tmp_path / "data"
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    rng = np.random.default_rng(0)
    for i in range(4):
        write_rgb(root / "rgb" / f"f{i}.png", rng.integers(0, 255, (96, 128, 3), dtype=np.uint8))
        write_depth_png(root / "depth" / f"f{i}.png", np.full((96, 128), 0.5 + 0.2 * i))
    write_intrinsics(root / "intrinsics.txt", HANNES_640x480.scaled(128, 96))
    return root


def _keys(obj):
    return {f.name for f in dataclasses.fields(obj)}


def test_config_toml_is_complete_and_repeats_the_run(folder, tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(SMALL)
    run = tmp_path / "run"
    argv = ["train", "depth", "--data", str(folder), "--config", str(cfg), "--out", str(run), "--no-progress"]
    sets = ["--set", "train.seed=7", "--set", "augment.p_flip=0.0", "--set", "model.params.decoder_rays=true"]
    assert main([*argv, *sets, "--set", "train.epochs=5", "--epochs", "1"]) == 0  # a flag wins over --set
    assert "config.toml" in capsys.readouterr().out
    table = read_toml(run / "config.toml")
    ref = TrainConfig()
    assert set(table) == {"model", "data", "train", "loss", "augment", "eval"}
    for name in ("model", "data", "train", "loss", "augment"):  # every key written, defaults too
        assert set(table[name]) == _keys(getattr(ref, name)), name
    rec = load_train_config(run / "config.toml")
    assert (rec.train.seed, rec.train.epochs, rec.augment.p_flip) == (7, 1, 0.0)
    assert rec.model.params["decoder_rays"] is True and rec.data.train == str(folder)
    assert rec.eval_band_m == (0.2, 2.0)
    # the file alone repeats the run: no --data, no --set; the same recorded recipe and the same weights
    run2 = tmp_path / "run2"
    assert main(["train", "depth", "--config", str(run / "config.toml"), "--out", str(run2), "--no-progress"]) == 0
    assert (run2 / "config.json").read_text() == (run / "config.json").read_text()
    assert (run2 / "config.toml").read_text() == (run / "config.toml").read_text()
    a = torch.load(run / "best.pt", map_location="cpu", weights_only=True)["model"]
    b = torch.load(run2 / "best.pt", map_location="cpu", weights_only=True)["model"]
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_set_errors_are_one_line(folder, tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(SMALL)
    base = ["train", "depth", "--data", str(folder), "--config", str(cfg), "--out", str(tmp_path / "r")]
    for override, words in (
        ("train.epochs", ("--set", "KEY=VALUE")),
        ("train.epoch=3", ("unknown key", "epoch")),
        ("train.lr=-1", ("train.lr", "> 0")),
        ("train.epochs.x=1", ("train.epochs", "not a table")),
    ):
        assert main([*base, "--set", override]) == 2, override
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and all(w in err[0] for w in words), (override, err)
    assert not (tmp_path / "r").exists()
