"""The last check before a command leaves a hand driver: command limits, clamp or refuse.

A driver that talks to a real hand (``serial``, a vendor adapter) passes every value through
:func:`limit_command` and every thumb pre-shape through :func:`check_thumb` *before* it writes
anything, so no value outside the configured ranges reaches the wire, whatever the caller sent.
The policies are those of :class:`~byogg.hw.simulated.SimulatedProsthesis`: ``"clamp"`` moves an
out-of-range value to the nearest limit (logged by the caller), ``"refuse"`` raises
:class:`~byogg.errors.InputError` and nothing is sent. A value that is not a finite number is
always refused.

Example:
    >>> limit_command("wps_cmd", 130, (-100, 100), "clamp")
    (100, True)
    >>> limit_command("wfe_cmd", 49.6, (0, 100), "refuse")
    (50, False)
"""

from __future__ import annotations

import math
from collections.abc import Collection
from typing import Any

from byogg.errors import InputError

__all__ = ["LIMIT_POLICIES", "limit_command", "check_thumb"]

LIMIT_POLICIES: tuple[str, ...] = ("clamp", "refuse")
"""What a driver does with an out-of-range command."""


def limit_command(name: str, value: Any, cmd_range: tuple[int, int], policy: str) -> tuple[int, bool]:
    """The integer command to send for ``value``, and whether it was clamped.

    Args:
        name: the degree of freedom (``wps_cmd``, ``wfe_cmd``, ``fingers_cmd``), for the message.
        value: the requested command (a number; rounded to the nearest integer).
        cmd_range: ``(low, high)`` accepted commands, inclusive.
        policy: ``"clamp"`` or ``"refuse"``.

    Returns:
        ``(command, clamped)`` with ``low <= command <= high``.

    Raises:
        InputError: ``value`` is not a finite number, or it is out of range with ``policy="refuse"``.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if isinstance(value, bool) or not math.isfinite(v):
        raise InputError(f"{name}: expected a finite command value, got {value!r}")
    lo, hi = cmd_range
    iv = int(round(v))
    if lo <= iv <= hi:
        return iv, False
    if policy == "refuse":
        raise InputError(f"{name}: expected a command in {lo}..{hi}, got {value!r}")
    return min(max(iv, lo), hi), True


def check_thumb(thumb: Any, preshapes: Collection[str]) -> str:
    """``thumb`` if it is one of ``preshapes``.

    Raises:
        InputError: an unknown pre-shape.
    """
    if not isinstance(thumb, str) or thumb not in preshapes:
        raise InputError(f"thumb: expected one of {tuple(preshapes)}, got {thumb!r}")
    return thumb
