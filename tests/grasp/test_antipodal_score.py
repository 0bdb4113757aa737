"""The antipodal score and its factors, against values computed by hand.

score = sqrt(q_far q_first) * (0.4 + 0.6 (0.5 q_depth + 0.25 q_cover + 0.25 q_count)) * (0.8 + 0.2 clip(cos_view, 0, 1))

Each row changes one factor from the all-ones grasp (score 1), so replacing any factor (or any
term of the hold factor) by 1.0 changes the score of at least one row.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from byogg.grasp.antipodal.score import antipodal_score, contact_quality, hold_qualities

# q_far, q_first, q_depth, q_cover, q_count, cos_view -> score (by hand)
ROWS = [
    ((1.0, 1.0, 1.0, 1.0, 1.0, 1.0), 1.0),
    ((0.25, 1.0, 1.0, 1.0, 1.0, 1.0), 0.5),  # sqrt(0.25 * 1)
    ((1.0, 0.36, 1.0, 1.0, 1.0, 1.0), 0.6),  # sqrt(1 * 0.36)
    ((0.25, 0.64, 1.0, 1.0, 1.0, 1.0), 0.4),  # sqrt(0.16)
    ((1.0, 1.0, 0.0, 1.0, 1.0, 1.0), 0.7),  # 0.4 + 0.6 * (0 + 0.25 + 0.25)
    ((1.0, 1.0, 1.0, 0.0, 1.0, 1.0), 0.85),  # 0.4 + 0.6 * (0.5 + 0 + 0.25)
    ((1.0, 1.0, 1.0, 1.0, 0.0, 1.0), 0.85),  # 0.4 + 0.6 * (0.5 + 0.25 + 0)
    ((1.0, 1.0, 0.0, 0.0, 0.0, 1.0), 0.4),  # the hold factor's floor
    ((1.0, 1.0, 1.0, 1.0, 1.0, 0.0), 0.8),  # 0.8 + 0.2 * 0
    ((1.0, 1.0, 1.0, 1.0, 1.0, 0.5), 0.9),  # 0.8 + 0.2 * 0.5
    ((1.0, 1.0, 1.0, 1.0, 1.0, -0.7), 0.8),  # the view cosine is clipped at 0
    ((1.0, 1.0, 1.0, 1.0, 1.0, 1.5), 1.0),  # ... and at 1
    # all together: sqrt(0.64 * 1) * (0.4 + 0.6 * (0.25 + 0.125 + 0)) * (0.8 + 0.2 * 0.5) = 0.8 * 0.625 * 0.9
    ((0.64, 1.0, 0.5, 0.5, 0.0, 0.5), 0.45),
]


def test_antipodal_score_by_hand():
    factors = np.array([r[0] for r in ROWS]).T
    expected = np.array([r[1] for r in ROWS])
    score = antipodal_score(*factors)
    assert score.shape == (len(ROWS),) and score.dtype == np.float64
    np.testing.assert_allclose(score, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("row", range(len(ROWS)))
def test_antipodal_score_of_each_row(row):
    factors, expected = ROWS[row]
    assert antipodal_score(*(np.array([f]) for f in factors))[0] == pytest.approx(expected, abs=1e-12)


ALPHA = math.atan(0.4)
OFFSET = 0.012


def quality(angle, verified, reach, weight=0.5):
    return contact_quality(
        np.array([angle], dtype=float),
        np.array([verified]),
        np.array([reach], dtype=float),
        friction_half_angle_rad=ALPHA,
        max_contact_offset_m=OFFSET,
        inferred_contact_weight=weight,
    )[0]


@pytest.mark.parametrize(
    "angle, verified, reach, weight, expected",
    [
        (0.0, True, 0.0, 0.5, 1.0),  # on the cone's axis, reaching the contact line
        (ALPHA, True, 0.0, 0.5, 0.5),  # on the cone's boundary: 1 - 0.5
        (0.5 * ALPHA, True, 0.0, 0.5, 0.75),
        (2 * ALPHA, True, 0.0, 0.5, 0.0),  # 1 - 1
        (3 * ALPHA, True, 0.0, 0.5, 0.0),  # clipped at 0
        (0.0, True, -0.5 * OFFSET, 0.5, 0.75),  # half the offset short: 1 - 0.5 * 0.5
        (0.0, True, -OFFSET, 0.5, 0.5),  # the whole offset short: 1 - 0.5
        (0.0, True, -3 * OFFSET, 0.5, 0.5),  # clipped
        (0.0, True, 0.004, 0.5, 1.0),  # past the contact line: no penalty
        (ALPHA, True, -OFFSET, 0.5, 0.25),  # both: 0.5 * 0.5
        (0.0, False, 0.0, 0.5, 0.5),  # inferred: the weight, whatever its angle and reach
        (ALPHA, False, -OFFSET, 0.3, 0.3),
        (np.inf, False, -np.inf, 0.7, 0.7),
    ],
)
def test_contact_quality_by_hand(angle, verified, reach, weight, expected):
    assert quality(angle, verified, reach, weight) == pytest.approx(expected, abs=1e-12)


def test_hold_qualities_by_hand():
    q_depth, q_cover, q_count = hold_qualities(
        np.array([0.0, 0.01, 0.02, 0.05, -0.01]),
        np.array([1.0, 0.5, 0.25, 0.0, 1.0]),
        np.array([1.0, 0.0, 0.75, 0.0, 0.5]),
        np.array([0, 5, 20, 40, 10]),
        depth_reference_m=0.02,
        count_reference=20,
    )
    np.testing.assert_allclose(q_depth, [0.0, 0.5, 1.0, 1.0, 0.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(q_cover, [1.0, 0.25, 0.5, 0.0, 0.75], rtol=0, atol=1e-12)
    np.testing.assert_allclose(q_count, [0.0, 0.25, 1.0, 1.0, 0.5], rtol=0, atol=1e-12)


def test_score_of_a_grasp_from_its_measurements():
    """From the measurements of one grasp to its score, every step by hand.

    Far contact: verified, half the cone angle, reaching the line -> 0.75; first contact:
    inferred, weight 0.5 -> 0.5; object 1 cm deep (0.5), pads covered 1/2 and 1 (0.75), 10 of 20
    points (0.5); approach 60 deg off the viewing ray (cos 0.5).
    """
    q_far = quality(0.5 * ALPHA, True, 0.0)
    q_first = quality(0.0, False, 0.0)
    q_depth, q_cover, q_count = hold_qualities(
        np.array([0.01]), np.array([0.5]), np.array([1.0]), np.array([10]), depth_reference_m=0.02, count_reference=20
    )
    score = antipodal_score(np.array([q_far]), np.array([q_first]), q_depth, q_cover, q_count, np.array([0.5]))
    hold = 0.4 + 0.6 * (0.5 * 0.5 + 0.25 * 0.75 + 0.25 * 0.5)  # 0.7375
    assert score[0] == pytest.approx(math.sqrt(0.75 * 0.5) * hold * 0.9, abs=1e-12)
