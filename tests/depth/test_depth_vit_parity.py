"""Our DINOv2 ViT against timm's ``vit_small_patch14_dinov2`` / ``_reg4_dinov2`` with the same random weights.

Weights go from our model (official DINOv2 names) to timm through timm's own converter
(``checkpoint_filter_fn``, the one it applies to the hub checkpoints). Compared: the normed outputs
of the tapped blocks and their class tokens (what the DPT heads consume).

Position embeddings at a non-square input: DINOv2 (no registers) interpolates with
``scale_factor = (h + 0.1) / 37, (w + 0.1) / 37`` and no antialias; timm resamples to the size with
antialias, which differs (checked below). For that case timm is built at the fixed input size and
given the position embedding pre-interpolated the DINOv2 way by :func:`_dinov2_reference_pos` (written
here from DINOv2's formula, independent of our module), so the comparison covers everything else
exactly. DINOv2 *with* registers uses ``offset 0`` + antialias = timm's rule, so the reg4 model is
compared with timm's own dynamic resampling and no help.

Reduced depth (4 blocks) keeps the default tests fast (same code path); the full 12-block ViT-S is
checked once at 518x518 (marked slow).
"""

import math

import pytest

torch = pytest.importorskip("torch")
timm = pytest.importorskip("timm")

from timm.models.vision_transformer import checkpoint_filter_fn  # noqa: E402

from byogg.depth.vit import build_dinov2_vit, dinov2_interpolate_pos_embed  # noqa: E402

TOL = 1e-4


def _randomise(model, seed):
    """Random values everywhere (norm scales, LayerScale, tokens, positions too), moderate magnitudes."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for name, p in model.named_parameters():
            r = torch.randn(p.shape, generator=g)
            if name.endswith("gamma"):
                p.copy_(0.3 + 0.2 * r)
            elif ("norm" in name) and name.endswith("weight"):
                p.copy_(1.0 + 0.1 * r)
            elif name.endswith("bias"):
                p.copy_(0.02 * r)
            elif name in ("pos_embed", "cls_token", "register_tokens", "mask_token"):
                p.copy_(0.5 * r)
            else:
                p.copy_(0.03 * r)
    return model.eval()


def _dinov2_reference_pos(pos_embed, h, w, offset=0.1):
    """DINOv2 ``interpolate_pos_encoding`` (no registers), written from its formula."""
    m = int(math.sqrt(pos_embed.shape[1] - 1))
    grid = pos_embed[:, 1:].reshape(1, m, m, -1).permute(0, 3, 1, 2)
    grid = torch.nn.functional.interpolate(
        grid, scale_factor=((h + offset) / m, (w + offset) / m), mode="bicubic", antialias=False
    )
    assert grid.shape[-2:] == (h, w)
    return torch.cat((pos_embed[:, :1], grid.permute(0, 2, 3, 1).reshape(1, h * w, -1)), dim=1)


def _pair(*, registers, depth, img_size=518, dynamic=False, seed=0):
    ours = _randomise(build_dinov2_vit("vits", num_register_tokens=registers, depth=depth), seed)
    name = "vit_small_patch14_reg4_dinov2" if registers else "vit_small_patch14_dinov2"
    peer = timm.create_model(
        name, pretrained=False, depth=depth, num_classes=0, img_size=img_size, dynamic_img_size=dynamic
    ).eval()
    sd = checkpoint_filter_fn({k: v.clone() for k, v in ours.state_dict().items()}, peer)
    return ours, peer, sd


def _compare(ours, peer, x, indices):
    n_prefix = 1 + ours.num_register_tokens
    with torch.no_grad():
        a = ours.get_intermediate_layers(x, indices, return_class_token=True, norm=True)
        b = peer.forward_intermediates(
            x,
            indices=indices,
            norm=True,
            output_fmt="NLC",
            intermediates_only=True,
            return_prefix_tokens=True,
        )
    diff = 0.0
    for (tok, cls), (ptok, pprefix) in zip(a, b, strict=True):
        assert tok.shape == ptok.shape and pprefix.shape[1] == n_prefix
        diff = max(diff, (tok - ptok).abs().max().item(), (cls - pprefix[:, 0]).abs().max().item())
    scale = max(t.abs().max().item() for t, _ in a)
    print(f"{type(peer).__name__} {tuple(x.shape[-2:])}: max abs diff {diff:.2e} (max |feature| {scale:.2f})")
    return diff, scale


def test_vit_small_matches_timm_at_518():
    ours, peer, sd = _pair(registers=0, depth=4)
    peer.load_state_dict(sd, strict=True)
    x = torch.randn(1, 3, 518, 518, generator=torch.Generator().manual_seed(1))
    diff, scale = _compare(ours, peer, x, [0, 1, 2, 3])
    assert scale > 0.5  # not a degenerate comparison
    assert diff <= TOL, diff


def test_vit_small_matches_timm_at_476x630_with_dinov2_positions():
    h, w = 476 // 14, 630 // 14
    ours, peer, sd = _pair(registers=0, depth=4, img_size=(476, 630))
    sd["pos_embed"] = _dinov2_reference_pos(ours.pos_embed.detach(), h, w)
    peer.load_state_dict(sd, strict=True)
    x = torch.randn(1, 3, 476, 630, generator=torch.Generator().manual_seed(2))
    diff, scale = _compare(ours, peer, x, [0, 1, 2, 3])
    assert scale > 0.5
    assert diff <= TOL, diff
    # our interpolation is DINOv2's ...
    ref = _dinov2_reference_pos(ours.pos_embed.detach(), h, w)
    assert (ours.interpolate_pos_encoding(h, w).detach() - ref).abs().max().item() == 0.0
    # ... and timm's own resampling is not (the reason for the pre-interpolation above)
    from timm.layers import resample_abs_pos_embed

    timm_pos = resample_abs_pos_embed(ours.pos_embed.detach(), (h, w), old_size=(37, 37), num_prefix_tokens=1)
    assert (timm_pos - ref).abs().max().item() > 1e-3


@pytest.mark.parametrize("hw", [(518, 518), (476, 630)])
def test_vit_small_reg4_matches_timm_dynamic(hw):
    ours, peer, sd = _pair(registers=4, depth=4, dynamic=True, seed=3)
    peer.load_state_dict(sd, strict=True)
    x = torch.randn(1, 3, *hw, generator=torch.Generator().manual_seed(4))
    diff, scale = _compare(ours, peer, x, [0, 1, 2, 3])
    assert scale > 0.5
    assert diff <= TOL, diff


def test_interpolation_settings_follow_the_hub():
    plain = build_dinov2_vit("vits", depth=1)
    reg = build_dinov2_vit("vits", num_register_tokens=4, depth=1)
    assert (plain.interpolate_offset, plain.interpolate_antialias) == (0.1, False)
    assert (reg.interpolate_offset, reg.interpolate_antialias) == (0.0, True)
    pe = torch.randn(1, 1 + 37 * 37, 8)
    assert dinov2_interpolate_pos_embed(pe, 37, 37) is pe  # nothing interpolated at 518x518


@pytest.mark.slow
def test_vit_small_full_depth_matches_timm_at_518():
    ours, peer, sd = _pair(registers=0, depth=12, seed=5)
    peer.load_state_dict(sd, strict=True)
    x = torch.randn(1, 3, 518, 518, generator=torch.Generator().manual_seed(6))
    diff, scale = _compare(ours, peer, x, [2, 5, 8, 11])
    assert scale > 0.5
    assert diff <= TOL, diff


def test_vit_giant_swiglu_matches_timm():
    """ViT-g's fused SwiGLU (official ``mlp.w12``/``w3``, timm ``fc1``/``fc2``): one block, 56x84 input."""
    ours = _randomise(build_dinov2_vit("vitg", depth=1), 7)
    assert tuple(ours.blocks[0].mlp.w12.weight.shape) == (2 * 4096, 1536)
    peer = timm.create_model(
        "vit_giant_patch14_dinov2", pretrained=False, depth=1, num_classes=0, img_size=(56, 84)
    ).eval()
    sd = checkpoint_filter_fn({k: v.clone() for k, v in ours.state_dict().items()}, peer)
    sd["pos_embed"] = _dinov2_reference_pos(ours.pos_embed.detach(), 4, 6)
    peer.load_state_dict(sd, strict=True)
    x = torch.randn(1, 3, 56, 84, generator=torch.Generator().manual_seed(8))
    diff, scale = _compare(ours, peer, x, [0])
    assert scale > 0.5
    assert diff <= TOL, diff
