"""Training loop (2 steps on a handful of small images), checkpoints, resume, export; data and config."""

import csv
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from byogg.errors import ConfigError, InputError, WeightsError  # noqa: E402
from byogg.geometry.camera import Intrinsics  # noqa: E402
from byogg.io.calibration import write_intrinsics  # noqa: E402
from byogg.io.images import write_depth_png, write_rgb  # noqa: E402
from byogg.training.config import load_train_config, train_config_from_dict  # noqa: E402
from byogg.training.data import AugmentConfig, DepthFolder, augment, list_pairs  # noqa: E402
from byogg.training.models import build_model, load_part  # noqa: E402
from byogg.training.train import lr_at, train_depth  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def write_planes(root, n=6, size=(64, 48), seed=0):
    """A tiny depth dataset: textured tilted planes with their exact depth."""
    w, h = size
    K = Intrinsics(fx=60.0, fy=60.0, cx=31.5, cy=23.5, width_px=w, height_px=h)
    rng = np.random.default_rng(seed)
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    v, u = np.mgrid[0:h, 0:w]
    for i in range(n):
        d = (
            rng.uniform(0.4, 1.2)
            + rng.uniform(-0.004, 0.004) * (u - w / 2)
            + rng.uniform(-0.004, 0.004) * (v - h / 2)
        )
        rgb = (127 + 100 * np.sin(u / rng.uniform(2, 6) / d)[..., None] * np.array([1.0, 0.6, 0.3])).astype(
            np.uint8
        )
        write_rgb(root / "rgb" / f"{i:06d}.png", np.ascontiguousarray(rgb))
        write_depth_png(root / "depth" / f"{i:06d}.png", d)
    write_intrinsics(root / "intrinsics.txt", K)
    return root


def small_cfg(val, **train):
    t = {
        "epochs": 1,
        "batch_size": 2,
        "lr": 1e-3,
        "warmup_steps": 1,
        "seed": 3,
        "device": "cpu",
        "num_threads": 1,
        "checkpoint_every_steps": 1,
        **train,
    }
    return train_config_from_dict(
        {
            "model": {
                "name": "tiny",
                "params": {
                    "encoder_channels": [4, 8, 8, 12, 16],
                    "encoder_blocks": [0, 1, 1, 1, 1],
                    "decoder_channels": [4, 8, 8, 12],
                },
            },
            "data": {"val": str(val), "input_size_wh": [64, 48], "limit_train": 4},
            "train": t,
        }
    )


@pytest.fixture(scope="module")
def planes(tmp_path_factory):
    return write_planes(tmp_path_factory.mktemp("planes") / "data")


def test_two_step_training_writes_checkpoints_and_resumes(planes, tmp_path):
    out = tmp_path / "run"
    res = train_depth(small_cfg(planes), out, data=planes, progress=False)  # 4 images / batch 2 = 2 steps
    assert res["epochs_done"] == 1
    for f in ("last.pt", "best.pt", "metrics.csv", "config.json", "model.onnx"):
        assert (out / f).is_file(), f
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert len(rows) == 1 and rows[0]["step"] == "2"
    assert 0 <= float(rows[0]["val_delta1"]) <= 1 and float(rows[0]["train_loss"]) > 0
    # same OUT with more epochs: resumes at epoch 1 and appends one row
    res2 = train_depth(small_cfg(planes, epochs=2), out, data=planes, progress=False)
    assert res2["epochs_done"] == 2
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert [r["epoch"] for r in rows] == ["1", "2"]
    state = torch.load(out / "last.pt", map_location="cpu", weights_only=False)
    assert state["epoch"] == 2


def test_resume_mid_epoch_equals_uninterrupted(planes, tmp_path, monkeypatch):
    cfg = small_cfg(planes, epochs=2)
    train_depth(cfg, tmp_path / "a", data=planes, progress=False)
    from byogg.training import train as train_mod

    calls = {"n": 0}
    real = train_mod.DepthLoss.__call__

    def crash_after_three(self, pred, gt):
        calls["n"] += 1
        if calls["n"] > 3:
            raise KeyboardInterrupt
        return real(self, pred, gt)

    monkeypatch.setattr(train_mod.DepthLoss, "__call__", crash_after_three)
    with pytest.raises(KeyboardInterrupt):
        train_depth(cfg, tmp_path / "b", data=planes, progress=False)
    monkeypatch.setattr(train_mod.DepthLoss, "__call__", real)
    st = torch.load(tmp_path / "b" / "last.pt", map_location="cpu", weights_only=False)
    assert (st["epoch"], st["step_in_epoch"]) in ((1, 0), (1, 1))  # crashed in epoch 2
    train_depth(cfg, tmp_path / "b", data=planes, progress=False)
    a = torch.load(tmp_path / "a" / "last.pt", map_location="cpu", weights_only=False)["model"]
    b = torch.load(tmp_path / "b" / "last.pt", map_location="cpu", weights_only=False)["model"]
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=1e-6)


def test_bf16_channels_last_training_tracks_fp32(planes, tmp_path):
    """bf16 autocast + NHWC: the same run within bf16 rounding of fp32, exported as a float32 ONNX."""
    a = train_depth(small_cfg(planes), tmp_path / "fp32", data=planes, progress=False)
    b = train_depth(
        small_cfg(planes, precision="bf16", channels_last=True),
        tmp_path / "bf16",
        data=planes,
        progress=False,
    )
    la = float(next(csv.DictReader((tmp_path / "fp32" / "metrics.csv").open()))["train_loss"])
    lb = float(next(csv.DictReader((tmp_path / "bf16" / "metrics.csv").open()))["train_loss"])
    assert lb == pytest.approx(la, rel=0.05) and lb != la  # bf16 really ran, and ran the same recipe
    wa = torch.load(tmp_path / "fp32" / "last.pt", map_location="cpu", weights_only=False)["model"]
    wb = torch.load(tmp_path / "bf16" / "last.pt", map_location="cpu", weights_only=False)["model"]
    assert all(v.dtype == torch.float32 for v in wb.values() if v.is_floating_point())
    diffs = [float((wa[k] - wb[k]).abs().max()) for k in wa if wa[k].is_floating_point()]
    assert max(diffs) < 5e-3  # two AdamW steps of lr 1e-3 move a weight by at most ~2e-3
    assert a["onnx"] and b["onnx"]
    ort = pytest.importorskip("onnxruntime")
    sess = ort.InferenceSession(b["onnx"], providers=["CPUExecutionProvider"])
    assert all(i.type == "tensor(float)" for i in sess.get_inputs())
    with pytest.raises(ConfigError, match="train.precision"):
        small_cfg(planes, precision="fp16")


def test_resume_with_other_model_is_refused(planes, tmp_path):
    train_depth(small_cfg(planes), tmp_path / "r", data=planes, progress=False)
    cfg = small_cfg(planes)
    other = replace(
        cfg, model=replace(cfg.model, params={**cfg.model.params, "decoder_channels": [4, 8, 8, 16]})
    )
    with pytest.raises(ConfigError, match=r"\[model\] differs"):
        train_depth(other, tmp_path / "r", data=planes, progress=False)


def test_frozen_encoder_and_checkpoint_decoder(planes, tmp_path):
    run = tmp_path / "first"
    train_depth(small_cfg(planes), run, data=planes, progress=False)
    cfg = small_cfg(planes)
    cfg = replace(
        cfg,
        model=replace(
            cfg.model,
            encoder="frozen",
            encoder_checkpoint=str(run / "best.pt"),
            decoder="checkpoint",
            decoder_checkpoint=str(run / "best.pt"),
        ),
    )
    model, _ = build_model(cfg.model)
    best = torch.load(run / "best.pt", map_location="cpu", weights_only=False)["model"]
    torch.testing.assert_close(model.decode_head.head.weight, best["decode_head.head.weight"])
    before = {k: v.clone() for k, v in model.backbone.state_dict().items()}
    train_depth(cfg, tmp_path / "second", data=planes, progress=False)
    after = torch.load(tmp_path / "second" / "last.pt", map_location="cpu", weights_only=False)["model"]
    for k, v in before.items():
        torch.testing.assert_close(after[f"backbone.{k}"], v)  # frozen: unchanged, BN statistics included
    assert not torch.equal(after["decode_head.head.weight"], best["decode_head.head.weight"])


def test_load_part_errors(tmp_path):
    cfg = small_cfg(tmp_path)
    model, _ = build_model(cfg.model)
    sd = {f"backbone.{k}": v for k, v in model.backbone.state_dict().items()}
    load_part(model.backbone, sd, "backbone", "x.pt")
    sd.pop(next(iter(sd)))
    sd["backbone.extra.weight"] = torch.zeros(1)
    with pytest.raises(WeightsError, match="missing .*unexpected .*extra.weight"):
        load_part(model.backbone, sd, "backbone", "x.pt")
    with pytest.raises(WeightsError, match="no 'decode_head"):
        load_part(model.decode_head, sd, "decode_head", "x.pt")
    with pytest.raises(WeightsError, match="not found"):
        build_model(replace(cfg.model, decoder="checkpoint", decoder_checkpoint=str(tmp_path / "none.pt")))


def test_augment_zoom_and_flip_keep_intrinsics_consistent():
    h, w = 48, 64
    rgb = np.zeros((h, w, 3), np.uint8)
    u0, v0 = 40, 30
    rgb[v0, u0] = 255
    depth = np.full((h, w), 0.7, np.float32)
    K = np.array([60.0, 60.0, 31.5, 23.5], np.float32)
    none = dict(brightness=0, contrast=0, saturation=0, channel_gain=0, noise_std=0)
    for seed in range(5):
        cfg = AugmentConfig(p_flip=float(seed % 2), p_zoom=1.0, max_zoom=1.3, **none)
        x, d, K2 = augment(rgb, depth, K, cfg, np.random.default_rng(seed))
        assert x.shape == (h, w, 3) and d.shape == (h, w) and x.dtype == np.float32
        v1, u1 = np.unravel_index(np.argmax(x[..., 0]), (h, w))
        # the ray of the marked pixel is the same before and after: (u - cx) / fx
        ray = (u0 - K[2]) / K[0]
        ray2 = (u1 - K2[2]) / K2[0]
        assert abs(abs(ray2) - abs(ray)) < 1.5 / K2[0]
        assert abs((v1 - K2[3]) / K2[1] - (v0 - K[3]) / K[1]) < 1.5 / K2[1]
        assert np.all((d == 0) | (d == np.float32(0.7)))  # depth values are never interpolated


def test_depth_folder_and_errors(planes, tmp_path):
    D = DepthFolder(planes, (32, 24))
    assert len(D) == 6 and D.rgb_u8.shape == (6, 24, 32, 3)
    rgb, d, K = D.item(0)
    assert d.dtype == np.float32 and 0.3 < float(np.median(d)) < 1.3
    assert K[0] == pytest.approx(30.0)
    with pytest.raises(InputError, match="not a depth dataset"):
        list_pairs(tmp_path)
    (tmp_path / "rgb").mkdir()
    (tmp_path / "depth").mkdir()
    write_rgb(tmp_path / "rgb" / "a.png", np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(InputError, match="a.png"):
        list_pairs(tmp_path)


def test_config_file_and_errors(tmp_path):
    cfg = load_train_config(ROOT / "configs" / "history" / "tiny_depth.toml")
    assert cfg.model.name == "tiny" and cfg.loss.sig_lambda == 0.85 and cfg.data.input_size_wh == (128, 96)
    with pytest.raises(ConfigError, match="unknown key"):
        train_config_from_dict({"train": {"epoch": 3}})
    with pytest.raises(ConfigError, match="unknown section"):
        train_config_from_dict({"optim": {}})
    with pytest.raises(ConfigError, match="decoder_checkpoint"):
        train_config_from_dict({"model": {"decoder": "checkpoint"}})
    with pytest.raises(ConfigError, match="encoder"):
        train_config_from_dict({"model": {"encoder": "partly"}})
    bad = tmp_path / "bad.toml"
    bad.write_text("[train\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_train_config(bad)
    with pytest.raises(InputError, match="not found"):
        load_train_config(tmp_path / "none.toml")


def test_lr_schedule():
    o = small_cfg(".").train
    o = replace(o, lr=1.0, warmup_steps=10, min_lr_ratio=0.1)
    assert lr_at(0, 100, o) == pytest.approx(0.1)
    assert lr_at(10, 100, o) == pytest.approx(1.0)
    assert lr_at(100, 100, o) == pytest.approx(0.1)
    assert lr_at(55, 100, o) == pytest.approx(0.55)


def test_several_training_folders(planes, tmp_path):
    """--data A --data B: the folders' images in that order, each with its folder's camera; the config records both."""
    other = write_planes(tmp_path / "other", n=3, seed=5)
    both = DepthFolder([planes, other], (32, 24))
    a, b = DepthFolder(planes, (32, 24)), DepthFolder(other, (32, 24))
    assert len(both) == 9 and both.cameras == a.cameras + b.cameras
    np.testing.assert_array_equal(both.depth_mm, np.concatenate([a.depth_mm, b.depth_mm]))
    assert DepthFolder([planes, other], (32, 24), limit=7).depth_mm.shape[0] == 7
    cam = write_planes(tmp_path / "cam", n=2, size=(64, 48))
    write_intrinsics(
        cam / "intrinsics.txt", Intrinsics(fx=80.0, fy=80.0, cx=31.5, cy=23.5, width_px=64, height_px=48)
    )
    mixed = DepthFolder([planes, cam], (32, 24))  # another camera, at another size: scaled to the training size
    np.testing.assert_allclose(mixed.item(0)[2], [30.0, 30.0, 15.5, 11.5])  # 60 px at 64x48 -> 30 px at 32x24
    np.testing.assert_allclose(mixed.item(6)[2], [40.0, 40.0, 15.5, 11.5])  # 80 px at 64x48 -> 40 px
    assert mixed.camera_index.tolist() == [0] * 6 + [1] * 2
    cfg = replace(small_cfg(planes), data=replace(small_cfg(planes).data, limit_train=0))
    out = tmp_path / "run"
    res = train_depth(cfg, out, data=[planes, other], progress=False)  # 9 images / batch 2 = 4 steps
    assert res["epochs_done"] == 1
    assert json.loads((out / "config.json").read_text())["data"]["train"] == [str(planes), str(other)]
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert rows[0]["step"] == "4"
    assert train_config_from_dict({"data": {"train": ["x", "y"]}}).data.train == ("x", "y")
    assert train_config_from_dict({"data": {"train": ["x"]}}).data.train == "x"
    with pytest.raises(ConfigError, match="data.train"):
        train_config_from_dict({"data": {"train": []}})
