"""DPVO's per-frame logic (the reference's ``DPVO.__call__``, ``update``, ``keyframe``, ``motion_probe``).

State (``N`` = buffer size, ``M`` patches per frame, ``P`` = 3): the keyframes' poses
``T_cam_world`` (N, 7), their patches (N, M, 3, P, P) = ``(x, y, inverse depth)`` at 1/4
resolution, intrinsics (N, 4) at 1/4 resolution; ring buffers of the last 36 frames' context
features, patch features and matching-feature pyramids; the edges ``(ii, jj, kk)`` (source frame,
target frame, global patch index ``frame * M + p``) with their hidden state, targets and weights.

Per frame: features and ``M`` random patch centres; the damped-linear pose prediction; patch
depths random until initialisation, then the median of the last three keyframes'; before
initialisation the frame is kept only when the update operator's median flow (the "motion probe")
is at least 2 px; edges from the patches of the last ``patch_lifetime`` frames into the new frame and
from the new frame's patches into those frames; after ``init_frames`` kept frames, 12 updates; then
one update (network + 2 Gauss-Newton steps on the last ``optimization_window`` poses) per frame and
the keyframe test (frame ``n - 4`` is dropped when the mean flow between its neighbours is under
the threshold) and the removal of edges older than ``removal_window`` frames.

Not ported: loop closure (DPV-SLAM, off in the configurations used), the global bundle adjustment
(it runs only with loop-closure edges) and ``terminate``'s interpolation of dropped frames (an online
odometry reports each frame's pose when it arrives).
"""

from __future__ import annotations

from contextlib import nullcontext
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from byogg.errors import InputError
from byogg.odometry.dpvo.ba import bundle_adjust, flow_magnitude, reproject
from byogg.odometry.dpvo.config import DPVOConfig
from byogg.odometry.dpvo.corr import correlation_features, gather_patches
from byogg.odometry.dpvo.lie import se3_exp, se3_identity, se3_inv, se3_log, se3_mul
from byogg.odometry.dpvo.net import DIM, DPVONet, normalise_image

__all__ = ["StepResult", "DPVOTracker", "MEMORY"]

MEMORY = 36
"""Frames of features kept (the reference's ``mem``)."""


@dataclass(frozen=True, slots=True)
class StepResult:
    """What one frame did: ``accepted`` (kept as a frame), ``initialized``, ``ba_ok`` (no failed factorisation)."""

    accepted: bool
    initialized: bool
    ba_ok: bool


class DPVOTracker:
    """The DPVO state machine on one device. ``track`` takes (3, H, W) uint8 BGR images, H and W multiples of 16."""

    def __init__(self, net: DPVONet, cfg: DPVOConfig, height_px: int, width_px: int, device: torch.device) -> None:
        if height_px % 16 or width_px % 16:
            raise InputError(f"dpvo: image size must be a multiple of 16, got {width_px}x{height_px}")
        self.net, self.cfg, self.device = net, cfg, device
        self.M, self.N, self.P = cfg.patches_per_frame, cfg.buffer_size, net.P
        self.h, self.w = height_px // 4, width_px // 4
        self._amp = cfg.mixed_precision and device.type == "cuda"
        self.gen = torch.Generator(device="cpu").manual_seed(cfg.seed)
        self._reset_state()

    def _reset_state(self) -> None:
        N, M, P, d, f32 = self.N, self.M, self.P, self.device, torch.float32
        self.n = self.m = self.counter = 0
        self.initialized = False
        self.tlist: list[float] = []
        self.tstamps = torch.zeros(N, dtype=torch.long)
        self.poses = se3_identity(N, device=d)
        self.patches_ = torch.zeros(N, M, 3, P, P, device=d, dtype=f32)
        self.intrinsics = torch.zeros(N, 4, device=d, dtype=f32)
        self.imap_ = torch.zeros(MEMORY, M, DIM, device=d, dtype=f32)
        self.gmap_ = torch.zeros(MEMORY, M, 128, P, P, device=d, dtype=f32)
        # (MEMORY, 128, h, w) views of channels-last storage: the correlation reads feature rows without a copy
        self.fmap1_ = torch.zeros(MEMORY, self.h, self.w, 128, device=d, dtype=f32).permute(0, 3, 1, 2)
        self.fmap2_ = torch.zeros(MEMORY, self.h // 4, self.w // 4, 128, device=d, dtype=f32).permute(0, 3, 1, 2)
        self.delta: dict[int, tuple[int, torch.Tensor]] = {}
        e = torch.zeros(0, dtype=torch.long, device=d)
        self.ii, self.jj, self.kk = e, e.clone(), e.clone()
        self.hidden = torch.zeros(1, 0, DIM, device=d, dtype=f32)
        self.target = torch.zeros(1, 0, 2, device=d, dtype=f32)
        self.weight = torch.zeros(1, 0, 2, device=d, dtype=f32)
        self.ba_ok = True

    # ----------------------------------------------------------------- views
    @property
    def patches(self) -> torch.Tensor:
        """(N * M, 3, P, P) view of all patches (global patch index)."""
        return self.patches_.view(self.N * self.M, 3, self.P, self.P)

    def _autocast(self):
        return torch.autocast("cuda", dtype=torch.float16) if self._amp else nullcontext()

    def _corr(self, coords: torch.Tensor, kk: torch.Tensor, jj: torch.Tensor) -> torch.Tensor:
        gmap = self.gmap_.view(MEMORY * self.M, 128, self.P, self.P)
        return correlation_features(gmap, (self.fmap1_, self.fmap2_), coords, kk % (self.M * MEMORY), jj % MEMORY)

    def _reproject(self, ii: torch.Tensor, jj: torch.Tensor, kk: torch.Tensor) -> torch.Tensor:
        """(E, 2, P, P) reprojected patch pixels."""
        return reproject(self.poses, self.patches, self.intrinsics, ii, jj, kk).permute(0, 3, 1, 2).contiguous()

    def _run_update(self, net, ii, jj, kk):
        coords = self._reproject(ii, jj, kk)
        with self._autocast():
            corr = self._corr(coords, kk, jj)
            ctx = self.imap_.view(MEMORY * self.M, DIM)[kk % (self.M * MEMORY)][None]
            net, delta, weight = self.net.update(net, ctx, corr, ii, jj, kk)
        return coords, net.float(), delta.float(), weight.float()

    # ----------------------------------------------------------------- steps
    def _patchify(self, image_bgr_u8: torch.Tensor):
        img = normalise_image(image_bgr_u8.to(self.device))[None]
        with self._autocast():
            fmap, imap = self.net.patchify(img)
        fmap, imap = fmap[0].float(), imap[0].float()
        x = torch.randint(1, self.w - 1, (self.M,), generator=self.gen)
        y = torch.randint(1, self.h - 1, (self.M,), generator=self.gen)
        coords = torch.stack((x, y), dim=-1).to(self.device, torch.float32)
        gmap = gather_patches(fmap, coords, self.P // 2)
        imap = gather_patches(imap, coords, 0)[:, :, 0, 0]
        r = torch.arange(-(self.P // 2), self.P // 2 + 1, device=self.device, dtype=torch.float32)
        patches = torch.empty(self.M, 3, self.P, self.P, device=self.device)
        patches[:, 0] = coords[:, 0, None, None] + r[None, None, :]
        patches[:, 1] = coords[:, 1, None, None] + r[None, :, None]
        patches[:, 2] = 1.0
        return fmap, gmap, imap, patches

    def _predict_pose(self) -> None:
        n = self.n
        if n <= 1:
            return
        if self.cfg.motion_model == "constant":
            self.poses[n] = self.poses[n - 1]
            return
        a, b, c = ([1.0] * 3 + self.tlist)[-3:]
        fac = (c - b) / (b - a) if b != a else 1.0
        P1, P2 = self.poses[n - 1], self.poses[n - 2]
        xi = self.cfg.motion_damping * fac * se3_log(se3_mul(P1, se3_inv(P2)))
        self.poses[n] = se3_mul(se3_exp(xi), P1)

    def _motion_probe(self) -> float:
        kk = torch.arange(self.m - self.M, self.m, device=self.device)
        jj = torch.full_like(kk, self.n)
        ii = kk // self.M
        net = torch.zeros(1, kk.numel(), DIM, device=self.device)
        _, _, delta, _ = self._run_update(net, ii, jj, kk)
        return float(torch.quantile(delta[0].norm(dim=-1), 0.5))

    def _append_edges(self, kk: torch.Tensor, jj: torch.Tensor) -> None:
        self.kk = torch.cat((self.kk, kk))
        self.jj = torch.cat((self.jj, jj))
        self.ii = torch.cat((self.ii, kk // self.M))
        self.hidden = torch.cat((self.hidden, torch.zeros(1, kk.numel(), DIM, device=self.device)), dim=1)

    def _remove_edges(self, drop: torch.Tensor) -> None:
        keep = ~drop
        self.ii, self.jj, self.kk = self.ii[keep], self.jj[keep], self.kk[keep]
        self.hidden = self.hidden[:, keep]
        if self.target.shape[1] == keep.numel():
            self.target, self.weight = self.target[:, keep], self.weight[:, keep]

    def _new_edges(self) -> None:
        r, n, M, d = self.cfg.patch_lifetime, self.n, self.M, self.device
        fk, fj = torch.meshgrid(torch.arange(M * max(n - r, 0), M * max(n - 1, 0), device=d),
                                torch.arange(n - 1, n, device=d), indexing="ij")
        self._append_edges(fk.reshape(-1), fj.reshape(-1))
        bk, bj = torch.meshgrid(torch.arange(M * max(n - 1, 0), M * n, device=d),
                                torch.arange(max(n - r, 0), n, device=d), indexing="ij")
        self._append_edges(bk.reshape(-1), bj.reshape(-1))

    def update(self) -> None:
        """One update: network on every edge, then the local bundle adjustment."""
        coords, self.hidden, delta, weight = self._run_update(self.hidden, self.ii, self.jj, self.kk)
        c = self.P // 2
        self.target = coords[:, :, c, c][None] + delta
        self.weight = weight
        t0 = max(self.n - self.cfg.optimization_window if self.initialized else 1, 1)
        ok = bundle_adjust(self.poses, self.patches, self.intrinsics[0], self.target[0], self.weight[0],
                           self.ii, self.jj, self.kk, t0, self.n, iterations=2)
        self.ba_ok = self.ba_ok and ok

    def _motion_mag(self, i: int, j: int) -> float:
        k = (self.ii == i) & (self.jj == j)
        flow = flow_magnitude(self.poses, self.patches, self.intrinsics, self.ii[k], self.jj[k], self.kk[k], beta=0.5)
        return float(flow.mean()) if flow.numel() else float("nan")

    def keyframe(self) -> None:
        """Drop frame ``n - keyframe_index`` when its neighbours barely moved; drop edges out of the window."""
        ki = self.cfg.keyframe_index
        i, j = self.n - ki - 1, self.n - ki + 1
        mag = self._motion_mag(i, j) + self._motion_mag(j, i)
        if mag / 2 < self.cfg.keyframe_thresh_px:
            k = self.n - ki
            t0, t1 = int(self.tstamps[k - 1]), int(self.tstamps[k])
            self.delta[t1] = (t0, se3_mul(self.poses[k], se3_inv(self.poses[k - 1])).cpu())
            self._remove_edges((self.ii == k) | (self.jj == k))
            later = self.ii > k
            self.kk[later] -= self.M
            self.ii[later] -= 1
            self.jj[self.jj > k] -= 1
            for a in range(k, self.n - 1):
                self.tstamps[a] = self.tstamps[a + 1]
                self.poses[a] = self.poses[a + 1]
                self.patches_[a] = self.patches_[a + 1]
                self.intrinsics[a] = self.intrinsics[a + 1]
                self.imap_[a % MEMORY] = self.imap_[(a + 1) % MEMORY]
                self.gmap_[a % MEMORY] = self.gmap_[(a + 1) % MEMORY]
                self.fmap1_[a % MEMORY] = self.fmap1_[(a + 1) % MEMORY]
                self.fmap2_[a % MEMORY] = self.fmap2_[(a + 1) % MEMORY]
            self.n -= 1
            self.m -= self.M
        self._remove_edges(self.kk // self.M < self.n - self.cfg.removal_window)

    @torch.no_grad()
    def track(self, timestamp_s: float, image_bgr_u8: torch.Tensor, intrinsics_px: torch.Tensor) -> StepResult:
        """Process one frame (the reference's ``DPVO.__call__``).

        Args:
            timestamp_s: capture time (the damped-linear model scales by the ratio of frame intervals).
            image_bgr_u8: (3, H, W) uint8, BGR (the channel order DPVO was trained on).
            intrinsics_px: (4,) ``(fx, fy, cx, cy)`` at full resolution.
        """
        if self.n + 1 >= self.N:
            raise InputError(f"dpvo: more than buffer_size={self.N} keyframes; raise odometry.dpvo.buffer_size")
        self.ba_ok = True
        fmap, gmap, imap, patches = self._patchify(image_bgr_u8)
        n = self.n
        self.tlist.append(float(timestamp_s))
        self.tstamps[n] = self.counter
        self.intrinsics[n] = intrinsics_px.to(self.device, torch.float32) / 4.0
        self._predict_pose()
        depth = torch.rand(self.M, generator=self.gen).to(self.device)[:, None, None]
        if self.initialized:
            depth = torch.median(self.patches_[n - 3:n, :, 2]).expand(self.M, 1, 1)
        patches[:, 2] = depth
        self.patches_[n] = patches
        self.imap_[n % MEMORY] = imap
        self.gmap_[n % MEMORY] = gmap
        self.fmap1_[n % MEMORY] = fmap
        self.fmap2_[n % MEMORY] = F.avg_pool2d(fmap[None], 4, 4)[0]
        self.counter += 1
        if n > 0 and not self.initialized and self._motion_probe() < self.cfg.motion_probe_px:
            self.delta[self.counter - 1] = (self.counter - 2, se3_identity())
            return StepResult(False, False, True)
        self.n += 1
        self.m += self.M
        self._new_edges()
        if self.n == self.cfg.init_frames and not self.initialized:
            self.initialized = True
            for _ in range(self.cfg.init_iterations):
                self.update()
        elif self.initialized:
            self.update()
            self.keyframe()
        return StepResult(True, self.initialized, self.ba_ok)

    def current_pose(self) -> torch.Tensor:
        """(7,) ``T_cam_world`` of the newest kept frame."""
        return self.poses[max(self.n - 1, 0)].clone()

    def frame0_patches(self) -> tuple[torch.Tensor, torch.Tensor]:
        """F0's patch centres (M, 2) ``(x, y)`` at 1/4 resolution and their inverse depths (M,)."""
        c = self.P // 2
        return self.patches_[0, :, :2, c, c].clone(), self.patches_[0, :, 2, c, c].clone()

    def frame0_active(self) -> bool:
        """Whether F0's patches are still on edges (still optimised)."""
        return bool((self.kk < self.M).any())
