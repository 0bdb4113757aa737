"""Checkpoint layouts (strict loading, one-line errors), preprocessing, and the registered torch depth models.

The official key sets are written out here from the published layouts (learned-models.md §C.1,
the authors' ``build_dinov2_depther``), independently of the modules under test.
"""

import subprocess
import sys

import cv2
import numpy as np
import pytest

torch = pytest.importorskip("torch")

from byogg.depth import DEPTH, DepthEstimator  # noqa: E402
from byogg.depth.checkpoints import (  # noqa: E402
    dinov2_dpt_checkpoint_dict,
    load_dinov2_backbone_weights,
)
from byogg.depth.depth_anything_v2 import (  # noqa: E402
    depth_anything_v2_input_size,
    preprocess_depth_anything_v2,
)
from byogg.depth.dinov2_dpt import preprocess_dinov2_dpt  # noqa: E402
from byogg.errors import ConfigError, InputError, WeightsError  # noqa: E402
from byogg.geometry.camera import Intrinsics  # noqa: E402
from byogg.types import DepthMap, RgbFrame  # noqa: E402

D = 384  # ViT-S


def _vit_spec(prefix, *, patch=14, blocks=12, registers=0, mask_token=True):
    s = {f"{prefix}cls_token": (1, 1, D), f"{prefix}pos_embed": (1, 1370, D)}
    if mask_token:
        s[f"{prefix}mask_token"] = (1, D)
    if registers:
        s[f"{prefix}register_tokens"] = (1, registers, D)
    s[f"{prefix}patch_embed.proj.weight"] = (D, 3, patch, patch)
    s[f"{prefix}patch_embed.proj.bias"] = (D,)
    for i in range(blocks):
        b = f"{prefix}blocks.{i}."
        for n in ("norm1", "norm2"):
            s[b + n + ".weight"] = s[b + n + ".bias"] = (D,)
        s[b + "attn.qkv.weight"], s[b + "attn.qkv.bias"] = (3 * D, D), (3 * D,)
        s[b + "attn.proj.weight"], s[b + "attn.proj.bias"] = (D, D), (D,)
        s[b + "ls1.gamma"] = s[b + "ls2.gamma"] = (D,)
        s[b + "mlp.fc1.weight"], s[b + "mlp.fc1.bias"] = (4 * D, D), (4 * D,)
        s[b + "mlp.fc2.weight"], s[b + "mlp.fc2.bias"] = (D, 4 * D), (D,)
    s[f"{prefix}norm.weight"] = s[f"{prefix}norm.bias"] = (D,)
    return s


def _resize_spec(p, oc):
    return {
        f"{p}resize_layers.0.weight": (oc[0], oc[0], 4, 4),
        f"{p}resize_layers.0.bias": (oc[0],),
        f"{p}resize_layers.1.weight": (oc[1], oc[1], 2, 2),
        f"{p}resize_layers.1.bias": (oc[1],),
        f"{p}resize_layers.3.weight": (oc[3], oc[3], 3, 3),
        f"{p}resize_layers.3.bias": (oc[3],),
    }


def _da_v2_vits_spec():
    """Depth-Anything V2 ViT-S (depth_anything_v2_vits.pth / metric_*_vits.pth): features 64."""
    oc, f = (48, 96, 192, 384), 64
    s = _vit_spec("pretrained.")
    h = "depth_head."
    for i, c in enumerate(oc):
        s[f"{h}projects.{i}.weight"], s[f"{h}projects.{i}.bias"] = (c, D, 1, 1), (c,)
        s[f"{h}scratch.layer{i + 1}_rn.weight"] = (f, c, 3, 3)
    s.update(_resize_spec(h, oc))
    for r in range(1, 5):
        b = f"{h}scratch.refinenet{r}."
        s[b + "out_conv.weight"], s[b + "out_conv.bias"] = (f, f, 1, 1), (f,)
        for u in (1, 2):
            for c in (1, 2):
                s[f"{b}resConfUnit{u}.conv{c}.weight"], s[f"{b}resConfUnit{u}.conv{c}.bias"] = (
                    (f, f, 3, 3),
                    (f,),
                )
    s[h + "scratch.output_conv1.weight"], s[h + "scratch.output_conv1.bias"] = (32, 64, 3, 3), (32,)
    s[h + "scratch.output_conv2.0.weight"], s[h + "scratch.output_conv2.0.bias"] = (32, 32, 3, 3), (32,)
    s[h + "scratch.output_conv2.2.weight"], s[h + "scratch.output_conv2.2.bias"] = (1, 32, 1, 1), (1,)
    return s


def _authors_spec():
    """The authors' DepthEncoderDecoder (ViT-S, 16-px patches, DINOv2 DPT head with 256 channels)."""
    oc, c = (48, 96, 192, 384), 256
    s = _vit_spec("backbone.", patch=16)
    h = "decode_head."
    for i, ch in enumerate(oc):
        s[f"{h}reassemble_blocks.projects.{i}.conv.weight"] = (ch, D, 1, 1)
        s[f"{h}reassemble_blocks.projects.{i}.conv.bias"] = (ch,)
        s[f"{h}reassemble_blocks.readout_projects.{i}.0.weight"] = (D, 2 * D)
        s[f"{h}reassemble_blocks.readout_projects.{i}.0.bias"] = (D,)
        s[f"{h}convs.{i}.conv.weight"] = (c, ch, 3, 3)
        s[f"{h}fusion_blocks.{i}.project.conv.weight"], s[f"{h}fusion_blocks.{i}.project.conv.bias"] = (
            (c, c, 1, 1),
            (c,),
        )
        for u in (1, 2) if i else (2,):
            for k in (1, 2):
                s[f"{h}fusion_blocks.{i}.res_conv_unit{u}.conv{k}.conv.weight"] = (c, c, 3, 3)
    s.update(_resize_spec(f"{h}reassemble_blocks.", oc))
    s[h + "project.conv.weight"], s[h + "project.conv.bias"] = (c, c, 3, 3), (c,)
    for i, (o, n, k) in {0: (128, c, 3), 2: (32, 128, 3), 4: (1, 32, 1)}.items():
        s[f"{h}conv_depth.head.{i}.weight"], s[f"{h}conv_depth.head.{i}.bias"] = (o, n, k, k), (o,)
    return s


def _random_sd(spec, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {k: 0.02 * torch.randn(shape, generator=g) for k, shape in spec.items()}


def _frame(h=48, w=64, seed=0):
    rng = np.random.default_rng(seed)
    K = Intrinsics(fx=60.0, fy=60.0, cx=w / 2 - 0.5, cy=h / 2 - 0.5, width_px=w, height_px=h)
    return RgbFrame(
        image_rgb_u8=rng.integers(0, 256, (h, w, 3), dtype=np.uint8), intrinsics=K, timestamp_s=0.0
    )


def _one_line(exc):
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


# ------------------------------------------------------------------ official layouts load strictly


def test_depth_anything_v2_official_layout_loads_strictly(tmp_path):
    spec = _da_v2_vits_spec()
    sd = _random_sd(spec)
    path = tmp_path / "depth_anything_v2_metric_hypersim_vits.pth"
    torch.save(sd, path)
    est = DEPTH.create("depth_anything_v2", weights=str(path), device="cpu", input_size=28)
    own = est.net.state_dict()
    assert {k: tuple(v.shape) for k, v in own.items()} == spec
    assert all(torch.equal(own[k], sd[k]) for k in spec)
    out = est.predict(_frame(24, 32))
    assert isinstance(out, DepthMap) and out.depth_m.shape == (24, 32)
    assert 0 < out.valid_fraction and float(out.depth_m.max()) < 20.0  # sigmoid x 20


def test_authors_layout_round_trip(tmp_path):
    spec = _authors_spec()
    src = DEPTH.create("dinov2_dpt", random_weights=True, seed=3, device="cpu", input_hw=(96, 128))
    assert {k: tuple(v.shape) for k, v in src.net.state_dict().items()} == spec
    with torch.no_grad():
        src.net.decode_head.conv_depth.head[4].bias.fill_(1.0)  # a depth inside (0, 2) m
    path = tmp_path / "best_bbsmall_semisphere_free_encoder_rand_decoder.pt"
    torch.save(dinov2_dpt_checkpoint_dict(src.net, epoch=7), path)
    loaded = DEPTH.create("dinov2_dpt", weights=str(path), device="cpu", input_hw=(96, 128))
    f = _frame(48, 64)
    a, b = src.predict(f), loaded.predict(f)
    assert a.depth_m.shape == (48, 64) and a.valid_fraction > 0.5
    np.testing.assert_array_equal(a.depth_m, b.depth_m)
    # the other wrappers are accepted too
    from byogg.depth.checkpoints import unwrap_state_dict

    sd = src.net.state_dict()
    for wrapped in ({"model": {"state_dict": sd}}, {"state_dict": sd}, sd):
        assert unwrap_state_dict(wrapped, path="x", layout="y").keys() == sd.keys()
    with pytest.raises(WeightsError, match="no state dict found"):
        unwrap_state_dict({"optimizer": {}}, path="x", layout="y")


# ------------------------------------------------------------------ errors


def test_wrong_layout_is_one_line_weights_error(tmp_path):
    path = tmp_path / "da.pth"
    torch.save(_random_sd(_da_v2_vits_spec()), path)
    with pytest.raises(WeightsError) as exc:
        DEPTH.create("dinov2_dpt", weights=str(path), device="cpu")
    msg = _one_line(exc)
    assert str(path) in msg
    n_own = len(_authors_spec())
    assert f"{n_own} missing keys (backbone.cls_token, backbone.pos_embed, backbone.mask_token, ...)" in msg
    assert (
        "239 unexpected keys (pretrained.cls_token, pretrained.pos_embed, pretrained.mask_token, ...)" in msg
    )
    assert "expected the BYOGG authors' layout" in msg


def test_shape_mismatch_is_reported(tmp_path):
    sd = _random_sd(_authors_spec())
    sd["backbone.patch_embed.proj.weight"] = torch.zeros(D, 3, 14, 14)  # a 14-px kernel, not resampled
    del sd["decode_head.project.conv.bias"]
    path = tmp_path / "bad.pt"
    torch.save({"model.state_dict": sd}, path)
    with pytest.raises(WeightsError) as exc:
        DEPTH.create("dinov2_dpt", weights=str(path), device="cpu")
    msg = _one_line(exc)
    assert "1 missing keys (decode_head.project.conv.bias)" in msg
    assert (
        "1 shape mismatches, file vs model (backbone.patch_embed.proj.weight (384, 3, 14, 14) vs (384, 3, 16, 16))"
        in msg
    )
    assert "unexpected" not in msg


@pytest.mark.parametrize("name", ["dinov2_dpt", "depth_anything_v2"])
def test_missing_or_unreadable_weights(tmp_path, name):
    with pytest.raises(WeightsError) as exc:
        DEPTH.create(name, weights=str(tmp_path / "nope.pth"), device="cpu")
    msg = _one_line(exc)
    assert msg.startswith(f"weights file not found: {tmp_path / 'nope.pth'}; expected ")
    assert "official weights: " in msg
    with pytest.raises(WeightsError, match=r"weights file not found: \(none given\)"):
        DEPTH.create(name, device="cpu")
    (tmp_path / "junk.pth").write_bytes(b"not a checkpoint")
    with pytest.raises(WeightsError) as exc:
        DEPTH.create(name, weights=str(tmp_path / "junk.pth"), device="cpu")
    assert "cannot be read as a checkpoint" in _one_line(exc)


def test_bad_images_and_configs():
    est = DEPTH.create("dinov2_dpt", random_weights=True, device="cpu", input_hw=(96, 128))
    for bad in (
        np.zeros((48, 64), np.uint8),
        np.zeros((48, 64, 3), np.float32),
        np.zeros((48, 64, 4), np.uint8),
    ):
        with pytest.raises(InputError) as exc:
            est.predict_image(bad)
        assert "expected an (H, W, 3) uint8 RGB image" in _one_line(exc)
    with pytest.raises(InputError) as exc:
        est.predict(_frame(48, 48))  # square frame, 4:3 network
    assert "does not match the network input 128x96" in _one_line(exc)
    with pytest.raises(ConfigError, match="input_hw"):
        DEPTH.create("dinov2_dpt", input_hw=(100, 128))
    with pytest.raises(ConfigError, match="variant"):
        DEPTH.create("depth_anything_v2", variant="disparity")
    with pytest.raises(ConfigError, match="device"):
        DEPTH.create("depth_anything_v2", device="gpu")


# ------------------------------------------------------------------ backbone initialisation


def test_dinov2_hub_backbone_resampled_to_16px(tmp_path):
    from byogg.depth.vit import build_dinov2_vit

    sd = _random_sd(_vit_spec("", blocks=2), seed=5)
    torch.save(sd, tmp_path / "dinov2_vits14_pretrain.pth")
    vit = build_dinov2_vit("vits", patch_size=16, depth=2)
    load_dinov2_backbone_weights(vit, tmp_path / "dinov2_vits14_pretrain.pth")
    w = torch.nn.functional.interpolate(
        sd["patch_embed.proj.weight"], (16, 16), mode="bicubic", align_corners=False
    )
    assert torch.equal(vit.patch_embed.proj.weight.detach(), w)
    assert torch.equal(vit.pos_embed.detach(), sd["pos_embed"])
    # the encoder of a Depth-Anything checkpoint (how the authors initialised theirs) loads the same way
    torch.save(
        {"pretrained." + k: v for k, v in sd.items()} | {"depth_head.x.weight": torch.zeros(1)},
        tmp_path / "da.pth",
    )
    load_dinov2_backbone_weights(build_dinov2_vit("vits", patch_size=16, depth=2), tmp_path / "da.pth")


def test_timm_reg4_backbone_loads():
    timm = pytest.importorskip("timm")
    from timm.models.vision_transformer import checkpoint_filter_fn

    from byogg.depth.checkpoints import timm_to_dinov2
    from byogg.depth.vit import build_dinov2_vit

    ours = build_dinov2_vit("vits", num_register_tokens=4, depth=1).eval()
    peer = timm.create_model("vit_small_patch14_reg4_dinov2", pretrained=False, depth=1, num_classes=0)
    peer.load_state_dict(checkpoint_filter_fn(dict(ours.state_dict()), peer))
    back = build_dinov2_vit("vits", num_register_tokens=4, depth=1).eval()
    back.load_state_dict(timm_to_dinov2(peer.state_dict(), mask_token_dim=D), strict=True)
    x = torch.randn(1, 3, 56, 84)
    with torch.no_grad():
        assert (back(x) - ours(x)).abs().max().item() < 1e-5


# ------------------------------------------------------------------ preprocessing and predict


def test_authors_normalisation_matches_torchvision_order():
    img = np.random.default_rng(1).integers(0, 256, (8, 12, 3), dtype=np.uint8)
    t = torch.from_numpy(img).permute(2, 0, 1).float().div(255) * 255.0
    ref = (t - torch.tensor([123.675, 116.28, 103.53])[:, None, None]) / torch.tensor(
        [58.395, 57.12, 57.375]
    )[:, None, None]
    np.testing.assert_allclose(preprocess_dinov2_dpt(img)[0], ref.numpy(), rtol=0, atol=1e-6)


def test_depth_anything_v2_preprocessing():
    assert depth_anything_v2_input_size(480, 640) == (518, 686)
    assert depth_anything_v2_input_size(518, 518) == (518, 518)
    assert depth_anything_v2_input_size(720, 1280) == (518, 924)
    rgb = np.random.default_rng(2).integers(0, 256, (48, 64, 3), dtype=np.uint8)
    x = preprocess_depth_anything_v2(rgb, 56)
    assert x.shape == (1, 3, 56, 70) and x.dtype == np.float32
    # the official path starts from a BGR image: cvtColor(BGR2RGB) / 255, INTER_CUBIC, ImageNet stats
    raw = cv2.cvtColor(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), cv2.COLOR_BGR2RGB) / 255.0
    ref = (cv2.resize(raw, (70, 56), interpolation=cv2.INTER_CUBIC) - [0.485, 0.456, 0.406]) / [
        0.229,
        0.224,
        0.225,
    ]
    np.testing.assert_array_equal(x[0], ref.transpose(2, 0, 1).astype(np.float32))


def test_dinov2_dpt_create_and_predict_on_small_frames():
    f = _frame(48, 64)
    est = DEPTH.create("dinov2_dpt", random_weights=True, device="cpu", input_hw=(96, 128))
    assert isinstance(est, DepthEstimator)
    with torch.no_grad():
        est.net.decode_head.conv_depth.head[4].bias.fill_(1.0)
    d = est.predict(f)
    assert d.depth_m.shape == (48, 64) and d.intrinsics == f.intrinsics and d.valid_fraction > 0.5
    assert float(d.depth_m.max()) < 2.0 and np.all(d.depth_m[~d.valid_mask] == 0)
    # frames of the network's own size are not resized
    assert est.predict(_frame(96, 128)).depth_m.shape == (96, 128)


def test_depth_anything_v2_relative_needs_an_alignment():
    f = _frame(48, 64)
    rel = DEPTH.create(
        "depth_anything_v2", random_weights=True, variant="relative", device="cpu", input_size=28
    )
    with pytest.raises(ConfigError) as exc:
        rel.predict(f)
    assert "predicts affine-invariant disparity, not metres" in _one_line(exc)
    disp = rel.predict_raw(f.image_rgb_u8)
    assert disp.shape == (48, 64) and disp.dtype == np.float32
    aligned = DEPTH.create(
        "depth_anything_v2",
        random_weights=True,
        variant="relative",
        device="cpu",
        input_size=28,
        disparity_scale=2.0,
        disparity_shift=0.5,
    )
    d = aligned.predict(f)
    ok = d.valid_mask
    np.testing.assert_allclose(d.depth_m[ok], 1.0 / (2.0 * disp[ok] + 0.5), rtol=1e-5)  # same seed, same net
    assert ok.mean() > 0.5


def test_depth_anything_v2_metric_predict():
    f = _frame(48, 64)
    met = DEPTH.create("depth_anything_v2", random_weights=True, device="cpu", input_size=28).predict(f)
    assert met.depth_m.shape == (48, 64) and met.valid_fraction > 0


def test_core_import_does_not_import_torch():
    code = "import sys, byogg.depth as d; assert 'torch' not in sys.modules, 'torch imported'; print(d.DEPTH.names())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "dinov2_dpt" in out and "depth_anything_v2" in out


def test_dinov2_dpt_with_registers_and_unclamped_output():
    from byogg.depth.nets import Dinov2DPTNet

    net = Dinov2DPTNet(num_register_tokens=4, depth=4, out_indices=(0, 1, 2, 3)).eval()
    with torch.no_grad():
        net.decode_head.conv_depth.head[4].bias.fill_(5.0)  # above the 2 m maximum
        x = torch.randn(1, 3, 64, 96)
        raw, out = net(x, clamp=False), net(x)
    assert out.shape == (1, 1, 64, 96) and float(raw.max()) > 2.0
    assert float(out.max()) == 2.0 and float(out.min()) >= 0.0
