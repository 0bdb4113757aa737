"""The ``contact_graspnet`` grasp generator: NVIDIA's network and inference steps, output as a :class:`GraspSet`.

CONVENTIONS: input and output in the cloud's OpenCV camera frame, metres. The network's 4x4 grasp for a
predicted contact ``c`` (a point of the input cloud), baseline ``b``, approach ``a`` and width bin ``w``
is ``[b, a x b, a | c + (w/2) b - 0.1034 a]``; the gripper opening is ``o = min(w + extra_opening,
gripper_width)``. The :class:`GraspSet` holds ``widths_m = o`` and ``contacts_m = c - ((o - w)/2) b``,
the inner face of the first jaw of the opened gripper, 2.5 mm off the surface with the default extra
opening, so that :meth:`GraspSet.poses` is the network's 4x4 grasp exactly (the convention of
:mod:`byogg.grasp.formats.cgn`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import NDArray

from byogg.errors import ConfigError, InputError
from byogg.grasp.contact_graspnet import postprocess as pp
from byogg.grasp.contact_graspnet.config import OFFSET_BIN_EDGES_M, ContactGraspNetConfig
from byogg.grasp.contact_graspnet.net import ContactGraspNet, bin_values
from byogg.grasp.contact_graspnet.weights import load_weights_file
from byogg.grasp.formats.cgn import from_cgn_arrays
from byogg.types import GraspConvention, GraspSet, PointCloud

__all__ = ["CGNPrediction", "ContactGraspNetGenerator"]


@dataclass(frozen=True, slots=True)
class CGNPrediction:
    """Every prediction of one pass, camera frame (M = contacts of the network times forward passes).

    Attributes:
        contacts_m: (M, 3) float32 predicted contact points (input points).
        approaches: (M, 3) float32 unit approach vectors.
        baselines: (M, 3) float32 unit baselines.
        scores: (M,) float32 contact confidences.
        bin_widths_m: (M,) float32 width of the arg-max offset bin (what the 4x4 grasp uses).
        openings_m: (M,) float32 gripper openings ``min(bin + extra_opening, gripper_width)``.
        selected: (K,) int64 ascending indices chosen by the selection step.
    """

    contacts_m: NDArray[np.float32]
    approaches: NDArray[np.float32]
    baselines: NDArray[np.float32]
    scores: NDArray[np.float32]
    bin_widths_m: NDArray[np.float32]
    openings_m: NDArray[np.float32]
    selected: NDArray[np.int64]

    def poses(self) -> NDArray[np.float64]:
        """(M, 4, 4) the network's grasps (gripper base, camera frame)."""
        return pp.build_grasps(self.approaches, self.baselines, self.contacts_m, self.bin_widths_m)


def _device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError(f"grasps.contact_graspnet.device: {name!r} requested but CUDA is not available; use 'auto' or 'cpu'")
    return torch.device(name)


class ContactGraspNetGenerator:
    """Contact-GraspNet on a camera-frame cloud (see the module docstring for the conventions).

    Raises:
        WeightsError: no weights file (naming where NVIDIA's weights come from), or one that does not fit.
        ConfigError: CUDA asked for but not available.
    """

    def __init__(self, cfg: ContactGraspNetConfig | None = None) -> None:
        self.cfg = cfg = cfg or ContactGraspNetConfig()
        self.device = _device(cfg.device)
        if cfg.random_weights:
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(cfg.seed)
                net = ContactGraspNet(cfg.architecture, chunk_elems=cfg.chunk_elems)
        else:
            state = load_weights_file(cfg.weights, cfg.architecture)
            net = ContactGraspNet(cfg.architecture, chunk_elems=cfg.chunk_elems)
            net.load_state_dict(state, strict=True)
        self.net = net.to(self.device).eval()
        self.bin_vals = bin_values(OFFSET_BIN_EDGES_M, cfg.bin_vals, cfg.gripper_width_m, cfg.extra_opening_m)
        mw = GraspConvention().max_width_m
        self.convention = GraspConvention() if cfg.gripper_width_m <= mw else GraspConvention(max_width_m=cfg.gripper_width_m)

    # ------------------------------------------------------------------ network
    def forward(self, points_cam_m: NDArray[np.floating]) -> CGNPrediction:
        """One pass on exactly the given points (no z filter, no resampling), with the selection.

        Args:
            points_cam_m: (N, 3) camera-frame points.
        """
        pts = np.asarray(points_cam_m, dtype=np.float32)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] == 0:
            raise InputError(f"grasps.contact_graspnet: expected (N, 3) points with N > 0, got shape {pts.shape}")
        x, mean = pp.to_network_frame(pts)
        with torch.inference_mode():
            out = self.net(torch.from_numpy(x)[None].to(self.device))
        o = {k: v[0].float().cpu().numpy() for k, v in out.items()}
        flip = pp.FLIP.astype(np.float32)
        bins = np.argmax(o["grasp_offset_head"], axis=1)
        w = self.bin_vals[bins]
        reps = self.cfg.forward_passes  # identical copies: the network is deterministic per batch element

        def tile(a: np.ndarray) -> np.ndarray:
            return np.tile(a, (reps,) + (1,) * (a.ndim - 1)) if reps > 1 else a

        contacts = tile(((o["pred_points"] + mean) * flip).astype(np.float32))
        scores = tile(o["binary_seg_pred"][:, 0])
        c = self.cfg
        sel = pp.select_grasps(
            contacts, scores, max_farthest_points=c.max_farthest_points, num_grasps=c.num_grasps,
            first_threshold=c.first_threshold, second_threshold=c.second_threshold,
        )
        return CGNPrediction(
            contacts_m=contacts,
            approaches=tile(o["approach_dir_head"] * flip),
            baselines=tile(o["grasp_dir_head"] * flip),
            scores=scores,
            bin_widths_m=tile(w),
            openings_m=tile(np.minimum(w + np.float32(c.extra_opening_m), np.float32(c.gripper_width_m))),
            selected=sel,
        )

    def to_grasp_set(self, pred: CGNPrediction, idx: NDArray[np.int64] | None = None, frame: str = "cam") -> GraspSet:
        """The predictions ``idx`` (default: the selected ones) as a :class:`GraspSet`."""
        i = pred.selected if idx is None else np.asarray(idx, dtype=np.int64)
        return from_cgn_arrays(
            contacts_m=pred.contacts_m[i], approaches=pred.approaches[i], baselines=pred.baselines[i],
            bin_widths_m=pred.bin_widths_m[i], openings_m=pred.openings_m[i], scores=pred.scores[i],
            frame=frame, convention=self.convention,
        )

    # ------------------------------------------------------------------ generator protocol
    def _in_range(self, pts: NDArray[np.float32]) -> NDArray[np.bool_]:
        z0, z1 = self.cfg.z_range_m
        return (pts[:, 2] > z0) & (pts[:, 2] < z1)

    def predict_cloud(self, points_cam_m: NDArray[np.floating], rng: np.random.Generator) -> CGNPrediction | None:
        """Resample to ``num_points`` with ``rng`` and run :meth:`forward`; None for no points."""
        pts = np.asarray(points_cam_m, dtype=np.float32)
        if pts.shape[0] == 0:
            return None
        return self.forward(pts[pp.regularize_count(pts, self.cfg.num_points, rng)])

    def generate(self, cloud: PointCloud, *, rng: np.random.Generator) -> GraspSet:
        """Grasps on the whole cloud (points outside ``z_range_m`` removed first), camera frame."""
        pts = cloud.points_cam_m[self._in_range(cloud.points_cam_m)]
        pred = self.predict_cloud(pts, rng)
        return GraspSet.empty() if pred is None else self.to_grasp_set(pred)

    def generate_segments(
        self,
        cloud: PointCloud,
        labels: NDArray[np.integer],
        *,
        rng: np.random.Generator,
        local_regions: bool = True,
        filter_grasps: bool = True,
        filter_threshold_m: float = 1e-4,
    ) -> dict[int, GraspSet]:
        """Per-segment grasps, as the reference's ``predict_scene_grasps``.

        Args:
            cloud: the scene, camera frame.
            labels: (N,) segment id of each point (0 = no object).
            local_regions: predict in a cube around each segment (:func:`postprocess.segment_regions`),
                otherwise once on the whole scene.
            filter_grasps: keep the grasps whose contact lies within ``filter_threshold_m`` of a point of
                the segment (the outlier-free segment with ``local_regions``).

        Returns:
            segment id -> grasps; with neither option, ``{-1: grasps of the whole scene}``.
        """
        lab = np.asarray(labels).reshape(-1)
        if lab.shape[0] != len(cloud):
            raise InputError(f"grasps.contact_graspnet: labels: expected {len(cloud)} values, got {lab.shape[0]}")
        keep = self._in_range(cloud.points_cam_m)
        full, lab = cloud.points_cam_m[keep], lab[keep]
        segments = {int(i): full[lab == i] for i in np.unique(lab[lab > 0])}
        preds: dict[int, CGNPrediction | None] = {}
        if local_regions:
            for i in list(segments):
                inside, segments[i] = pp.segment_regions(full, segments[i])
                if inside.any():
                    preds[i] = self.predict_cloud(full[inside], rng)
        else:
            preds[-1] = self.predict_cloud(full, rng)
        out: dict[int, GraspSet] = {}
        for k, pred in preds.items():
            out[k] = GraspSet.empty() if pred is None else self.to_grasp_set(pred)
        if filter_grasps:
            for k in list(preds) if local_regions else list(segments):
                pred = preds[k if local_regions else -1]
                if pred is None or segments[k].shape[0] == 0 or pred.selected.size == 0:
                    continue
                sel = pred.selected
                on = pp.on_segment(pred.contacts_m[sel], segments[k], filter_threshold_m)
                out[k] = self.to_grasp_set(pred, sel[on])
            if not local_regions:
                out.pop(-1, None)
        return out
