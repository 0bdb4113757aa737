"""The antipodal score of a grasp, as pure functions of its factors (arrays, one value per grasp).

The score in [0, 1] is the product of three factors::

    score = sqrt(q_far * q_first)                                        antipodality of the two contacts
            * (0.4 + 0.6 * (0.5 q_depth + 0.25 q_cover + 0.25 q_count))  how much the jaws hold
            * (0.8 + 0.2 * clip(cos_view, 0, 1))                         approach along the viewing ray

with each contact's quality from :func:`contact_quality` and the hold qualities from
:func:`hold_qualities`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["antipodal_score", "contact_quality", "hold_qualities"]


def contact_quality(
    angle_rad: ArrayLike,
    verified: ArrayLike,
    reach_m: ArrayLike,
    *,
    friction_half_angle_rad: float,
    max_contact_offset_m: float,
    inferred_contact_weight: float,
) -> NDArray[np.float64]:
    """Quality in [0, 1] of one contact per grasp.

    A verified contact scores ``clip(1 - angle / (2 alpha), 0, 1) * (1 - 0.5 clip(-reach /
    max_contact_offset_m, 0, 1))``: 1 with its normal on the friction cone's axis, 0.5 on the
    cone's boundary (``alpha = friction_half_angle_rad``); full when its points reach the contact
    line, half when they stop ``max_contact_offset_m`` or more short of it. An inferred contact
    scores ``inferred_contact_weight``.

    Args:
        angle_rad: (N,) angle between the contact's normal (or silhouette) and the jaw's closing axis.
        verified: (N,) bool, the contact is verified (else inferred).
        reach_m: (N,) depth along the approach of the contact's deepest point relative to the
            contact line (<= 0: short of it).
        friction_half_angle_rad: ``alpha``, half-angle of the friction cone.
        max_contact_offset_m: offset that halves the quality.
        inferred_contact_weight: quality of an inferred contact.

    Returns:
        (N,) float64.
    """
    alpha = friction_half_angle_rad
    off = 1.0 - 0.5 * np.clip(-np.asarray(reach_m) / max_contact_offset_m, 0.0, 1.0)
    q_ver = np.clip(1.0 - 0.5 * np.asarray(angle_rad) / alpha, 0.0, 1.0) * off
    return np.where(verified, q_ver, inferred_contact_weight)


def hold_qualities(
    depth_m: ArrayLike,
    cover_far: ArrayLike,
    cover_first: ArrayLike,
    n_between: ArrayLike,
    *,
    depth_reference_m: float,
    count_reference: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``(q_depth, q_cover, q_count)``, each (N,) in [0, 1]: how much the jaws hold.

    ``q_depth = clip(depth / depth_reference_m, 0, 1)``, ``q_cover = (cover_far + cover_first) / 2``,
    ``q_count = clip(n_between / count_reference, 0, 1)``.

    Args:
        depth_m: (N,) how deep the object reaches into the closing region, behind the contact line.
        cover_far, cover_first: (N,) fraction of each pad that the object supports.
        n_between: (N,) object points (sweep voxels) between the jaws.
        depth_reference_m: depth of full quality.
        count_reference: count of full quality.
    """
    q_depth = np.clip(np.asarray(depth_m) / depth_reference_m, 0.0, 1.0)
    q_cover = 0.5 * (np.asarray(cover_far) + np.asarray(cover_first))
    q_count = np.clip(np.asarray(n_between) / count_reference, 0.0, 1.0)
    return q_depth, q_cover, q_count


def antipodal_score(
    q_far: ArrayLike,
    q_first: ArrayLike,
    q_depth: ArrayLike,
    q_cover: ArrayLike,
    q_count: ArrayLike,
    cos_view: ArrayLike,
) -> NDArray[np.float64]:
    """The score of each grasp from its factors (see the module for the formula).

    Args:
        q_far, q_first: (N,) qualities of the far and the first contact (:func:`contact_quality`).
        q_depth, q_cover, q_count: (N,) hold qualities (:func:`hold_qualities`).
        cos_view: (N,) cosine of the angle between the approach and the viewing ray to the grasp centre.

    Returns:
        (N,) ``sqrt(q_far q_first) * (0.4 + 0.6 (0.5 q_depth + 0.25 q_cover + 0.25 q_count))
        * (0.8 + 0.2 clip(cos_view, 0, 1))``, in [0, 1] for factors in [0, 1].
    """
    q_anti = np.sqrt(np.asarray(q_far) * np.asarray(q_first))
    hold = 0.4 + 0.6 * (0.5 * np.asarray(q_depth) + 0.25 * np.asarray(q_cover) + 0.25 * np.asarray(q_count))
    view = 0.8 + 0.2 * np.clip(cos_view, 0, 1)
    return q_anti * hold * view
