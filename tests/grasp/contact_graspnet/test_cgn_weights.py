"""NVIDIA's checkpoint layout, the TF1 converter (``byogg convert contact-graspnet``) and strict loading."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from safetensors.numpy import save_file  # noqa: E402

from byogg.errors import WeightsError  # noqa: E402
from byogg.grasp.base import GRASP  # noqa: E402
from byogg.grasp.contact_graspnet.net import ContactGraspNet, tf_variable_names  # noqa: E402
from byogg.grasp.contact_graspnet.weights import (  # noqa: E402
    checkpoint_settings,
    expected_variables,
    find_checkpoint,
    load_weights_file,
    select_model_variables,
)

HAS_TF = importlib.util.find_spec("tensorflow") is not None


def _random_layout(rng: np.random.Generator) -> dict[str, np.ndarray]:
    return {k: rng.normal(size=s).astype(np.float32) for k, s in expected_variables().items()}


def test_every_checkpoint_variable_is_one_tensor_of_the_module_tree() -> None:
    exp = expected_variables()
    assert tf_variable_names(ContactGraspNet()) == exp
    assert len(exp) == 254 and exp["layer1/conv0_0/weights"] == (1, 1, 3, 32)  # xyz only: 3 input channels
    assert exp["layer2/conv0_0/weights"] == (1, 1, 320 + 3, 64)  # [features, relative xyz]
    assert exp["layer4/conv0/weights"] == (1, 1, 3 + 640, 256)  # [xyz, features]
    assert exp["fa_layer1/conv_0/weights"] == (1, 1, 1024 + 640, 256)  # [interpolated, skip]
    assert exp["fa_layer3/conv_0/weights"] == (1, 1, 128 + 320, 128)
    assert exp["fc1_seg/weights"] == (1, 128, 128) and exp["fc2_off/weights"] == (1, 128, 10)
    assert sum(int(np.prod(s)) for s in exp.values()) == 2_330_129  # 2 316 497 parameters + the BN moving statistics


def test_optimiser_and_step_variables_are_skipped() -> None:
    v = {"layer1/conv0_0/weights": 1, "layer1/conv0_0/weights/Adam": 2, "layer1/conv0_0/weights/Adam_1": 3,
         "Variable": 4, "beta1_power": 5, "fc2_seg/biases": 6}
    model, skipped = select_model_variables(v)
    assert sorted(model) == ["fc2_seg/biases", "layer1/conv0_0/weights"] and len(skipped) == 4


def test_strict_loading_names_missing_unexpected_and_misshaped_keys(tmp_path) -> None:
    rng = np.random.default_rng(0)
    good = {k.replace("/", "."): v for k, v in _random_layout(rng).items()}
    f = tmp_path / "ok.safetensors"
    save_file(good, str(f))
    sd = load_weights_file(f)
    net = ContactGraspNet()
    net.load_state_dict(sd, strict=True)
    assert torch.equal(net.layer3.conv2_1.bn.moving_variance, torch.from_numpy(good["layer3.conv2_1.bn.moving_variance"]))
    bad = dict(good)
    del bad["fc1.bn.gamma"]
    bad["layer1.conv0_0.weights"] = np.zeros((1, 1, 6, 32), np.float32)  # a 6-channel first layer (elchun's)
    bad["layer5.conv0.weights"] = np.zeros(3, np.float32)
    save_file(bad, str(tmp_path / "bad.safetensors"))
    with pytest.raises(WeightsError) as e:
        load_weights_file(tmp_path / "bad.safetensors")
    msg = str(e.value)
    assert "\n" not in msg
    assert "1 missing keys (fc1/bn/gamma)" in msg and "1 unexpected keys (layer5/conv0/weights)" in msg
    assert "layer1/conv0_0/weights (1, 1, 6, 32) vs (1, 1, 3, 32)" in msg


def test_missing_files_name_the_official_weights_and_pytorch_checkpoints_are_refused(tmp_path) -> None:
    with pytest.raises(WeightsError, match=r"weights file not found: .*nope.safetensors.*NVlabs/contact_graspnet"):
        load_weights_file(tmp_path / "nope.safetensors")
    with pytest.raises(WeightsError, match=r"no TF checkpoint .*NVlabs/contact_graspnet"):
        find_checkpoint(tmp_path)
    pt = tmp_path / "model.pt"
    torch.save({"model": {"w": torch.zeros(1)}}, pt)
    for f in (lambda: load_weights_file(pt), lambda: find_checkpoint(tmp_path), lambda: find_checkpoint(pt)):
        with pytest.raises(WeightsError, match="elchun/contact_graspnet_pytorch.*BatchNorm eps 1e-5"):
            f()


def test_the_generator_without_weights_names_the_file_and_the_source(tmp_path) -> None:
    with pytest.raises(WeightsError, match=r"weights file not found: \(none given\); official weights: NVIDIA"):
        GRASP.create("contact_graspnet")
    with pytest.raises(WeightsError, match=str(tmp_path / "w.safetensors")):
        GRASP.create("contact_graspnet", weights=str(tmp_path / "w.safetensors"))


def test_checkpoint_settings_read_from_config_yaml() -> None:
    text = "DATA:\n  gripper_width: 0.085\n  labels:\n    k: 1\nTEST:\n  first_thres: 0.23\n  second_thres: 0.18\n  bin_vals: max\n"
    assert checkpoint_settings(text) == {"gripper_width_m": 0.085, "first_threshold": 0.23, "second_threshold": 0.18, "bin_vals": "max"}


_WRITER = """
import sys
import numpy as np
import tensorflow.compat.v1 as tf

for folder in sys.argv[1:]:
    variables = dict(np.load(folder + "/vars.npz"))
    g = tf.Graph()
    with g.as_default():
        for k, v in variables.items():
            tf.Variable(v, name=k.replace("|", "/"))
        for k, v in list(variables.items())[:5]:  # optimiser slots and the step, as NVIDIA's checkpoint has them
            tf.Variable(np.zeros_like(v), name=k.replace("|", "/") + "/Adam")
        tf.Variable(7, name="Variable")
        tf.Variable(0.9, name="beta1_power")
        saver = tf.train.Saver(save_relative_paths=True)
        with tf.Session(graph=g) as sess:
            sess.run(tf.variables_initializer(tf.global_variables()))
            saver.save(sess, folder + "/model.ckpt", global_step=7)
"""


def _tf_checkpoints(*folders_and_vars) -> None:
    """Write TF1 checkpoints in a subprocess: TensorFlow in the test process breaks MuJoCo's EGL renderer later."""
    for folder, variables in folders_and_vars:
        folder.mkdir()
        np.savez(folder / "vars.npz", **{k.replace("/", "|"): v for k, v in variables.items()})
    folders = [str(f) for f, _ in folders_and_vars]
    subprocess.run([sys.executable, "-c", _WRITER, *folders], check=True, capture_output=True, env={**os.environ, "TF_CPP_MIN_LOG_LEVEL": "2"})


def _convert(src, out) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "byogg.cli.main", "convert", "contact-graspnet", str(src), "--out", str(out)],
                          capture_output=True, text=True, env={**os.environ, "TF_CPP_MIN_LOG_LEVEL": "2"})


@pytest.mark.slow
@pytest.mark.skipif(not HAS_TF, reason="needs tensorflow (pip install 'byogg[convert]')")
def test_convert_command_on_a_tf1_checkpoint(tmp_path) -> None:
    rng = np.random.default_rng(1)
    layout = _random_layout(rng)
    bad = dict(layout)  # a checkpoint of another architecture
    bad["layer1/conv0_0/weights"] = np.zeros((1, 1, 6, 32), np.float32)
    del bad["fc3_app/biases"]
    ck, ck2 = tmp_path / "scene_test_2048_bs3_hor_sigma_001", tmp_path / "other"
    _tf_checkpoints((ck, layout), (ck2, bad))
    (ck / "config.yaml").write_text("DATA:\n  gripper_width: 0.085\nTEST:\n  second_thres: 0.18\n")
    out = tmp_path / "cgn.safetensors"
    r = _convert(ck, out)
    assert r.returncode == 0, r.stderr
    assert "254 tensors of model.ckpt-7 (7 optimiser/step variables skipped)" in r.stdout
    assert "gripper_width_m = 0.085" in r.stdout and "second_threshold = 0.18" in r.stdout
    sd = load_weights_file(out)
    for k, v in layout.items():
        np.testing.assert_array_equal(sd[k.replace("/", ".")].numpy(), v)
    gen = GRASP.create("contact_graspnet", weights=str(out), device="cpu")
    assert torch.equal(gen.net.fc2_off.weights, torch.from_numpy(layout["fc2_off/weights"]))
    # the other architecture: nothing written, one line naming the keys, exit code 2
    out2 = tmp_path / "other.safetensors"
    r = _convert(ck2, out2)
    assert r.returncode == 2
    err = r.stderr.strip().splitlines()[-1]
    assert "1 missing keys (fc3_app/biases)" in err and "(1, 1, 6, 32) vs (1, 1, 3, 32)" in err
    assert not out2.exists() and not list(tmp_path.glob("*.part"))
