"""The built-in components, registered: the one place that knows every registry.

Importing a stage package registers its components (``@DEPTH.register(...)`` and so on); heavy
dependencies (torch, mujoco) load only inside the factories, so this import stays light.
:func:`component_params` turns a component's parameters read from TOML into its config's values.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import byogg.cogload
import byogg.control
import byogg.depth
import byogg.grasp
import byogg.hand
import byogg.hw
import byogg.hw.tobii_glasses
import byogg.odometry
from byogg.cogload.ivt import FIXATION_FILTER
from byogg.control import TRIGGER
from byogg.depth.base import DEPTH
from byogg.errors import ConfigError
from byogg.grasp.base import GRASP
from byogg.hand.base import HAND
from byogg.hw.base import PROSTHESIS
from byogg.hw.sources import CAMERA, EMG
from byogg.hw.tobii_glasses import GAZE_RECORDER
from byogg.odometry.base import ODOMETRY
from byogg.registry import Registry

__all__ = ["all_registries", "component_params", "registries"]

_STAGE_PACKAGES = (  # imported for their registrations
    byogg.cogload,
    byogg.control,
    byogg.depth,
    byogg.grasp,
    byogg.hand,
    byogg.hw,
    byogg.hw.tobii_glasses,
    byogg.odometry,
)


def registries() -> dict[str, Registry]:
    """The pipeline's stages: stage name -> registry, with the built-ins registered."""
    return {"depth": DEPTH, "grasps": GRASP, "odometry": ODOMETRY, "hand": HAND}


def all_registries() -> dict[str, Registry]:
    """Every registry of byogg: the pipeline's stages, the EMG start trigger, the prosthesis drivers, the
    live camera and EMG sources, the gaze recorders and the fixation filters (registry name -> registry)."""
    return {
        **registries(),
        "trigger": TRIGGER,
        "prosthesis": PROSTHESIS,
        "camera": CAMERA,
        "emg": EMG,
        "gaze_recorder": GAZE_RECORDER,
        "fixation_filter": FIXATION_FILTER,
    }


def _field_default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def _from_toml(value: Any, default: Any) -> Any:
    """A TOML value as a config takes it: arrays become tuples, a table ``default`` (a dataclass) with its keys set."""
    if isinstance(value, list):
        return tuple(_from_toml(v, None) for v in value)
    if isinstance(value, dict) and dataclasses.is_dataclass(default) and not isinstance(default, type):
        current = {f.name: getattr(default, f.name) for f in dataclasses.fields(default)}
        unknown = sorted(set(value) - set(current))
        if unknown:
            raise ConfigError(f"{type(default).__name__}: unknown key(s) {unknown}; valid: {sorted(current)}")
        return dataclasses.replace(default, **{k: _from_toml(v, current[k]) for k, v in value.items()})
    return value


def component_params(registry: Registry, name: str, params: Mapping[str, Any]) -> dict[str, Any]:
    """``params`` of component ``name`` (a TOML table) as the Python values its config takes, checked.

    Arrays become tuples, and a table given for a field that holds a dataclass (a nested config, e.g. the
    antipodal gripper) becomes that field's default with the table's keys set. The config is built once
    (:meth:`Registry.make_config`), so unknown names and parameters, and bad values, fail here. The
    complete table of a config (``byogg.io.toml.to_table`` of it) comes back to an equal config.

    Raises:
        UnknownComponentError: ``name`` is not registered (listing the valid names).
        ConfigError: an unknown parameter, or a value the config rejects.
    """
    cls = registry.get_config_cls(name)
    defaults = {f.name: _field_default(f) for f in dataclasses.fields(cls)} if cls is not None else {}
    out = {k: _from_toml(v, defaults.get(k)) for k, v in params.items()}
    registry.make_config(name, out)
    return out
