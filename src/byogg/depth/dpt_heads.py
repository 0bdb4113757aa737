"""The two DPT decoders of the learned depth models, with the parameter names of their checkpoints.

* :class:`DepthAnythingDPTHead`: Depth-Anything V2's ``DPTHead`` (keys under ``depth_head.``):
  ``projects.{i}`` 1x1 convs, ``resize_layers`` (ConvT 4/s4, ConvT 2/s2, identity, 3x3/s2 conv),
  ``scratch.layer{1..4}_rn`` (3x3, no bias), ``scratch.refinenet{1..4}`` (``resConfUnit1/2.conv1/2``,
  ``out_conv``; bilinear ``align_corners=True``), ``scratch.output_conv1``, ``scratch.output_conv2.{0,2}``.
  Output: ReLU (relative model: affine-invariant *disparity*) or sigmoid x ``max_depth`` (metric, metres).
* :class:`Dinov2DPTHead`: the mmseg-style ``DPTHead`` of DINOv2's depth evaluation, as vendored by
  the BYOGG authors (keys under ``decode_head.``): ``reassemble_blocks.{projects, resize_layers,
  readout_projects}``, ``convs``, ``fusion_blocks`` (pre-activation residual units without bias),
  ``project``, ``conv_depth.head.{0,2,4}``. Output ``relu(x) + min_depth`` (or ``sigmoid(x) *
  max_depth`` with ``scale_up``); the depther clamps it to ``[min_depth, max_depth]``.

Feature maps are (B, C, h, w); images are (B, 3, H, W). Importing this module needs torch.
"""

from __future__ import annotations

from collections.abc import Sequence

from byogg.errors import require_package
from byogg.validate import check_one_of

torch = require_package("torch", "torch")
from torch import nn  # noqa: E402
from torch.nn import functional as F  # noqa: E402

__all__ = ["DepthAnythingDPTHead", "Dinov2DPTHead"]


def _resize_layers(out_channels: Sequence[int]):
    """x4 (ConvT), x2 (ConvT), x1, x1/2 (3x3 stride-2 conv): the DPT reassemble resampling."""
    c = out_channels
    return nn.ModuleList(
        [
            nn.ConvTranspose2d(c[0], c[0], kernel_size=4, stride=4, padding=0),
            nn.ConvTranspose2d(c[1], c[1], kernel_size=2, stride=2, padding=0),
            nn.Identity(),
            nn.Conv2d(c[3], c[3], kernel_size=3, stride=2, padding=1),
        ]
    )


def _readout_projects(in_channels: int, n: int):
    """Readout "project": Linear(2D -> D) + GELU on [patch token, class token]."""
    return nn.ModuleList(
        [nn.Sequential(nn.Linear(2 * in_channels, in_channels), nn.GELU()) for _ in range(n)]
    )


def _readout(proj, tokens, cls_token):
    """tokens (B, N, D), cls (B, D) -> (B, N, D)."""
    return proj(torch.cat((tokens, cls_token.unsqueeze(1).expand_as(tokens)), -1))


# --------------------------------------------------------------------------------------------------
# Depth-Anything V2


class _ResidualConvUnit(nn.Module):
    """relu - conv1 (3x3, bias) [- bn1] - relu - conv2 [- bn2], plus the input."""

    def __init__(self, features: int, use_bn: bool) -> None:
        super().__init__()
        self.use_bn = use_bn
        self.conv1 = nn.Conv2d(features, features, 3, padding=1, bias=True)
        self.conv2 = nn.Conv2d(features, features, 3, padding=1, bias=True)
        if use_bn:
            self.bn1 = nn.BatchNorm2d(features)
            self.bn2 = nn.BatchNorm2d(features)

    def forward(self, x):
        out = self.conv1(F.relu(x))
        if self.use_bn:
            out = self.bn1(out)
        out = self.conv2(F.relu(out))
        if self.use_bn:
            out = self.bn2(out)
        return out + x


class _FeatureFusionBlock(nn.Module):
    """[x + resConfUnit1(skip)], resConfUnit2, bilinear upsampling (to ``size`` or x2, align_corners), out_conv 1x1."""

    def __init__(self, features: int, use_bn: bool) -> None:
        super().__init__()
        self.out_conv = nn.Conv2d(features, features, 1, bias=True)
        self.resConfUnit1 = _ResidualConvUnit(features, use_bn)
        self.resConfUnit2 = _ResidualConvUnit(features, use_bn)

    def forward(self, x, skip=None, size=None):
        if skip is not None:
            x = x + self.resConfUnit1(skip)
        x = self.resConfUnit2(x)
        kw = {"scale_factor": 2} if size is None else {"size": tuple(size)}
        x = F.interpolate(x, mode="bilinear", align_corners=True, **kw)
        return self.out_conv(x)


class DepthAnythingDPTHead(nn.Module):
    """Depth-Anything V2 DPT decoder.

    Args:
        in_channels: encoder width D.
        features: fusion width (64 / 128 / 256 / 384 for vits / vitb / vitl / vitg).
        out_channels: reassemble widths ([48, 96, 192, 384] for vits).
        use_bn: batch norm in the residual units (False in every released model).
        use_clstoken: readout projection with the class token (False in every released model).
        output: "relative" (ReLU: disparity up to scale and shift) or "metric" (sigmoid x ``max_depth``, metres).
        max_depth: metric scale (20 for the Hypersim models, 80 for the Virtual-KITTI ones).
        patch_size: encoder patch size (14): the output is (14 h, 14 w).
    """

    def __init__(
        self,
        in_channels: int,
        features: int = 64,
        out_channels: Sequence[int] = (48, 96, 192, 384),
        *,
        use_bn: bool = False,
        use_clstoken: bool = False,
        output: str = "relative",
        max_depth: float = 20.0,
        patch_size: int = 14,
    ) -> None:
        super().__init__()
        check_one_of("depth_anything_v2 head.output", output, ("relative", "metric"))
        self.output = output
        self.max_depth = float(max_depth)
        self.patch_size = patch_size
        self.use_clstoken = use_clstoken
        self.projects = nn.ModuleList([nn.Conv2d(in_channels, c, 1) for c in out_channels])
        self.resize_layers = _resize_layers(out_channels)
        if use_clstoken:
            self.readout_projects = _readout_projects(in_channels, len(out_channels))
        self.scratch = nn.Module()
        for i, c in enumerate(out_channels, start=1):
            setattr(self.scratch, f"layer{i}_rn", nn.Conv2d(c, features, 3, padding=1, bias=False))
        for i in range(1, 5):
            setattr(self.scratch, f"refinenet{i}", _FeatureFusionBlock(features, use_bn))
        self.scratch.output_conv1 = nn.Conv2d(features, features // 2, 3, padding=1)
        self.scratch.output_conv2 = nn.Sequential(
            nn.Conv2d(features // 2, 32, 3, padding=1),
            nn.ReLU(),
            nn.Conv2d(32, 1, 1),
            nn.ReLU() if output == "relative" else nn.Sigmoid(),
            nn.Identity(),
        )

    def forward(self, features, patch_h: int, patch_w: int):
        """Decode four encoder outputs.

        Args:
            features: four (tokens (B, h*w, D), class token (B, D)) pairs (normed block outputs).
            patch_h, patch_w: token grid h, w.

        Returns:
            (B, 1, p h, p w): disparity (relative) or metres (metric).
        """
        maps = []
        for i, (x, cls) in enumerate(features):
            if self.use_clstoken:
                x = _readout(self.readout_projects[i], x, cls)
            x = x.permute(0, 2, 1).reshape(x.shape[0], x.shape[-1], patch_h, patch_w)
            maps.append(self.resize_layers[i](self.projects[i](x)))
        s = self.scratch
        l1, l2, l3, l4 = (getattr(s, f"layer{i + 1}_rn")(m) for i, m in enumerate(maps))
        p4 = s.refinenet4(l4, size=l3.shape[2:])
        p3 = s.refinenet3(p4, l3, size=l2.shape[2:])
        p2 = s.refinenet2(p3, l2, size=l1.shape[2:])
        p1 = s.refinenet1(p2, l1)
        out = s.output_conv1(p1)
        out = F.interpolate(
            out,
            (int(patch_h * self.patch_size), int(patch_w * self.patch_size)),
            mode="bilinear",
            align_corners=True,
        )
        out = s.output_conv2(out)
        if self.output == "metric":
            return out * self.max_depth
        return F.relu(out)


# --------------------------------------------------------------------------------------------------
# DINOv2 depth evaluation (mmseg style), as used by the BYOGG authors


class _ConvModule(nn.Module):
    """mmcv ``ConvModule`` without norm: parameters under ``conv.``; optional ReLU after (or before: pre-act)."""

    def __init__(
        self, cin: int, cout: int, k: int, *, padding: int = 0, bias: bool = True, act: str | None = None
    ):
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, k, padding=padding, bias=bias)
        self.act = act

    def forward(self, x):
        if self.act == "pre":
            return self.conv(F.relu(x))
        x = self.conv(x)
        return F.relu(x) if self.act == "post" else x


class _ReassembleBlocks(nn.Module):
    """Tokens (B, D, h, w) + class token -> four maps at x4, x2, x1, x1/2 (readout "ignore" / "add" / "project")."""

    def __init__(self, in_channels: int, out_channels: Sequence[int], readout_type: str) -> None:
        super().__init__()
        check_one_of("dinov2_dpt head.readout_type", readout_type, ("ignore", "add", "project"))
        self.readout_type = readout_type
        self.projects = nn.ModuleList([_ConvModule(in_channels, c, 1) for c in out_channels])
        self.resize_layers = _resize_layers(out_channels)
        if readout_type == "project":
            self.readout_projects = _readout_projects(in_channels, len(out_channels))

    def forward(self, inputs):
        out = []
        for i, (x, cls) in enumerate(inputs):
            shape = x.shape
            if self.readout_type == "project":
                t = x.flatten(2).permute(0, 2, 1)
                x = _readout(self.readout_projects[i], t, cls).permute(0, 2, 1).reshape(shape)
            elif self.readout_type == "add":
                x = (x.flatten(2) + cls.unsqueeze(-1)).reshape(shape)
            out.append(self.resize_layers[i](self.projects[i](x)))
        return out


class _PreActResidualConvUnit(nn.Module):
    """relu - conv1 (3x3, no bias) - relu - conv2 (3x3, no bias), plus the input."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv1 = _ConvModule(channels, channels, 3, padding=1, bias=False, act="pre")
        self.conv2 = _ConvModule(channels, channels, 3, padding=1, bias=False, act="pre")

    def forward(self, x):
        return self.conv2(self.conv1(x)) + x


class _FusionBlock(nn.Module):
    """[x + res_conv_unit1(skip resized to x)], res_conv_unit2, x2 bilinear (align_corners=True), project 1x1."""

    def __init__(self, channels: int, with_skip: bool) -> None:
        super().__init__()
        self.project = _ConvModule(channels, channels, 1, bias=True)
        self.res_conv_unit1 = _PreActResidualConvUnit(channels) if with_skip else None
        self.res_conv_unit2 = _PreActResidualConvUnit(channels)

    def forward(self, x, skip=None):
        if skip is not None:
            if skip.shape != x.shape:
                skip = F.interpolate(skip, size=x.shape[2:], mode="bilinear", align_corners=False)
            x = x + self.res_conv_unit1(skip)
        x = self.res_conv_unit2(x)
        x = F.interpolate(x, scale_factor=2, mode="bilinear", align_corners=True)
        return self.project(x)


class _HeadDepth(nn.Module):
    """conv 3x3 (C -> C/2), x2 bilinear (align_corners=True), conv 3x3 (-> 32), ReLU, conv 1x1 (-> 1)."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.head = nn.Sequential(
            nn.Conv2d(channels, channels // 2, 3, padding=1),
            nn.Upsample(scale_factor=2, mode="bilinear", align_corners=True),
            nn.Conv2d(channels // 2, 32, 3, padding=1),
            nn.ReLU(),
            nn.Conv2d(32, 1, 1),
        )

    def forward(self, x):
        return self.head(x)


class Dinov2DPTHead(nn.Module):
    """DINOv2 depth-evaluation DPT decoder (mmseg ``DPTHead``), BYOGG authors' variant.

    Args:
        embed_dims: encoder width D.
        post_process_channels: reassemble widths (hub default [D/8, D/4, D/2, D]: [48, 96, 192, 384] for ViT-S).
        channels: fusion width (256).
        readout_type: "project" (the hub and the authors' config), "add" or "ignore".
        min_depth, max_depth: output range in metres (the authors: 0 and 2).
        scale_up: ``sigmoid(x) * max_depth`` instead of ``relu(x) + min_depth`` (off for the authors' model).
    """

    def __init__(
        self,
        embed_dims: int = 384,
        post_process_channels: Sequence[int] | None = None,
        channels: int = 256,
        *,
        readout_type: str = "project",
        min_depth: float = 0.0,
        max_depth: float = 2.0,
        scale_up: bool = False,
    ) -> None:
        super().__init__()
        ppc = list(post_process_channels or [embed_dims // 2 ** (3 - i) for i in range(4)])
        self.min_depth, self.max_depth, self.scale_up = float(min_depth), float(max_depth), scale_up
        self.reassemble_blocks = _ReassembleBlocks(embed_dims, ppc, readout_type)
        self.convs = nn.ModuleList([_ConvModule(c, channels, 3, padding=1, bias=False) for c in ppc])
        self.fusion_blocks = nn.ModuleList([_FusionBlock(channels, with_skip=i > 0) for i in range(len(ppc))])
        self.project = _ConvModule(channels, channels, 3, padding=1, bias=True, act="post")
        self.conv_depth = _HeadDepth(channels)

    def forward(self, inputs):
        """Decode four (patch tokens (B, D, h, w), class token (B, D)) pairs.

        Returns:
            (B, 1, 16 h, 16 w) depth in metres (not clamped: the depther clamps).
        """
        x = self.reassemble_blocks(list(inputs))
        x = [conv(f) for conv, f in zip(self.convs, x, strict=True)]
        out = self.fusion_blocks[0](x[-1])
        for i in range(1, len(self.fusion_blocks)):
            out = self.fusion_blocks[i](out, x[-(i + 1)])
        out = self.conv_depth(self.project(out))
        if self.scale_up:
            return torch.sigmoid(out) * self.max_depth
        return F.relu(out) + self.min_depth
