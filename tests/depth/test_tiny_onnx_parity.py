"""Our ONNX export of the tiny network against the torch model (<= 1e-4 m), and the component against torch."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

from byogg.depth.tiny import TinyDepth, TinyDepthConfig, network_input, resize_rgb  # noqa: E402
from byogg.geometry.camera import Intrinsics  # noqa: E402
from byogg.training.export import compare_onnx, export_onnx  # noqa: E402
from byogg.training.tiny_net import TinyDepthNet, TinyNetConfig  # noqa: E402


def _random_net(seed=0, decoder_rays=False):
    torch.manual_seed(seed)
    return TinyDepthNet(
        TinyNetConfig(
            encoder_channels=(8, 12, 16, 24, 32),
            encoder_blocks=(0, 1, 1, 1, 1),
            decoder_channels=(8, 12, 16, 24),
            decoder_rays=decoder_rays,
        )
    ).eval()


@pytest.fixture(scope="module", params=[False, True], ids=["plain", "decoder_rays"])
def exported(tmp_path_factory, request, batchnorm_like_trained):
    # non-trivial BatchNorm statistics, so the folded BN is exercised
    net = batchnorm_like_trained(_random_net(decoder_rays=request.param))
    path = tmp_path_factory.mktemp("onnx") / "tiny.onnx"
    diff = export_onnx(net, path, (96, 64))
    return net, path, diff


def test_tiny_onnx_parity_export_size(exported):
    net, path, diff = exported
    assert diff <= 1e-4
    g = torch.Generator().manual_seed(3)
    x = torch.rand(2, 3, 64, 96, generator=g)
    K = torch.tensor([[80.0, 82.0, 47.5, 31.5], [60.0, 60.0, 40.0, 30.0]])
    d = compare_onnx(net, path, x, K)
    with torch.no_grad():
        scale = float(net(x, K).abs().max())
    assert scale > 0.01  # the comparison is not between two zero maps
    assert d <= 1e-4


def test_tiny_onnx_parity_other_size(exported):
    net, path, _ = exported
    x = torch.rand(1, 3, 120, 160, generator=torch.Generator().manual_seed(4))  # dynamic H, W
    K = torch.tensor([[150.0, 150.0, 79.5, 59.5]])
    assert compare_onnx(net, path, x, K) <= 1e-4


@pytest.mark.parametrize("frame_wh", [(200, 150), (80, 72)], ids=["shrink", "mixed"])
def test_tiny_component_matches_torch(exported, frame_wh):
    """The onnxruntime component (resize, intrinsics scaling, upsampling) equals torch on the same inputs.

    The reference follows the documented preprocessing without the component's helpers: OpenCV area
    resize when the frame shrinks in both axes (else bilinear), RGB / 255, intrinsics scaled about pixel
    centres (``c' = (c + 0.5) s - 0.5``), the torch network, then bilinear upsampling with
    ``torch.nn.functional.interpolate`` (half-pixel centres, as OpenCV's INTER_LINEAR).
    """
    import cv2

    net, path, _ = exported
    W, H = frame_wh
    K = Intrinsics(fx=0.6 * W, fy=0.59 * W, cx=0.495 * W, cy=0.507 * H, width_px=W, height_px=H)
    img = np.random.default_rng(5).integers(0, 255, (H, W, 3), dtype=np.uint8)
    est = TinyDepth(
        TinyDepthConfig(weights=str(path), threads=1, min_depth_m=0.0, max_depth_m=100.0, flip_average=False)
    )
    assert est.input_size_wh == (96, 64)  # from the file's metadata (the export size)
    got = est.predict_array(img, K)

    w, h = 96, 64
    interp = cv2.INTER_AREA if (w < W and h < H) else cv2.INTER_LINEAR
    small = cv2.resize(img, (w, h), interpolation=interp)
    x = torch.from_numpy(small).permute(2, 0, 1)[None].float() / 255.0
    sx, sy = w / W, h / H
    k = torch.tensor([[K.fx * sx, K.fy * sy, (K.cx + 0.5) * sx - 0.5, (K.cy + 0.5) * sy - 0.5]])
    with torch.no_grad():
        ref_small = net(x, k)
        ref = torch.nn.functional.interpolate(ref_small, size=(H, W), mode="bilinear", align_corners=False)
    ref = ref.numpy()[0, 0]
    assert got.shape == (H, W)
    assert float(ref_small.abs().max()) > 0.01  # not two zero maps
    assert np.max(np.abs(got - ref)) <= 1e-4


def test_tiny_flip_average_matches_torch(exported):
    """flip_average = the mean of torch on the frame and on its mirror (cx mirrored), mirrored back."""
    net, path, _ = exported
    w, h = 96, 64  # the export size: no resizing, only the flip differs
    K = Intrinsics(fx=70.0, fy=71.0, cx=40.0, cy=33.0, width_px=w, height_px=h)
    img = np.random.default_rng(8).integers(0, 255, (h, w, 3), dtype=np.uint8)
    cfg = dict(weights=str(path), threads=1, min_depth_m=0.0, max_depth_m=100.0)
    plain = TinyDepth(TinyDepthConfig(**cfg, flip_average=False)).predict_array(img, K)
    got = TinyDepth(TinyDepthConfig(**cfg, flip_average=True)).predict_array(img, K)
    x = torch.from_numpy(img).permute(2, 0, 1)[None].float() / 255.0
    with torch.no_grad():
        a = net(x, torch.tensor([[70.0, 71.0, 40.0, 33.0]]))[0, 0]
        b = net(torch.flip(x, dims=[3]), torch.tensor([[70.0, 71.0, (w - 1) - 40.0, 33.0]]))[0, 0]
    ref = (0.5 * (a + torch.flip(b, dims=[1]))).numpy()
    assert np.max(np.abs(got - ref)) <= 1e-4
    assert np.max(np.abs(plain - a.numpy())) <= 1e-4
    assert np.max(np.abs(got - plain)) > 1e-3  # a random net is not mirror-symmetric: the average did run


def test_tiny_preprocessing_matches_documented_recipe():
    """resize_rgb / network_input / Intrinsics.scaled equal an independent computation of the same recipe."""
    import cv2

    img = np.random.default_rng(7).integers(0, 255, (150, 200, 3), dtype=np.uint8)
    K = Intrinsics(fx=120.0, fy=118.0, cx=99.0, cy=76.0, width_px=200, height_px=150)
    # shrinking both axes: area averaging; otherwise bilinear; same size: untouched
    np.testing.assert_array_equal(
        resize_rgb(img, (96, 64)), cv2.resize(img, (96, 64), interpolation=cv2.INTER_AREA)
    )
    np.testing.assert_array_equal(
        resize_rgb(img, (96, 200)), cv2.resize(img, (96, 200), interpolation=cv2.INTER_LINEAR)
    )
    assert resize_rgb(img, (200, 150)) is img
    x, k = network_input(img[:64, :96], K.scaled(96, 64))
    assert x.shape == (1, 3, 64, 96) and x.dtype == np.float32 and k.shape == (1, 4) and k.dtype == np.float32
    np.testing.assert_allclose(x[0], img[:64, :96].transpose(2, 0, 1) / 255.0, rtol=0, atol=1e-7)
    # pixel-centre convention: the image edges (-0.5 and W - 0.5) map onto each other
    np.testing.assert_allclose(
        k[0],
        [120.0 * 0.48, 118.0 * 64 / 150, (99.0 + 0.5) * 0.48 - 0.5, (76.0 + 0.5) * 64 / 150 - 0.5],
        rtol=1e-6,
    )


def test_tiny_decoder_rays_use_the_intrinsics_in_the_decoder(batchnorm_like_trained):
    """With decoder_rays the decoder's output depends on the principal point even for a blank image."""
    net = batchnorm_like_trained(_random_net(decoder_rays=True))
    x = torch.full((1, 3, 64, 96), 0.5)
    with torch.no_grad():
        feats = net.backbone(torch.zeros(1, 5, 64, 96))
        r1 = torch.zeros(1, 2, 64, 96)
        r2 = torch.ones(1, 2, 64, 96)
        assert float((net.decode_head(feats, r1) - net.decode_head(feats, r2)).abs().max()) > 1e-3
        K1, K2 = torch.tensor([[80.0, 80.0, 47.5, 31.5]]), torch.tensor([[80.0, 80.0, 20.0, 31.5]])
        assert float((net(x, K1) - net(x, K2)).abs().max()) > 1e-4
