"""The Contact-GraspNet network (NVlabs, ``contact_graspnet.get_model``) as a module tree of the TF variable scopes.

Every TF variable of the model is one tensor here, under the same name with ``/`` written ``.``:
``layer1/conv0_1/weights`` is ``layer1.conv0_1.weights``, ``fa_layer2/conv_0/bn/moving_mean`` is the buffer
``fa_layer2.conv_0.bn.moving_mean``, ``fc1_seg/biases`` is ``fc1_seg.biases``. Kernels keep TF's layout,
``(1, 1, Cin, Cout)`` for the 1x1 conv2d layers and ``(1, Cin, Cout)`` for the conv1d heads, and every
layer runs channels-last as a matmul, as TF's NHWC 1x1 convolutions do. Batch normalisation is the
inference form with TF's epsilon 1e-3 (``tf.compat.v1.layers.batch_normalization``); dropout is the
identity (inference).

Tensor layout: point sets are ``(B, N, 3)`` float32, features ``(B, N, C)``; the input is the centred
cloud in the network's internal frame (x left, y up, z forward: OpenCV with x and y negated).

Concatenation orders (they decide which kernel rows meet which inputs):

* ``layer1..3`` (multi-scale grouping): ``[grouped features, xyz relative to the centre]``; ``layer1``
  has no input features (``input_normals: false``), so it sees only the relative xyz;
* ``layer4`` (group all): ``[xyz, features]`` of the 128 ``layer3`` centres, not centred;
* ``fa_layer*``: ``[interpolated coarse features, skip features]``.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from byogg.grasp.contact_graspnet import ops
from byogg.grasp.contact_graspnet.config import CGNArchitecture

__all__ = ["TFConv", "TFBatchNorm", "SetAbstractionMSG", "SetAbstractionAll", "FeaturePropagation", "ContactGraspNet", "BN_EPS"]

BN_EPS = 1e-3
"""Epsilon of TF's batch normalisation (PyTorch's default is 1e-5)."""


class TFBatchNorm(nn.Module):
    """Inference batch norm with TF's names: parameters ``gamma``, ``beta``; buffers ``moving_mean``, ``moving_variance``."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.gamma = nn.Parameter(torch.ones(channels))
        self.beta = nn.Parameter(torch.zeros(channels))
        self.register_buffer("moving_mean", torch.zeros(channels))
        self.register_buffer("moving_variance", torch.ones(channels))

    def scale_shift(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``(s, t)`` with ``bn(x) = x * s + t``."""
        scale = self.gamma * torch.rsqrt(self.moving_variance + BN_EPS)
        return scale, self.beta - self.moving_mean * scale

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        s, t = self.scale_shift()
        return x * s + t


class TFConv(nn.Module):
    """A ``tf_util.conv2d``/``conv1d`` 1x1 layer: ``weights``, ``biases``, optional ``bn``, optional ReLU.

    Args:
        cin, cout: channels.
        conv1d: kernel shape ``(1, Cin, Cout)`` (the heads) instead of ``(1, 1, Cin, Cout)``.
        bn: with batch norm (scope ``bn``).
        relu: with the ReLU.
    """

    def __init__(self, cin: int, cout: int, *, conv1d: bool = False, bn: bool = True, relu: bool = True) -> None:
        super().__init__()
        shape = (1, cin, cout) if conv1d else (1, 1, cin, cout)
        w = torch.empty(cin, cout)
        nn.init.xavier_normal_(w)  # Glorot scale, as TF initialises; only matters for random weights
        self.weights = nn.Parameter(w.reshape(shape))
        self.biases = nn.Parameter(torch.zeros(cout))
        self.bn = TFBatchNorm(cout) if bn else None
        self.relu = relu
        self.cin, self.cout = cin, cout

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(..., Cin) -> (..., Cout). The batch norm is folded into the kernel and bias (one matmul)."""
        w, b = self.weights.reshape(self.cin, self.cout), self.biases
        if self.bn is not None:
            s, t = self.bn.scale_shift()
            w, b = w * s, b * s + t
        y = torch.addmm(b, x.reshape(-1, self.cin), w).reshape(*x.shape[:-1], self.cout)
        return torch.relu_(y) if self.relu else y


def _mlp(owner: nn.Module, names: list[str], cin: int, widths: tuple[int, ...]) -> int:
    for name, cout in zip(names, widths, strict=True):
        owner.add_module(name, TFConv(cin, cout))
        cin = cout
    return cin


class SetAbstractionMSG(nn.Module):
    """``pointnet_sa_module_msg``: FPS centres, then per scale a ball query, a shared MLP ``conv{i}_{j}`` and a max.

    Args:
        npoint: centres.
        radii, nsamples, mlps: per scale.
        in_channels: input feature channels (0: xyz only).
        chunk_elems: memory bound: ball-query distances held at once, and the centres go through the
            MLPs in chunks of about ``chunk_elems / (sum(nsamples) * 64)``.
    """

    def __init__(
        self,
        npoint: int,
        radii: tuple[float, ...],
        nsamples: tuple[int, ...],
        mlps: tuple[tuple[int, ...], ...],
        in_channels: int,
        chunk_elems: int,
    ) -> None:
        super().__init__()
        self.npoint, self.radii, self.nsamples = npoint, tuple(radii), tuple(nsamples)
        self.chunk_elems = chunk_elems
        self.scales: list[list[str]] = []
        self.out_channels = 0
        for i, widths in enumerate(mlps):
            names = [f"conv{i}_{j}" for j in range(len(widths))]
            self.out_channels += _mlp(self, names, in_channels + 3, widths)
            self.scales.append(names)

    def forward(self, xyz: torch.Tensor, feats: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, N, 3), (B, N, C) or None -> centres (B, npoint, 3), features (B, npoint, out_channels)."""
        centres = ops.gather_points(xyz, ops.farthest_point_sample(xyz, self.npoint))
        all_idx = ops.ball_query(xyz, centres, self.radii, self.nsamples, chunk_elems=self.chunk_elems)
        step = max(1, self.chunk_elems // (64 * sum(self.nsamples)))
        out = []
        for s0 in range(0, self.npoint, step):
            c = centres[:, s0 : s0 + step]
            per_scale = []
            for idx, names in zip((a[:, s0 : s0 + step] for a in all_idx), self.scales, strict=True):
                g = ops.group_points(xyz, idx) - c[:, :, None, :]
                if feats is not None:
                    g = torch.cat([ops.group_points(feats, idx), g], dim=-1)
                for name in names:
                    g = getattr(self, name)(g)
                per_scale.append(g.amax(dim=2))
            out.append(torch.cat(per_scale, dim=-1))
        return centres, torch.cat(out, dim=1)


class SetAbstractionAll(nn.Module):
    """``pointnet_sa_module`` with ``group_all``: MLP ``conv0..`` over ``[xyz, features]`` of all points, then a max."""

    def __init__(self, mlp: tuple[int, ...], in_channels: int) -> None:
        super().__init__()
        self.names = [f"conv{i}" for i in range(len(mlp))]
        self.out_channels = _mlp(self, self.names, in_channels + 3, mlp)

    def forward(self, xyz: torch.Tensor, feats: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, N, 3), (B, N, C) -> centre (B, 1, 3) zeros, features (B, 1, out_channels)."""
        g = torch.cat([xyz, feats], dim=-1)
        for name in self.names:
            g = getattr(self, name)(g)
        return xyz.new_zeros(xyz.shape[0], 1, 3), g.amax(dim=1, keepdim=True)


class FeaturePropagation(nn.Module):
    """``pointnet_fp_module``: 3-NN inverse squared distance interpolation, ``[interpolated, skip]``, MLP ``conv_i``."""

    def __init__(self, mlp: tuple[int, ...], in_channels: int) -> None:
        super().__init__()
        self.names = [f"conv_{i}" for i in range(len(mlp))]
        self.out_channels = _mlp(self, self.names, in_channels, mlp)

    def forward(self, xyz1: torch.Tensor, xyz2: torch.Tensor, feats1: torch.Tensor, feats2: torch.Tensor) -> torch.Tensor:
        """Dense (B, N1, 3), sparse (B, N2, 3), skip (B, N1, C1), coarse (B, N2, C2) -> (B, N1, mlp[-1])."""
        dist2, idx = ops.three_nn(xyz1, xyz2)
        x = torch.cat([ops.three_interpolate(feats2, idx, ops.inverse_distance_weights(dist2)), feats1], dim=-1)
        for name in self.names:
            x = getattr(self, name)(x)
        return x


def _l2_normalize(x: torch.Tensor) -> torch.Tensor:
    """``tf.math.l2_normalize`` on the last axis: ``x / sqrt(max(sum(x^2), 1e-12))``."""
    return x * torch.rsqrt(torch.clamp_min((x * x).sum(dim=-1, keepdim=True), 1e-12))


class ContactGraspNet(nn.Module):
    """Contact-GraspNet (``asymmetric_model``, separate heads, binned offsets), inference only.

    Args:
        arch: the network's shape.
        chunk_elems: memory bound of the ball queries.
    """

    def __init__(self, arch: CGNArchitecture | None = None, *, chunk_elems: int = 1 << 22) -> None:
        super().__init__()
        a = arch or CGNArchitecture()
        self.arch = a
        cin = 0
        for i in range(3):
            layer = SetAbstractionMSG(
                a.sa_npoints[i], a.sa_radii_m[i], a.sa_nsamples[i], a.sa_mlps[i], cin, chunk_elems
            )
            self.add_module(f"layer{i + 1}", layer)
            cin = layer.out_channels
        self.layer4 = SetAbstractionAll(a.sa_all_mlp, cin)
        c1, c2, c3 = self.layer1.out_channels, self.layer2.out_channels, self.layer3.out_channels
        self.fa_layer1 = FeaturePropagation(a.fp_mlps[0], self.layer4.out_channels + c3)
        self.fa_layer2 = FeaturePropagation(a.fp_mlps[1], self.fa_layer1.out_channels + c2)
        self.fa_layer3 = FeaturePropagation(a.fp_mlps[2], self.fa_layer2.out_channels + c1)
        f, h = self.fa_layer3.out_channels, a.head_width
        self.fc1 = TFConv(f, h, conv1d=True)
        self.fc3 = TFConv(h, 3, conv1d=True, bn=False, relu=False)
        self.fc1_app = TFConv(f, h, conv1d=True)
        self.fc3_app = TFConv(h, 3, conv1d=True, bn=False, relu=False)
        self.fc1_off = TFConv(f, h, conv1d=True)
        self.fc2_off = TFConv(h, a.n_offset_bins, conv1d=True, bn=False, relu=False)
        self.fc1_seg = TFConv(f, h, conv1d=True)
        self.fc2_seg = TFConv(h, 1, conv1d=True, bn=False, relu=False)

    def forward(self, xyz: torch.Tensor) -> dict[str, torch.Tensor]:
        """(B, N, 3) centred internal-frame cloud -> the reference's end points.

        Returns:
            ``pred_points`` (B, M, 3) contact points (the ``layer1`` centres, M = sa_npoints[0]),
            ``grasp_dir_head`` (B, M, 3) unit baselines, ``approach_dir_head`` (B, M, 3) unit approaches
            orthogonal to them, ``binary_seg_head`` (B, M, 1) contact logits, ``binary_seg_pred`` their
            sigmoid, ``grasp_offset_head`` (B, M, bins) width logits, ``grasp_offset_pred`` their sigmoid.
        """
        l1_xyz, l1 = self.layer1(xyz, None)
        l2_xyz, l2 = self.layer2(l1_xyz, l1)
        l3_xyz, l3 = self.layer3(l2_xyz, l2)
        l4_xyz, l4 = self.layer4(l3_xyz, l3)
        l3 = self.fa_layer1(l3_xyz, l4_xyz, l3, l4)
        l2 = self.fa_layer2(l2_xyz, l3_xyz, l2, l3)
        feat = self.fa_layer3(l1_xyz, l2_xyz, l1, l2)
        base = _l2_normalize(self.fc3(self.fc1(feat)))
        app = self.fc3_app(self.fc1_app(feat))
        app = _l2_normalize(app - (base * app).sum(dim=-1, keepdim=True) * base)
        off = self.fc2_off(self.fc1_off(feat))
        seg = self.fc2_seg(self.fc1_seg(feat))
        return {
            "pred_points": l1_xyz,
            "grasp_dir_head": base,
            "approach_dir_head": app,
            "binary_seg_head": seg,
            "binary_seg_pred": torch.sigmoid(seg),
            "grasp_offset_head": off,
            "grasp_offset_pred": torch.sigmoid(off),
        }


def tf_variable_names(net: nn.Module) -> dict[str, tuple[int, ...]]:
    """Our state-dict keys as TF variable names (``/`` separators) -> shapes."""
    return {k.replace(".", "/"): tuple(v.shape) for k, v in net.state_dict().items()}


def bin_values(edges: tuple[float, ...] | np.ndarray, mode: str, gripper_width_m: float, extra_opening_m: float) -> np.ndarray:
    """Width of each offset bin (``get_bin_vals``): centres with the top edge last ("max") or upper edges
    ("mean"), capped at ``gripper_width - extra_opening``. Returns (bins,) float32."""
    e = np.asarray(edges, dtype=np.float64)
    if mode == "max":
        v = (e[1:] + e[:-1]) / 2
        v[-1] = e[-1]
    else:
        v = e[1:].copy()
    return np.minimum(v, gripper_width_m - extra_opening_m).astype(np.float32)
