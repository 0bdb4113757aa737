"""``contact_graspnet``: NVIDIA's Contact-GraspNet (Sundermeyer et al., ICRA 2021) in PyTorch, loading its checkpoint.

The network (:mod:`.net`) mirrors the original TF variable scopes one to one, so NVIDIA's
``scene_test_2048_bs3_hor_sigma_001`` checkpoint loads exactly once converted (:mod:`.weights`,
``byogg convert contact-graspnet``); its PointNet++ operators (:mod:`.ops`) follow the original kernels
and run on CPU and CUDA; the steps around it (:mod:`.postprocess`, :mod:`.generator`) are the reference's
inference. ``docs/grasps.md`` has the conventions, the parity evidence and the speed.

Importing this package needs no torch; the ``torch`` extra is needed to create the generator.
"""

from byogg.errors import require_package
from byogg.grasp.base import GRASP
from byogg.grasp.contact_graspnet.config import CGN_WEIGHTS_SOURCE, CGNArchitecture, ContactGraspNetConfig

__all__ = ["CGNArchitecture", "ContactGraspNetConfig", "CGN_WEIGHTS_SOURCE"]


@GRASP.register(
    "contact_graspnet",
    config=ContactGraspNetConfig,
    extra="torch",
    requires=("torch", "safetensors"),
    summary="NVIDIA's Contact-GraspNet (its converted TF checkpoint; PyTorch, CPU or CUDA)",
)
def _make_contact_graspnet(cfg: ContactGraspNetConfig):
    require_package("torch", "torch")
    require_package("safetensors", "torch")
    from byogg.grasp.contact_graspnet.generator import ContactGraspNetGenerator  # imports torch

    return ContactGraspNetGenerator(cfg)
