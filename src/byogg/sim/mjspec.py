"""Small helpers for building MuJoCo models with ``MjSpec``, shared by the scene and the hand.

MuJoCo comes with the ``sim`` extra: :func:`load_mujoco` imports it when a model is built (and
names the extra when it is missing), so importing this module needs nothing beyond numpy.

Conventions: MuJoCo quaternions are ``(w, x, y, z)``; byogg's are ``(x, y, z, w)``
(:func:`byogg.geometry.se3.quat_xyzw_from_matrix`). Texture images are (H, W, 3) uint8 RGB with
row 0 at the top (MuJoCo's texture v axis points up: the rows are flipped on the way in).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from byogg.errors import require_package
from byogg.geometry.se3 import quat_xyzw_from_matrix

__all__ = ["load_mujoco", "quat_wxyz", "add_texture", "add_material"]


def load_mujoco() -> Any:
    """The ``mujoco`` module (a :class:`~byogg.errors.MissingDependencyError` naming the ``sim`` extra if absent)."""
    return require_package("mujoco", "sim")


def quat_wxyz(R: NDArray[np.float64]) -> list[float]:
    """MuJoCo quaternion ``[w, x, y, z]`` of a (3, 3) rotation matrix."""
    x, y, z, w = quat_xyzw_from_matrix(R)
    return [float(w), float(x), float(y), float(z)]


def add_texture(spec: Any, name: str, img: NDArray[np.uint8]) -> None:
    """Add a 2D RGB texture ``name`` holding ``img`` (H, W, 3) uint8 to an ``MjSpec``."""
    mj = load_mujoco()
    h, w = img.shape[:2]
    t = spec.add_texture(name=name, type=mj.mjtTexture.mjTEXTURE_2D, width=w, height=h, nchannel=3)
    t.data = np.ascontiguousarray(img[::-1]).tobytes()  # MuJoCo's v axis points up


def add_material(spec: Any, name: str, texture: str, *, repeat: tuple[float, float] = (1.0, 1.0),
                 uniform: bool = False, specular: float = 0.3, shininess: float = 0.3,
                 reflectance: float = 0.0) -> None:
    """Add a material ``name`` painted with ``texture`` (``repeat``: texture repetitions, ``uniform``: per metre)."""
    mj = load_mujoco()
    m = spec.add_material(name=name)
    m.textures[mj.mjtTextureRole.mjTEXROLE_RGB] = texture
    m.texrepeat = list(repeat)
    m.texuniform = uniform
    m.specular = specular
    m.shininess = shininess
    m.reflectance = reflectance
