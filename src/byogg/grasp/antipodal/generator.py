"""The ``antipodal`` generator: the orchestration of its steps, from a cloud to a :class:`GraspSet`."""

from __future__ import annotations

import dataclasses
import logging
from contextlib import AbstractContextManager
from typing import Any

import numpy as np
from threadpoolctl import ThreadpoolController

from byogg.grasp.antipodal.candidates import Candidates, candidates
from byogg.grasp.antipodal.collisions import coarse_collision_free, exact_checks
from byogg.grasp.antipodal.config import AntipodalConfig
from byogg.grasp.antipodal.scene import View, object_surfaces, observed_first, segment
from byogg.grasp.antipodal.selection import select_grasps
from byogg.types import GraspConvention, GraspSet, PointCloud

__all__ = ["AntipodalGraspGenerator"]

log = logging.getLogger("byogg.grasp.antipodal")

_blas: ThreadpoolController | None = None


def one_blas_thread() -> AbstractContextManager[Any]:
    """A context in which BLAS (numpy's OpenBLAS) runs on one thread.

    The generator's matrix products are small (3-long inner dimensions, a few thousand rows): a second
    BLAS thread costs more to wake than it saves, and its spinning takes CPU from the other work of a
    small computer (a quarter of the generator's CPU time on 2 cores). The values do not change (the
    threads split the rows and columns of a product, not its sums). The controller is made at the first
    call, when the modules that load a BLAS are imported.
    """
    global _blas
    if _blas is None:
        _blas = ThreadpoolController()
    return _blas.limit(limits=1, user_api="blas")


class AntipodalGraspGenerator:
    """Analytic single-view parallel-jaw grasp generator (see :mod:`byogg.grasp.antipodal`).

    Example:
        >>> gen = AntipodalGraspGenerator(AntipodalConfig())
        >>> empty = PointCloud(points_cam_m=np.zeros((0, 3), np.float32))
        >>> len(gen.generate(empty, rng=np.random.default_rng(0)))
        0
    """

    def __init__(self, cfg: AntipodalConfig | None = None) -> None:
        self.cfg = cfg if cfg is not None else AntipodalConfig()
        g = self.cfg.gripper
        self.convention = GraspConvention(
            base_to_contact_m=g.base_to_contact_m,
            base_to_centre_m=g.finger_base_z_m,
            max_width_m=g.max_width_m,
        )

    def generate(self, cloud: PointCloud, *, rng: np.random.Generator) -> GraspSet:
        """Grasp candidates on ``cloud``, in its camera frame.

        Args:
            cloud: points in the camera frame (the camera centre is the origin).
            rng: random generator (RANSAC, seeds, baseline phases), drawn in that order.

        Returns:
            Up to ``max_grasps`` grasps, farthest-point picks first (an empty set when nothing
            graspable is found, e.g. for an empty or tiny cloud).
        """
        with one_blas_thread():
            return self._generate(cloud, rng)

    def _generate(self, cloud: PointCloud, rng: np.random.Generator) -> GraspSet:
        """:meth:`generate` (its steps, in order)."""
        cfg = self.cfg
        pts = np.asarray(cloud.points_cam_m, dtype=np.float64)
        if pts.shape[0] < cfg.min_cloud_points:
            return self._empty()
        plane, is_obj, obstacle_mask = segment(pts, cfg, rng)
        obj_idx = np.flatnonzero(is_obj)
        if obj_idx.shape[0] < cfg.min_cloud_points:
            return self._empty()
        view = View.of(pts)
        surf = object_surfaces(pts, obj_idx, pts[obstacle_mask], plane, view, cfg)
        obstacle = surf.obstacle_m
        c = candidates(surf, plane, cfg, rng)
        if c is None:
            return self._empty()
        n_found = len(c)
        # 1) every candidate against a coarse subset of the obstacles: any point inside the
        #    fingers or the palm is a real collision
        if obstacle.shape[0]:
            clear = coarse_collision_free(c.contacts_m, c.approaches, c.baselines, c.widths_m, obstacle, cfg)
            c = c.take(clear)
        n_coarse = len(c)
        # 2) the cheap tests on every survivor: the observed contact first, and the grasp must
        #    hold what the camera saw
        c = c.take(observed_first(c.contacts_m, c.baselines, c.widths_m, view, cfg))
        n_plausible = len(c)
        # 3) a spread-out pool of the best survivors: jaws re-placed and checked on the dense obstacles
        pool = self._select(c, max_farthest_points=cfg.max_exact_checks // 2, max_grasps=cfg.max_exact_checks)
        if pool.size == 0:
            return self._empty()
        c = c.take(pool)
        contacts, widths, ok, n_contour = exact_checks(
            c.contacts_m, c.approaches, c.baselines, c.widths_m, obstacle, plane, cfg
        )
        c = dataclasses.replace(c, contacts_m=contacts, widths_m=widths).take(np.flatnonzero(ok))
        if len(c) == 0:
            return self._empty()
        # 4) the jaws moved a little: the observed contact first again; then the selection
        c = c.take(observed_first(c.contacts_m, c.baselines, c.widths_m, view, cfg))
        n_exact = len(c)
        if n_exact == 0:
            return self._empty()
        c = c.take(self._select(c, max_farthest_points=cfg.max_farthest_points, max_grasps=cfg.max_grasps))
        log.debug(
            "antipodal: %d candidates, %d clear of the coarse obstacles, %d plausible, %d in the pool, "
            "%d pass the jaw silhouettes, %d collision-free and plausible, %d returned",
            n_found,
            n_coarse,
            n_plausible,
            pool.size,
            n_contour,
            n_exact,
            len(c),
        )
        return GraspSet(
            contacts_m=c.contacts_m,
            approaches=c.approaches,
            baselines=c.baselines,
            widths_m=c.widths_m,
            scores=c.scores,
            convention=self.convention,
        )

    def _select(self, c: Candidates, *, max_farthest_points: int, max_grasps: int) -> np.ndarray:
        """:func:`select_grasps` of ``c`` with the configured score thresholds."""
        return select_grasps(
            c.contacts_m,
            c.scores,
            max_farthest_points=max_farthest_points,
            max_grasps=max_grasps,
            first_threshold=self.cfg.first_score_threshold,
            second_threshold=self.cfg.second_score_threshold,
        )

    def _empty(self) -> GraspSet:
        z = np.zeros((0, 3))
        return GraspSet(
            contacts_m=z,
            approaches=z.copy(),
            baselines=z.copy(),
            widths_m=np.zeros(0),
            scores=np.zeros(0),
            convention=self.convention,
        )
