"""TrialConfig.grasps_see_the_hand (off by default) tells the antipodal generator the simulated hand's open envelope."""

from __future__ import annotations

import pytest

pytest.importorskip("mujoco")

from byogg.errors import ConfigError  # noqa: E402
from byogg.hand.hannes import HannesHand  # noqa: E402
from byogg.sim.hannes_mjcf import HannesMjcfConfig, open_hand_envelope_m  # noqa: E402
from byogg.sim.trials import TrialConfig, _pipeline  # noqa: E402


def test_the_generator_gets_the_measured_envelope_when_asked():
    env = open_hand_envelope_m(HannesHand(), HannesMjcfConfig())
    assert _pipeline(TrialConfig(grasps_see_the_hand=True)).grasps.cfg.hand_envelope_m == env
    assert _pipeline(TrialConfig()).grasps.cfg.hand_envelope_m == ()  # default: the Panda boxes alone
    # a wider simulated hand gives a wider envelope
    wide = HannesMjcfConfig(finger_lengths_m=(0.056, 0.040))
    assert (
        _pipeline(TrialConfig(hand=wide, grasps_see_the_hand=True)).grasps.cfg.hand_envelope_m[0]
        > env[0] + 0.01
    )


def test_flag_must_be_a_bool():
    with pytest.raises(ConfigError, match="grasps_see_the_hand"):
        TrialConfig(grasps_see_the_hand="yes")
