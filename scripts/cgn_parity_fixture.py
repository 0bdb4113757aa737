"""Build the Contact-GraspNet parity fixture from NVIDIA's original TF code (needs ``pip install 'byogg[convert]'``).

    python scripts/cgn_parity_fixture.py --reference ~/src/contact_graspnet [--out tests/fixtures]

Besides tensorflow-cpu, the original's ``tf.compat.v1.layers.batch_normalization`` needs Keras 2 under
TF >= 2.16: ``pip install --no-deps tf-keras==<the TF version>`` (the script sets ``TF_USE_LEGACY_KERAS=1``).

``--reference`` is a checkout of github.com/NVlabs/contact_graspnet; its code runs from there and none of
it is copied. The script

1. builds the original graph (``GraspEstimator.build_network``, ``contact_graspnet.get_model``, the
   ``pointnet2`` layers and ``tf_util``) under tensorflow-cpu in TF1 graph mode, with the PointNet++ ops
   (``tf_sampling``, ``tf_grouping``, ``tf_interpolate``: CUDA-only or compiled kernels) replaced by the
   TF-native equivalents below, which follow the kernels' rules (FPS from index 0 with the 512-thread tie
   rule, first-in-index-order ball query padded with the first hit, 3-NN by squared distance);
2. sets every model variable at random (weights and biases, and the batch-norm gamma, beta, moving mean
   and a moving variance spread over [1e-3, 2] so that the 1e-3 epsilon matters), rounded to float16
   values so that the committed weights can be float16 and still exact, adds Adam slots (as NVIDIA's
   checkpoint has them) and saves a TF checkpoint;
3. runs a fixed synthetic scene (a table and three objects, camera frame) through the network and through
   the reference's own ``predict_grasps`` (axis flip, mean centring, selection);
4. converts the checkpoint with ``byogg.grasp.contact_graspnet.weights.convert_checkpoint`` and runs
   byogg's network and generator on the same input, printing the largest difference of every output.

Written files (``--out``): ``cgn_parity_weights.safetensors`` (float16 copy of the converted weights) and
``cgn_parity.npz`` (input, reference outputs, the settings as JSON). The default sizes (2048 input points,
512/128/64 centres) keep the fixture and its test small; ``--num-points 20000 --npoints 2048,512,128``
runs the published sizes (nothing is written then unless ``--out`` is given).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import types
from pathlib import Path

import numpy as np

BLOCK = 512  # threads of the original FPS kernel


def _tf_ops(tf):
    """Module objects standing in for tf_sampling, tf_grouping and tf_interpolate (TF-native ops)."""

    def farthest_point_sample(npoint, inp):
        b, n = int(inp.shape[0]), int(inp.shape[1])
        k = tf.range(n)
        key = tf.broadcast_to((k % BLOCK) * n + k, (b, n))
        big = tf.fill((b, n), np.int32(2**31 - 1))

        def body(j, old, temp, arr):
            p = tf.gather(inp, old, batch_dims=1)[:, None, :]
            d = (inp - p) * (inp - p)
            temp = tf.minimum(temp, (d[..., 0] + d[..., 1]) + d[..., 2])
            top = tf.reduce_max(temp, axis=1, keepdims=True)
            old = tf.cast(tf.argmin(tf.where_v2(tf.equal(temp, top), key, big), axis=1), tf.int32)
            return j + 1, old, temp, arr.write(j, old)

        arr = tf.TensorArray(tf.int32, size=npoint).write(0, tf.zeros((b,), tf.int32))
        _, _, _, arr = tf.while_loop(
            lambda j, *_: j < npoint, body, (1, tf.zeros((b,), tf.int32), tf.fill((b, n), 1e38), arr)
        )
        return tf.transpose(arr.stack())

    def gather_point(inp, idx):
        return tf.gather(inp, idx, batch_dims=1)

    def query_ball_point(radius, nsample, xyz1, xyz2):
        n = int(xyz1.shape[1])
        d = xyz2[:, :, None, :] - xyz1[:, None, :, :]
        d = d * d
        dist = tf.maximum(tf.sqrt((d[..., 0] + d[..., 1]) + d[..., 2]), 1e-20)
        inball = dist < radius
        rank = tf.broadcast_to(n - tf.range(n), tf.shape(inball))
        vals, idx = tf.math.top_k(tf.where_v2(inball, rank, -tf.ones_like(rank)), k=nsample)  # smallest indices first
        idx = tf.where_v2(vals > 0, idx, tf.broadcast_to(idx[..., :1], tf.shape(idx)))
        cnt = tf.reduce_sum(tf.cast(inball, tf.int32), axis=-1)
        return tf.where_v2(cnt[..., None] > 0, idx, tf.zeros_like(idx)), tf.minimum(cnt, nsample)

    def group_point(points, idx):
        return tf.gather(points, idx, batch_dims=1)

    def knn_point(k, xyz1, xyz2):
        d = tf.reduce_sum((xyz2[:, :, None, :] - xyz1[:, None, :, :]) ** 2, axis=-1)
        val, idx = tf.math.top_k(-d, k=k)
        return -val, idx

    def three_nn(xyz1, xyz2):
        m = int(xyz2.shape[1])
        d = xyz2[:, None, :, :] - xyz1[:, :, None, :]
        d = d * d
        neg, idx = tf.math.top_k(-((d[..., 0] + d[..., 1]) + d[..., 2]), k=min(3, m))  # ties: lower index first
        dist = -neg
        if m < 3:
            pad = 3 - m
            dist = tf.concat([dist, tf.fill(tf.concat([tf.shape(dist)[:2], [pad]], 0), np.float32(np.inf))], -1)
            idx = tf.concat([idx, tf.zeros(tf.concat([tf.shape(idx)[:2], [pad]], 0), tf.int32)], -1)
        return dist, idx

    def three_interpolate(points, idx, weight):
        g = tf.gather(points, idx, batch_dims=1)
        w = weight[..., None]
        return (g[:, :, 0] * w[:, :, 0] + g[:, :, 1] * w[:, :, 1]) + g[:, :, 2] * w[:, :, 2]

    mods = {
        "tf_sampling": {"farthest_point_sample": farthest_point_sample, "gather_point": gather_point},
        "tf_grouping": {"query_ball_point": query_ball_point, "group_point": group_point, "knn_point": knn_point},
        "tf_interpolate": {"three_nn": three_nn, "three_interpolate": three_interpolate},
    }
    for name, fns in mods.items():
        mod = types.ModuleType(name)
        mod.__dict__.update(fns)
        sys.modules[name] = mod


def _scene(n: int, seed: int) -> np.ndarray:
    """A tabletop seen from 0.7 m (OpenCV camera frame): a tilted table plane, a box, a cylinder, a sphere."""
    rng = np.random.default_rng(seed)
    parts = []
    k = n // 2
    u, v = rng.uniform(-0.3, 0.3, k), rng.uniform(-0.2, 0.25, k)
    parts.append(np.stack([u, 0.15 + 0.5 * v, 0.75 + v], 1))  # table, rising away from the camera
    k2 = (n - k) // 3
    box = rng.uniform([-0.2, -0.02, 0.62], [-0.12, 0.12, 0.70], (k2, 3))
    box[: k2 // 2, 2] = 0.62
    parts.append(box)
    th, h = rng.uniform(0, np.pi, k2), rng.uniform(-0.05, 0.12, k2)
    parts.append(np.stack([0.05 + 0.035 * np.cos(th), h, 0.72 - 0.035 * np.sin(th)], 1))
    k3 = n - k - 2 * k2
    q = rng.normal(size=(k3, 3))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[:, 2] = -np.abs(q[:, 2])
    parts.append(np.array([0.18, 0.06, 0.78]) + 0.045 * q)
    pc = np.concatenate(parts).astype(np.float32)
    return pc[rng.permutation(n)]


def _model_vars(tf, suffix: str) -> list:
    return [v for v in tf.global_variables() if v.name.startswith(("layer", "fa_layer", "fc"))
            and "/Adam" not in v.name and v.name.split(":")[0].endswith(suffix)]


def _var(tf, name: str):
    return [v for v in tf.global_variables() if v.name == name + ":0"][0]


def _condition_heads(tf, sess, rng: np.random.Generator) -> None:
    """Keep the float32 noise of the outputs small, so that 1e-4 tests the graph and not the rounding.

    The last layer of each head is scaled by 0.1 (logits of order 1), and the approach head is made
    mostly orthogonal to the baseline head (``fc1_app`` = ``fc1``; ``fc3_app`` = ``u x fc3`` plus 20 %
    noise): with independent random heads some raw approaches are nearly parallel to their baseline, and
    the orthogonalisation then amplifies float32 rounding a hundredfold.
    """
    for a, b in (("fc1", "fc1_app"),):
        for sub in ("weights", "biases", "bn/gamma", "bn/beta"):
            _var(tf, f"{b}/{sub}").load(sess.run(_var(tf, f"{a}/{sub}")), sess)
    u = np.array([0.3, 0.5, 0.81]) / np.linalg.norm([0.3, 0.5, 0.81])
    ux = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    wb, cb = sess.run(_var(tf, "fc3/weights")), sess.run(_var(tf, "fc3/biases"))
    wa = wb @ ux.T
    _var(tf, "fc3_app/weights").load((wa + 0.2 * np.std(wa) * rng.normal(size=wa.shape)).astype(np.float32), sess)
    _var(tf, "fc3_app/biases").load((ux @ cb).astype(np.float32), sess)
    for head in ("fc3", "fc3_app", "fc2_off", "fc2_seg"):
        for sub in ("weights", "biases"):
            v = _var(tf, f"{head}/{sub}")
            v.load(0.1 * sess.run(v), sess)


def _randomise(tf, sess, seed: int, feed_train: dict, bn_iterations: int = 40) -> None:
    """Random biases, gamma and beta; moving statistics near the batch statistics of the fixed input.

    The moving mean and variance come from running the batch-norm updates in training mode until they
    converge (so that activations keep a sane scale through the layers), then are perturbed (mean by 0.1
    standard deviation, variance by a factor in [0.7, 1.4]). Weights keep TF's Glorot initialisation; the
    heads are conditioned by :func:`_condition_heads`. The first layer's inputs are centimetre-scale
    offsets, so its variances are ~1e-4 and the 1e-3 epsilon matters there.
    """
    rng = np.random.default_rng(seed)
    for suffix, draw in (("/biases", lambda s: rng.normal(0, 0.1, s)), ("/gamma", lambda s: rng.uniform(0.5, 1.5, s)),
                         ("/beta", lambda s: rng.normal(0, 0.2, s))):
        for v in _model_vars(tf, suffix):
            v.load(draw(tuple(v.shape)).astype(np.float32), sess)
    _condition_heads(tf, sess, rng)
    updates = tf.get_collection(tf.GraphKeys.UPDATE_OPS)
    for _ in range(bn_iterations):  # momentum 0.5 at step 0: 0.5^k of the initial values remain
        sess.run(updates, feed_train)
    for v in _model_vars(tf, "/moving_mean"):
        var = [w for w in _model_vars(tf, "/moving_variance") if w.name == v.name.replace("moving_mean", "moving_variance")][0]
        m, s2 = sess.run(v), sess.run(var)
        v.load((m + 0.1 * np.sqrt(s2) * rng.normal(size=m.shape)).astype(np.float32), sess)
        var.load((s2 * rng.uniform(0.7, 1.4, s2.shape)).astype(np.float32), sess)
    for v in _model_vars(tf, ""):
        v.load(np.asarray(sess.run(v), dtype=np.float16).astype(np.float32), sess)


def _import_reference(ref: Path, tf) -> tuple:
    for p in (ref / "pointnet2", ref / "pointnet2" / "utils", ref, ref / "contact_graspnet"):
        sys.path.insert(0, str(p))
    _tf_ops(tf)
    try:
        import pyrender  # noqa: F401
    except Exception:  # data.py imports scene_renderer (pyrender), which inference never uses
        sys.modules["scene_renderer"] = types.SimpleNamespace(SceneRenderer=None)
    import contact_grasp_estimator  # noqa: E402  (from the reference checkout)

    return contact_grasp_estimator


def _config(ref: Path, n: int, npoints: list[int]) -> dict:
    import yaml

    cfg = yaml.safe_load((ref / "contact_graspnet" / "config.yaml").read_text())
    cfg["OPTIMIZER"]["batch_size"] = 1
    cfg["DATA"]["raw_num_points"] = cfg["DATA"]["ndataset_points"] = n
    for layer, k in zip(cfg["MODEL"]["pointnet_sa_modules_msg"], npoints, strict=True):
        layer["npoint"] = k
    cfg["DATA"]["classes"] = None
    return cfg


def _reference_run(args, work: Path) -> dict:
    os.environ.setdefault("TF_USE_LEGACY_KERAS", "1")  # tf.compat.v1.layers needs Keras 2 (the tf-keras package)
    import tensorflow.compat.v1 as tf

    tf.disable_eager_execution()
    est_mod = _import_reference(args.reference, tf)
    cfg = _config(args.reference, args.num_points, args.npoints)
    tf.set_random_seed(args.seed)
    est = est_mod.GraspEstimator(cfg)
    ops = est.build_network()
    loss = tf.reduce_mean(ops["binary_seg_head"])
    train = tf.train.AdamOptimizer(1e-3).minimize(loss)  # only to create the optimiser slots a checkpoint has
    del train
    sess = tf.Session()
    sess.run(tf.global_variables_initializer())
    pc = _scene(args.num_points, args.seed)
    pl = est.placeholders
    x, _ = _network_input(pc)
    feed = {pl["pointclouds_pl"]: x[None], pl["is_training_pl"]: False}
    _randomise(tf, sess, args.seed, {pl["pointclouds_pl"]: x[None], pl["is_training_pl"]: True}, args.bn_iterations)
    # put the contact scores around the selection thresholds: shift the last bias of the contact head
    logits = sess.run(ops["binary_seg_head"], feed)[0, :, 0]
    bias = [v for v in tf.global_variables() if v.name == "fc2_seg/biases:0"][0]
    shift = np.log(0.23 / 0.77) - np.quantile(logits, 0.7)
    bias.load(np.asarray(sess.run(bias) + shift, dtype=np.float16).astype(np.float32), sess)
    saver = tf.train.Saver(save_relative_paths=True)
    saver.save(sess, str(work / "model.ckpt"), global_step=0)
    ep = ops["end_points"]
    names = ["pred_points", "grasp_dir_head", "approach_dir_head", "binary_seg_head", "binary_seg_pred", "grasp_offset_head", "grasp_offset_pred"]
    vals = sess.run([ep[k] for k in names] + [ops["offset_bin_pred_vals"], ops["grasp_preds"]], feed)
    out = {f"net_{k}": v[0] for k, v in zip(names, vals, strict=False)}
    out["net_offset_bin_pred_vals"], out["net_grasp_preds"] = vals[-2][0], vals[-1][0]
    if not hasattr(np, "in1d"):  # the reference's select_grasps calls np.in1d (removed in NumPy 2.4)
        np.in1d = np.isin
    g, s, c, o = est.predict_grasps(sess, pc.copy(), convert_cam_coords=True)
    out.update(sel_grasps=g, sel_scores=s, sel_contacts=c.reshape(-1, 3), sel_openings=np.asarray(o).reshape(-1))
    out["input_cam"], out["net_input"] = pc, x
    out["tf_version"] = tf.__version__
    return out


def _network_input(pc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = pc.copy()
    p[:, :2] *= -1
    mean = np.mean(p, 0)
    return p - mean, mean


def _compare(args, ref: dict, weights: Path) -> dict[str, float]:
    import torch

    from byogg.grasp.contact_graspnet.config import CGNArchitecture, ContactGraspNetConfig
    from byogg.grasp.contact_graspnet.generator import ContactGraspNetGenerator
    from byogg.grasp.contact_graspnet.net import ContactGraspNet
    from byogg.grasp.contact_graspnet.weights import load_weights_file

    torch.set_num_threads(2)
    arch = CGNArchitecture(sa_npoints=tuple(args.npoints))
    net = ContactGraspNet(arch).eval()
    net.load_state_dict(load_weights_file(weights, arch), strict=True)
    with torch.inference_mode():
        out = net(torch.from_numpy(ref["net_input"])[None])
    err = {k: float(np.abs(v[0].numpy() - ref[f"net_{k}"]).max()) for k, v in out.items()}
    gen = ContactGraspNetGenerator(ContactGraspNetConfig(weights=str(weights), num_points=args.num_points, architecture=arch, device="cpu"))
    pred = gen.forward(ref["input_cam"])
    gs = gen.to_grasp_set(pred)
    err["selection_count"] = float(abs(len(gs) - len(ref["sel_scores"])))
    if len(gs) == len(ref["sel_scores"]):
        err["sel_grasps"] = float(np.abs(gs.poses() - ref["sel_grasps"]).max())
        err["sel_scores"] = float(np.abs(gs.scores - ref["sel_scores"]).max())
        err["sel_openings"] = float(np.abs(gs.widths_m - ref["sel_openings"]).max())
        err["sel_contacts"] = float(np.abs(pred.contacts_m[pred.selected] - ref["sel_contacts"]).max())
    return err


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference", type=Path, required=True, help="checkout of NVlabs/contact_graspnet")
    ap.add_argument("--out", type=Path, default=None, help="folder for cgn_parity.npz and cgn_parity_weights.safetensors")
    ap.add_argument("--work", type=Path, default=Path("/tmp/cgn_parity"), help="scratch folder (TF checkpoint)")
    ap.add_argument("--num-points", type=int, default=2048)
    ap.add_argument("--npoints", type=lambda s: [int(x) for x in s.split(",")], default=[512, 128, 64])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--bn-iterations", type=int, default=40, help="training-mode passes that set the moving statistics")
    args = ap.parse_args()
    if not (args.reference / "contact_graspnet" / "contact_graspnet.py").is_file():
        print(f"error: {args.reference} is not a checkout of NVlabs/contact_graspnet", file=sys.stderr)
        return 2
    args.work.mkdir(parents=True, exist_ok=True)
    ref = _reference_run(args, args.work)
    from safetensors.numpy import load_file, save_file

    from byogg.grasp.contact_graspnet.weights import convert_checkpoint

    f32 = args.work / "converted.safetensors"
    n_written, n_skipped, _ = convert_checkpoint(args.work, f32)
    print(f"converted {n_written} tensors ({n_skipped} optimiser/step variables skipped)")
    err = _compare(args, ref, f32)
    for k, v in err.items():
        print(f"max |byogg - reference| {k}: {v:.3g}")
    if args.out is not None:
        w = load_file(str(f32))
        half = {k: v.astype(np.float16) for k, v in w.items()}
        assert all(np.array_equal(half[k].astype(np.float32), w[k]) for k in w), "weights are not float16-exact"
        args.out.mkdir(parents=True, exist_ok=True)
        save_file(half, str(args.out / "cgn_parity_weights.safetensors"), metadata={"format": "byogg-contact-graspnet-tf1"})
        try:
            commit = subprocess.run(["git", "-C", str(args.reference), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
        except OSError:
            commit = ""
        meta = {"num_points": args.num_points, "npoints": args.npoints, "seed": args.seed, "tf_version": ref.pop("tf_version"),
                "reference_commit": commit, "max_errors": err}
        np.savez_compressed(args.out / "cgn_parity.npz", meta=json.dumps(meta), **ref)
        print(f"wrote {args.out / 'cgn_parity.npz'} and {args.out / 'cgn_parity_weights.safetensors'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
