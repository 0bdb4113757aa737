"""Surface kinds of the table and the objects: textured, plain, glossy, repetitive (a scene option).

* ``textured``: the procedural textures of :mod:`byogg.sim.textures`, as drawn by the scene.
* ``plain``: textureless, one colour (the mean colour of the texture the scene drew), matte.
* ``glossy``: the drawn texture under a strong, tight specular highlight (MuJoCo material ``specular``,
  ``shininess``) and, on the table top, a mirror reflection of the scene (``reflectance``; MuJoCo draws
  reflections on planes and boxes only, so objects get the highlight alone). The highlight moves with the
  camera: the surface is not brightness-constant.
* ``repetitive``: one motif tiled exactly (:func:`byogg.sim.textures.repetitive`) with a period of
  ``table_period_m`` on the table, ``object_cells`` motifs per texture on objects.

A :class:`Surfacer` draws the kinds and their values from its own random generator, after the scene has
drawn its own textures and materials: the layout, the lights and the objects of a scene are the same with
or without it. Per scene: one kind for the table, one per object (shared by its parts).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.sim import textures as tx
from byogg.validate import check_pair, fail

__all__ = ["SURFACE_KINDS", "SurfaceConfig", "Surfacer", "MaterialValues", "SURFACE_PRESETS", "surface_preset"]

#: the surface kinds, in the order of :class:`SurfaceConfig`'s weights
SURFACE_KINDS = ("textured", "plain", "glossy", "repetitive")

U8 = NDArray[np.uint8]


@dataclass(frozen=True)
class SurfaceConfig:
    """How surface kinds are drawn.

    Attributes:
        table_weights: relative probabilities of the table's kind, in :data:`SURFACE_KINDS` order.
        object_weights: relative probabilities of each object's kind.
        glossy_specular: specular range of glossy surfaces (MuJoCo ``specular``, 0..1).
        glossy_shininess: shininess range of glossy surfaces (MuJoCo ``shininess``, 0..1; 1 = tightest).
        glossy_reflectance: mirror reflectance range of a glossy table top (0..1).
        table_period_m: range of the motif period on a repetitive table, metres.
        object_cells: range (inclusive integers) of motifs per texture side on a repetitive object.
    """

    table_weights: tuple[float, float, float, float] = (0.25, 0.25, 0.25, 0.25)
    object_weights: tuple[float, float, float, float] = (0.4, 0.2, 0.2, 0.2)
    glossy_specular: tuple[float, float] = (0.7, 1.0)
    glossy_shininess: tuple[float, float] = (0.8, 1.0)
    glossy_reflectance: tuple[float, float] = (0.15, 0.4)
    table_period_m: tuple[float, float] = (0.01, 0.04)
    object_cells: tuple[int, int] = (6, 16)

    def __post_init__(self) -> None:
        for name in ("table_weights", "object_weights"):
            w = getattr(self, name)
            if len(w) != len(SURFACE_KINDS) or any(not np.isfinite(x) or x < 0 for x in w) or sum(w) <= 0:
                fail(name, f"{len(SURFACE_KINDS)} weights >= 0 with a positive sum ({', '.join(SURFACE_KINDS)})", w)
        for name in ("glossy_specular", "glossy_shininess", "glossy_reflectance"):
            check_pair(name, getattr(self, name), lo=0.0, hi=1.0)
        check_pair("table_period_m", self.table_period_m, lo=0.001)
        check_pair("object_cells", self.object_cells, lo=1)


def _only(kind: str) -> tuple[float, float, float, float]:
    return tuple(float(k == kind) for k in SURFACE_KINDS)  # type: ignore[return-value]


#: ``byogg synth sequences --surfaces``: "textured" is the scene as drawn (no :class:`Surfacer`)
SURFACE_PRESETS: dict[str, SurfaceConfig] = {
    "mixed": SurfaceConfig(),
    **{k: SurfaceConfig(table_weights=_only(k), object_weights=_only(k)) for k in SURFACE_KINDS if k != "textured"},
}


def surface_preset(name: str) -> SurfaceConfig | None:
    """``"textured"`` -> None (the scene's own textures), else :data:`SURFACE_PRESETS` ``[name]``."""
    if name == "textured":
        return None
    if name not in SURFACE_PRESETS:
        fail("surfaces", f"one of {['textured', *SURFACE_PRESETS]}", name)
    return SURFACE_PRESETS[name]


@dataclass(frozen=True)
class MaterialValues:
    """A material as the scene makes it: the texture image, its repeat and the specular values."""

    image: U8
    repeat: tuple[float, float]
    specular: float
    shininess: float
    reflectance: float = 0.0


class Surfacer:
    """Restyles the scene's materials to the drawn surface kinds (its own generator; see the module doc).

    Args:
        cfg: the kinds' weights and ranges.
        rng: this surfacer's random generator (not the scene's).
    """

    def __init__(self, cfg: SurfaceConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        self.table_kind = ""
        self.object_kinds: dict[int, str] = {}
        self.values: dict[str, dict] = {}

    def _kind(self, weights: tuple[float, ...]) -> str:
        w = np.asarray(weights, np.float64)
        return str(SURFACE_KINDS[int(self.rng.choice(len(w), p=w / w.sum()))])

    def table(self, mat: MaterialValues, texture_px: int) -> MaterialValues:
        """The table top's material (and its legs') in the drawn kind; the first call of a scene draw (it forgets
        the kinds of a draw before, which the scene retried)."""
        self.object_kinds, self.values = {}, {}
        self.table_kind = kind = self._kind(self.cfg.table_weights)
        out, vals = self._restyle(kind, mat, texture_px, table=True)
        self.values["table"] = {"kind": kind, **vals}
        return out

    def obj(self, index: int, role: str, mat: MaterialValues, texture_px: int) -> MaterialValues:
        """Object ``index``'s (0 = the target) material of part ``role``; the kind is drawn once per object."""
        if index not in self.object_kinds:
            self.object_kinds[index] = self._kind(self.cfg.object_weights)
        kind = self.object_kinds[index]
        out, vals = self._restyle(kind, mat, texture_px, table=False)
        self.values[f"object{index + 1}.{role}"] = {"kind": kind, **vals}
        return out

    def _restyle(self, kind: str, mat: MaterialValues, px: int, *, table: bool) -> tuple[MaterialValues, dict]:
        c, rng = self.cfg, self.rng
        mean = mat.image.reshape(-1, 3).mean(0).astype(np.float32) / 255.0
        if kind == "textured":
            return mat, {}
        if kind == "plain":
            return MaterialValues(tx.plain(8, mean), (1.0, 1.0), min(mat.specular, 0.2), mat.shininess), {}
        if kind == "glossy":
            spec = float(rng.uniform(*c.glossy_specular))
            shin = float(rng.uniform(*c.glossy_shininess))
            refl = float(rng.uniform(*c.glossy_reflectance)) if table else 0.0
            vals = {"specular": spec, "shininess": shin, "reflectance": refl}
            return MaterialValues(mat.image, mat.repeat, spec, shin, refl), vals
        if table:
            period = float(rng.uniform(*c.table_period_m))
            cells = int(rng.choice([4, 8, 16]))
            img = tx.repetitive(px, rng, cells=cells, base=mean)
            rep = 1.0 / (cells * period)  # texuniform: repetitions per metre
            return MaterialValues(img, (rep, rep), mat.specular, mat.shininess), {"period_m": period, "cells": cells}
        cells = int(rng.integers(c.object_cells[0], c.object_cells[1] + 1))
        img = tx.repetitive(px, rng, cells=cells, base=mean)
        return MaterialValues(img, mat.repeat, mat.specular, mat.shininess), {"cells": cells}

    def info(self) -> dict:
        """What was drawn (for meta.json ``scene.surfaces``)."""
        return {"table": self.table_kind, "objects": [self.object_kinds[k] for k in sorted(self.object_kinds)],
                "values": self.values}

