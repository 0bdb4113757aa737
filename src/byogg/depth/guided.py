"""Edge-aware refinement of an upsampled depth map: the guided filter (He, Sun, Tang, ECCV 2010).

A low-resolution network (``tiny`` runs at 160x120) gives a depth map whose object edges are smeared over
several pixels once it is resized to the frame: the depth ramps from the object down to the table, and a
grasp generator finds no gap a finger fits in. The guided filter takes the frame's own grey image ``I`` as
the guide and models the depth ``p`` as a local linear function of it, ``q = a_k I + b_k`` in every
``(2r + 1)^2`` window ``w_k``:

    a_k = cov_k(I, p) / (var_k(I) + eps),    b_k = mean_k(p) - a_k mean_k(I),
    q_i = mean_{k: i in w_k}(a_k) I_i + mean_{k: i in w_k}(b_k)        (He et al., eqs. 7, 8, 6)

so the depth follows the image's edges where the image has them and stays a local mean where it is flat
(``eps`` sets which image contrasts count as edges, in guide units squared). It is written here with
OpenCV box filters (O(N), about 5 ms at 640x480 on this 2-core CPU) rather than taken from
``opencv-contrib`` (``cv2.ximgproc.guidedFilter``): that wheel replaces the ``opencv-python-headless``
the core install depends on. ``tests/depth/test_depth_guided.py`` checks it against a direct evaluation
of the equations above, window by window.

CONVENTIONS: images (H, W) float32; borders are reflected (the windows at the border are the reflected
ones, not shrunk).
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.errors import InputError
from byogg.validate import check_positive, fail

__all__ = ["guided_filter", "grey_guide"]

F32 = NDArray[np.float32]


def _box(x: F32, r: int) -> F32:
    return cv2.boxFilter(x, -1, (2 * r + 1, 2 * r + 1), normalize=True, borderType=cv2.BORDER_REFLECT)


def grey_guide(image_rgb_u8: NDArray[np.uint8]) -> F32:
    """(H, W) float32 grey image in [0, 1] of an (H, W, 3) uint8 RGB image (the guide)."""
    return cv2.cvtColor(image_rgb_u8, cv2.COLOR_RGB2GRAY).astype(np.float32) / np.float32(255.0)


def guided_filter(guide: np.ndarray, src: np.ndarray, radius_px: int, eps: float) -> F32:
    """The guided filter of ``src`` with ``guide`` (He et al. 2010, the grey-guide form).

    Args:
        guide: (H, W) guide image (e.g. :func:`grey_guide`, values in [0, 1]).
        src: (H, W) image to filter (e.g. depth in metres).
        radius_px: window radius r (the window is (2r + 1) x (2r + 1) pixels), >= 1.
        eps: regularisation (guide units squared), > 0: larger smooths across weaker edges.

    Returns:
        (H, W) float32 filtered ``src``.

    Raises:
        InputError: the two images are not 2-D of the same shape.
        ConfigError: ``radius_px < 1`` or ``eps <= 0``.
    """
    I = np.asarray(guide, dtype=np.float32)  # noqa: E741  (the paper's name)
    p = np.asarray(src, dtype=np.float32)
    if I.ndim != 2 or I.shape != p.shape:
        raise InputError(
            f"guided_filter: expected two (H, W) images of one shape, got {I.shape} and {p.shape}"
        )
    if int(radius_px) != radius_px or radius_px < 1:
        fail("guided_filter.radius_px", "an integer >= 1", radius_px)
    check_positive("guided_filter.eps", eps)
    r = int(radius_px)
    mean_I, mean_p = _box(I, r), _box(p, r)
    cov_Ip = _box(I * p, r) - mean_I * mean_p
    var_I = _box(I * I, r) - mean_I * mean_I
    a = cov_Ip / (var_I + np.float32(eps))
    b = mean_p - a * mean_I
    return _box(a, r) * I + _box(b, r)
