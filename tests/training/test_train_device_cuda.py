"""train.device = 'cuda' without CUDA: a one-line ConfigError naming the field, before any data is read."""

import pytest

torch = pytest.importorskip("torch")

from byogg.errors import ConfigError  # noqa: E402
from byogg.training.config import train_config_from_dict  # noqa: E402
from byogg.training.train import train_depth  # noqa: E402


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without CUDA")
def test_train_cuda_without_cuda_is_a_config_error(tmp_path):
    cfg = train_config_from_dict({"train": {"device": "cuda", "epochs": 1}})
    with pytest.raises(ConfigError, match=r"train\.device: 'cuda' requested but CUDA is not available") as e:
        train_depth(cfg, tmp_path / "run", data=tmp_path / "no_data_needed")
    assert len(str(e.value).splitlines()) == 1
    assert not (tmp_path / "run" / "last.pt").exists()
