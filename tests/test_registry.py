from dataclasses import dataclass

import pytest

from byogg.errors import ConfigError, RegistryError, UnknownComponentError
from byogg.registry import Registry


@dataclass(frozen=True)
class GainConfig:
    gain: float = 1.0

    def __post_init__(self):
        if self.gain <= 0:
            raise ConfigError(f"gain: expected > 0, got {self.gain}")


def make():
    r = Registry("demo")

    @r.register("echo", config=GainConfig, summary="echo")
    def _echo(cfg):
        return ("echo", cfg.gain)

    return r


def test_create_and_names():
    r = make()
    assert r.names() == ["echo"]
    assert r.create("echo") == ("echo", 1.0)
    assert r.create("echo", gain=3.0) == ("echo", 3.0)
    assert r.create("echo", GainConfig(2.0)) == ("echo", 2.0)


def test_errors():
    r = make()
    with pytest.raises(UnknownComponentError, match="unknown demo component 'nope'; valid names: echo"):
        r.create("nope")
    with pytest.raises(ConfigError, match=r"unknown parameter\(s\) \['gian'\]"):
        r.create("echo", gian=1.0)
    with pytest.raises(ConfigError, match="gain: expected > 0"):
        r.create("echo", gain=-1.0)
    with pytest.raises(RegistryError, match="already registered"):
        r.register("echo")(lambda cfg: None)
    with pytest.raises(RegistryError, match="snake case"):
        r.register("Bad Name")
    r.unregister("echo")
    assert "echo" not in r.names()
    with pytest.raises(UnknownComponentError, match="echo"):
        r.unregister("echo")
    r.register("echo")(lambda cfg: "again")
    assert r.create("echo") == "again"
