"""Shared fixtures of the MuJoCo sim tests: small, fast configurations and one generated sequence."""

from __future__ import annotations

import os

import pytest

from byogg.sim.approach import ApproachConfig
from byogg.sim.objects import PAPER_OBJECTS
from byogg.sim.scene import SceneConfig
from byogg.sim.sequences import SequenceConfig, generate_sequence

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="session")
def small_seq_cfg():
    """A 320x240 sequence config with short reaches and small textures (fast)."""
    pytest.importorskip("mujoco")

    return SequenceConfig(
        width_px=320,
        height_px=240,
        scene=SceneConfig(targets=PAPER_OBJECTS, n_objects_min=3, n_objects_max=5, texture_px=64,
                          structure_texture_px=128, shadow_px=512),
        approach=ApproachConfig(n_frames=(18, 22), hold_frames=(2, 3)),
    )


@pytest.fixture(scope="session")
def small_sequence(tmp_path_factory, small_seq_cfg):
    """One generated sequence folder (seed 7), shared by the read-only tests."""

    out = tmp_path_factory.mktemp("synth") / "seq"
    return generate_sequence(small_seq_cfg, 7, out)
