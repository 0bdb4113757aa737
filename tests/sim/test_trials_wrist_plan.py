"""TrialConfig.wrist_plan reaches the byogg pipeline's hand, not the SSC users' wrist."""

from __future__ import annotations

import pytest

from byogg.errors import ConfigError
from byogg.sim.trials import TrialConfig, _pipeline


def test_wrist_plan_reaches_the_pipeline_hand():
    assert _pipeline(TrialConfig()).hand.config.wrist_plan == "camera"
    pipe = _pipeline(TrialConfig(wrist_plan="forearm_swing"))
    assert pipe.hand.config.wrist_plan == "forearm_swing"


def test_unknown_wrist_plan_is_a_one_line_error():
    with pytest.raises(ConfigError, match="--wrist-plan"):
        TrialConfig(wrist_plan="shoulder")
