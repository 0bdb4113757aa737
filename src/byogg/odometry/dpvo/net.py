"""DPVO's network (Teed, Lipson, Deng, NeurIPS 2023) in plain PyTorch: the patch encoders and the update operator.

The module tree reproduces the reference's attribute names one to one, so that the official
``dpvo.pth`` loads with ``strict=True`` (see :mod:`byogg.odometry.dpvo.weights`):

* ``patchify.fnet`` / ``patchify.inet``: two stride-4 residual CNNs (``BasicEncoder4``): a 7x7/2
  conv (3 -> 32), norm, ReLU; ``layer1`` = two residual blocks at 32 channels; ``layer2`` = two
  at 64 (the first strided, with a 1x1 ``downsample``); a 1x1 ``conv2`` to 128 (``fnet``, instance
  norm without parameters: matching features) or 384 (``inet``, no norm: context). Both outputs
  are divided by 4.
* ``update``: ``corr`` (882 -> 384 MLP with a LayerNorm), ``norm``, ``c1`` / ``c2`` (messages from
  the previous / next edge of the same patch), ``agg_kk`` / ``agg_ij`` (soft aggregation over the
  edges of a patch / of a frame pair), ``gru`` (LayerNorm, gated residual, LayerNorm, gated
  residual), heads ``d`` (flow correction, 2) and ``w`` (confidence, 2, sigmoid).

The reference's gradient clipping layers (identity in the forward pass) are kept as identity
modules so that the parameter indices (``d.1``, ``w.1``) are the same. Soft aggregation uses
``scatter_reduce`` / ``index_add`` instead of torch-scatter. Shapes: ``E`` edges, batch 1.
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["DIM", "ResidualBlock", "Encoder4", "Patchifier", "SoftAgg", "GatedResidual", "Update", "DPVONet",
           "edge_neighbours", "normalise_image"]

DIM = 384
"""Width of the context features and of the update operator's hidden state."""

_ENC = 32


def normalise_image(image_bgr_u8: torch.Tensor) -> torch.Tensor:
    """DPVO's input scaling ``2 * (img / 255) - 0.5`` of a (..., 3, H, W) BGR image (float32)."""
    return 2.0 * (image_bgr_u8.float() / 255.0) - 0.5


def _norm(kind: str, channels: int) -> nn.Module:
    if kind == "instance":
        return nn.InstanceNorm2d(channels)
    return nn.Sequential()


class ResidualBlock(nn.Module):
    """Two 3x3 convs with norm and ReLU, plus the (1x1, strided) shortcut when ``stride > 1``."""

    def __init__(self, cin: int, cout: int, norm: str, stride: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, kernel_size=3, padding=1, stride=stride)
        self.conv2 = nn.Conv2d(cout, cout, kernel_size=3, padding=1)
        self.relu = nn.ReLU(inplace=True)
        self.norm1 = _norm(norm, cout)
        self.norm2 = _norm(norm, cout)
        self.downsample: nn.Module | None = None
        if stride != 1:
            self.norm3 = _norm(norm, cout)
            self.downsample = nn.Sequential(nn.Conv2d(cin, cout, kernel_size=1, stride=stride), self.norm3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.relu(self.norm1(self.conv1(x)))
        y = self.relu(self.norm2(self.conv2(y)))
        if self.downsample is not None:
            x = self.downsample(x)
        return self.relu(x + y)


class Encoder4(nn.Module):
    """Stride-4 feature encoder (the reference's ``BasicEncoder4``): (B, 3, H, W) -> (B, out, H/4, W/4)."""

    def __init__(self, out_dim: int, norm: str) -> None:
        super().__init__()
        self.norm1 = _norm(norm, _ENC)
        self.conv1 = nn.Conv2d(3, _ENC, kernel_size=7, stride=2, padding=3)
        self.relu1 = nn.ReLU(inplace=True)
        self.layer1 = nn.Sequential(ResidualBlock(_ENC, _ENC, norm, 1), ResidualBlock(_ENC, _ENC, norm, 1))
        self.layer2 = nn.Sequential(ResidualBlock(_ENC, 2 * _ENC, norm, 2), ResidualBlock(2 * _ENC, 2 * _ENC, norm, 1))
        self.conv2 = nn.Conv2d(2 * _ENC, out_dim, kernel_size=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.relu1(self.norm1(self.conv1(x)))
        return self.conv2(self.layer2(self.layer1(x)))


class Patchifier(nn.Module):
    """The two encoders; ``forward`` gives the matching (128) and context (384) maps at 1/4 resolution."""

    def __init__(self) -> None:
        super().__init__()
        self.fnet = Encoder4(128, "instance")
        self.inet = Encoder4(DIM, "none")

    def forward(self, image: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, 3, H, W) normalised image -> fmap (B, 128, H/4, W/4), imap (B, 384, H/4, W/4)."""
        return self.fnet(image) / 4.0, self.inet(image) / 4.0


class GatedResidual(nn.Module):
    """``x + sigmoid(gate(x)) * res(x)`` (the reference's ``GatedResidual``)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.gate = nn.Sequential(nn.Linear(dim, dim), nn.Sigmoid())
        self.res = nn.Sequential(nn.Linear(dim, dim), nn.ReLU(inplace=True), nn.Linear(dim, dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.gate(x) * self.res(x)


class SoftAgg(nn.Module):
    """Soft aggregation over groups of edges: ``h(sum_g softmax_g(g(x)) * f(x))``, broadcast back to the edges."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.f = nn.Linear(dim, dim)
        self.g = nn.Linear(dim, dim)
        self.h = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor, group: torch.Tensor) -> torch.Tensor:
        """x: (1, E, D); group: (E,) integer labels -> (1, E, D)."""
        _, inv = torch.unique(group, return_inverse=True)
        n = int(inv.max()) + 1 if inv.numel() else 0
        logits = self.g(x)[0]
        idx = inv[:, None].expand_as(logits)
        gmax = torch.full((n, logits.shape[1]), float("-inf"), dtype=logits.dtype, device=logits.device)
        gmax = gmax.scatter_reduce(0, idx, logits, reduce="amax", include_self=True)
        e = torch.exp(logits - gmax[inv])
        den = torch.zeros_like(gmax).index_add_(0, inv, e)
        w = e / den[inv]
        y = torch.zeros_like(gmax).index_add_(0, inv, self.f(x)[0] * w)
        return self.h(y)[inv][None]


class _Identity(nn.Module):
    """Stands for the reference's gradient clipping (identity in the forward pass, no parameters)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x


def edge_neighbours(kk: torch.Tensor, jj: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """For each edge, the previous and next edge of the same patch ``kk`` ordered by target frame ``jj``.

    Ties keep the edges' order (the reference's stable sort). -1 where there is none. (E,) each.
    """
    E = kk.numel()
    if E == 0:
        return kk.clone(), kk.clone()
    key = kk * (int(jj.max()) + 1) + jj
    order = torch.sort(key, stable=True).indices
    ks = kk[order]
    same_prev = torch.zeros(E, dtype=torch.bool, device=kk.device)
    same_prev[1:] = ks[1:] == ks[:-1]
    prev_sorted = torch.where(same_prev, torch.roll(order, 1), torch.full_like(order, -1))
    same_next = torch.zeros(E, dtype=torch.bool, device=kk.device)
    same_next[:-1] = same_prev[1:]
    next_sorted = torch.where(same_next, torch.roll(order, -1), torch.full_like(order, -1))
    prev = torch.empty_like(order)
    nxt = torch.empty_like(order)
    prev[order] = prev_sorted
    nxt[order] = next_sorted
    return prev, nxt


class Update(nn.Module):
    """DPVO's update operator on the edges (patch ``kk`` seen from frame ``ii`` into frame ``jj``)."""

    def __init__(self, patch_size: int = 3) -> None:
        super().__init__()
        self.c1 = nn.Sequential(nn.Linear(DIM, DIM), nn.ReLU(inplace=True), nn.Linear(DIM, DIM))
        self.c2 = nn.Sequential(nn.Linear(DIM, DIM), nn.ReLU(inplace=True), nn.Linear(DIM, DIM))
        self.norm = nn.LayerNorm(DIM, eps=1e-3)
        self.agg_kk = SoftAgg(DIM)
        self.agg_ij = SoftAgg(DIM)
        self.gru = nn.Sequential(
            nn.LayerNorm(DIM, eps=1e-3), GatedResidual(DIM), nn.LayerNorm(DIM, eps=1e-3), GatedResidual(DIM)
        )
        self.corr = nn.Sequential(
            nn.Linear(2 * 49 * patch_size * patch_size, DIM),
            nn.ReLU(inplace=True),
            nn.Linear(DIM, DIM),
            nn.LayerNorm(DIM, eps=1e-3),
            nn.ReLU(inplace=True),
            nn.Linear(DIM, DIM),
        )
        self.d = nn.Sequential(nn.ReLU(inplace=False), nn.Linear(DIM, 2), _Identity())
        self.w = nn.Sequential(nn.ReLU(inplace=False), nn.Linear(DIM, 2), _Identity(), nn.Sigmoid())

    def forward(
        self, net: torch.Tensor, inp: torch.Tensor, corr: torch.Tensor,
        ii: torch.Tensor, jj: torch.Tensor, kk: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """One update.

        Args:
            net: (1, E, 384) hidden state of the edges.
            inp: (1, E, 384) context features of each edge's patch.
            corr: (1, E, 882) correlation features (:func:`byogg.odometry.dpvo.corr.correlation`).
            ii, jj, kk: (E,) source frame, target frame, patch index.

        Returns:
            the new hidden state (1, E, 384), the flow correction ``delta`` (1, E, 2) in 1/4-resolution
            pixels and the confidence ``weight`` (1, E, 2) in (0, 1).
        """
        net = self.norm(net + inp + self.corr(corr))
        ix, jx = edge_neighbours(kk, jj)
        mask_ix = (ix >= 0).to(net.dtype).reshape(1, -1, 1)
        mask_jx = (jx >= 0).to(net.dtype).reshape(1, -1, 1)
        net = net + self.c1(mask_ix * net[:, ix])
        net = net + self.c2(mask_jx * net[:, jx])
        net = net + self.agg_kk(net, kk)
        net = net + self.agg_ij(net, ii * 12345 + jj)
        net = self.gru(net)
        return net, self.d(net), self.w(net)


class DPVONet(nn.Module):
    """The trained network: ``patchify`` (encoders) and ``update``; its state dict is ``dpvo.pth`` less ``module.``."""

    P = 3
    RES = 4

    def __init__(self) -> None:
        super().__init__()
        self.patchify = Patchifier()
        self.update = Update(self.P)

