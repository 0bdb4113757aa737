"""Build the DPVO layout manifest and the random-weight parity fixture from the reference's own module definitions.

    python scripts/dpvo_parity_fixture.py --reference ~/src/DPVO [--out tests/fixtures]

``--reference`` is a checkout of github.com/princeton-vl/DPVO; its ``dpvo/net.py``, ``blocks.py``,
``extractor.py`` and ``utils.py`` run from there under CPU torch and none of it is copied. Their
compiled imports are replaced by stand-ins, written here as plain loops that follow the
reference's C++ / CUDA rules:

* ``torch_scatter.scatter_softmax`` / ``scatter_sum`` (SoftAgg): a loop over the groups;
* ``fastba.neighbors`` (C++): per patch, its edges stably sorted by target frame, previous / next;
* ``altcorr``, ``lietorch``, ``fastba.BA``, ``ba``, ``projective_ops``: not called by the parts run
  here (the encoders and the update operator); importing them raises nothing, calling them raises.

The script

1. builds the reference ``VONet()`` and writes ``dpvo_layout.json``: every key of its state dict
   with the ``module.`` prefix of the official ``dpvo.pth`` and its shape (the checkpoint's extra
   ``module.update.lmbda`` is not defined by the published code and is listed apart);
2. loads the seeded random weights of :func:`byogg.odometry.dpvo.weights.seeded_state_dict` into it,
   runs ``patchify.fnet`` / ``patchify.inet`` on a seeded 64x32 image and ``update`` on seeded edges
   (repeated patches and frame pairs, so that the neighbours and both aggregations matter), and
   writes ``dpvo_parity.npz`` (inputs, outputs; the weights are re-made from the seed);
3. runs byogg's port on the same input and prints the largest difference of every output.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import types
from pathlib import Path

import numpy as np
import torch

from byogg.odometry.dpvo.net import DPVONet, normalise_image
from byogg.odometry.dpvo.weights import seeded_state_dict

SEED = 2512
H, W, E = 32, 64, 24


def _scatter_softmax(src, index, dim=1):
    out = torch.empty_like(src)
    for g in index.unique():
        sel = (index == g).nonzero()[:, 0]
        out[:, sel] = torch.softmax(src[:, sel], dim=1)
    return out


def _scatter_sum(src, index, dim=1):
    n = int(index.max()) + 1
    out = torch.zeros(src.shape[0], n, *src.shape[2:], dtype=src.dtype)
    for e in range(index.numel()):
        out[:, int(index[e])] += src[:, e]
    return out


def _neighbors(ii, jj):
    ix = torch.full_like(ii, -1)
    jx = torch.full_like(ii, -1)
    for g in ii.unique():
        idx = sorted((ii == g).nonzero()[:, 0].tolist(), key=lambda e: int(jj[e]))  # sorted() is stable
        for a, e in enumerate(idx):
            ix[e] = idx[a - 1] if a > 0 else -1
            jx[e] = idx[a + 1] if a + 1 < len(idx) else -1
    return ix, jx


def _not_here(*_a, **_k):
    raise RuntimeError("compiled DPVO operator: not available under CPU torch")


def load_reference(root: Path) -> types.ModuleType:
    """The reference ``dpvo.net`` module, imported from ``root/dpvo`` with the stand-ins above."""
    pkg = types.ModuleType("dpvo")
    pkg.__path__ = [str(root / "dpvo")]
    sys.modules["dpvo"] = pkg
    ts = types.ModuleType("torch_scatter")
    ts.scatter_softmax, ts.scatter_sum = _scatter_softmax, _scatter_sum
    sys.modules["torch_scatter"] = ts
    fastba = types.ModuleType("dpvo.fastba")
    fastba.neighbors, fastba.BA, fastba.reproject = _neighbors, _not_here, _not_here
    lie = types.ModuleType("dpvo.lietorch")
    lie.SE3 = lie.Sim3 = type("SE3", (), {})
    altcorr = types.ModuleType("dpvo.altcorr")
    altcorr.corr = altcorr.patchify = _not_here
    ba = types.ModuleType("dpvo.ba")
    ba.BA = _not_here
    pops = types.ModuleType("dpvo.projective_ops")
    for name, mod in (("fastba", fastba), ("lietorch", lie), ("altcorr", altcorr), ("ba", ba), ("projective_ops", pops)):
        sys.modules[f"dpvo.{name}"] = mod
        setattr(pkg, name, mod)
    for name in ("utils", "blocks", "extractor", "net"):
        spec = importlib.util.spec_from_file_location(f"dpvo.{name}", root / "dpvo" / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[f"dpvo.{name}"] = mod
        spec.loader.exec_module(mod)
    return sys.modules["dpvo.net"]


def edges(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """E edges over 6 patches of 3 frames into 4 frames: repeated patches and (i, j) pairs, shuffled."""
    kk = rng.integers(0, 6, E)
    ii = kk // 2
    jj = rng.integers(0, 4, E)
    return ii.astype(np.int64), jj.astype(np.int64), kk.astype(np.int64)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference", type=Path, required=True, help="checkout of princeton-vl/DPVO")
    ap.add_argument("--out", type=Path, default=Path("tests/fixtures"))
    args = ap.parse_args()
    torch.set_grad_enabled(False)
    ref = load_reference(args.reference.expanduser())
    vonet = ref.VONet()
    layout = {f"module.{k}": list(v.shape) for k, v in vonet.state_dict().items()}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "dpvo_layout.json").write_text(json.dumps({
        "source": "princeton-vl/DPVO dpvo/net.py VONet() state dict, with the DataParallel prefix of dpvo.pth",
        "dropped_by_the_reference_loader": ["module.update.lmbda (any key containing update.lmbda)"],
        "keys": layout}, indent=1) + "\n")

    sd = seeded_state_dict(SEED, {k[len("module."):]: tuple(v) for k, v in layout.items()})
    vonet.load_state_dict(sd, strict=True)
    vonet.eval()
    rng = np.random.default_rng(SEED + 1)
    image = rng.integers(0, 256, (3, H, W), dtype=np.uint8)
    x = normalise_image(torch.from_numpy(image))[None, None]
    fmap = vonet.patchify.fnet(x)[0] / 4.0
    imap = vonet.patchify.inet(x)[0] / 4.0
    ii, jj, kk = edges(rng)
    net = rng.standard_normal((1, E, 384)).astype(np.float32)
    inp = rng.standard_normal((1, E, 384)).astype(np.float32)
    corr = rng.standard_normal((1, E, 882)).astype(np.float32)
    t = torch.from_numpy
    net1, (delta, weight, _) = vonet.update(t(net), t(inp), t(corr), None, t(ii), t(jj), t(kk))
    np.savez_compressed(args.out / "dpvo_parity.npz", seed=SEED, image_bgr_u8=image, fmap=fmap.numpy(),
                        imap=imap.numpy(), ii=ii, jj=jj, kk=kk, net=net, inp=inp, corr=corr,
                        net_out=net1.numpy(), delta=delta.numpy(), weight=weight.numpy())

    ours = DPVONet().eval()
    ours.load_state_dict(sd, strict=True)
    f2, i2 = ours.patchify(normalise_image(torch.from_numpy(image))[None])
    n2, d2, w2 = ours.update(t(net), t(inp), t(corr), t(ii), t(jj), t(kk))
    for name, a, b in (("fmap", fmap, f2), ("imap", imap, i2), ("net", net1, n2), ("delta", delta, d2), ("weight", weight, w2)):
        print(f"{name:7s} max |ref - byogg| = {float((a - b).abs().max()):.3g}  (max |ref| {float(a.abs().max()):.3g})")
    print(f"wrote {args.out / 'dpvo_layout.json'} ({len(layout)} keys) and {args.out / 'dpvo_parity.npz'}")


if __name__ == "__main__":
    main()
