"""Our Depth-Anything V2 against ``transformers``' ``DepthAnythingForDepthEstimation`` with the same random weights.

The peer is a ViT-S Depth-Anything V2 config (features 64, reassemble [48, 96, 192, 384]); its random
weights are converted with our HF -> official key mapping
(:func:`byogg.depth.checkpoints.hf_depth_anything_to_official`) and loaded *strictly* into ours.
Compared: the final output (relative disparity or metric metres) at 518x518 and 476x630.

Position embeddings: transformers' DINOv2 resamples to the target size (no offset), the official
Depth-Anything V2 by ``scale_factor (n + 0.1) / 37``. At 518x518 nothing is interpolated. For
476x630 the peer's ``interpolate_pos_encoding`` is replaced by :func:`_dinov2_reference_pos`
(DINOv2's formula written here), so both sides use the official positions; the rest of the peer runs
unchanged. Default tests use 4 encoder blocks (same code path); the 12-block model is checked once (slow).
"""

import math

import pytest

torch = pytest.importorskip("torch")
transformers = pytest.importorskip("transformers")

from byogg.depth.checkpoints import hf_depth_anything_to_official, load_strict  # noqa: E402
from byogg.depth.nets import DepthAnythingV2Net  # noqa: E402

TOL = 1e-4


def _dinov2_reference_pos(pos_embed, h, w, offset=0.1):
    m = int(math.sqrt(pos_embed.shape[1] - 1))
    grid = pos_embed[:, 1:].reshape(1, m, m, -1).permute(0, 3, 1, 2)
    grid = torch.nn.functional.interpolate(
        grid, scale_factor=((h + offset) / m, (w + offset) / m), mode="bicubic", antialias=False
    )
    return torch.cat((pos_embed[:, :1], grid.permute(0, 2, 3, 1).reshape(1, h * w, -1)), dim=1)


def _peer(variant, depth, seed):
    from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation, Dinov2Config

    stages = [1, 2, 3, 4] if depth == 4 else [3, 6, 9, 12]
    bc = Dinov2Config(
        image_size=518,
        patch_size=14,
        hidden_size=384,
        num_attention_heads=6,
        num_hidden_layers=depth,
        out_indices=stages,
        reshape_hidden_states=False,
        apply_layernorm=True,
        layerscale_value=1.0,
    )
    cfg = DepthAnythingConfig(
        backbone_config=bc,
        reassemble_hidden_size=384,
        neck_hidden_sizes=[48, 96, 192, 384],
        fusion_hidden_size=64,
        depth_estimation_type=variant,
        max_depth=20 if variant == "metric" else 1,
    )
    torch.manual_seed(seed)
    peer = DepthAnythingForDepthEstimation(cfg).eval()
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():  # random values everywhere, moderate magnitudes
        for name, p in peer.named_parameters():
            r = torch.randn(p.shape, generator=g)
            if "lambda1" in name:
                p.copy_(0.3 + 0.2 * r)
            elif ("norm" in name) and name.endswith("weight"):
                p.copy_(1.0 + 0.1 * r)
            elif name.endswith("bias"):
                p.copy_(0.02 * r)
            elif "embeddings" in name and "patch" not in name:
                p.copy_(0.5 * r)
            elif p.ndim == 2:
                p.copy_(0.03 * r)
            elif p.ndim == 4:  # convolutions: unit gain (1 / sqrt(fan-in))
                p.copy_(r / math.sqrt(p[0].numel()))
        peer.head.conv3.bias.fill_(1.0)  # keep the relative (ReLU) output mostly positive
    return peer, [s - 1 for s in stages]


@pytest.fixture(scope="module", params=["relative", "metric"])
def pair(request):
    """(variant, peer, ours) with the peer's random weights loaded strictly into ours (built once per variant)."""
    variant = request.param
    peer, idx = _peer(variant, depth=4, seed=11)
    ours = DepthAnythingV2Net("vits", variant=variant, max_depth=20.0, out_indices=idx, depth=4).eval()
    load_strict(
        ours, hf_depth_anything_to_official(peer.state_dict()), path="hf", layout="official", what="ours"
    )
    return variant, peer, ours


@pytest.mark.parametrize("hw", [(518, 518), (476, 630)])
def test_depth_anything_v2_matches_transformers(pair, hw, monkeypatch):
    variant, peer, ours = pair
    h, w = hw[0] // 14, hw[1] // 14
    if hw[0] != hw[1]:
        emb = peer.backbone.embeddings
        pos = emb.position_embeddings
        monkeypatch.setattr(
            emb, "interpolate_pos_encoding", lambda e, H, W: _dinov2_reference_pos(pos, h, w), raising=False
        )
    x = torch.randn(1, 3, *hw, generator=torch.Generator().manual_seed(12))
    with torch.no_grad():
        a = ours(x)
        b = peer(pixel_values=x).predicted_depth
    assert a.shape == (1, 1, *hw) and b.shape == (1, *hw)
    diff = (a[:, 0] - b).abs().max().item()
    print(f"{variant} {hw}: max abs diff {diff:.2e}, output range {a.min().item():.3f}..{a.max().item():.3f}")
    assert (a > 0).float().mean().item() > 0.5 and a.std().item() > 1e-3  # a meaningful comparison
    assert diff <= TOL, diff


def test_key_mapping_covers_every_official_key():
    peer, idx = _peer("relative", depth=4, seed=0)
    mapped = hf_depth_anything_to_official(peer.state_dict())
    ours = DepthAnythingV2Net("vits", out_indices=idx, depth=4)
    assert set(mapped) == set(ours.state_dict())
    sd = peer.state_dict()
    (k_name,) = [
        n
        for n in sd
        if n.startswith("backbone.encoder.layer.2.") and n.endswith(("k_proj.weight", "key.weight"))
    ]
    assert torch.equal(
        mapped["pretrained.blocks.2.attn.qkv.weight"][384:768], sd[k_name]
    )  # k is the middle third


@pytest.mark.slow
def test_depth_anything_v2_full_depth_matches_transformers():
    peer, idx = _peer("metric", depth=12, seed=13)
    ours = DepthAnythingV2Net("vits", variant="metric", max_depth=20.0).eval()
    assert list(ours.out_indices) == idx
    load_strict(
        ours, hf_depth_anything_to_official(peer.state_dict()), path="hf", layout="official", what="ours"
    )
    x = torch.randn(1, 3, 518, 518, generator=torch.Generator().manual_seed(14))
    with torch.no_grad():
        diff = (ours(x)[:, 0] - peer(pixel_values=x).predicted_depth).abs().max().item()
    print(f"metric 12 blocks (518, 518): max abs diff {diff:.2e}")
    assert diff <= TOL, diff
