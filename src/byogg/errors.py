"""The whole byogg exception hierarchy.

Expected failures of a stage (IK that does not converge, no grasps, lost tracking) are
*values*, not exceptions. Exceptions are for bad input, bad configuration and missing
dependencies or weights. Messages follow "what, expected, got".
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = [
    "ByoggError",
    "ConfigError",
    "ShapeError",
    "InputError",
    "CalibrationError",
    "SequenceError",
    "UnknownComponentError",
    "RegistryError",
    "MissingDependencyError",
    "WeightsError",
    "DeviceNotConnectedError",
    "check_weights_layout",
]


class ByoggError(Exception):
    """Base class of every error raised on purpose by byogg."""


class ConfigError(ByoggError, ValueError):
    """A configuration value is out of range or of the wrong kind."""


class ShapeError(ByoggError, ValueError):
    """An array has the wrong shape or dtype.

    Attributes:
        expected: the expected shape (or a description of it).
        actual: the shape that was received.
    """

    def __init__(self, message: str, *, expected: Any = None, actual: Any = None) -> None:
        super().__init__(message)
        self.expected = expected
        self.actual = actual


class InputError(ByoggError, ValueError):
    """User input (a file, a field, an image) is missing, unreadable or malformed."""


class CalibrationError(InputError):
    """Camera intrinsics are missing, malformed or inconsistent with the images."""


class SequenceError(InputError):
    """A sequence directory or video does not follow the input contract (docs/design.md §5)."""


class UnknownComponentError(ByoggError, LookupError):
    """A component name is not registered; the message lists the valid names."""


class RegistryError(ByoggError):
    """A registry was misused (e.g. a name registered twice)."""


class MissingDependencyError(ByoggError, ImportError):
    """An optional dependency is missing; the message names the pip extra to install."""


class WeightsError(ByoggError):
    """A weights file is missing or does not have the expected layout."""


class DeviceNotConnectedError(ByoggError, ConnectionError):
    """A hardware device is used before ``connect()`` or after ``close()``."""


def require_package(module: str, extra: str) -> Any:
    """Import ``module`` or raise :class:`MissingDependencyError` naming the pip extra.

    Args:
        module: importable module name, e.g. ``"mujoco"``.
        extra: the byogg extra that provides it, e.g. ``"sim"``.

    Returns:
        The imported module.
    """
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingDependencyError(
            f"optional dependency '{module}' is not installed; install it with: pip install 'byogg[{extra}]'"
        ) from exc


def check_weights_layout(shapes: Mapping[str, tuple[int, ...]], expected: Mapping[str, tuple[int, ...]], *,
                         path: str | Path, what: str, hint: str = "") -> None:
    """Raise one :class:`WeightsError` line unless a weights file's tensor ``shapes`` are exactly ``expected``.

    The line names the file and the model, counts missing keys, unexpected keys and shape mismatches
    (file vs model) and shows the first few of each; ``hint`` (e.g. the expected layout) ends it.
    """
    def first(keys: list[str]) -> str:
        return ", ".join(keys[:3]) + (", ..." if len(keys) > 3 else "")

    missing = [k for k in expected if k not in shapes]
    unexpected = [k for k in shapes if k not in expected]
    wrong = [f"{k} {tuple(shapes[k])} vs {tuple(expected[k])}"
             for k in expected if k in shapes and tuple(shapes[k]) != tuple(expected[k])]
    parts = [f"{len(v)} {label} ({first(v)})" for v, label in
             ((missing, "missing keys"), (unexpected, "unexpected keys"), (wrong, "shape mismatches, file vs model"))
             if v]
    if parts:
        raise WeightsError(f"{path}: does not fit {what}: {'; '.join(parts)}" + (f"; {hint}" if hint else ""))

