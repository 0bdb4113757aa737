"""The command boundary of the Hannes hand: limits, the linear angle <-> command maps, clamping.

Radians and degrees are model angles; ``*_cmd`` are the integer command units the hand takes. Every
:class:`~byogg.types.HandCommand` of :class:`byogg.hand.hannes.HannesHand` is built by
:func:`clamp_command`, so all outputs are finite and inside the limits whatever the input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from byogg.hand.hannes.config import HannesConfig
from byogg.hand.ik import OrientationIKResult
from byogg.types import HandCommand

__all__ = [
    "HannesLimits",
    "angles_from_command",
    "clamp_command",
    "command_from_angles",
    "finite_or_none",
    "fingers_cmd_from_width",
    "linear_map",
    "to_int_command",
]


@dataclass(frozen=True, slots=True)
class HannesLimits:
    """Every limit a command is clamped to (all inclusive).

    Attributes:
        wps_deg, wfe_deg: joint limits, degrees.
        wps_cmd, wfe_cmd: command ranges, integers.
        fingers_cmd: (open, closed) finger command, integers.
        fingers: (0.0, 1.0): closure fraction, 0 = open.
    """

    wps_deg: tuple[float, float]
    wfe_deg: tuple[float, float]
    wps_cmd: tuple[int, int]
    wfe_cmd: tuple[int, int]
    fingers_cmd: tuple[int, int]
    fingers: tuple[float, float] = (0.0, 1.0)

    @classmethod
    def from_config(cls, c: HannesConfig) -> HannesLimits:
        """The limits ``c`` sets."""
        return cls(
            wps_deg=c.wps_limits_deg,
            wfe_deg=c.wfe_limits_deg,
            wps_cmd=c.wps_cmd_limits,
            wfe_cmd=c.wfe_cmd_limits,
            fingers_cmd=c.fingers_cmd_limits,
        )

    def contains(self, cmd: HandCommand) -> bool:
        """Whether every field of ``cmd`` is finite and inside these limits."""
        vals = (cmd.wps_deg, cmd.wfe_deg, cmd.fingers)
        if not all(math.isfinite(float(v)) for v in vals):
            return False
        ints = (cmd.wps_cmd, cmd.wfe_cmd, cmd.fingers_cmd)
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in ints):
            return False
        return (
            self.wps_deg[0] <= cmd.wps_deg <= self.wps_deg[1]
            and self.wfe_deg[0] <= cmd.wfe_deg <= self.wfe_deg[1]
            and self.wps_cmd[0] <= cmd.wps_cmd <= self.wps_cmd[1]
            and self.wfe_cmd[0] <= cmd.wfe_cmd <= self.wfe_cmd[1]
            and self.fingers_cmd[0] <= cmd.fingers_cmd <= self.fingers_cmd[1]
            and 0.0 <= cmd.fingers <= 1.0
        )


def linear_map(x: float, src: tuple[float, float], dst: tuple[float, float]) -> float:
    """The linear map sending ``src[0] -> dst[0]`` and ``src[1] -> dst[1]`` at ``x`` (no clamping)."""
    return dst[0] + (x - src[0]) * (dst[1] - dst[0]) / (src[1] - src[0])


def finite_or_none(x: object) -> float | None:
    """``float(x)`` when that is a finite number, else None."""
    if x is None:
        return None
    try:
        v = float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def to_int_command(x: object, lim: tuple[int, int], home: int, rounding: str) -> int:
    """``x`` clamped into ``lim`` and rounded (``"nearest"``, or ``"truncate"`` toward zero); ``home`` when
    ``x`` is not a finite number."""
    v = finite_or_none(x)
    if v is None:
        return home
    v = min(max(v, float(lim[0])), float(lim[1]))
    i = math.floor(v + 0.5) if rounding == "nearest" else int(v)
    return int(min(max(i, lim[0]), lim[1]))


def angles_from_command(c: HannesConfig, wps_cmd: float, wfe_cmd: float) -> tuple[float, float]:
    """Model angles (wps_deg, wfe_deg) of a command by the inverse linear maps (inputs clamped first)."""
    w = min(max(float(wps_cmd), c.wps_cmd_limits[0]), c.wps_cmd_limits[1])
    f = min(max(float(wfe_cmd), c.wfe_cmd_limits[0]), c.wfe_cmd_limits[1])
    return linear_map(w, c.wps_cmd_limits, c.wps_limits_deg), linear_map(f, c.wfe_cmd_limits, c.wfe_limits_deg)


def fingers_cmd_from_width(c: HannesConfig, width_m: float) -> float:
    """Finger command (float, already inside ``fingers_cmd_limits``) for a grasp width in metres.

    The width is clamped into ``fingers_map_width_m``, mapped linearly onto ``fingers_map_cmd`` and
    the result clamped into the finger limits. Non-finite widths give the open command.

    Example:
        >>> fingers_cmd_from_width(HannesConfig(), 0.08), fingers_cmd_from_width(HannesConfig(), 0.0)
        (25.0, 70.0)
    """
    open_cmd, closed_cmd = c.fingers_cmd_limits
    try:
        w = float(width_m)
    except (TypeError, ValueError):
        return float(open_cmd)
    if not math.isfinite(w):
        return float(open_cmd)
    w = min(max(w, c.fingers_map_width_m[0]), c.fingers_map_width_m[1])
    f = linear_map(w, c.fingers_map_width_m, c.fingers_map_cmd)
    return float(min(max(f, open_cmd), closed_cmd))


def clamp_command(
    c: HannesConfig,
    wps_cmd: float,
    wfe_cmd: float,
    fingers_cmd: float,
    *,
    wps_deg: float | None = None,
    wfe_deg: float | None = None,
    ik: OrientationIKResult | None = None,
) -> HandCommand:
    """THE limit-enforcing function: every command of the Hannes hand is built here.

    Command values are clamped into their ranges and rounded to integers (non-finite or non-numeric
    values are replaced by the home command of that channel). Angles, when given and finite, are
    clamped into the joint limits; otherwise they are the inverse linear map of the integer command.

    Args:
        c: the hand's configuration (limits, maps, rounding, home command).
        wps_cmd, wfe_cmd, fingers_cmd: requested commands (any float; rounded per ``command_rounding``).
        wps_deg, wfe_deg: the model angles these commands stand for, degrees (optional).
        ik: the IK result to attach.

    Returns:
        A command inside the limits of ``c`` (checked by :meth:`HannesLimits.contains`).
    """
    wps_i = to_int_command(wps_cmd, c.wps_cmd_limits, c.home_wps_cmd, c.command_rounding)
    wfe_i = to_int_command(wfe_cmd, c.wfe_cmd_limits, c.home_wfe_cmd, c.command_rounding)
    fing_i = to_int_command(fingers_cmd, c.fingers_cmd_limits, c.home_fingers_cmd, c.command_rounding)
    wps_from_cmd, wfe_from_cmd = angles_from_command(c, wps_i, wfe_i)
    a = finite_or_none(wps_deg)
    b = finite_or_none(wfe_deg)
    wps_out = wps_from_cmd if a is None else min(max(a, c.wps_limits_deg[0]), c.wps_limits_deg[1])
    wfe_out = wfe_from_cmd if b is None else min(max(b, c.wfe_limits_deg[0]), c.wfe_limits_deg[1])
    lo, hi = c.fingers_cmd_limits
    fingers = min(max((fing_i - lo) / (hi - lo), 0.0), 1.0)
    return HandCommand(
        wps_deg=float(wps_out),
        wfe_deg=float(wfe_out),
        fingers=float(fingers),
        wps_cmd=wps_i,
        wfe_cmd=wfe_i,
        fingers_cmd=fing_i,
        ik=ik,
    )


def command_from_angles(
    c: HannesConfig, wps_deg: float, wfe_deg: float, fingers: float, *, ik: OrientationIKResult | None = None
) -> HandCommand:
    """Command for model angles (degrees) and a finger closure fraction (0 open .. 1 closed).

    No mapping rules (narrow grasp, right-hand fold) are applied here; values are clamped.
    Non-finite angles give the home command of that joint; a non-finite closure gives open.
    """
    a = finite_or_none(wps_deg)
    b = finite_or_none(wfe_deg)
    if a is not None:
        a = min(max(a, c.wps_limits_deg[0]), c.wps_limits_deg[1])
    if b is not None:
        b = min(max(b, c.wfe_limits_deg[0]), c.wfe_limits_deg[1])
    f = finite_or_none(fingers)
    lo, hi = c.fingers_cmd_limits
    f_cmd = float(lo) if f is None else lo + min(max(f, 0.0), 1.0) * (hi - lo)
    return clamp_command(
        c,
        math.nan if a is None else linear_map(a, c.wps_limits_deg, c.wps_cmd_limits),
        math.nan if b is None else linear_map(b, c.wfe_limits_deg, c.wfe_cmd_limits),
        f_cmd,
        wps_deg=a,
        wfe_deg=b,
        ik=ik,
    )
