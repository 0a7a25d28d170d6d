"""The admissible values of a configuration field, and the error a bad value raises."""

from __future__ import annotations

import math
import numbers
from typing import Any, NamedTuple


class ConfigError(ValueError):
    """A configuration field has a value the model cannot use; ``fields`` names the field(s)."""

    def __init__(self, message: str, *fields: str) -> None:
        super().__init__(message)
        self.fields = fields


class Number(NamedTuple):
    """The values of a numeric field: a finite number (an integer if ``integer``; never a bool)
    in ``interval``, written like ``"(0, 86400]"``; ``pi``, ``2pi`` and ``inf`` may be bounds."""

    interval: str
    unit: str = "-"
    integer: bool = False

    def describe(self) -> str:
        kind = "an integer" if self.integer else "a finite number"
        unit = "" if self.unit == "-" else f" [{self.unit}]"
        if self.interval.endswith("inf)"):  # "(0, inf)" reads better as "> 0"
            low = self.interval[1:].split(",")[0]
            return f"{kind} {'>=' if self.interval[0] == '[' else '>'} {low}{unit}"
        return f"{kind} in {self.interval}{unit}"

    @property
    def bounds(self) -> tuple[float, float]:
        """The interval's ends (whether each belongs to it is told by its bracket)."""
        low, high = (_bound(b) for b in self.interval[1:-1].split(","))
        return low, high

    def check(self, name: str, value: Any) -> int | float:
        """``value`` as stored (numpy scalars become Python numbers), or :class:`ConfigError`."""
        kind = numbers.Integral if self.integer else numbers.Real
        if isinstance(value, bool) or not isinstance(value, kind):
            raise ConfigError(
                f"config field {name!r} must be {self.describe()}, "
                f"got {type(value).__name__} {value!r}",
                name,
            )
        if self.integer:
            number: int | float = int(value)
        else:
            number = value if type(value) in (int, float) else float(value)
        try:
            x = float(number)
        except OverflowError:  # an int beyond float range
            x = math.inf
        low, high = self.bounds
        above = x >= low if self.interval[0] == "[" else x > low
        below = x <= high if self.interval[-1] == "]" else x < high
        if not (math.isfinite(x) and above and below):
            raise ConfigError(
                f"config field {name!r} must be {self.describe()}, got {value!r}", name
            )
        return number


class Choice(NamedTuple):
    """The values of a field that names one of a few options."""

    options: tuple[str, ...]

    def check(self, name: str, value: Any) -> str:
        if not isinstance(value, str) or value not in self.options:
            raise ConfigError(
                f"config field {name!r} must be one of {', '.join(map(repr, self.options))}, "
                f"got {value!r}",
                name,
            )
        return value


_CONSTANTS = {"pi": math.pi, "2pi": 2 * math.pi}


def _bound(text: str) -> float:
    text = text.strip()
    return _CONSTANTS[text] if text in _CONSTANTS else float(text)
