"""Parts of the hand in the palm camera's view: fingers (capsules) and a palm edge (a box) fixed to the camera.

A palm camera sees the hand that carries it: fingertips curling into one border of the image, the
heel of the palm along it. :class:`HandInView` adds such geometry to a scene (no collisions, geom
group :data:`GROUP_HAND`) and moves it with the camera before each render (:meth:`HandInView.place`),
so it appears at the same place in every frame, in the colour image and in the depth (the camera effects
treat it as part of the scene: the hand moves with the camera, so it stays sharp).

Geometry, in the OpenCV camera frame (x right, y down, z forward, metres), built for the bottom border
and turned about the optical axis for the others: each finger runs from behind the image border
(``z`` = 12 mm) forward and inwards to its tip at ``tip_depth_m``, its inner edge at ``reach`` (a fraction
of the image side across the border) in from the border; the palm edge is a box 15-33 mm ahead of the lens,
along 40-70 % of the border, whose inner edge is ``palm_reach`` in.

Ground truth: the depth images include the hand (the z-depth of its surface, what a depth sensor on the
palm sees); the segmentation gives its pixels the id :data:`HAND_LABEL`; objects.json lists it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.geometry.camera import Intrinsics
from byogg.sim import textures as tx
from byogg.sim.mjspec import add_material, add_texture, load_mujoco, quat_wxyz
from byogg.validate import check_int, check_pair, check_unit_interval, fail

__all__ = ["HandInViewConfig", "HandInView", "HAND_LABEL", "GROUP_HAND", "HAND_BORDERS"]

F64 = NDArray[np.float64]

#: segmentation id of the hand's pixels (truth/seg is uint16: the largest id, far from the objects' 1..N)
HAND_LABEL = 65535
#: MuJoCo geom group of the hand's geoms
GROUP_HAND = 3
#: image borders the hand may enter from
HAND_BORDERS = ("bottom", "top", "left", "right")
_PARK_Z_M = -100.0  # where the hand's geoms sit until placed: below the floor, beyond the far plane

# rotation about the optical axis taking the bottom border (+y) to each border
_BORDER_ANGLE = {"bottom": 0.0, "top": np.pi, "left": np.pi / 2, "right": -np.pi / 2}


@dataclass(frozen=True)
class HandInViewConfig:
    """How the hand in view is drawn (once per scene).

    Attributes:
        p_in_view: probability that a sequence has the hand in view.
        borders: borders to draw from (uniformly).
        n_fingers: range of fingers (inclusive).
        finger_radius_m: finger radius range.
        reach: range of how far the fingertips come in from the border, a fraction of the image side.
        tip_depth_m: range of the fingertips' z-depth.
        p_palm: probability of a palm edge along the border.
        palm_reach: range of how far the palm edge comes in, a fraction of the image side.
    """

    p_in_view: float = 1.0
    borders: tuple[str, ...] = HAND_BORDERS
    n_fingers: tuple[int, int] = (1, 3)
    finger_radius_m: tuple[float, float] = (0.007, 0.010)
    reach: tuple[float, float] = (0.06, 0.16)
    tip_depth_m: tuple[float, float] = (0.04, 0.08)
    p_palm: float = 0.5
    palm_reach: tuple[float, float] = (0.03, 0.08)

    def __post_init__(self) -> None:
        check_unit_interval("p_in_view", self.p_in_view)
        if not self.borders or any(b not in HAND_BORDERS for b in self.borders):
            fail("borders", f"a non-empty subset of {HAND_BORDERS}", self.borders)
        check_pair("n_fingers", self.n_fingers, lo=0, hi=5)
        check_int("n_fingers[0]", self.n_fingers[0], min_value=0)
        check_pair("finger_radius_m", self.finger_radius_m, lo=0.002, hi=0.03)
        check_pair("reach", self.reach, lo=0.0, hi=0.4)
        check_pair("tip_depth_m", self.tip_depth_m, lo=0.02, hi=0.2)
        check_unit_interval("p_palm", self.p_palm)
        check_pair("palm_reach", self.palm_reach, lo=0.0, hi=0.4)


def _look(z_axis: F64) -> F64:
    """A rotation whose z axis is ``z_axis`` (the capsule's axis)."""
    z = z_axis / np.linalg.norm(z_axis)
    a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(a, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], 1)


def _tip_offset(slope: float, z_m: float, radius_m: float) -> float:
    """Offset across the border of a sphere centred at depth ``z_m`` whose inner silhouette edge is the ray of
    ``slope`` (offset / depth): the centre's angle is the ray's plus ``asin(r / distance)``."""
    phi = float(np.arctan(slope))
    beta = phi
    for _ in range(20):
        beta = phi + float(np.arcsin(min(1.0, radius_m * np.cos(beta) / z_m)))
    return z_m * float(np.tan(beta))


class HandInView:
    """The hand's geometry in one scene, drawn from its own generator.

    Args:
        cfg: what to draw.
        rng: this hand's random generator (not the scene's: the scene is the same with or without a hand).
        intrinsics: the camera.
    """

    def __init__(self, cfg: HandInViewConfig, rng: np.random.Generator, intrinsics: Intrinsics) -> None:
        self.cfg = cfg
        self.rng = rng
        self.K = intrinsics
        self.parts: list[tuple[str, F64, F64]] = []  # (geom name, p_cam (3,), R_cam_geom (3, 3))
        self.geom_ids: list[int] = []
        self.info: dict = {}

    def add_to_spec(self, spec) -> dict:
        """Draw the hand and add its geoms to an ``MjSpec`` (parked out of view) -> what was drawn."""
        mj = load_mujoco()
        c, rng, K = self.cfg, self.rng, self.K
        self.parts, self.geom_ids = [], []
        if rng.random() >= c.p_in_view:
            self.info = {"in_view": False}
            return self.info
        border = str(rng.choice(c.borders))
        ang = _BORDER_ANGLE[border]
        Rz = np.array([[np.cos(ang), -np.sin(ang), 0.0], [np.sin(ang), np.cos(ang), 0.0], [0.0, 0.0, 1.0]])
        vertical = border in ("top", "bottom")
        f_n, f_t = (K.fy, K.fx) if vertical else (K.fx, K.fy)
        side_n, side_t = (K.height_px, K.width_px) if vertical else (K.width_px, K.height_px)
        c_n = {"bottom": K.height_px - 1 - K.cy, "top": K.cy, "left": K.cx, "right": K.width_px - 1 - K.cx}[border]
        skin = rng.random() < 0.6
        colour = (tx.random_colour(rng, hue=rng.uniform(0.03, 0.09), sat=(0.25, 0.55), val=(0.45, 0.9)) if skin
                  else tx.random_colour(rng, sat=(0.0, 0.15), val=(0.1, 0.35)))
        add_texture(spec, "tex_hand", tx.plaster(64, rng, base=colour))
        add_material(spec, "mat_hand", "tex_hand", specular=float(rng.uniform(0.05, 0.3)),
                     shininess=float(rng.uniform(0.1, 0.4)))
        body = spec.worldbody.add_body(name="hand_in_view", pos=[0.0, 0.0, _PARK_Z_M])
        n_f = int(rng.integers(c.n_fingers[0], c.n_fingers[1] + 1))
        fingers = []
        for i in range(n_f):
            r = float(rng.uniform(*c.finger_radius_m))
            reach = float(rng.uniform(*c.reach))
            z_tip = float(rng.uniform(*c.tip_depth_m))
            n_tip = _tip_offset((c_n - reach * side_n) / f_n, z_tip, r)  # the finger's axis at the tip, across
            t_frac = (i + 0.5) / n_f - 0.5 + rng.uniform(-0.1, 0.1) / max(n_f, 1)
            t_tip = 0.7 * t_frac * side_t / f_t * z_tip
            z_base = 0.012
            base = np.array([t_tip * z_base / z_tip, (c_n + 0.3 * side_n) / f_n * z_base + r, z_base])
            tip = np.array([t_tip, n_tip, z_tip])
            self._capsule(body, mj, f"hand_finger{i}", Rz @ base, Rz @ tip, r)
            fingers.append({"radius_m": r, "reach": reach, "tip_depth_m": z_tip})
        palm = None
        if rng.random() < c.p_palm:
            pr = float(rng.uniform(*c.palm_reach))
            z_p = float(rng.uniform(0.015, 0.025))  # the near face; the far face (+8 mm) makes the inner edge
            z_far = z_p + 0.008
            inner = (c_n - pr * side_n) / f_n * z_far
            along = float(rng.uniform(0.2, 0.35)) * side_t / f_t * z_far
            offset = float(rng.uniform(-0.3, 0.3)) * side_t / f_t * z_far
            half = np.array([along, 0.02, 0.004])  # tangent, across, along z
            p = np.array([offset, inner + half[1], z_p + half[2]])
            self._box(body, mj, "hand_palm", Rz @ p, Rz, half)
            palm = {"reach": pr, "depth_m": z_p}
        self.info = {"in_view": True, "border": border, "skin": bool(skin), "colour": colour.tolist(),
                     "fingers": fingers, "palm": palm, "label": HAND_LABEL}
        return self.info

    def _capsule(self, body, mj, name: str, a: F64, b: F64, radius: float) -> None:
        R = _look(b - a)
        p = 0.5 * (a + b)
        g = body.add_geom(name=name, type=mj.mjtGeom.mjGEOM_CAPSULE, size=[radius, 0.5 * np.linalg.norm(b - a), 0],
                          pos=p.tolist(), quat=quat_wxyz(R), material="mat_hand")
        self._finish(g, name, p, R)

    def _box(self, body, mj, name: str, p: F64, R: F64, half: F64) -> None:
        g = body.add_geom(name=name, type=mj.mjtGeom.mjGEOM_BOX, size=half.tolist(), pos=p.tolist(),
                          quat=quat_wxyz(R), material="mat_hand")
        self._finish(g, name, p, R)

    def _finish(self, g, name: str, p: F64, R: F64) -> None:
        g.contype = 0
        g.conaffinity = 0
        g.group = GROUP_HAND
        self.parts.append((name, p, R))

    def bind(self, model, geom_label: NDArray[np.int32]) -> list[int]:
        """Find the hand's geoms in the compiled model and label them :data:`HAND_LABEL` in ``geom_label`` -> ids."""
        self.geom_ids = [int(model.geom(name).id) for name, _, _ in self.parts]
        geom_label[self.geom_ids] = HAND_LABEL
        return self.geom_ids

    def place(self, data, T_mj_cam: F64) -> None:
        """Put the hand in front of the camera at ``T_mj_cam`` (OpenCV camera pose, MuJoCo world)."""
        R, t = T_mj_cam[:3, :3], T_mj_cam[:3, 3]
        for gid, (_, p, Rg) in zip(self.geom_ids, self.parts, strict=True):
            data.geom_xpos[gid] = R @ p + t
            data.geom_xmat[gid] = (R @ Rg).ravel()
