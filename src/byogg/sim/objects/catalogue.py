"""The object catalogue: names, categories, the known / unknown split, procedural shapes, and building one.

:data:`CATALOGUE` lists every named object with its category, split and builder
(:mod:`byogg.sim.objects.shapes`); the procedural objects (random boxes, cans, bottles, balls for
depth training) are made from their index. :func:`make_object` builds an object and centres it on
its bounding box (the canonical object frame of :mod:`byogg.sim.objects.model`).
"""

from __future__ import annotations

import functools

import numpy as np

from byogg.sim.objects import shapes as S
from byogg.sim.objects.model import ObjectInfo, ObjectModel, Part
from byogg.validate import check_one_of, fail

__all__ = [
    "CATALOGUE",
    "PAPER_OBJECTS",
    "N_PROCEDURAL",
    "OBJECT_SPLITS",
    "procedural_name",
    "object_names",
    "make_object",
]

CATALOGUE: dict[str, ObjectInfo] = {
    info.name: info
    for info in [
        # the paper's five test objects
        ObjectInfo("mustard_bottle", "bottle", "known", S.mustard_bottle, "006_mustard_bottle"),
        ObjectInfo("baseball", "ball", "known", S.baseball, "055_baseball"),
        ObjectInfo("mug", "mug", "known", S.mug, "025_mug", (0.0, 25.0)),
        ObjectInfo("small_box", "box", "unknown", S.small_box, ""),
        ObjectInfo("spray_bottle", "bottle", "unknown", S.spray_bottle, ""),
        # known extras
        ObjectInfo("water_bottle", "bottle", "known", S.bottle(0.033, 0.15, 0.014, 0.045, 0.58, 0.35), ""),
        ObjectInfo("bowl", "mug", "known", S.bowl, "024_bowl", (10.0, 35.0)),
        ObjectInfo("cracker_box", "box", "known", S.box((0.158, 0.060, 0.210), 0.0, 0.41, upright_w=0.5), "003_cracker_box"),
        ObjectInfo("pudding_box", "box", "known", S.box((0.110, 0.089, 0.035), 0.08, 0.19, upright_w=2.0), "008_pudding_box"),
        ObjectInfo("wood_block", "box", "known", S.box((0.085, 0.085, 0.200), 0.08, 0.73, kinds=("wood",)), "036_wood_block"),
        ObjectInfo("soda_can", "can", "known", S.can(0.033, 0.122, None, 0.35), ""),
        ObjectInfo("master_chef_can", "can", "known", S.can(0.051, 0.14, 0.6, 0.41), "002_master_chef_can"),
        ObjectInfo("potted_meat_can", "can", "known",
                   S.box((0.097, 0.050, 0.083), 0.6, 0.37, kinds=("label",)), "010_potted_meat_can"),
        ObjectInfo("apple", "fruit", "known", S.apple, "013_apple"),
        ObjectInfo("lemon", "fruit", "known", S.lemon, "014_lemon"),
        ObjectInfo("banana", "fruit", "known", S.banana, "011_banana"),
        ObjectInfo("screwdriver", "tool", "known", S.screwdriver, "043_phillips_screwdriver"),
        # unknown extras
        ObjectInfo("bleach_bottle", "bottle", "unknown",
                   S.bottle(0.049, 0.19, 0.016, 0.04, None, 0.5, exponent=3.0, b_ratio=0.66), "021_bleach_cleanser"),
        ObjectInfo("tennis_ball", "ball", "unknown", S.ball(0.033, 0.2, ("ball", "speckle"), 0.058), "056_tennis_ball"),
        ObjectInfo("glass", "glass", "unknown", S.glass, "", (0.0, 25.0)),
        ObjectInfo("sugar_box", "box", "unknown", S.box((0.089, 0.038, 0.175), 0.15, 0.51, upright_w=0.5), "004_sugar_box"),
        ObjectInfo("gelatin_box", "box", "unknown", S.box((0.085, 0.073, 0.028), 0.95, 0.1, upright_w=2.0), "009_gelatin_box"),
        ObjectInfo("tomato_soup_can", "can", "unknown", S.can(0.033, 0.101, 0.0, 0.35), "005_tomato_soup_can"),
        ObjectInfo("chips_can", "can", "unknown", S.chips_can, "001_chips_can"),
        ObjectInfo("orange", "fruit", "unknown", S.ball(0.036, 0.08, ("speckle",), 0.14, squash=0.93), "017_orange"),
        ObjectInfo("hammer", "tool", "unknown", S.hammer, "048_hammer"),
        ObjectInfo("marker", "tool", "unknown", S.marker, "040_large_marker"),
    ]
}

PAPER_OBJECTS = ("mustard_bottle", "baseball", "mug", "small_box", "spray_bottle")

# ---- procedural objects (depth training only) -----------------------------------------------------------
#
# Random boxes, cylinders, bottles and balls of random size, proportions and paint, never in the test split:
# more shapes and sizes for the depth network to learn from, so that it cannot rely on the few sizes of the
# known objects (the unseen test objects are boxes, bottles, cans and balls of other sizes). Each is built
# from its index alone (``procedural_017`` is always the same object). They are not in :data:`CATALOGUE`
# (so its splits, the scenes' default draws and the trials never hold them); ``object_names("procedural")``
# and ``"known+procedural"`` name them.

N_PROCEDURAL = 64
_PROCEDURAL_PREFIX = "procedural_"
_PROCEDURAL_KINDS = ("box", "can", "bottle", "ball")


def procedural_name(index: int) -> str:
    """Name of procedural object ``index`` (0 <= index < :data:`N_PROCEDURAL`)."""
    if not 0 <= int(index) < N_PROCEDURAL:
        fail("procedural object", f"an index in [0, {N_PROCEDURAL})", index)
    return f"{_PROCEDURAL_PREFIX}{int(index):03d}"


def _procedural_info(name: str) -> ObjectInfo | None:
    if not name.startswith(_PROCEDURAL_PREFIX) or not name[len(_PROCEDURAL_PREFIX) :].isdigit():
        return None
    i = int(name[len(_PROCEDURAL_PREFIX) :])
    if i >= N_PROCEDURAL or name != procedural_name(i):
        return None
    rng = np.random.default_rng(np.random.SeedSequence([0x0B1EC7, i]))
    kind = _PROCEDURAL_KINDS[i % len(_PROCEDURAL_KINDS)]
    paint = tuple(rng.choice(("label", "speckle", "wood", "fabric", "plaster"), size=2, replace=False).tolist())
    hue = None if rng.random() < 0.5 else float(rng.random())
    if kind == "box":
        size = tuple(float(v) for v in rng.uniform(0.02, 0.20, 3))
        mass = 600.0 * size[0] * size[1] * size[2] + 0.02
        build = S.box(size, hue, mass, kinds=paint, upright_w=float(rng.uniform(0.5, 2.0)))
    elif kind == "can":
        r, h = float(rng.uniform(0.015, 0.06)), float(rng.uniform(0.03, 0.25))
        build = S.can(r, h, hue, 500.0 * np.pi * r * r * h + 0.02)
    elif kind == "bottle":
        r = float(rng.uniform(0.02, 0.055))
        h_body = float(rng.uniform(0.06, 0.20))
        r_neck = float(rng.uniform(0.008, 0.5 * r))
        build = S.bottle(
            r, h_body, r_neck, float(rng.uniform(0.02, 0.06)), hue, 400.0 * np.pi * r * r * h_body + 0.02,
            exponent=float(rng.choice((2.0, 2.0, 3.0))), b_ratio=float(rng.uniform(0.6, 1.0)), kinds=paint,
        )
    else:
        r = float(rng.uniform(0.02, 0.08))
        build = S.ball(r, hue, paint, 300.0 * r**3 + 0.01, squash=float(rng.choice((1.0, rng.uniform(0.7, 1.0)))))
    return ObjectInfo(name, kind, "procedural", build)


OBJECT_SPLITS = ("known", "unknown", "paper", "all", "procedural", "known+procedural")


def object_names(split: str = "all") -> tuple[str, ...]:
    """Object names of a split: ``"known"``, ``"unknown"``, ``"paper"`` (the five test objects), ``"all"`` (the
    catalogue), ``"procedural"`` (the random training shapes) or ``"known+procedural"``.

    Raises:
        ConfigError: unknown split.
    """
    check_one_of("split", split, OBJECT_SPLITS)
    if split == "all":
        return tuple(CATALOGUE)
    if split == "paper":
        return PAPER_OBJECTS
    if split in ("known", "unknown"):
        return tuple(n for n, i in CATALOGUE.items() if i.split == split)
    if split == "procedural":
        return tuple(procedural_name(i) for i in range(N_PROCEDURAL))
    return object_names("known") + object_names("procedural")  # "known+procedural"


@functools.lru_cache(maxsize=64)
def make_object(name: str) -> ObjectModel:
    """Build the catalogue object ``name`` (cached; the result is immutable).

    Raises:
        ConfigError: ``name`` is not in :data:`CATALOGUE` (the message lists the names).
    """
    info = CATALOGUE.get(name) or _procedural_info(name)
    if info is None:
        fail("object", f"one of {sorted(CATALOGUE)} or procedural_000..{procedural_name(N_PROCEDURAL - 1)}", name)
    parts, mats, rest, aims, mass = info.builder()
    allv = np.concatenate([p.mesh.vertices_m for p in parts])
    lo, hi = allv.min(0), allv.max(0)
    centre = 0.5 * (lo + hi)
    parts = tuple(Part(p.mesh.transformed(t=-centre), p.role) for p in parts)
    for p in parts:
        p.mesh.vertices_m.flags.writeable = False
    aims = np.asarray(aims, dtype=np.float64) - centre
    return ObjectModel(
        name=name,
        category=info.category,
        split=info.split,
        parts=parts,
        materials=dict(mats),
        dims_m=hi - lo,
        rest_poses=tuple(rest),
        grasp_aims_obj=aims,
        mass_kg=float(mass),
        ycb=info.ycb,
        approach_elevation_deg=info.approach_elevation_deg,
    )
