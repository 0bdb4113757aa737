"""DPVO's patch extraction and its two-level local correlation, as tensor gathers (no CUDA kernel).

Correlation (the reference's ``cuda_corr.forward`` plus its bilinear step): for edge ``e`` (patch
``kk[e]`` into frame ``jj[e]``) and each of the patch's 3x3 pixels ``(a, b)`` reprojected to
``(x, y)`` in that frame's feature map, the dot products of the patch's feature with the target
features on the 8x8 integer window ``floor(x) - 3 .. floor(x) + 4`` (same in y), zero outside the
map, are bilinearly blended with the fractional part of ``(x, y)`` into a 7x7 window. Output
order per edge and level: ``[x offset, y offset, a (row), b (column)]``; the two levels (1/4 and
1/16 resolution, coordinates divided by 1 and 4) are stacked last, giving the 882 features of
:class:`~byogg.odometry.dpvo.net.Update` in the order its trained ``corr.0`` expects.

Written as gathers of feature windows and batched dot products, in chunks of edges.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ["RADIUS", "gather_patches", "pyramid", "correlation", "correlation_features"]

RADIUS = 3
"""Correlation radius: a 7x7 window of offsets -3..3."""

_CHUNK = 512
_SLACK = 2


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


def _window_dots(gmap, table, kk, jj, x0, y0, size, H, W):
    """Dot products of each edge's P*P patch features with a ``size`` x ``size`` window of its target map.

    x0, y0: (n,) window corners. Returns (n, P*P, size, size), 0 where the window leaves the map.
    """
    n = x0.shape[0]
    r = torch.arange(size, device=x0.device)
    yy = y0[:, None, None] + r[None, :, None]
    xx = x0[:, None, None] + r[None, None, :]
    inside = (xx >= 0) & (xx < W) & (yy >= 0) & (yy < H)
    idx = (jj.view(n, 1, 1) * H + yy.clamp(0, H - 1)) * W + xx.clamp(0, W - 1)
    feats = table.index_select(0, idx.reshape(-1)).view(n, size * size, -1)
    g = gmap[kk].flatten(2)  # (n, C, P*P)
    dots = torch.bmm(g.transpose(1, 2), feats.transpose(1, 2))  # (n, P*P, size*size)
    return dots.view(n, -1, size, size) * inside[:, None].to(dots.dtype)


def _blend(raw, dx, dy):
    """Bilinear blend of (n, P, P, D, D) integer-window correlations -> (n, P, P, D-1, D-1)."""
    wx, wy = dx[..., None, None], dy[..., None, None]
    return ((1 - wy) * (1 - wx) * raw[..., :-1, :-1] + (1 - wy) * wx * raw[..., :-1, 1:]
            + wy * (1 - wx) * raw[..., 1:, :-1] + wy * wx * raw[..., 1:, 1:])


def correlation(gmap: torch.Tensor, fmaps: torch.Tensor, coords: torch.Tensor, kk: torch.Tensor, jj: torch.Tensor,
                radius: int = RADIUS) -> torch.Tensor:
    """One correlation level.

    Args:
        gmap: (K, C, P, P) patch features.
        fmaps: (F, C, H, W) target feature maps (one level); a view of channels-last (F, H, W, C) storage
            avoids a copy of all of them per call.
        coords: (E, 2, P, P) reprojected patch pixels ``(x, y)`` in that level's pixels.
        kk: (E,) patch of each edge (row of ``gmap``); jj: (E,) target map (row of ``fmaps``).
        radius: window radius R (window 2R+1).

    Returns:
        (E, 2R+1 [x offset], 2R+1 [y offset], P, P) correlation.

    An edge whose P*P pixels' integer windows all lie within ``_SLACK`` cells of its centre pixel's
    (the usual case: a reprojected patch keeps about its size) reads one shared window of
    ``2R + 2 + 2 * _SLACK`` cells a side, a quarter of the features of nine separate 8x8 windows;
    the others read each pixel's window. Both give the same numbers.
    """
    E, _, P, _ = coords.shape
    _, C, H, W = fmaps.shape
    D = 2 * radius + 2
    c = P // 2
    out = torch.empty(E, 2 * radius + 1, 2 * radius + 1, P, P, dtype=gmap.dtype, device=gmap.device)
    table = fmaps.permute(0, 2, 3, 1).reshape(-1, C)
    x0 = coords[:, 0].floor()
    y0 = coords[:, 1].floor()
    dx = (coords[:, 0] - x0).to(gmap.dtype)
    dy = (coords[:, 1] - y0).to(gmap.dtype)
    x0, y0 = x0.long(), y0.long()
    ox = x0 - x0[:, c:c + 1, c:c + 1]
    oy = y0 - y0[:, c:c + 1, c:c + 1]
    fits = ((ox.abs() <= _SLACK) & (oy.abs() <= _SLACK)).flatten(1).all(1)
    S = D + 2 * _SLACK
    r = torch.arange(D, device=coords.device)
    for shared, sel in ((True, fits.nonzero()[:, 0]), (False, (~fits).nonzero()[:, 0])):
        for s in range(0, sel.numel(), _CHUNK):
            e = sel[s:s + _CHUNK]
            n = e.numel()
            if shared:
                win = _window_dots(gmap, table, kk[e], jj[e], x0[e, c, c] - radius - _SLACK,
                                   y0[e, c, c] - radius - _SLACK, S, H, W)  # (n, P*P, S, S)
                rows = (_SLACK + oy[e]).view(n, P * P, 1, 1) + r.view(1, 1, D, 1)
                cols = (_SLACK + ox[e]).view(n, P * P, 1, 1) + r.view(1, 1, 1, D)
                raw = win.flatten(2).gather(2, (rows * S + cols).flatten(2)).view(n, P, P, D, D)
            else:  # every pixel its own window: the pixels as n*P*P one-pixel patches
                g1 = gmap[kk[e]].permute(0, 2, 3, 1).reshape(n * P * P, C, 1, 1)
                raw = _window_dots(g1, table, torch.arange(n * P * P, device=coords.device),
                                   jj[e].repeat_interleave(P * P), x0[e].reshape(-1) - radius,
                                   y0[e].reshape(-1) - radius, D, H, W).view(n, P, P, D, D)
            out[e] = _blend(raw, dx[e], dy[e]).permute(0, 4, 3, 1, 2)
    return out


def correlation_features(gmap: torch.Tensor, levels: tuple[torch.Tensor, torch.Tensor], coords: torch.Tensor,
                         kk: torch.Tensor, jj: torch.Tensor) -> torch.Tensor:
    """Both levels, flattened as the update operator expects: (1, E, 2 * 49 * P * P).

    ``coords`` (E, 2, P, P) are 1/4-resolution pixels; ``levels`` from :func:`pyramid`.
    """
    c1 = correlation(gmap, levels[0], coords, kk, jj)
    c2 = correlation(gmap, levels[1], coords / 4.0, kk, jj)
    return torch.stack((c1, c2), dim=-1).reshape(1, coords.shape[0], -1)
