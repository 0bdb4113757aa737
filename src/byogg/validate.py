"""Checks of configuration values, shared by every config dataclass (foundation: imports only errors).

Each check raises :class:`~byogg.errors.ConfigError` with a message of the form
``"<what>: expected <rule>, got <value>"`` and returns nothing, so a ``__post_init__`` reads as
a list of rules:

Example:
    >>> check_positive("t_grasp_s", 2.0)
    >>> check_range("score_min", 0.3, 0.0, 1.0)
    >>> check_one_of("wrist_plan", "authors", ("authors", "forearm_swing"))
    >>> check_pair("depth_range_m", (0.2, 2.0), lo=0.0)
    >>> check_positive("n_points", 0)
    Traceback (most recent call last):
    ...
    byogg.errors.ConfigError: n_points: expected a finite number > 0, got 0
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Collection, Iterable
from typing import Any

from byogg.errors import ConfigError

__all__ = [
    "check_bool",
    "check_finite",
    "check_int",
    "check_one_of",
    "check_pair",
    "check_positive",
    "check_range",
    "check_unit_interval",
    "fail",
]


def fail(what: str, expected: str, got: Any) -> None:
    """Raise ``ConfigError("<what>: expected <expected>, got <got!r>")``."""
    raise ConfigError(f"{what}: expected {expected}, got {got!r}")


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def check_finite(what: str, value: Any) -> None:
    """A finite real number (bools are not numbers here)."""
    if not _is_real(value):
        fail(what, "a finite number", value)


def check_positive(what: str, value: Any, *, allow_zero: bool = False) -> None:
    """A finite real number ``> 0`` (``>= 0`` with ``allow_zero``)."""
    if not (_is_real(value) and (value >= 0 if allow_zero else value > 0)):
        fail(what, f"a finite number {'>= 0' if allow_zero else '> 0'}", value)


def check_range(
    what: str,
    value: Any,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    unit: str = "",
) -> None:
    """A finite real number in ``[lo, hi]`` (either end open with ``lo_open`` / ``hi_open``, or absent)."""
    ok = _is_real(value)
    if ok and lo is not None:
        ok = value > lo if lo_open else value >= lo
    if ok and hi is not None:
        ok = value < hi if hi_open else value <= hi
    if not ok:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        fail(what, f"a number in {left}{lo_s}, {hi_s}{right}{' ' + unit if unit else ''}", value)


def check_unit_interval(what: str, value: Any) -> None:
    """A number in ``[0, 1]`` (a probability, a fraction, a score)."""
    check_range(what, value, 0.0, 1.0)


def check_int(what: str, value: Any, *, min_value: int | None = None, max_value: int | None = None) -> None:
    """An integer (not a bool) in ``[min_value, max_value]``."""
    ok = isinstance(value, numbers.Integral) and not isinstance(value, bool)
    if ok and min_value is not None:
        ok = value >= min_value
    if ok and max_value is not None:
        ok = value <= max_value
    if not ok:
        if min_value is not None and max_value is not None:
            rule = f"an integer in [{min_value}, {max_value}]"
        elif min_value is not None:
            rule = f"an integer >= {min_value}"
        elif max_value is not None:
            rule = f"an integer <= {max_value}"
        else:
            rule = "an integer"
        fail(what, rule, value)


def check_bool(what: str, value: Any) -> None:
    """``True`` or ``False`` (not 0/1, not a string)."""
    if not isinstance(value, bool):
        fail(what, "a bool", value)


def check_one_of(what: str, value: Any, choices: Collection[Any]) -> None:
    """One of ``choices``."""
    if value not in choices:
        fail(what, f"one of {sorted(choices, key=str)}", value)


def check_pair(
    what: str,
    value: Any,
    *,
    lo: float | None = None,
    hi: float | None = None,
    strict: bool = False,
    unit: str = "",
) -> None:
    """A pair ``(a, b)`` of finite numbers with ``a <= b`` (``a < b`` with ``strict``), both in ``[lo, hi]``."""
    ok = isinstance(value, Iterable) and not isinstance(value, str | bytes)
    items = tuple(value) if ok else ()
    ok = ok and len(items) == 2 and all(_is_real(v) for v in items)
    if ok:
        a, b = items
        ok = a < b if strict else a <= b
        ok = ok and (lo is None or a >= lo) and (hi is None or b <= hi)
    if not ok:
        order = "a < b" if strict else "a <= b"
        bounds = ""
        if lo is not None or hi is not None:
            bounds = f", within [{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
        fail(what, f"a pair (a, b) of numbers with {order}{bounds}{' ' + unit if unit else ''}", value)
