"""DPVO's patch extraction and its two-level local correlation, as tensor gathers (no CUDA kernel).

Correlation (the reference's ``cuda_corr.forward`` plus its bilinear step): for edge ``e`` (patch
``kk[e]`` into frame ``jj[e]``) and each of the patch's 3x3 pixels ``(a, b)`` reprojected to
``(x, y)`` in that frame's feature map, the dot products of the patch's feature with the target
features on the 8x8 integer window ``floor(x) - 3 .. floor(x) + 4`` (same in y), zero outside the
map, are bilinearly blended with the fractional part of ``(x, y)`` into a 7x7 window. Output
order per edge and level: ``[x offset, y offset, a (row), b (column)]``; the two levels (1/4 and
1/16 resolution, coordinates divided by 1 and 4) are stacked last, giving the 882 features of
:class:`~byogg.odometry.dpvo.net.Update` in the order its trained ``corr.0`` expects.

Written as gathers of the 8x8 windows in chunks of edges (memory ~ chunk x 9 x 64 x 128 floats).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ["RADIUS", "gather_patches", "pyramid", "correlation", "correlation_features"]

RADIUS = 3
"""Correlation radius: a 7x7 window of offsets -3..3."""

_CHUNK = 512


def gather_patches(fmap: torch.Tensor, coords: torch.Tensor, radius: int) -> torch.Tensor:
    """Windows of ``fmap`` (C, H, W) around integer centres ``coords`` (M, 2) = (x, y) -> (M, C, 2r+1, 2r+1).

    The reference's ``patchify`` at integer centres (its bilinear weights are then 0 and 1);
    pixels outside the map are 0.
    """
    C, H, W = fmap.shape
    d = torch.arange(-radius, radius + 1, device=fmap.device)
    x = coords[:, 0].floor().long()[:, None, None] + d[None, None, :]
    y = coords[:, 1].floor().long()[:, None, None] + d[None, :, None]
    inside = (x >= 0) & (x < W) & (y >= 0) & (y < H)
    flat = (y.clamp(0, H - 1) * W + x.clamp(0, W - 1)).reshape(-1)
    out = fmap.reshape(C, H * W)[:, flat].reshape(C, coords.shape[0], 2 * radius + 1, 2 * radius + 1)
    return (out * inside[None].to(out.dtype)).permute(1, 0, 2, 3).contiguous()


def pyramid(fmap: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The two correlation levels of (F, C, h, w) matching features: as is, and 4x4 average-pooled."""
    return fmap, F.avg_pool2d(fmap, 4, stride=4)


def correlation(gmap: torch.Tensor, fmaps: torch.Tensor, coords: torch.Tensor, kk: torch.Tensor, jj: torch.Tensor,
                radius: int = RADIUS) -> torch.Tensor:
    """One correlation level.

    Args:
        gmap: (K, C, P, P) patch features.
        fmaps: (F, C, H, W) target feature maps (one level).
        coords: (E, 2, P, P) reprojected patch pixels ``(x, y)`` in that level's pixels.
        kk: (E,) patch of each edge (row of ``gmap``); jj: (E,) target map (row of ``fmaps``).
        radius: window radius R (window 2R+1).

    Returns:
        (E, 2R+1 [x offset], 2R+1 [y offset], P, P) correlation.
    """
    E, _, P, _ = coords.shape
    _, C, H, W = fmaps.shape
    D = 2 * radius + 2
    out = torch.empty(E, 2 * radius + 1, 2 * radius + 1, P, P, dtype=gmap.dtype, device=gmap.device)
    table = fmaps.permute(0, 2, 3, 1).reshape(-1, C)
    off = torch.arange(D, device=coords.device) - radius
    for s in range(0, E, _CHUNK):
        c = coords[s:s + _CHUNK]
        n = c.shape[0]
        x0 = c[:, 0].floor()
        y0 = c[:, 1].floor()
        dx = (c[:, 0] - x0).to(gmap.dtype)
        dy = (c[:, 1] - y0).to(gmap.dtype)
        # (n, P, P, D[y], D[x]) target indices of the 8x8 window of every patch pixel
        yy = y0.long()[..., None, None] + off[:, None]
        xx = x0.long()[..., None, None] + off[None, :]
        inside = (xx >= 0) & (xx < W) & (yy >= 0) & (yy < H)
        idx = (jj[s:s + n].view(n, 1, 1, 1, 1) * H + yy.clamp(0, H - 1)) * W + xx.clamp(0, W - 1)
        feats = table[idx.reshape(-1)].view(n, P, P, D * D, C)
        g = gmap[kk[s:s + n]].permute(0, 2, 3, 1)  # (n, P, P, C)
        raw = torch.einsum("npqc,npqkc->npqk", g, feats).view(n, P, P, D, D)
        raw = raw * inside.to(raw.dtype)
        wx = dx[..., None, None]
        wy = dy[..., None, None]
        win = ((1 - wy) * (1 - wx) * raw[..., :-1, :-1] + (1 - wy) * wx * raw[..., :-1, 1:]
               + wy * (1 - wx) * raw[..., 1:, :-1] + wy * wx * raw[..., 1:, 1:])  # (n, P, P, 7[y], 7[x])
        out[s:s + n] = win.permute(0, 4, 3, 1, 2)
    return out


def correlation_features(gmap: torch.Tensor, levels: tuple[torch.Tensor, torch.Tensor], coords: torch.Tensor,
                         kk: torch.Tensor, jj: torch.Tensor) -> torch.Tensor:
    """Both levels, flattened as the update operator expects: (1, E, 2 * 49 * P * P).

    ``coords`` (E, 2, P, P) are 1/4-resolution pixels; ``levels`` from :func:`pyramid`.
    """
    c1 = correlation(gmap, levels[0], coords, kk, jj)
    c2 = correlation(gmap, levels[1], coords / 4.0, kk, jj)
    return torch.stack((c1, c2), dim=-1).reshape(1, coords.shape[0], -1)
