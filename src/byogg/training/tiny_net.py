"""The ``tiny`` monocular metric depth network (PyTorch; exported to ONNX for inference).

Design (why it looks like this):

* **Encoder** (``backbone``): a five-stage ResNet-style CNN (strided 3x3 conv + residual blocks,
  BatchNorm + ReLU) giving features at strides 2, 4, 8, 16, 32. Plain dense 3x3 convolutions are the
  fastest operation per FLOP on CPUs (oneDNN / onnxruntime), unlike depthwise convolutions, so both the
  CPU training and the 2-core inference stay cheap. BatchNorm folds into the convolutions at export.
* **Decoder** (``decode_head``): a U-Net decoder (bilinear upsampling, skip concatenation, two 3x3
  convs per level) plus a *global context* vector (global average pool of the stride-32 features added
  back everywhere): metric scale is a property of the whole scene (object and texture sizes, the table
  plane), which a purely local receptive field cannot see. With ``decoder_rays`` every decoder level
  also gets the two ray channels at its resolution (CoordConv): the depth of a plane is
  ``h / (n . ray)``, a function of the pixel's ray and a few scene-wide numbers, which convolutions
  cannot compute without knowing where in the image they are.
* **Intrinsics-aware**: the input carries two extra channels, the normalised ray coordinates
  ``((u - cx) / fx, (v - cy) / fy)`` of each pixel, so the network knows where the principal point is and
  how wide the field of view is (the depth of a tilted table plane depends on it). The network predicts
  depth for a *canonical* focal length ``focal_canonical_px`` (at the network's input resolution) and the
  output is rescaled by ``sqrt(fx * fy) / focal_canonical_px``: the same scene seen through a longer
  lens looks like a nearer one, so this keeps depth metric for other cameras and for any resize. Training
  uses random zoom crops (which change the effective focal length) so the rule is learned, not assumed.
* **Output**: ``depth = exp(log dmin + (log dmax - log dmin) * sigmoid(z))`` for the canonical camera,
  a bounded log-depth parameterisation (no exploding or negative depths, losses work in log depth).

Inputs and output (also the ONNX contract, see :mod:`byogg.depth.tiny`):
``image`` (N, 3, H, W) float32 RGB in [0, 1]; ``intrinsics`` (N, 4) float32 ``fx fy cx cy`` in pixels of
this input; output ``depth`` (N, 1, H, W) float32 metres along z. Any H, W >= 32 work (the decoder resizes to each skip level).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import nn

from byogg.validate import check_positive, fail

__all__ = ["TinyNetConfig", "TinyDepthNet", "TinyEncoder", "TinyDecoder"]

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


@dataclass(frozen=True)
class TinyNetConfig:
    """Shape of the tiny network.

    Attributes:
        encoder_channels: channels of the five encoder stages (strides 2..32).
        encoder_blocks: residual blocks per stage (after its strided conv).
        decoder_channels: channels of the four decoder levels (strides 2, 4, 8, 16).
        focal_canonical_px: focal length (pixels at the input resolution) the raw output refers to.
        min_depth_m: smallest depth the output can take.
        max_depth_m: largest depth the output can take (canonical camera).
        decoder_rays: feed the ray channels to every decoder level and the head (CoordConv).
    """

    encoder_channels: tuple[int, ...] = (16, 32, 64, 128, 192)
    encoder_blocks: tuple[int, ...] = (0, 1, 2, 2, 1)
    decoder_channels: tuple[int, ...] = (16, 32, 48, 96)
    focal_canonical_px: float = 300.0
    min_depth_m: float = 0.05
    max_depth_m: float = 5.0
    decoder_rays: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "encoder_channels", tuple(int(c) for c in self.encoder_channels))
        object.__setattr__(self, "encoder_blocks", tuple(int(c) for c in self.encoder_blocks))
        object.__setattr__(self, "decoder_channels", tuple(int(c) for c in self.decoder_channels))
        if len(self.encoder_channels) != 5 or min(self.encoder_channels) < 1:
            fail("model.params.encoder_channels", "5 stages of >= 1 channels", self.encoder_channels)
        if len(self.encoder_blocks) != 5 or min(self.encoder_blocks) < 0:
            fail("model.params.encoder_blocks", "5 stages of >= 0 blocks", self.encoder_blocks)
        if len(self.decoder_channels) != 4 or min(self.decoder_channels) < 1:
            fail("model.params.decoder_channels", "4 levels of >= 1 channels", self.decoder_channels)
        check_positive("model.params.focal_canonical_px", self.focal_canonical_px)
        if not 0 < self.min_depth_m < self.max_depth_m:
            fail("model.params.min_depth_m, max_depth_m", "0 < min < max", (self.min_depth_m, self.max_depth_m))

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def _cbr(c_in: int, c_out: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True)
    )


class _ResBlock(nn.Module):
    def __init__(self, c: int) -> None:
        super().__init__()
        self.conv1 = _cbr(c, c)
        self.conv2 = nn.Sequential(nn.Conv2d(c, c, 3, 1, 1, bias=False), nn.BatchNorm2d(c))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(x + self.conv2(self.conv1(x)))


class TinyEncoder(nn.Module):
    """(N, 5, H, W) normalised RGB + rays -> five feature maps at strides 2, 4, 8, 16, 32."""

    def __init__(self, cfg: TinyNetConfig) -> None:
        super().__init__()
        self.stages = nn.ModuleList()
        c_in = 5
        for c, n in zip(cfg.encoder_channels, cfg.encoder_blocks, strict=True):
            self.stages.append(nn.Sequential(_cbr(c_in, c, 2), *[_ResBlock(c) for _ in range(n)]))
            c_in = c

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        feats = []
        for stage in self.stages:
            x = stage(x)
            feats.append(x)
        return feats


class TinyDecoder(nn.Module):
    """Five encoder feature maps -> (N, 1, H/2, W/2) raw output ``z`` (before the depth mapping)."""

    def __init__(self, cfg: TinyNetConfig) -> None:
        super().__init__()
        enc, dec = cfg.encoder_channels, cfg.decoder_channels
        r = 2 if cfg.decoder_rays else 0
        self.decoder_rays = cfg.decoder_rays
        self.context = nn.Sequential(
            nn.AdaptiveAvgPool2d(1), nn.Conv2d(enc[-1], enc[-1], 1), nn.ReLU(inplace=True)
        )
        self.levels = nn.ModuleList()
        c_in = enc[-1]
        for k in range(3, -1, -1):
            self.levels.append(nn.Sequential(_cbr(c_in + enc[k] + r, dec[k]), _cbr(dec[k], dec[k])))
            c_in = dec[k]
        self.head = nn.Conv2d(c_in + r, 1, 3, 1, 1)

    def forward(self, feats: list[torch.Tensor], rays: torch.Tensor | None = None) -> torch.Tensor:
        """``feats`` from the encoder; ``rays`` (N, 2, H, W) the input's ray channels (with ``decoder_rays``)."""
        x = feats[-1] + self.context(feats[-1])
        for k, level in zip(range(3, -1, -1), self.levels, strict=True):
            x = F.interpolate(x, size=feats[k].shape[-2:], mode="bilinear", align_corners=False)
            parts = [x, feats[k]]
            if self.decoder_rays:
                parts.append(
                    F.interpolate(rays, size=feats[k].shape[-2:], mode="bilinear", align_corners=False)
                )
            x = level(torch.cat(parts, dim=1))
        if self.decoder_rays:
            x = torch.cat(
                [x, F.interpolate(rays, size=x.shape[-2:], mode="bilinear", align_corners=False)], dim=1
            )
        return self.head(x)


class TinyDepthNet(nn.Module):
    """The tiny metric depth network; ``backbone`` (encoder) and ``decode_head`` (decoder) as the DPT models.

    Example:
        >>> net = TinyDepthNet().eval()
        >>> img = torch.rand(1, 3, 64, 96)
        >>> K = torch.tensor([[60.0, 60.0, 47.5, 31.5]])
        >>> net(img, K).shape
        torch.Size([1, 1, 64, 96])
    """

    def __init__(self, cfg: TinyNetConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg or TinyNetConfig()
        self.backbone = TinyEncoder(self.cfg)
        self.decode_head = TinyDecoder(self.cfg)
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)
        with torch.no_grad():  # start in the middle of the log-depth range's useful part (~0.6 m)
            lo, hi = math.log(self.cfg.min_depth_m), math.log(self.cfg.max_depth_m)
            p = (math.log(0.6) - lo) / (hi - lo)
            self.decode_head.head.bias.fill_(math.log(p / (1 - p)))

    def forward(self, image: torch.Tensor, intrinsics: torch.Tensor) -> torch.Tensor:
        """Depth (N, 1, H, W) metres for ``image`` (N, 3, H, W) in [0, 1] and ``intrinsics`` (N, 4) fx fy cx cy."""
        n, _, h, w = image.shape
        fx, fy, cx, cy = (intrinsics[:, i].view(n, 1, 1, 1) for i in range(4))
        u = torch.arange(w, dtype=image.dtype, device=image.device).view(1, 1, 1, w)
        v = torch.arange(h, dtype=image.dtype, device=image.device).view(1, 1, h, 1)
        ray_x = ((u - cx) / fx).expand(n, 1, h, w)
        ray_y = ((v - cy) / fy).expand(n, 1, h, w)
        rays = torch.cat([ray_x, ray_y], dim=1)
        x = torch.cat([(image - self.mean) / self.std, rays], dim=1)
        z = self.decode_head(self.backbone(x), rays)
        z = F.interpolate(z, size=(h, w), mode="bilinear", align_corners=False)
        lo, hi = math.log(self.cfg.min_depth_m), math.log(self.cfg.max_depth_m)
        log_depth = lo + (hi - lo) * torch.sigmoid(z)
        scale = torch.sqrt(fx * fy) / self.cfg.focal_canonical_px
        return torch.exp(log_depth) * scale
