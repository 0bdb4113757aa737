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

__all__ = ["all_registries", "check_value_kind", "component_params", "registries"]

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


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _split_top(inner: str) -> list[str]:
    """``"tuple[str,float],..."`` -> ``["tuple[str,float]", "..."]`` (commas outside brackets)."""
    parts, depth, cur = [], 0, ""
    for ch in inner:
        depth += (ch == "[") - (ch == "]")
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    return [*parts, cur]


def _fits(value: Any, ann: str) -> bool | None:
    """Whether a TOML value fits a plain annotation (``float``, ``int``, ``str``, ``bool``, ``tuple[...]`` of
    them, nested); None where the annotation is of another form (a union, a class): the config decides."""
    plain = {"float": _is_number, "int": lambda v: isinstance(v, int) and not isinstance(v, bool),
             "str": lambda v: isinstance(v, str), "bool": lambda v: isinstance(v, bool)}
    if ann in plain:
        return bool(plain[ann](value))
    if not (ann.startswith("tuple[") and ann.endswith("]")):
        return None
    items = _split_top(ann[6:-1])
    if not isinstance(value, (list, tuple)):
        return False
    if len(items) == 2 and items[1] == "...":
        checks = [_fits(v, items[0]) for v in value]
    elif len(value) != len(items):
        return False
    else:
        checks = [_fits(v, a) for v, a in zip(value, items, strict=True)]
    return False if False in checks else (None if None in checks else True)


def check_value_kind(where: str, value: Any, default: Any, annotation: Any = None) -> None:
    """Raise one :class:`ConfigError` line unless a TOML ``value`` is of the kind of its config field.

    The field's ``annotation`` decides when it is plainly ``bool``, ``int``, ``float`` or ``str``;
    otherwise (none given) the ``default``'s type does: a bool takes a bool, an int an integer, a float a
    number, a string a string. A tuple default takes an array, of the annotation's form when that is made of
    plain types (``tuple[float, float]``: two numbers; ``tuple[tuple[str, float], ...]``: pairs), a nested
    config a table; a ``None`` default, or one of another kind, takes any
    value (its config checks it). Configs check ranges; this check keeps a string or an array from
    reaching a comparison or a numpy call inside a config as a TypeError.

    Example:
        >>> check_value_kind("grasps.max_width_m", 0.09, 0.085)
        >>> check_value_kind("grasps.max_width_m", "wide", 0.085)
        Traceback (most recent call last):
        ...
        byogg.errors.ConfigError: grasps.max_width_m: expected a number, got 'wide'
    """
    def bad(kind: str) -> None:
        raise ConfigError(f"{where}: expected {kind}, got {value!r}"[:240])

    plain = {bool: "bool", int: "int", float: "float", str: "str"}
    kind = annotation if annotation in plain.values() else plain.get(annotation)  # type: ignore[arg-type]
    if kind is None and annotation is None and default is not None:
        kind = plain.get(type(default))
    if kind == "bool" and not isinstance(value, bool):
        bad("true or false")
    elif kind == "int" and (not isinstance(value, int) or isinstance(value, bool)):
        bad("an integer")
    elif kind == "float" and not _is_number(value):
        bad("a number")
    elif kind == "str" and not isinstance(value, str):
        bad("a string")
    elif kind is None and isinstance(default, tuple):
        if not isinstance(value, (list, tuple)):
            bad("an array")
        ann = str(annotation or "").replace(" ", "")
        if _fits(value, ann) is False:
            bad(f"an array of the form {ann}")
    elif kind is None and dataclasses.is_dataclass(default) and not isinstance(default, type):
        if not isinstance(value, Mapping):
            bad("a table")


def _from_toml(value: Any, default: Any, where: str = "", annotation: Any = None) -> Any:
    """A TOML value as a config takes it (checked by :func:`check_value_kind`): arrays become tuples, a table
    ``default`` (a dataclass) with its keys set."""
    check_value_kind(where, value, default, annotation)
    if isinstance(value, list):
        return tuple(_from_toml(v, None) for v in value)
    if isinstance(value, dict) and dataclasses.is_dataclass(default) and not isinstance(default, type):
        fields = {f.name: f for f in dataclasses.fields(default)}
        current = {k: getattr(default, k) for k in fields}
        unknown = sorted(set(value) - set(current))
        if unknown:
            raise ConfigError(f"{type(default).__name__}: unknown key(s) {unknown}; valid: {sorted(current)}")
        return dataclasses.replace(
            default, **{k: _from_toml(v, current[k], f"{where}.{k}", fields[k].type) for k, v in value.items()})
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
    fields = {f.name: f for f in dataclasses.fields(cls)} if cls is not None else {}
    out = {k: _from_toml(v, _field_default(fields[k]) if k in fields else None, k,
                         fields[k].type if k in fields else None) for k, v in params.items()}
    registry.make_config(name, out)
    return out
