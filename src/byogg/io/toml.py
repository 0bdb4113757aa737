"""TOML documents: read a file with one-line errors, build a config dataclass from a table."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import tomllib

from byogg.errors import ConfigError

__all__ = ["dataclass_from_table", "read_toml"]


def dataclass_from_table(cls: type, data: Any, where: str) -> Any:
    """Build dataclass ``cls`` from a TOML table (lists become tuples); unknown keys name the valid ones.

    Raises:
        ConfigError: not a table, unknown keys, or values ``cls`` rejects.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"[{where}]: expected a table, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"[{where}]: unknown key(s) {unknown}; valid: {sorted(names)}")
    try:
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in data.items()})
    except TypeError as exc:
        raise ConfigError(f"[{where}]: {exc}") from None


def read_toml(path: str | Path, *, error: type[Exception] = ConfigError) -> dict[str, Any]:
    """Parse a TOML file; a missing or invalid file raises ``error`` with one line naming it."""
    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: config file not found")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML ({exc})") from None
