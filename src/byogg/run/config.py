"""A run configuration (pipeline, controller timers, EMG trigger) from a TOML file.

```toml
seed = 0
grasp_attempts = 3      # clouds sampled from D0 until the generator finds a grasp (the authors: 1)
search_every_frames = 10  # no grasp at the trigger: every 10th tracked approach frame is tried (0: off, the authors)
[depth]                 # any stage: name + params of its config dataclass
name = "sensor"
params = { max_depth_m = 2.0 }
[grasps]
name = "antipodal"
[odometry]
name = "anchored"
[hand]
name = "hannes"
[cloud]                 # byogg.pointcloud.CloudConfig fields
n_points = 20000
[selection]             # byogg.selection.SelectionConfig fields
trigger_distance_m = 0.05
[controller]            # byogg.control.ControllerConfig fields
t_grasp_s = 2.0
[trigger]               # EMG start trigger for --trigger emg
name = "cocontraction"
params = { threshold_norm = 2.5 }
```
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from byogg.control import ControllerConfig
from byogg.errors import ConfigError
from byogg.io.toml import dataclass_from_table, read_toml
from byogg.pipeline import PipelineConfig, StageSpec
from byogg.pointcloud import CloudConfig
from byogg.selection import SelectionConfig

__all__ = ["RunConfig", "load_run_config", "run_config_from_dict"]

_STAGES = ("depth", "grasps", "odometry", "hand")


@dataclass(frozen=True)
class RunConfig:
    """A pipeline, the controller's timers and the EMG start trigger."""

    pipeline: PipelineConfig = field(default_factory=PipelineConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    trigger: StageSpec = StageSpec("cocontraction")




def _spec(data: Any, where: str, default: StageSpec) -> StageSpec:
    if not isinstance(data, dict):
        raise ConfigError(f"[{where}]: expected a table with 'name' and optional 'params'")
    unknown = sorted(set(data) - {"name", "params"})
    if unknown:
        raise ConfigError(f"[{where}]: unknown key(s) {unknown}; valid: ['name', 'params']")
    name = data.get("name", default.name)
    params = data.get("params", {})
    if not isinstance(name, str) or not isinstance(params, dict):
        raise ConfigError(f"[{where}]: 'name' must be a string and 'params' a table")
    return StageSpec(name, params)


def run_config_from_dict(data: dict[str, Any]) -> RunConfig:
    """Build a :class:`RunConfig` from a parsed TOML document (unknown keys are errors)."""
    valid = set(_STAGES) | {"cloud", "selection", "controller", "trigger", "seed", "grasp_attempts",
                                "search_every_frames"}
    unknown = sorted(set(data) - valid)
    if unknown:
        raise ConfigError(f"config: unknown section(s) {unknown}; valid: {sorted(valid)}")
    base = PipelineConfig()
    kw: dict[str, Any] = {}
    for st in _STAGES:
        if st in data:
            kw[st] = _spec(data[st], st, getattr(base, st))
    if "cloud" in data:
        kw["cloud"] = dataclass_from_table(CloudConfig, data["cloud"], "cloud")
    if "selection" in data:
        kw["selection"] = dataclass_from_table(SelectionConfig, data["selection"], "selection")
    if "seed" in data:
        if not isinstance(data["seed"], int):
            raise ConfigError(f"seed: expected an integer, got {data['seed']!r}")
        kw["seed"] = data["seed"]
    if "grasp_attempts" in data:
        kw["grasp_attempts"] = data["grasp_attempts"]  # PipelineConfig checks it
    if "search_every_frames" in data:
        kw["search_every_frames"] = data["search_every_frames"]  # PipelineConfig checks it
    ctl = dataclass_from_table(ControllerConfig, data["controller"], "controller") if "controller" in data else ControllerConfig()
    trig = _spec(data["trigger"], "trigger", StageSpec("cocontraction")) if "trigger" in data else StageSpec("cocontraction")
    return RunConfig(pipeline=PipelineConfig(**kw), controller=ctl, trigger=trig)




def load_run_config(path: str | Path) -> RunConfig:
    """Read a TOML run configuration.

    Raises:
        ConfigError: missing file, invalid TOML, unknown keys or bad values (naming them).
    """
    data = read_toml(path)
    try:
        return run_config_from_dict(data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
