"""One trainer for both model families: `dinov2_dpt` (the other helper's port) trains through the same loop."""

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
nets = pytest.importorskip("byogg.depth.nets")

from byogg.geometry.camera import Intrinsics  # noqa: E402
from byogg.io.calibration import write_intrinsics  # noqa: E402
from byogg.io.images import write_depth_png, write_rgb  # noqa: E402
from byogg.training.config import train_config_from_dict  # noqa: E402
from byogg.training.models import build_model, read_state_dict  # noqa: E402
from byogg.training.train import train_depth  # noqa: E402

PARAMS = {"encoder": "vits", "depth": 4, "out_indices": [0, 1, 2, 3]}


def _data(root: Path) -> Path:
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    rng = np.random.default_rng(0)
    for i in range(4):
        write_rgb(root / "rgb" / f"{i}.png", rng.integers(0, 255, (96, 128, 3), dtype=np.uint8))
        write_depth_png(root / "depth" / f"{i}.png", np.full((96, 128), 0.4 + 0.1 * i))
    write_intrinsics(
        root / "intrinsics.txt", Intrinsics(fx=120.0, fy=120.0, cx=63.5, cy=47.5, width_px=128, height_px=96)
    )
    return root


def _cfg(**model):
    return train_config_from_dict(
        {
            "model": {"name": "dinov2_dpt", "params": PARAMS, **model},
            "data": {"input_size_wh": [128, 96]},
            "train": {"epochs": 1, "batch_size": 2, "device": "cpu", "num_threads": 1, "warmup_steps": 1},
        }
    )


@pytest.mark.slow
def test_dinov2_dpt_trains_with_frozen_encoder_and_checkpoint_decoder(tmp_path):
    data = _data(tmp_path / "d")
    run = tmp_path / "a"
    res = train_depth(_cfg(), run, data=data, progress=False)
    assert res["epochs_done"] == 1 and res["onnx"] is None  # only `tiny` exports to the embedded format
    sd = read_state_dict(run / "best.pt")
    assert all(k.startswith(("backbone.", "decode_head.")) for k in sd)  # the authors' key layout
    cfg = _cfg(
        encoder="frozen",
        encoder_checkpoint=str(run / "best.pt"),
        decoder="checkpoint",
        decoder_checkpoint=str(run / "best.pt"),
    )
    model, _ = build_model(cfg.model)
    torch.testing.assert_close(
        model.decode_head.state_dict(), {k[12:]: v for k, v in sd.items() if k.startswith("decode_head.")}
    )
    before = {k: v.clone() for k, v in model.backbone.state_dict().items()}
    train_depth(cfg, tmp_path / "b", data=data, progress=False)
    after = read_state_dict(tmp_path / "b" / "last.pt")
    for k, v in before.items():
        torch.testing.assert_close(after[f"backbone.{k}"], v)
    assert any(not torch.equal(after[k], sd[k]) for k in sd if k.startswith("decode_head."))
