import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("MPLBACKEND", "Agg")

import contextlib

# MuJoCo's EGL context (Mesa llvmpipe) and triton both bundle LLVM: loading triton *after* an EGL
# context exists segfaults the process, and torch loads triton lazily (at the first optimizer step).
# Every pytest process loads it here first, before any test can render.
with contextlib.suppress(ImportError):
    import triton  # noqa: F401

import numpy as np
import pytest

from byogg.geometry.camera import HANNES_640x480
from byogg.io.sequence import SequenceWriter


def write_analytic_sequence(root, *, seed=0, n_frames=40, size=(320, 240), emg=None):
    """Render an approach in the analytic scene and write it in the sequence contract (+ truth/)."""
    from byogg.sim.analytic import make_demo_scene, render

    K = HANNES_640x480.scaled(*size)
    rng = np.random.default_rng(seed)
    demo = make_demo_scene(rng)
    poses = demo.trajectory(rng=rng, n_frames=n_frames)
    with SequenceWriter(root, K, fps=30) as w:
        (w.tmp / "truth" / "seg").mkdir(parents=True)
        for i, T in enumerate(poses):
            rgb, depth, seg = render(demo.scene, K, T)
            w.add(rgb, depth_m=depth, T_world_cam=T)
            if i == 0:
                import cv2

                cv2.imwrite(str(w.tmp / "truth" / "seg" / "000000.png"), seg.astype(np.uint16))
        import json

        (w.tmp / "truth" / "objects.json").write_text(json.dumps({"target_id": int(demo.target.index)}))
        w.finish(emg=emg, meta={"source": "byogg.sim.analytic", "seed": seed})
    return root, demo, poses


@pytest.fixture(scope="session")
def analytic_seq(tmp_path_factory):
    root = tmp_path_factory.mktemp("seqs") / "analytic0"
    return write_analytic_sequence(root)


@pytest.fixture()
def small_seq(tmp_path):
    """A tiny valid sequence (8 frames, 64x48) to corrupt in error tests."""
    from byogg.geometry.camera import Intrinsics

    K = Intrinsics(fx=60.0, fy=60.0, cx=31.5, cy=23.5, width_px=64, height_px=48)
    rng = np.random.default_rng(1)
    with SequenceWriter(tmp_path / "seq", K) as w:
        for _ in range(8):
            w.add(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8), depth_m=np.full((48, 64), 0.5))
    return tmp_path / "seq"


@pytest.fixture(scope="session")
def load_script():
    """``load_script("name")``: the module ``scripts/name.py`` of the repository, imported from its file."""
    import importlib.util
    from pathlib import Path

    def load(name: str):
        path = Path(__file__).resolve().parents[1] / "scripts" / f"{name}.py"
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    return load


@pytest.fixture(scope="session")
def batchnorm_like_trained():
    """A function giving a torch network's BatchNorms non-trivial statistics and affine parameters (in place, as
    after training), so that folding or unfolding them is exercised; it returns the network in eval mode."""

    def apply(net):
        import torch

        with torch.no_grad():
            for m in net.modules():
                if isinstance(m, torch.nn.BatchNorm2d):
                    m.running_mean.uniform_(-0.5, 0.5)
                    m.running_var.uniform_(0.5, 2.0)
                    m.weight.uniform_(0.5, 1.5)
                    m.bias.uniform_(-0.2, 0.2)
        return net.eval()

    return apply
