import math

import pytest

torch = pytest.importorskip("torch")

from byogg.errors import ConfigError  # noqa: E402
from byogg.training.losses import DepthLoss, DepthLossConfig, gradient_matching_loss, sig_loss  # noqa: E402


def _maps(seed=0, shape=(2, 1, 24, 32)):
    g = torch.Generator().manual_seed(seed)
    gt = 0.3 + 1.5 * torch.rand(shape, generator=g, dtype=torch.float64)
    return gt, torch.ones(shape, dtype=torch.bool)


def test_sig_loss_hand_computed():
    gt, valid = _maps()
    assert float(sig_loss(gt.clone(), gt, valid)) == pytest.approx(0.0, abs=1e-5)
    # pred = 2 gt: g is (almost) the constant log 2, so the loss is sqrt(1 - lambda) * log 2
    pred = 2 * gt + 1e-3  # log(pred + eps) - log(gt + eps) = log 2 exactly
    assert float(sig_loss(pred, gt, valid, lam=0.85)) == pytest.approx(
        math.sqrt(0.15) * math.log(2), rel=1e-6
    )
    assert float(sig_loss(pred, gt, valid, lam=1.0)) == pytest.approx(0.0, abs=1e-5)


def test_sig_loss_ignores_invalid():
    gt, valid = _maps()
    pred = gt.clone()
    valid[..., :5] = False
    pred[..., :5] = 10.0
    assert float(sig_loss(pred, gt, valid)) == pytest.approx(0.0, abs=1e-5)


def test_gradient_matching_scale_invariant_and_zero_on_truth():
    gt, valid = _maps(1)
    assert float(gradient_matching_loss(gt.clone(), gt, valid)) == pytest.approx(0.0, abs=1e-9)
    assert float(gradient_matching_loss(3.0 * gt, gt, valid)) == pytest.approx(0.0, abs=1e-9)
    noisy = gt * (
        1 + 0.1 * torch.rand(gt.shape, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    )
    assert float(gradient_matching_loss(noisy, gt, valid)) > 0.01


def test_gradient_matching_hand_computed():
    gt = torch.ones(1, 1, 1, 3, dtype=torch.float64)
    pred = torch.tensor([[[[1.0, math.e, 1.0]]]], dtype=torch.float64)  # log residual 0, 1, 0
    valid = torch.ones_like(gt, dtype=torch.bool)
    # scale 0: x-differences |1| + |-1| over 2 pairs, no y pairs -> 1.0; scale 1: pixels 0, 2 -> diff 0 -> 0
    assert float(gradient_matching_loss(pred, gt, valid, scales=2)) == pytest.approx(0.5)


def test_gradient_matching_has_gradients():
    """Unlike the authors' GradientLoss (detached), ours gives a non-zero gradient w.r.t. the prediction."""
    gt, valid = _maps(3)
    pred = gt * (
        1 + 0.2 * torch.rand(gt.shape, generator=torch.Generator().manual_seed(4), dtype=torch.float64)
    )
    pred.requires_grad_(True)
    loss = gradient_matching_loss(pred, gt, valid)
    assert loss.requires_grad
    loss.backward()
    assert pred.grad is not None
    assert torch.isfinite(pred.grad).all()
    assert float(pred.grad.abs().sum()) > 0
    assert float((pred.grad != 0).double().mean()) > 0.5


def test_depth_loss_total_and_parts():
    gt, _ = _maps(5)
    gt[0, 0, 0, 0] = 0.0  # no value
    gt[0, 0, 0, 1] = 4.0  # beyond max_depth_m
    pred = (1.2 * gt).clamp_min(0.1).requires_grad_(True)
    loss, parts = DepthLoss(DepthLossConfig(grad_weight=0.5))(pred, gt)
    assert set(parts) == {"sig", "grad"}
    assert float(loss.detach()) == pytest.approx(parts["sig"] + 0.5 * parts["grad"], rel=1e-6)
    loss.backward()
    assert pred.grad[0, 0, 0, 0] == 0 and pred.grad[0, 0, 0, 1] == 0
    with pytest.raises(ConfigError, match="sig_lambda"):
        DepthLossConfig(sig_lambda=1.5)
