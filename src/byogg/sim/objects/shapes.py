"""How each catalogue object is shaped: YCB-like parts, paint hints, rest poses and grasp aims.

Every builder returns ``(parts, materials, rest poses, grasp aims (K, 3) m, mass kg)`` in the
object's modelling frame (:data:`~byogg.sim.objects.model.Builder`); :func:`byogg.sim.objects.make_object`
re-centres it on the bounding box. Fixed objects are builders themselves (:func:`mustard_bottle`,
...); the families (:func:`can`, :func:`box`, :func:`bottle`, :func:`ball`) return a builder for
given dimensions. Non-convex shapes (a mug handle, a banana, a hammer) are split into nearly
convex parts, since MuJoCo collides a mesh as its convex hull.

Dimensions follow the YCB object set where an object has a YCB counterpart (rounded to the
millimetre); the others are typical of the real thing. Metres, kilograms, degrees in rotations.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from byogg.sim.objects.mesh import box_mesh, revolve, split_path, sweep
from byogg.sim.objects.model import MaterialHint, Part, RestPose

__all__ = [
    "UPRIGHT",
    "mustard_bottle",
    "baseball",
    "mug",
    "small_box",
    "spray_bottle",
    "can",
    "box",
    "chips_can",
    "bottle",
    "glass",
    "bowl",
    "ball",
    "apple",
    "lemon",
    "banana",
    "hammer",
    "screwdriver",
    "marker",
]

F64 = NDArray[np.float64]

_I3 = np.eye(3)


def _rx(deg: float) -> F64:
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(deg: float) -> F64:
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


UPRIGHT = RestPose("upright", _I3, 1.0)


def _side_poses(w: float = 1.0) -> list[RestPose]:
    return [RestPose("side_x", _rx(90.0), w), RestPose("side_y", _ry(90.0), w)]


def _all_faces(w: float = 1.0) -> list[RestPose]:
    return [UPRIGHT, RestPose("side_x", _rx(90.0), w), RestPose("side_y", _ry(90.0), w)]


def _random_rotations(n: int = 6) -> list[RestPose]:
    # fixed, spread orientations for balls (a ball rolls to rest whatever the orientation)
    rots = [_I3, _rx(90), _ry(90), _rx(45) @ _ry(30), _ry(120) @ _rx(-60), _rx(170) @ _ry(10)]
    return [RestPose(f"r{i}", r, 1.0) for i, r in enumerate(rots[:n])]


def _cyl_profile(r: float, h: float, *, bevel: float = 0.0, z0: float = 0.0) -> F64:
    if bevel <= 0:
        return np.array([[0, z0], [r, z0], [r, z0 + h], [0, z0 + h]], dtype=np.float64)
    b = bevel
    return np.array([[0, z0], [r - b, z0], [r, z0 + b], [r, z0 + h - b], [r - b, z0 + h], [0, z0 + h]], dtype=np.float64)


def _can_parts(r: float, h: float) -> list[Part]:
    rim = 0.003
    prof = np.array([
        [0, 0.004], [r - 0.006, 0.004], [r - 0.004, 0.0], [r - 0.001, 0.0], [r, 0.006], [r, h - 0.008],
        [r - 0.001, h - 0.002], [r - 0.002, h], [r - 0.004, h], [r - 0.005, h - rim], [0, h - rim],
    ])
    return [Part(revolve(prof, n_seg=48), "body")]


def _sphere_profile(r: float, n: int = 20, z0: float = 0.0, squash: float = 1.0) -> F64:
    t = np.linspace(-np.pi / 2, np.pi / 2, n)
    return np.stack([r * np.cos(t), z0 + squash * r * (1 + np.sin(t))], axis=1)


# ---- the paper's five objects ----------------------------------------------------------------------------


def mustard_bottle() -> tuple:
    # YCB 006_mustard_bottle: 58 x 95 x 190 mm, flattened body, shoulder, cap with slanted nozzle
    zs = np.array([0.0, 0.002, 0.02, 0.09, 0.13, 0.148, 0.158, 0.163])
    a = np.array([0.044, 0.0475, 0.0478, 0.0465, 0.044, 0.034, 0.022, 0.016])
    b = np.array([0.026, 0.029, 0.0292, 0.0285, 0.027, 0.022, 0.017, 0.0145])
    prof = np.concatenate([[[0, 0, 0.0]], np.stack([a, b, zs], 1), [[0, 0, 0.163]]])
    body = revolve(prof, n_seg=56, exponent=3.0)
    cap_prof = np.array([[0, 0.162], [0.0155, 0.162], [0.0155, 0.176], [0.011, 0.180], [0, 0.180]])
    cap = revolve(cap_prof, n_seg=32)
    noz_prof = np.array([[0, 0.179], [0.0065, 0.179], [0.004, 0.19], [0.0, 0.19]])
    nozzle = revolve(noz_prof, n_seg=16, offset_xy=np.array([[0.0, 0], [0.0, 0], [0.006, 0], [0.006, 0]]))
    parts = [Part(body, "body"), Part(cap, "cap"), Part(nozzle, "cap")]
    mats = {
        "body": MaterialHint(("label",), hue=0.14, sat=(0.8, 1.0), val=(0.8, 1.0), specular=(0.3, 0.6), shininess=(0.4, 0.8)),
        "cap": MaterialHint(("speckle",), hue=0.13, sat=(0.8, 1.0), val=(0.7, 0.95)),
    }
    rest = [UPRIGHT, RestPose("side_y", _ry(90.0), 0.3)]
    aims = np.array([[0, 0, 0.07], [0, 0, 0.09], [0, 0, 0.11]])
    return parts, mats, rest, aims, 0.43


def baseball() -> tuple:
    r = 0.0365  # YCB 055_baseball: 73 mm
    ball = revolve(_sphere_profile(r, 24), n_seg=48)
    mats = {"body": MaterialHint(("ball",), hue=0.1, sat=(0.0, 0.12), val=(0.8, 0.95), specular=(0.05, 0.2))}
    aims = np.array([[0, 0, r]])
    return [Part(ball, "body")], mats, _random_rotations(), aims, 0.148


def mug() -> tuple:
    # YCB 025_mug: body ~80 mm diameter x 82 mm, handle -> 117 mm overall
    r, h, wall, bottom = 0.040, 0.082, 0.004, 0.006
    prof = np.array([
        [0, 0.0], [r - 0.004, 0.0], [r - 0.001, 0.002], [r, 0.006], [r, h - 0.001], [r - 0.001, h],
        [r - wall + 0.001, h], [r - wall, h - 0.001], [r - wall, bottom + 0.004], [r - wall - 0.004, bottom], [0, bottom],
    ])
    body = revolve(prof, n_seg=56)
    # handle: a C-shaped elliptic tube in the x-z plane, split in 4 nearly convex pieces
    # a "D" whose ends leave the wall horizontally, so the tube's end caps stay inside the wall
    t = np.linspace(-np.pi / 2, np.pi / 2, 25)
    hx, hz, zc = 0.031, 0.026, 0.043
    path = np.stack([r - 0.0015 + hx * np.sqrt(np.clip(np.cos(t), 0, 1)), np.zeros_like(t), zc + hz * np.sin(t)], axis=1)
    pieces = [sweep(p, 0.0045, 0.007, n_seg=14, up=(0, 1, 0)) for p in split_path(path, 4)]
    parts = [Part(body, "body")] + [Part(p, "body") for p in pieces]
    mats = {"body": MaterialHint(("speckle", "label", "marble"), hue=0.0, sat=(0.6, 0.95), val=(0.5, 0.9),
                                 specular=(0.4, 0.8), shininess=(0.5, 0.9))}
    rest = [UPRIGHT]
    aims = np.array([[0, 0, 0.045], [0, 0, 0.035]])
    return parts, mats, rest, aims, 0.12


def small_box() -> tuple:
    # a stock-cube box (unknown object of the paper): 62 x 36 x 50 mm
    box = box_mesh((0.062, 0.036, 0.050), (0, 0, 0.025))
    mats = {"body": MaterialHint(("label",), hue=0.02, sat=(0.7, 1.0), val=(0.6, 0.95), texrepeat=1.0)}
    aims = np.array([[0, 0, 0.025]])
    return [Part(box, "body")], mats, _all_faces(0.5), aims, 0.09


def spray_bottle() -> tuple:
    # an orange spray bottle (unknown object of the paper): body 85 x 55, 250 mm tall with trigger head
    zs = np.array([0.0, 0.003, 0.03, 0.09, 0.15, 0.172, 0.185])
    a = np.array([0.039, 0.0425, 0.043, 0.040, 0.042, 0.030, 0.016])
    b = np.array([0.025, 0.0275, 0.028, 0.026, 0.027, 0.021, 0.015])
    body = revolve(np.concatenate([[[0, 0, 0.0]], np.stack([a, b, zs], 1), [[0, 0, 0.185]]]), n_seg=56, exponent=2.6)
    neck = revolve(_cyl_profile(0.0145, 0.02, z0=0.184, bevel=0.001), n_seg=28)
    head = box_mesh((0.075, 0.032, 0.045), (0.012, 0, 0.2265))
    nozzle = revolve(_cyl_profile(0.007, 0.012, z0=0.0), n_seg=16).transformed(_ry(90.0), np.array([0.049, 0, 0.235]))
    trigger = box_mesh((0.012, 0.020, 0.042), (0.036, 0, 0.190))
    parts = [Part(body, "body"), Part(neck, "cap"), Part(head, "cap"), Part(nozzle, "cap"), Part(trigger, "cap")]
    mats = {
        "body": MaterialHint(("label", "speckle"), hue=0.07, sat=(0.8, 1.0), val=(0.8, 1.0), specular=(0.3, 0.6)),
        "cap": MaterialHint(("speckle",), hue=0.0, sat=(0.0, 0.2), val=(0.85, 1.0)),
    }
    rest = [UPRIGHT]
    aims = np.array([[0, 0, 0.07], [0, 0, 0.1], [0, 0, 0.13]])
    return parts, mats, rest, aims, 0.35


# ---- extras ---------------------------------------------------------------------------------------------


def can(r: float, h: float, hue: float | None, mass: float) -> Callable[[], tuple]:
    def build() -> tuple:
        mats = {"body": MaterialHint(("label",), hue=hue, specular=(0.4, 0.9), shininess=(0.5, 0.9))}
        return _can_parts(r, h), mats, [UPRIGHT] + _side_poses(0.25), np.array([[0, 0, 0.5 * h]]), mass
    return build


def box(size: tuple[float, float, float], hue: float | None, mass: float, kinds: tuple[str, ...] = ("label",),
             upright_w: float = 1.0) -> Callable[[], tuple]:
    def build() -> tuple:
        mats = {"body": MaterialHint(kinds, hue=hue)}
        rest = [RestPose("upright", _I3, upright_w), RestPose("side_x", _rx(90.0), 1.0), RestPose("side_y", _ry(90.0), 1.0)]
        return [Part(box_mesh(size, (0, 0, size[2] / 2)), "body")], mats, rest, np.array([[0, 0, size[2] / 2]]), mass
    return build


def chips_can() -> tuple:
    # YCB 001_chips_can: 75 x 250 mm
    r, h = 0.0375, 0.25
    body = revolve(_cyl_profile(r, h - 0.012, bevel=0.002), n_seg=48)
    lid = revolve(_cyl_profile(r + 0.001, 0.013, z0=h - 0.013, bevel=0.002), n_seg=48)
    mats = {"body": MaterialHint(("label",), hue=0.0), "cap": MaterialHint(("speckle",), hue=None, val=(0.3, 0.9))}
    return [Part(body, "body"), Part(lid, "cap")], mats, [UPRIGHT] + _side_poses(0.3), np.array([[0, 0, 0.12]]), 0.2


def bottle(r: float, h_body: float, r_neck: float, h_neck: float, hue: float | None, mass: float,
            exponent: float = 2.0, b_ratio: float = 1.0, kinds: tuple[str, ...] = ("label",)) -> Callable[[], tuple]:
    def build() -> tuple:
        rb = r * b_ratio
        body_prof = np.array([[0, 0, 0], [r - 0.004, rb - 0.004, 0.0], [r, rb, 0.005], [r, rb, h_body]])
        shoulder = np.array([[r, rb, h_body], [0.7 * r + 0.3 * r_neck, 0.7 * rb + 0.3 * r_neck, h_body + 0.6 * h_neck],
                             [r_neck, r_neck, h_body + h_neck]])
        prof = np.concatenate([body_prof, [[0, 0, h_body]]])
        body = revolve(prof, n_seg=48, exponent=exponent)
        sh = revolve(np.concatenate([[[0, 0, h_body]], shoulder, [[0, 0, h_body + h_neck]]]), n_seg=48, exponent=exponent)
        cap_h = 0.02
        cap = revolve(_cyl_profile(r_neck + 0.0015, cap_h, z0=h_body + h_neck - 0.001, bevel=0.0015), n_seg=32)
        mats = {"body": MaterialHint(kinds, hue=hue, specular=(0.3, 0.8), shininess=(0.4, 0.9)),
                "cap": MaterialHint(("speckle",), hue=None)}
        parts = [Part(body, "body"), Part(sh, "body"), Part(cap, "cap")]
        aims = np.array([[0, 0, 0.45 * h_body], [0, 0, 0.65 * h_body]])
        return parts, mats, [UPRIGHT, RestPose("side_y", _ry(90.0), 0.3)], aims, mass
    return build


def glass() -> tuple:
    rb, rt, h, wall = 0.030, 0.040, 0.11, 0.0025
    prof = np.array([[0, 0], [rb, 0], [rt, h], [rt - wall, h], [rb - wall, 0.008], [0, 0.008]])
    mats = {"body": MaterialHint(("speckle", "fabric", "label"), hue=None, specular=(0.5, 0.9), shininess=(0.7, 1.0))}
    return [Part(revolve(prof, n_seg=48), "body")], mats, [UPRIGHT], np.array([[0, 0, 0.06]]), 0.2


def bowl() -> tuple:
    # YCB 024_bowl: 159 x 53 mm
    t = np.linspace(0, 1, 10)
    r_out = 0.035 + 0.0445 * np.sin(t * np.pi / 2) ** 0.8
    z_out = 0.053 * (1 - np.cos(t * np.pi / 2))
    outer = np.stack([r_out, z_out], 1)
    outer = np.concatenate([[[0, 0]], outer])
    inner = outer[1:][::-1].copy()
    inner[:, 0] -= 0.003
    inner[:, 1] += 0.003
    prof = np.concatenate([outer, inner, [[0, 0.003]]])
    mats = {"body": MaterialHint(("speckle", "marble"), hue=None, specular=(0.3, 0.8))}
    return [Part(revolve(prof, n_seg=56), "body")], mats, [UPRIGHT], np.array([[0.06, 0, 0.04]]), 0.15


def ball(r: float, hue: float | None, kinds: tuple[str, ...], mass: float, squash: float = 1.0) -> Callable[[], tuple]:
    def build() -> tuple:
        mesh = revolve(_sphere_profile(r, 22, squash=squash), n_seg=44)
        mats = {"body": MaterialHint(kinds, hue=hue, sat=(0.5, 0.95), val=(0.5, 0.95), specular=(0.05, 0.4))}
        return [Part(mesh, "body")], mats, _random_rotations() if squash == 1.0 else [UPRIGHT], np.array([[0, 0, squash * r]]), mass
    return build


def apple() -> tuple:
    t = np.linspace(0, 1, 22)
    r = 0.039 * np.sin(np.pi * t) ** 0.8 * (1 - 0.12 * t)
    z = 0.072 * t - 0.006 * np.sin(np.pi * t) ** 8
    prof = np.stack([r, z], 1)
    prof[0] = [0, 0.004]
    prof[-1] = [0, 0.066]
    body = revolve(prof, n_seg=40)
    stem = revolve(_cyl_profile(0.002, 0.014, z0=0.062), n_seg=8)
    mats = {"body": MaterialHint(("speckle",), hue=0.0, sat=(0.6, 0.95), val=(0.45, 0.85)),
            "cap": MaterialHint(("wood",), hue=0.08)}
    return [Part(body, "body"), Part(stem, "cap")], mats, [UPRIGHT], np.array([[0, 0, 0.035]]), 0.17


def lemon() -> tuple:
    t = np.linspace(0, 1, 22)
    r = 0.027 * np.sin(np.pi * t) ** 0.7
    z = 0.068 * t
    prof = np.stack([r, z], 1)
    mesh = revolve(prof, n_seg=36).transformed(_ry(90.0), np.array([-0.034, 0, 0.027]))
    mats = {"body": MaterialHint(("speckle",), hue=0.15, sat=(0.7, 1.0), val=(0.8, 1.0))}
    return [Part(mesh, "body")], mats, [UPRIGHT], np.array([[0, 0, 0.027]]), 0.1


def banana() -> tuple:
    # YCB 011_banana: ~190 mm long, 36 mm thick; lying, curved in the x-y plane
    t = np.linspace(-1, 1, 31)
    R = 0.16
    ang = t * 0.62
    path = np.stack([R * np.sin(ang), R * (1 - np.cos(ang)), np.full_like(t, 0.0)], axis=1)
    rad = 0.017 * np.clip(np.cos(t * np.pi / 2) ** 0.4, 0.25, 1.0)
    rad[-3:] = [0.007, 0.006, 0.005]
    pieces = []
    for idx in np.array_split(np.arange(len(t)), 5):
        lo, hi = idx[0], min(idx[-1] + 1, len(t) - 1)
        sl = slice(lo, hi + 1)
        pieces.append(sweep(path[sl], rad[sl], rad[sl] * 0.9, n_seg=10, exponent=1.6, up=(0, 0, 1)))
    z_lift = float(-min(p.vertices_m[:, 2].min() for p in pieces))
    pieces = [p.transformed(t=np.array([0, 0, z_lift])) for p in pieces]
    mats = {"body": MaterialHint(("speckle",), hue=0.14, sat=(0.7, 1.0), val=(0.75, 1.0))}
    return [Part(p, "body") for p in pieces], mats, [UPRIGHT], np.array([[0.0, 0.0, z_lift]]), 0.12


def hammer() -> tuple:
    L, r = 0.24, 0.012
    handle = revolve(_cyl_profile(r, L, bevel=0.003), n_seg=20, exponent=2.5).transformed(_ry(90.0), np.array([-L / 2, 0, 0.0]))
    head = box_mesh((0.026, 0.10, 0.026), (L / 2 - 0.01, 0.015, 0.0))
    parts = [Part(handle, "body"), Part(head, "cap")]
    z_lift = float(-min(p.mesh.vertices_m[:, 2].min() for p in parts))
    parts = [Part(p.mesh.transformed(t=np.array([0, 0, z_lift])), p.role) for p in parts]
    mats = {"body": MaterialHint(("wood",), hue=0.08), "cap": MaterialHint(("speckle", "marble"), hue=None, sat=(0, 0.2),
                                                                                val=(0.3, 0.7), specular=(0.6, 1.0))}
    return parts, mats, [UPRIGHT], np.array([[-0.04, 0, z_lift]]), 0.6


def screwdriver() -> tuple:
    handle = revolve(_cyl_profile(0.015, 0.10, bevel=0.004), n_seg=24, exponent=4.0).transformed(_ry(90.0), np.array([-0.1, 0, 0.0]))
    shaft = revolve(_cyl_profile(0.003, 0.10), n_seg=12).transformed(_ry(90.0), np.array([0.0, 0, 0.0]))
    parts = [Part(handle, "body"), Part(shaft, "cap")]
    mats = {"body": MaterialHint(("speckle", "label"), hue=None), "cap": MaterialHint(("speckle",), sat=(0, 0.1), val=(0.6, 0.9),
                                                                                    specular=(0.7, 1.0))}
    # it rests on its handle (the centre of mass is there); the thin shaft stays clear of the table
    z_lift = 0.015
    parts = [Part(p.mesh.transformed(t=np.array([0, 0, z_lift])), p.role) for p in parts]
    return parts, mats, [UPRIGHT], np.array([[-0.05, 0, z_lift]]), 0.15


def marker() -> tuple:
    # YCB 040_large_marker: 18 x 121 mm
    body = revolve(_cyl_profile(0.009, 0.09, bevel=0.001), n_seg=24).transformed(_ry(90.0), np.array([-0.06, 0, 0.0]))
    cap = revolve(_cyl_profile(0.0095, 0.031, bevel=0.003), n_seg=24).transformed(_ry(90.0), np.array([0.029, 0, 0.0]))
    parts = [Part(body, "body"), Part(cap, "cap")]
    parts = [Part(p.mesh.transformed(t=np.array([0, 0, 0.0095])), p.role) for p in parts]
    mats = {"body": MaterialHint(("label",), sat=(0, 0.15), val=(0.85, 1.0)), "cap": MaterialHint(("speckle",), hue=None)}
    return parts, mats, [UPRIGHT], np.array([[0.0, 0, 0.0095]]), 0.016

