"""One error family for robolab.

Every error a student can provoke (a bad slider value, an impossible spec, a robot file that
does not load, a simulation that diverges) is a :class:`RobolabError`. It subclasses
``ValueError`` so generic callers keep working, and its message names the field and the
allowed range, so the studio can show it verbatim in the panel.
"""

from __future__ import annotations

import math
from typing import SupportsFloat, SupportsIndex

__all__ = [
    "AnalysisError",
    "DesignError",
    "ParameterError",
    "RobolabError",
    "RobotError",
    "SimulationError",
    "check_number",
]


class RobolabError(ValueError):
    """Base class of every error robolab raises on purpose."""


class ParameterError(RobolabError):
    """A value is missing, not a number, or outside its allowed range."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field
        """Name of the offending field (as spelled in the API), if there is one."""


class DesignError(RobolabError):
    """A design request cannot be carried out (unknown controller, missing option)."""


class AnalysisError(RobolabError):
    """An analysis cannot be computed (e.g. the response is not finite)."""


class SimulationError(RobolabError):
    """A simulation diverged (NaN, runaway velocity) or was set up wrongly."""


class RobotError(RobolabError):
    """A robot model cannot be found or loaded."""


def _fmt(x: float) -> str:
    """Short, readable form of a bound or a value for messages."""
    if isinstance(x, float) and (math.isnan(x) or math.isinf(x)):
        return repr(x)
    return f"{x:g}"


def check_number(
    field: str,
    value: object,
    *,
    unit: str = "",
    low: float | None = 0.0,
    high: float | None = None,
    low_open: bool = True,
    high_open: bool = False,
) -> float:
    """Return ``value`` as a float, or raise :class:`ParameterError` naming ``field``.

    The allowed set is the interval between ``low`` and ``high`` (``None`` = unbounded),
    open or closed at each end; the default is the positive numbers (0, inf). The message
    states the interval, the unit and the value, e.g.
    ``"K_t must be a finite number in (0, 1e+06] N m/A (got nan)"``.
    """
    try:
        # What float() takes (concrete types first: isinstance stops at the first match).
        if isinstance(value, bool) or not isinstance(
            value, (float, int, str, bytes, bytearray, memoryview, SupportsFloat, SupportsIndex)
        ):
            raise TypeError
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{field} must be a finite number in {_interval(low, high, low_open, high_open)}"
            f"{f' {unit}' if unit else ''} (got {value!r})",
            field,
        ) from None
    ok = math.isfinite(x)
    if ok and low is not None:
        ok = x > low if low_open else x >= low
    if ok and high is not None:
        ok = x < high if high_open else x <= high
    if not ok:
        # The message is written only when it is needed: this runs on every slider event.
        raise ParameterError(
            f"{field} must be a finite number in {_interval(low, high, low_open, high_open)}"
            f"{f' {unit}' if unit else ''} (got {_fmt(x)})",
            field,
        )
    return x


def _interval(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    lo = "(" if (low is None or low_open) else "["
    hi = ")" if (high is None or high_open) else "]"
    return (
        f"{lo}{'-inf' if low is None else _fmt(low)}, {'inf' if high is None else _fmt(high)}{hi}"
    )
