"""TOML documents: read and write config files, dotted-key overrides, dataclasses to and from tables.

A config file is nested tables (``[pipeline]``, ``[trial.retry]``, ...). The command line overrides
any key with ``--set a.b.c=VALUE``, where VALUE is parsed as a TOML value (``3``, ``0.05``,
``true``, ``"tiny"``, ``[1, 2]``) and a bare word is a string. Every output folder holds the
complete resolved config (:func:`write_toml` of :func:`to_table`), which reproduces the run.

Example:
    >>> apply_overrides({"trial": {"retry": {"byogg": "retrigger"}}}, ["trial.retry.byogg=rewrap"])
    {'trial': {'retry': {'byogg': 'rewrap'}}}
    >>> parse_override("pipeline.selection.trigger_distance_m=0.08")
    (('pipeline', 'selection', 'trigger_distance_m'), 0.08)
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import tomli_w
import tomllib

from byogg.components import check_value_kind
from byogg.errors import ByoggError, ConfigError
from byogg.io.atomic import write_text_atomic

__all__ = [
    "apply_overrides",
    "parse_with_overrides",
    "dataclass_from_table",
    "parse_override",
    "read_toml",
    "to_table",
    "toml_text",
    "write_toml",
]


def dataclass_from_table(cls: type, data: Any, where: str) -> Any:
    """Build dataclass ``cls`` from a TOML table (lists become tuples); unknown keys name the valid ones.

    Raises:
        ConfigError: not a table, unknown keys, a value of the wrong kind (:func:`byogg.components.check_value_kind`),
            or values ``cls`` rejects.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"[{where}]: expected a table, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"[{where}]: unknown key(s) {unknown}; valid: {sorted(names)}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for k, v in data.items():
        f = fields[k]
        default = f.default if f.default is not dataclasses.MISSING else None
        check_value_kind(f"[{where}] {k}", v, default, f.type)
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
        return tomllib.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text (byte {exc.start}); a TOML file is UTF-8") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML ({exc})") from None


def parse_override(text: str) -> tuple[tuple[str, ...], Any]:
    """``"a.b.c=VALUE"`` -> ``(("a", "b", "c"), value)``; VALUE is a TOML value, a bare word a string.

    Raises:
        ConfigError: no ``=``, or an empty key part.
    """
    key, sep, raw = text.partition("=")
    parts = tuple(p.strip() for p in key.split("."))
    if not sep or not all(parts):
        raise ConfigError(f"--set {text!r}: expected KEY=VALUE with a dotted KEY (e.g. trial.retry.byogg=rewrap)")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare word: a string
    return parts, value


def apply_overrides(data: Mapping[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """A copy of the table ``data`` with each ``KEY=VALUE`` of ``overrides`` set (creating tables on the way).

    Raises:
        ConfigError: a malformed override, or a key path that runs through a value that is not a table.
    """
    out = _copy_tables(data)
    for text in overrides:
        parts, value = parse_override(text)
        node = out
        for i, part in enumerate(parts[:-1]):
            nxt = node.setdefault(part, {})
            if not isinstance(nxt, dict):
                raise ConfigError(f"--set {text!r}: {'.'.join(parts[: i + 1])} is a value, not a table")
            node = nxt
        node[parts[-1]] = value
    return out


def parse_with_overrides(
    data: Mapping[str, Any],
    overrides: Iterable[str],
    parse: Callable[[dict[str, Any]], Any],
    config_path: str | Path | None = None,
) -> Any:
    """``parse`` of the document ``data`` with ``overrides`` applied; a ByoggError (ConfigError,
    UnknownComponentError, ...) names where it came from (the file, ``--set``, or both)."""
    overrides = list(overrides)
    doc = apply_overrides(data, overrides)
    try:
        return parse(doc)
    except ByoggError as exc:  # ConfigError, UnknownComponentError, CalibrationError of a config value, ...
        if config_path is None and not overrides:
            raise
        where = f"{config_path} with --set" if config_path is not None and overrides else str(config_path or "--set")
        one_line = str(exc).replace("\r", "\\r").replace("\n", "\\n")  # a TOML key may hold a line break
        raise type(exc)(f"{where}: {one_line}") from None


def _copy_tables(data: Mapping[str, Any]) -> dict[str, Any]:
    return {k: (_copy_tables(v) if isinstance(v, Mapping) else v) for k, v in data.items()}


def to_table(obj: Any) -> Any:
    """A TOML-writable value of ``obj``: dataclasses and mappings become tables (``None`` entries dropped,
    TOML has no null), tuples lists, paths strings, numpy scalars and arrays plain numbers and lists."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        obj = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    if isinstance(obj, Mapping):
        return {str(k): to_table(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, (list, tuple)):
        return [to_table(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "tolist"):  # numpy scalars and arrays
        return to_table(obj.tolist())
    if hasattr(obj, "value") and hasattr(type(obj), "__members__"):  # an Enum
        return to_table(obj.value)
    return obj


def toml_text(table: Mapping[str, Any], *, header: str = "") -> str:
    """The TOML text of ``table`` (see :func:`to_table`), after ``header`` comment lines."""
    lines = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    return lines + _inline_flat_arrays(tomli_w.dumps(to_table(table)))


_FLAT_ARRAY = re.compile(r"\[\n((?:[ ]+[^\[\]{}\n]*,\n)*)[ ]*\]")


def _inline_flat_arrays(text: str) -> str:
    """tomli-w writes every array one item a line; an array of plain values reads better on one line.

    Innermost arrays are joined first, then the arrays that held them; the document is parsed again to
    check that it reads the same (else tomli-w's text is kept).
    """
    out = text
    while True:
        joined = _FLAT_ARRAY.sub(lambda m: "[" + ", ".join(v.strip().rstrip(",") for v in m.group(1).splitlines()) + "]", out)
        if joined == out:
            break
        out = joined
    return out if tomllib.loads(out) == tomllib.loads(text) else text


def write_toml(path: str | Path, table: Mapping[str, Any], *, header: str = "") -> Path:
    """Write ``table`` as TOML to ``path`` atomically (after ``header`` comment lines); returns ``path``."""
    return write_text_atomic(path, toml_text(table, header=header))
