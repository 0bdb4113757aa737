"""``dpvo``: DPVO (Deep Patch Visual Odometry, Teed et al. 2023) in pure PyTorch, made metric by D0 at F0.

A port of princeton-vl/DPVO's inference with no compiled extension, the same code on CPU and CUDA:

- :mod:`~byogg.odometry.dpvo.config`: :class:`DPVOConfig` (the authors' default.yaml operating point);
- :mod:`~byogg.odometry.dpvo.net`: the encoders and the update operator (the official module tree);
- :mod:`~byogg.odometry.dpvo.weights`: strict loading of the official ``dpvo.pth``;
- :mod:`~byogg.odometry.dpvo.corr`: patch extraction and the two-level correlation;
- :mod:`~byogg.odometry.dpvo.lie`: SE(3) in DPVO's ``(t, q_xyzw)`` layout;
- :mod:`~byogg.odometry.dpvo.ba`: reprojection and the bundle adjustment with its Schur complement;
- :mod:`~byogg.odometry.dpvo.runtime`: the per-frame logic (motion probe, edges, keyframes);
- :mod:`~byogg.odometry.dpvo.odometry`: :class:`DPVOOdometry`, the Odometry protocol and the metric scale.

Importing this package needs no torch; creating the component needs the ``torch`` extra and the
weights (``docs/odometry.md``, "DPVO").
"""

from byogg.errors import require_package
from byogg.odometry.base import ODOMETRY
from byogg.odometry.dpvo.config import DPVO_LAYOUT, DPVO_WEIGHTS_SOURCE, DPVOConfig

__all__ = ["DPVOConfig", "DPVO_WEIGHTS_SOURCE", "DPVO_LAYOUT"]


@ODOMETRY.register(
    "dpvo",
    config=DPVOConfig,
    extra="torch",
    requires=("torch",),
    summary="DPVO (deep patch VO, official dpvo.pth) in pure PyTorch on CPU or CUDA, metric by D0's median ratio at F0",
)
def _make_dpvo(cfg: DPVOConfig):
    require_package("torch", "torch")
    from byogg.odometry.dpvo.odometry import DPVOOdometry  # imports torch

    return DPVOOdometry(cfg)
