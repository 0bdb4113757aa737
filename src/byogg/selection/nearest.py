"""Nearest-grasp selection and the end-of-approach (distance) trigger.

Each frame, the candidate is the grasp whose centre (:attr:`byogg.types.GraspSet.centres_m`) is
nearest to the current camera position, among grasps within ``pool_radius_m``; the approach ends
when that distance falls below ``trigger_distance_m`` (5 cm in the paper's text, 8 cm in the authors' code).
The grasp score is not used, as in the paper.

Beyond the paper, an *arrival* rule (``arrival_distance_m > 0``) ends the approach when the hand
has reached a surface but no grasp centre came within the trigger distance (a grasp planned for
an approach from another side has its centre a few centimetres off the camera's path): when the
first point of the reference cloud along the optical axis is nearer than ``arrival_distance_m``,
the grasp is the nearest one within ``arrival_pool_m`` (the authors' 8 cm) whose contact lies
within ``arrival_object_m`` of that point, i.e. on the surface the hand arrived at, never on a
neighbour beside it.

Also beyond the paper, an *executable preference* (``prefer_executable``, on by default): the caller
may pass a boolean mask of the grasps the hand can execute as planned (the pipeline asks the hand
model, e.g. :meth:`byogg.hand.hannes.HannesHand.executable_mask`: with the authors' right-hand rule a
grasp whose PS the rule mirrors is not). It changes *which* grasp is chosen, never *when* the approach
ends: the distance trigger is still the nearest grasp's, and when that grasp is not executable the
candidate is the nearest executable grasp on the same spot (centre within ``executable_radius_m`` of
the nearest grasp's centre; grasp generators give many grasps around one spot with different closing
axes); the arrival rule chooses among the executable grasps on the surface ahead. When there is no
executable grasp there, the rule keeps its unmasked choice, so a trigger is never lost or delayed.
This stage knows nothing of the hand: the mask is just an array.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.errors import ShapeError
from byogg.validate import check_bool, check_range, fail

__all__ = ["SelectionConfig", "Selection", "select_nearest", "surface_ahead", "select_on_arrival"]


@dataclass(frozen=True, slots=True)
class SelectionConfig:
    """Parameters of the nearest-grasp rule.

    Attributes:
        pool_radius_m: grasps farther than this from the camera are not candidates (authors: 0.30 m).
        trigger_distance_m: the approach ends when the candidate is nearer than this (paper: 0.05 m;
            the authors' code used 0.08 m).
        arrival_distance_m: the arrival rule fires when the surface ahead is nearer than this
            (0 = off, the paper's rule alone).
        arrival_pool_m: on arrival, grasps whose centre is farther than this are not candidates.
        arrival_object_m: on arrival, the candidate's contact must be this near the surface ahead.
        arrival_ray_radius_m: cloud points within this distance of the optical axis make the
            surface ahead.
        prefer_executable: prefer the grasps of the ``executable`` mask given to
            :func:`select_nearest` / :func:`select_on_arrival` (module docstring); False ignores the
            mask (the paper's rule; the pipeline then does not compute it).
        executable_radius_m: an executable grasp replaces the nearest (non-executable) one only when its
            centre is this near the nearest one's (the same spot; 5 cm like ``arrival_object_m``).
    """

    pool_radius_m: float = 0.30
    trigger_distance_m: float = 0.05
    arrival_distance_m: float = 0.04
    arrival_pool_m: float = 0.08
    arrival_object_m: float = 0.05
    arrival_ray_radius_m: float = 0.01
    prefer_executable: bool = True
    executable_radius_m: float = 0.05

    def __post_init__(self) -> None:
        check_bool("selection.prefer_executable", self.prefer_executable)
        check_range("selection.pool_radius_m", self.pool_radius_m, 0.0, 10.0, lo_open=True, hi_open=True, unit="m")
        if not (0 < self.trigger_distance_m <= self.pool_radius_m):
            fail("selection.trigger_distance_m", f"in (0, pool_radius_m={self.pool_radius_m}] m", self.trigger_distance_m)
        check_range("selection.arrival_distance_m", self.arrival_distance_m, 0.0, 1.0, hi_open=True, unit="m")
        for name in ("arrival_pool_m", "arrival_object_m", "arrival_ray_radius_m", "executable_radius_m"):
            check_range(f"selection.{name}", getattr(self, name), 0.0, 1.0, lo_open=True, hi_open=True, unit="m")


@dataclass(frozen=True, slots=True)
class Selection:
    """Outcome of one selection step.

    Attributes:
        index: index of the candidate grasp, or None when no grasp is within the pool radius.
        distance_m: distance from the camera to the candidate's centre (inf when none).
        triggered: True when the nearest grasp is nearer than ``trigger_distance_m`` (or the arrival rule
            fired); with the executable preference the candidate may be up to ``executable_radius_m``
            farther than that grasp.
        rule: which rule chose it: ``"distance"`` (the paper's) or ``"arrival"``.
        executable_preferred: True when the executable mask changed the candidate (without it the rule
            would have chosen another grasp).
    """

    index: int | None
    distance_m: float
    triggered: bool
    rule: str = "distance"
    executable_preferred: bool = False


def _mask(executable: NDArray[np.bool_] | None, n: int, cfg: SelectionConfig) -> NDArray[np.bool_] | None:
    """The mask to apply ((n,) bool), or None (no mask given, or the preference is off)."""
    if executable is None or not cfg.prefer_executable:
        return None
    m = np.asarray(executable, dtype=bool).reshape(-1)
    if m.shape != (n,):
        raise ShapeError(f"executable: expected shape ({n},), got {m.shape}", expected=(n,), actual=m.shape)
    return m


def select_nearest(
    centres_m: NDArray[np.float64],
    position_m: NDArray[np.float64],
    cfg: SelectionConfig,
    executable: NDArray[np.bool_] | None = None,
) -> Selection:
    """Pick the grasp nearest to the camera.

    Args:
        centres_m: (N, 3) grasp centres, metres, world (= F0 camera) frame.
        position_m: (3,) camera optical centre in the same frame.
        cfg: selection parameters.
        executable: optional (N,) bool, the grasps the hand executes as planned; with
            ``cfg.prefer_executable``, when the nearest grasp is not one of them, the candidate is the
            nearest executable grasp whose centre is within ``executable_radius_m`` of the nearest one's
            (the nearest grasp when there is none). ``triggered`` is always the nearest grasp's.

    Returns:
        The :class:`Selection`.

    Example:
        >>> c = np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 0.2]])
        >>> select_nearest(c, np.array([0.0, 0.0, 0.16]), SelectionConfig())
        Selection(index=1, distance_m=0.04000000000000001, triggered=True, rule='distance', executable_preferred=False)
    """
    if len(centres_m) == 0 or not np.all(np.isfinite(position_m)):
        return Selection(None, float("inf"), False)
    m = _mask(executable, len(centres_m), cfg)
    d2 = np.einsum("ij,ij->i", centres_m - position_m, centres_m - position_m)
    i = int(np.argmin(d2))
    d = float(np.sqrt(d2[i]))
    if d >= cfg.pool_radius_m:
        return Selection(None, float("inf"), False)
    triggered = d < cfg.trigger_distance_m
    if m is not None and not m[i]:
        c = centres_m - centres_m[i]
        ok = m & (np.einsum("ij,ij->i", c, c) < cfg.executable_radius_m**2)
        if ok.any():
            j = int(np.flatnonzero(ok)[int(np.argmin(d2[ok]))])
            return Selection(j, float(np.sqrt(d2[j])), triggered, executable_preferred=True)
    return Selection(i, d, triggered)


def surface_ahead(
    points_m: NDArray[np.floating],
    position_m: NDArray[np.float64],
    axis: NDArray[np.float64],
    radius_m: float,
) -> tuple[float, NDArray[np.float64] | None]:
    """First cloud point along a ray: the surface the camera looks at.

    Args:
        points_m: (M, 3) reference cloud, world (= F0 camera) frame.
        position_m: (3,) camera centre.
        axis: (3,) unit optical axis (world frame).
        radius_m: points within this distance of the ray count.

    Returns:
        ``(distance along the axis in metres, the point (3,))``, or ``(inf, None)`` when no point
        lies ahead within ``radius_m`` of the axis.
    """
    P = np.asarray(points_m, dtype=np.float64) - position_m
    t = P @ axis
    perp2 = np.einsum("ij,ij->i", P, P) - t * t
    near = (t > 0) & (perp2 <= radius_m * radius_m)
    if not near.any():
        return float("inf"), None
    i = np.flatnonzero(near)[int(np.argmin(t[near]))]
    return float(t[i]), np.asarray(points_m[i], dtype=np.float64)


def select_on_arrival(
    centres_m: NDArray[np.float64],
    contacts_m: NDArray[np.float64],
    points_m: NDArray[np.floating],
    T_world_cam: NDArray[np.float64],
    cfg: SelectionConfig,
    executable: NDArray[np.bool_] | None = None,
) -> Selection:
    """The arrival rule (module docstring): a triggered selection, or an untriggered empty one.

    Args:
        centres_m: (N, 3) grasp centres, world frame.
        contacts_m: (N, 3) grasp contact points, world frame.
        points_m: (M, 3) the reference cloud, world frame.
        T_world_cam: (4, 4) current camera pose.
        cfg: selection parameters.
        executable: optional (N,) bool (see :func:`select_nearest`); with ``cfg.prefer_executable`` the
            candidate is the nearest executable grasp on the surface ahead, all of them when none is.
    """
    none = Selection(None, float("inf"), False)
    m = _mask(executable, len(centres_m), cfg)
    if cfg.arrival_distance_m <= 0 or len(centres_m) == 0 or not np.all(np.isfinite(T_world_cam)):
        return none
    p, z = T_world_cam[:3, 3], T_world_cam[:3, 2]
    d_c = np.linalg.norm(centres_m - p, axis=1)
    pool = d_c < cfg.arrival_pool_m
    if not pool.any():
        return none
    dist, hit = surface_ahead(points_m, p, z, cfg.arrival_ray_radius_m)
    if hit is None or dist >= cfg.arrival_distance_m:
        return none
    ok = pool & (np.linalg.norm(contacts_m - hit, axis=1) < cfg.arrival_object_m)
    if not ok.any():
        return none
    i = int(np.flatnonzero(ok)[int(np.argmin(d_c[ok]))])
    if m is not None and not m[i] and (ok & m).any():
        ok &= m
        j = int(np.flatnonzero(ok)[int(np.argmin(d_c[ok]))])
        return Selection(j, float(d_c[j]), True, "arrival", executable_preferred=True)
    return Selection(i, float(d_c[i]), True, "arrival")
