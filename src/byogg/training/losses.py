"""Depth losses (torch): the authors' SigLoss and a multi-scale gradient-matching term in log depth.

Shapes: ``pred`` and ``gt`` (N, 1, H, W) metres; ``valid`` (N, 1, H, W) bool (ground truth to use).
"""

from __future__ import annotations

import torch

from byogg.training.config import DepthLossConfig

__all__ = ["sig_loss", "gradient_matching_loss", "DepthLossConfig", "DepthLoss"]

_EPS = 1e-3  # the authors' log offset (losses/sigloss.py)


def sig_loss(pred: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor, lam: float = 0.85) -> torch.Tensor:
    """Scale-invariant log loss (Eigen et al.; the authors' SigLoss): sqrt(Var(g) + (1 - lam) mean(g)^2).

    ``g = log(pred + 1e-3) - log(gt + 1e-3)`` over all valid pixels of the batch (as the authors'
    mmcv loss). ``lam = 0.85`` as in their builder; ``lam = 1`` is fully scale invariant.
    """
    g = torch.log(pred[valid] + _EPS) - torch.log(gt[valid] + _EPS)
    if g.numel() < 2:
        return pred.sum() * 0.0
    return torch.sqrt(torch.var(g) + (1.0 - lam) * g.mean() ** 2 + 1e-12)


def gradient_matching_loss(
    pred: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor, scales: int = 4
) -> torch.Tensor:
    """Multi-scale gradient matching in log depth (MiDaS-style), with real gradients.

    At scales k = 0..scales-1 (pixels sub-sampled with stride 2^k), the residual
    ``R = log pred - log gt`` is differenced along x and y; the loss is the mean absolute difference
    over pairs whose both pixels are valid, averaged over scales. Unlike the authors' version (which
    packs the per-scale values into a new tensor and so detaches them) every term stays in the graph.
    Being a difference of log depths, it is invariant to the global scale: it shapes edges and slopes.
    """
    r = torch.log(pred.clamp_min(_EPS)) - torch.log(gt.clamp_min(_EPS))
    r = torch.where(valid, r, torch.zeros_like(r))
    total = pred.sum() * 0.0
    used = 0
    for k in range(scales):
        s = 2**k
        rk, vk = r[..., ::s, ::s], valid[..., ::s, ::s]
        mx = vk[..., :, 1:] & vk[..., :, :-1]
        my = vk[..., 1:, :] & vk[..., :-1, :]
        n = mx.sum() + my.sum()
        if n == 0:
            continue
        gx = (rk[..., :, 1:] - rk[..., :, :-1]).abs()[mx].sum()
        gy = (rk[..., 1:, :] - rk[..., :-1, :]).abs()[my].sum()
        total = total + (gx + gy) / n
        used += 1
    return total / max(used, 1)


class DepthLoss:
    """The training loss; returns the total and its parts (floats) for logging."""

    def __init__(self, cfg: DepthLossConfig | None = None) -> None:
        self.cfg = cfg or DepthLossConfig()

    def __call__(self, pred: torch.Tensor, gt: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
        c = self.cfg
        valid = (gt > 0) & (gt <= c.max_depth_m)
        sig = sig_loss(pred, gt, valid, c.sig_lambda)
        total = c.sig_weight * sig
        parts = {"sig": float(sig.detach())}
        if c.grad_weight > 0:
            grad = gradient_matching_loss(pred, gt, valid, c.grad_scales)
            total = total + c.grad_weight * grad
            parts["grad"] = float(grad.detach())
        return total, parts
