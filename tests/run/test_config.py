import pytest

from byogg.errors import ConfigError
from byogg.run.config import load_run_config


def test_full_config(tmp_path):
    p = tmp_path / "run.toml"
    p.write_text(
        'seed = 3\n[grasps]\nname = "antipodal"\n[selection]\ntrigger_distance_m = 0.08\n'
        '[controller]\nt_grasp_s = 1.5\n[trigger]\nname = "open_hold"\nparams = { hold_s = 0.4 }\n'
    )
    cfg = load_run_config(p)
    assert cfg.pipeline.seed == 3 and cfg.pipeline.selection.trigger_distance_m == 0.08
    assert cfg.controller.t_grasp_s == 1.5 and cfg.trigger.name == "open_hold" and cfg.trigger.params == {"hold_s": 0.4}
    assert cfg.pipeline.depth.name == "sensor"


@pytest.mark.parametrize(
    "text, match",
    [
        ("[selction]\n", "unknown section"),
        ("[selection]\ntrigger_dist = 1\n", r"\[selection\]: unknown key"),
        ("[selection]\ntrigger_distance_m = -1\n", "trigger_distance_m"),
        ("[depth]\nnam = 'x'\n", r"\[depth\]: unknown key"),
        ("seed = 'a'\n", "seed: expected an integer"),
        ("[selection\n", "not valid TOML"),
    ],
)
def test_bad_config(tmp_path, text, match):
    p = tmp_path / "run.toml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_run_config(p)
