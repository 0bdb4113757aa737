"""A run configuration (pipeline, controller timers, start trigger): one TOML document of nested tables.

```toml
[pipeline]
seed = 0                 # point-cloud and grasp sampling
grasp_attempts = 3       # clouds sampled from D0 until the generator finds a grasp (the authors: 1)
search_every_frames = 10 # no grasp at the trigger: every 10th tracked approach frame is tried (0: off, the authors)
frame_budget_ms = 0.0    # per approach frame (byogg.pipeline); 0: none, a replay decides the same on any machine
[pipeline.depth]         # any stage (depth, grasps, odometry, hand): name + params of its config dataclass
name = "sensor"
params = { max_depth_m = 2.0 }
[pipeline.grasps]
name = "antipodal"
[pipeline.odometry]
name = "anchored"
[pipeline.hand]
name = "hannes"
[pipeline.cloud]         # byogg.pointcloud.CloudConfig fields
n_points = 20000
[pipeline.selection]     # byogg.selection.SelectionConfig fields
trigger_distance_m = 0.05
[controller]             # byogg.control.ControllerConfig fields
t_grasp_s = 2.0
[trigger]                # the start trigger
source = "frame"         # "frame": at frame `frame`; "emg": the detector `name` on the sequence's emg.csv
frame = 0
name = "cocontraction"   # a byogg.control.TRIGGER detector, with its config's params
params = { threshold_norm = 2.5 }
```

Every key is optional; an absent one keeps its default. The command line sets any key with
``--set pipeline.selection.trigger_distance_m=0.08`` (:func:`byogg.io.toml.apply_overrides` on the
document). :func:`run_config_table` is the complete document of a config, every component's params
resolved to its config dataclass's defaults: a run writes it as ``OUT/config.toml``, and
``byogg run SEQ --config OUT/config.toml`` runs the same again.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from byogg.components import component_params, registries
from byogg.control import TRIGGER, ControllerConfig
from byogg.errors import ConfigError
from byogg.io.toml import dataclass_from_table, parse_with_overrides, read_toml, to_table
from byogg.pipeline import PipelineConfig, StageSpec
from byogg.pointcloud import CloudConfig
from byogg.registry import Registry
from byogg.selection import SelectionConfig
from byogg.validate import check_int, check_one_of

__all__ = [
    "PIPELINE_STAGES",
    "RunConfig",
    "TriggerSpec",
    "load_run_config",
    "override_components",
    "resolved_params",
    "run_config_from_dict",
    "run_config_table",
    "stage_specs",
]

PIPELINE_STAGES = ("depth", "grasps", "odometry", "hand")
_PIPELINE_SCALARS = ("seed", "grasp_attempts", "search_every_frames", "frame_budget_ms")
_PIPELINE_KEYS = (*PIPELINE_STAGES, "cloud", "selection", *_PIPELINE_SCALARS)
_TRIGGER_SOURCES = ("frame", "emg")


@dataclass(frozen=True)
class TriggerSpec:
    """The start trigger of a run.

    Attributes:
        source: ``"frame"`` (the run starts at frame ``frame``) or ``"emg"`` (detector ``name`` on ``emg.csv``).
        frame: the reference frame index for ``source="frame"``.
        name: the EMG detector (:data:`byogg.control.TRIGGER`), used with ``source="emg"``.
        params: parameters of the detector's config.
    """

    name: str = "cocontraction"
    params: Mapping[str, Any] = field(default_factory=dict)
    source: str = "frame"
    frame: int = 0

    def __post_init__(self) -> None:
        check_one_of("trigger.source", self.source, _TRIGGER_SOURCES)
        check_int("trigger.frame", self.frame, min_value=0)


@dataclass(frozen=True)
class RunConfig:
    """A pipeline, the controller's timers and the start trigger."""

    pipeline: PipelineConfig = field(default_factory=PipelineConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    trigger: TriggerSpec = field(default_factory=TriggerSpec)


def resolved_params(registry: Registry, name: str, params: Mapping[str, Any]) -> dict[str, Any]:
    """The complete TOML table of component ``name``'s config built from ``params`` (every field)."""
    cfg = registry.make_config(name, params)
    return to_table(cfg) if cfg is not None else {}


def _spec_table(data: Any, where: str, default_name: str, extra_keys: tuple[str, ...] = ()) -> tuple[str, dict]:
    if not isinstance(data, dict):
        raise ConfigError(f"[{where}]: expected a table with 'name' and optional 'params', got {data!r}")
    valid = ("name", "params", *extra_keys)
    unknown = sorted(set(data) - set(valid))
    if unknown:
        raise ConfigError(f"[{where}]: unknown key(s) {unknown}; valid: {sorted(valid)}")
    name = data.get("name", default_name)
    params = data.get("params", {})
    if not isinstance(name, str) or not isinstance(params, dict):
        raise ConfigError(f"[{where}]: 'name' must be a string and 'params' a table")
    return name, params


def stage_specs(table: Mapping[str, Any], where: str = "pipeline") -> dict[str, StageSpec]:
    """The component choices of a ``[pipeline]``-like table: its ``depth``, ``grasps``, ``odometry`` and
    ``hand`` tables (``name`` + ``params``), the defaults of :class:`PipelineConfig` for those absent.

    Other keys of ``table`` are left to the caller. Names and params are checked against the registries.

    Args:
        table: the parsed table.
        where: its dotted name in the document, for the error messages (``[pipeline.depth]: ...``).

    Raises:
        ConfigError, UnknownComponentError: a malformed stage table, an unknown name or parameter, a bad value.
    """
    base, regs, specs = PipelineConfig(), registries(), {}
    for stage in PIPELINE_STAGES:
        default: StageSpec = getattr(base, stage)
        if stage not in table:
            specs[stage] = default
            continue
        name, params = _spec_table(table[stage], f"{where}.{stage}", default.name)
        try:
            specs[stage] = StageSpec(name, component_params(regs[stage], name, params))
        except ConfigError as exc:
            raise ConfigError(f"[{where}.{stage}]: {exc}") from None
    return specs


def override_components(table: Mapping[str, Any], names: Mapping[str, str | None]) -> dict[str, Any]:
    """A copy of a ``[pipeline]``-like table with the command line's component names (``None``: keep).

    A name other than the table's drops the table's params (they belong to the other component).
    """
    out = copy.deepcopy(dict(table))
    base = PipelineConfig()
    for stage, name in names.items():
        if name is None:
            continue
        current = out.get(stage)
        current_name = current.get("name", getattr(base, stage).name) if isinstance(current, dict) else None
        if current_name != name:
            out[stage] = {"name": name}
    return out


def _old_layout_error(key: str) -> ConfigError:
    if key in PIPELINE_STAGES or key in ("cloud", "selection"):
        return ConfigError(f"[{key}]: unknown table; stage tables live under [pipeline], e.g. [pipeline.{key}]")
    if key in _PIPELINE_SCALARS:
        return ConfigError(f"{key}: unknown key; it lives under [pipeline] (pipeline.{key})")
    return ConfigError(f"{key}: unknown key; valid: [pipeline], [controller], [trigger]")


def _pipeline_config(data: Any) -> PipelineConfig:
    if not isinstance(data, dict):
        raise ConfigError(f"[pipeline]: expected a table, got {data!r}")
    unknown = sorted(set(data) - set(_PIPELINE_KEYS))
    if unknown:
        raise ConfigError(f"[pipeline]: unknown key(s) {unknown}; valid: {sorted(_PIPELINE_KEYS)}")
    kw: dict[str, Any] = dict(stage_specs(data))
    if "cloud" in data:
        kw["cloud"] = dataclass_from_table(CloudConfig, data["cloud"], "pipeline.cloud")
    if "selection" in data:
        kw["selection"] = dataclass_from_table(SelectionConfig, data["selection"], "pipeline.selection")
    if "seed" in data:
        check_int("pipeline.seed", data["seed"])
    for key in _PIPELINE_SCALARS:  # PipelineConfig checks grasp_attempts, search_every_frames, frame_budget_ms
        if key in data:
            kw[key] = data[key]
    return PipelineConfig(**kw)


def _trigger_spec(data: Any) -> TriggerSpec:
    base = TriggerSpec()
    name, params = _spec_table(data, "trigger", base.name, ("source", "frame"))
    try:
        params = component_params(TRIGGER, name, params)
    except ConfigError as exc:
        raise ConfigError(f"[trigger]: {exc}") from None
    return TriggerSpec(name, params, data.get("source", base.source), data.get("frame", base.frame))


def run_config_from_dict(data: Mapping[str, Any]) -> RunConfig:
    """Build a :class:`RunConfig` from a parsed TOML document (unknown keys are errors, naming the key).

    Raises:
        ConfigError, UnknownComponentError: an unknown or misplaced key, an unknown component or a bad value.
    """
    for key in sorted(data):
        if key not in ("pipeline", "controller", "trigger"):
            raise _old_layout_error(key)
    pipeline = _pipeline_config(data["pipeline"]) if "pipeline" in data else PipelineConfig()
    controller = (
        dataclass_from_table(ControllerConfig, data["controller"], "controller")
        if "controller" in data
        else ControllerConfig()
    )
    trigger = _trigger_spec(data["trigger"]) if "trigger" in data else TriggerSpec()
    return RunConfig(pipeline=pipeline, controller=controller, trigger=trigger)


def load_run_config(path: str | Path | None, overrides: tuple[str, ...] | list[str] = ()) -> RunConfig:
    """Read a TOML run configuration (``None``: the defaults), with ``--set`` style ``overrides`` applied.

    Raises:
        ConfigError: missing file, invalid TOML, unknown keys or bad values (naming them and the file).
    """
    data = read_toml(path) if path is not None else {}
    return parse_with_overrides(data, overrides, run_config_from_dict, path)


def run_config_table(cfg: RunConfig) -> dict[str, Any]:
    """The complete TOML document of ``cfg``: every field, each component's params resolved to its
    config's full defaults; :func:`run_config_from_dict` of it gives a config that runs the same."""
    regs, p = registries(), cfg.pipeline
    pipeline: dict[str, Any] = {k: getattr(p, k) for k in _PIPELINE_SCALARS}
    for stage in PIPELINE_STAGES:
        spec: StageSpec = getattr(p, stage)
        pipeline[stage] = {"name": spec.name, "params": resolved_params(regs[stage], spec.name, spec.params)}
    pipeline["cloud"] = to_table(p.cloud)
    pipeline["selection"] = to_table(p.selection)
    t = cfg.trigger
    trigger = {"source": t.source, "frame": t.frame, "name": t.name,
               "params": resolved_params(TRIGGER, t.name, t.params)}
    return {"pipeline": pipeline, "controller": to_table(cfg.controller), "trigger": trigger}
