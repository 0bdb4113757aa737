"""The rules a grasp's two contacts obey (:func:`byogg.grasp.antipodal.contacts.jaw_rules`), case by case."""

from __future__ import annotations

import numpy as np
import pytest

from byogg.grasp import AntipodalConfig
from byogg.grasp.antipodal.contacts import Jaw, jaw_rules

CFG = AntipodalConfig()  # near_contact_m 2.5 mm, max_contact_offset_m 12 mm: inferred tolerance 8.5 mm


def jaw(*, verified=True, inferred=False, reach=0.0, top=-0.02, silhouette_ok=True) -> Jaw:
    one = np.ones(1)
    return Jaw(
        angle=0.1 * one,
        verified=np.array([verified]),
        inferred=np.array([inferred]),
        reach=reach * one,
        top=top * one,
        cover=one,
        silhouette_ok=np.array([silhouette_ok]),
    )


VERIFIED = {}
INFERRED = {"verified": False, "inferred": True}


@pytest.mark.parametrize(
    "far, first, cfg, ok",
    [
        (VERIFIED, VERIFIED, CFG, True),
        ({"silhouette_ok": False}, VERIFIED, CFG, False),  # a silhouette out of the cone
        (VERIFIED, {"silhouette_ok": False}, CFG, False),
        (VERIFIED, {"verified": False}, CFG, False),  # neither verified nor inferred
        (VERIFIED, {**INFERRED, "reach": -0.025}, CFG, True),  # 25 mm <= 20 mm seen + 8.5 mm
        (VERIFIED, {**INFERRED, "reach": -0.030}, CFG, False),  # 30 mm > 28.5 mm
        ({**INFERRED, "reach": -0.030}, VERIFIED, CFG, False),  # the same, the other way round
        (INFERRED, INFERRED, AntipodalConfig(require_verified_contact=False), False),  # nothing seen, either way
        (VERIFIED, {**INFERRED, "reach": -0.025}, AntipodalConfig(inferred_contact_weight=0.0), False),
        ({"reach": -0.011}, VERIFIED, CFG, True),  # a verified contact 11 mm short of the line
        ({"reach": -0.013}, VERIFIED, CFG, False),  # 13 mm > max_contact_offset_m
        (VERIFIED, {"reach": -0.013}, CFG, False),
    ],
)
def test_jaw_rules(far, first, cfg, ok):
    assert jaw_rules(jaw(**far), jaw(**first), cfg).tolist() == [ok]
