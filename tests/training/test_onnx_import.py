"""A trainable `tiny` network from an exported ONNX file: BatchNorm unfolded, the same function, errors; the CLI."""

import copy
import hashlib
import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

from byogg.cli.main import main  # noqa: E402
from byogg.errors import WeightsError  # noqa: E402
from byogg.geometry.camera import HANNES_640x480  # noqa: E402
from byogg.io.calibration import write_intrinsics  # noqa: E402
from byogg.io.images import write_depth_png, write_rgb  # noqa: E402
from byogg.io.toml import read_toml  # noqa: E402
from byogg.training.export import compare_onnx, export_onnx  # noqa: E402
from byogg.training.onnx_import import tiny_from_onnx  # noqa: E402
from byogg.training.tiny_net import TinyDepthNet, TinyNetConfig  # noqa: E402

CFG = TinyNetConfig(
    encoder_channels=(4, 8, 8, 12, 16),
    encoder_blocks=(0, 1, 1, 1, 1),
    decoder_channels=(4, 8, 8, 12),
    decoder_rays=True,
)


def _net(seed=0):
    torch.manual_seed(seed)
    return TinyDepthNet(CFG)


def _calibration(n=24, seed=1):
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(n, 3, 48, 64, generator=g)
    K = torch.tensor([[50.0, 50.0, 31.5, 23.5]]).repeat(n, 1)
    return x, K


def _export(tmp_path, net):
    path = tmp_path / "m.onnx"
    export_onnx(net, path, (64, 48))
    recipe = {
        "config": {"model": {"name": "tiny", "params": CFG.to_dict()}, "data": {"input_size_wh": [64, 48]}}
    }
    path.with_suffix(".json").write_text(json.dumps(recipe))
    return path


def test_unfolded_network_computes_what_the_onnx_file_computes(tmp_path, batchnorm_like_trained):
    ref = batchnorm_like_trained(_net())
    path = _export(tmp_path, ref)
    x, K = _calibration()
    net = tiny_from_onnx(path, x, K)  # the network shape from the recipe next to the file
    assert set(net.state_dict()) == set(ref.state_dict())
    other = torch.rand(2, 3, 56, 80, generator=torch.Generator().manual_seed(7))  # another size and camera
    K2 = torch.tensor([[70.0, 66.0, 40.0, 27.0]]).repeat(2, 1)
    assert compare_onnx(net, path, other, K2) <= 1e-4
    for m in net.modules():  # each convolution followed by BatchNorm gives unit variance at its output
        if isinstance(m, torch.nn.BatchNorm2d):
            assert torch.allclose(m.running_var, torch.ones_like(m.running_var))
    with torch.no_grad():
        assert torch.allclose(net(other, K2), ref(other, K2), rtol=1e-4, atol=1e-5)
        y_eval = net(x, K)
        # train mode normalises by the batch's statistics: on the calibration batch they are the measured ones,
        # so it gives the same depth (a wrong unfolding, e.g. BatchNorm left at identity, does not)
        y_train = copy.deepcopy(net).train()(x, K)
    assert float(((y_train - y_eval).abs() / y_eval).max()) < 1e-3


def test_unfolded_network_trains(tmp_path, batchnorm_like_trained):
    path = _export(tmp_path, batchnorm_like_trained(_net(seed=2)))
    x, K = _calibration()
    net = tiny_from_onnx(path, x, K).train()
    opt = torch.optim.SGD(net.parameters(), lr=1e-3)
    before = net.backbone.stages[0][0][0].weight.detach().clone()
    net(x[:4], K[:4]).log().mean().backward()
    opt.step()
    assert not torch.equal(before, net.backbone.stages[0][0][0].weight)


def test_import_errors_name_the_problem(tmp_path, batchnorm_like_trained):
    path = _export(tmp_path, batchnorm_like_trained(_net()))
    x, K = _calibration(8)
    with pytest.raises(WeightsError, match="not found"):
        tiny_from_onnx(tmp_path / "missing.onnx", x, K)
    wider = TinyNetConfig(
        encoder_channels=(8, 8, 8, 12, 16),
        encoder_blocks=CFG.encoder_blocks,
        decoder_channels=CFG.decoder_channels,
        decoder_rays=True,
    )
    with pytest.raises(WeightsError, match=r"convolution 0 has weights \[4, 5, 3, 3\]"):
        tiny_from_onnx(path, x, K, wider)
    fewer = TinyNetConfig(
        encoder_channels=CFG.encoder_channels,
        encoder_blocks=(0, 0, 1, 1, 1),
        decoder_channels=CFG.decoder_channels,
        decoder_rays=True,
    )
    with pytest.raises(WeightsError, match="convolutions, the network"):
        tiny_from_onnx(path, x, K, fewer)
    bare = tmp_path / "bare.onnx"
    bare.write_bytes(path.read_bytes())
    with pytest.raises(WeightsError, match="recipe not found"):
        tiny_from_onnx(bare, x, K)
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not onnx")
    with pytest.raises(WeightsError, match="not an ONNX file"):
        tiny_from_onnx(junk, x, K, CFG)
    with pytest.raises(WeightsError, match="calibration"):
        tiny_from_onnx(path, x[:, :2], K)


def _folder(root, n=6, seed=0):
    K = HANNES_640x480.scaled(64, 48)
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    rng = np.random.default_rng(seed)
    for i in range(n):
        write_rgb(root / "rgb" / f"f{i}.png", rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
        write_depth_png(root / "depth" / f"f{i}.png", np.full((48, 64), 0.4 + 0.1 * i))
    write_intrinsics(root / "intrinsics.txt", K)
    return root


def test_cli_import_then_fine_tune_then_export_keeps_the_chain(tmp_path, capsys, batchnorm_like_trained):
    """`byogg train import-onnx` -> a checkpoint `byogg train depth` starts from; the next export's recipe
    records the imported file and the recipe that file came with (its seeds too)."""
    data = _folder(tmp_path / "data")
    path = _export(tmp_path, batchnorm_like_trained(_net()))
    recipe = json.loads(path.with_suffix(".json").read_text())
    recipe["config"]["train"] = {"seed": 11}
    recipe["seeds"] = {"train": 11, "init_train": 10}
    recipe["init_from"] = {"file": "runs/s10/best.pt", "config": {"train": {"seed": 10}}}
    path.with_suffix(".json").write_text(json.dumps(recipe))
    ckpt = tmp_path / "imp" / "best.pt"
    assert (
        main(["train", "import-onnx", str(path), "--data", str(data), "--images", "16", "--out", str(ckpt)])
        == 0
    )
    assert "BatchNorm measured on 6 images" in capsys.readouterr().out
    settings = read_toml(ckpt.with_suffix(".toml"))  # the settings and the network, beside the checkpoint
    assert settings["import_onnx"] == {
        "onnx": str(path),
        "onnx_sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "data": [str(data)],
        "images": 16,
        "out": str(ckpt),
    }
    assert settings["model"]["name"] == "tiny" and TinyNetConfig(**settings["model"]["params"]) == CFG
    cfg = tmp_path / "ft.toml"
    params = "\n".join(f"{k} = {json.dumps(v)}" for k, v in CFG.to_dict().items())
    cfg.write_text(
        f'[model]\nencoder_checkpoint = "{ckpt}"\ndecoder = "checkpoint"\ndecoder_checkpoint = "{ckpt}"\n'
        f"[model.params]\n{params}\n[data]\ninput_size_wh = [64, 48]\n"
        '[train]\nepochs = 1\nbatch_size = 2\nlr = 1e-9\nseed = 12\ndevice = "cpu"\nnum_threads = 1\n'
    )
    run = tmp_path / "run"
    assert (
        main(
            ["train", "depth", "--data", str(data), "--config", str(cfg), "--out", str(run), "--no-progress"]
        )
        == 0
    )
    out = tmp_path / "m12.onnx"
    assert main(["train", "export", str(run / "best.pt"), "--out", str(out)]) == 0
    r = json.loads(out.with_suffix(".json").read_text())
    assert r["seeds"] == {"train": 12, "init_train": 11, "init_train_2": 10}
    assert r["init_from"]["file"] == str(ckpt)
    assert r["init_from"]["imported_from"]["onnx"] == str(path)
    assert r["init_from"]["init_from"]["file"] == "runs/s10/best.pt"
    # a near-zero learning rate: the fine-tuned export is still the imported network
    x = torch.rand(1, 3, 48, 64, generator=torch.Generator().manual_seed(3))
    Kx = torch.tensor([[50.0, 50.0, 31.5, 23.5]])
    import onnxruntime as ort

    a = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(
        None, {"image": x.numpy(), "intrinsics": Kx.numpy()}
    )[0]
    b = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"]).run(
        None, {"image": x.numpy(), "intrinsics": Kx.numpy()}
    )[0]
    assert np.median(np.abs(a - b) / a) < 0.05  # train-mode BatchNorm moved its running statistics a little
    assert (
        main(
            [
                "train",
                "import-onnx",
                str(tmp_path / "nope.onnx"),
                "--data",
                str(data),
                "--out",
                str(tmp_path / "x.pt"),
            ]
        )
        == 2
    )
    assert "not found" in capsys.readouterr().err and not (tmp_path / "x.pt").exists()
    sizeless = tmp_path / "sizeless.onnx"
    sizeless.write_bytes(path.read_bytes())
    sizeless.with_suffix(".json").write_text(json.dumps({"config": {"model": recipe["config"]["model"]}}))
    assert (
        main(["train", "import-onnx", str(sizeless), "--data", str(data), "--out", str(tmp_path / "x.pt")])
        == 2
    )
    assert "no input_size_wh" in capsys.readouterr().err and not (tmp_path / "x.pt").exists()
