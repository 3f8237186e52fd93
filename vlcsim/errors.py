"""One error type for bad input, with one-line messages naming the parameter, value and range."""

from __future__ import annotations

import math


class ParameterError(ValueError):
    """Bad user input. ``str(err)`` is a single line: ``name=value: expected …``."""

    def __init__(self, name: str, value, expected: str):
        self.name, self.value, self.expected = name, value, expected
        super().__init__(f"{name}={value!r}: expected {expected}")

    def __reduce__(self):  # picklable, so that errors raised in worker processes reach the parent
        return type(self), (self.name, self.value, self.expected)


def check_positive(name: str, value, unit: str = "") -> float:
    """Return ``float(value)`` if finite and > 0, else raise ParameterError."""
    v = _as_float(name, value)
    if not v > 0:
        raise ParameterError(name, value, f"a finite value > 0{(' ' + unit) if unit else ''}")
    return v


def check_non_negative(name: str, value, unit: str = "") -> float:
    """Return ``float(value)`` if finite and >= 0, else raise ParameterError."""
    v = _as_float(name, value)
    if not v >= 0:
        raise ParameterError(name, value, f"a finite value >= 0{(' ' + unit) if unit else ''}")
    return v


def check_range(name: str, value, low: float, high: float, *, low_open: bool = False,
                high_open: bool = False, unit: str = "") -> float:
    """Return ``float(value)`` if it lies in the interval, else raise ParameterError."""
    v = _as_float(name, value)
    ok_low = v > low if low_open else v >= low
    ok_high = v < high if high_open else v <= high
    if not (ok_low and ok_high):
        lb, hb = ("(" if low_open else "["), (")" if high_open else "]")
        raise ParameterError(name, value, f"a value in {lb}{low:g}, {high:g}{hb}"
                             f"{(' ' + unit) if unit else ''}")
    return v


def check_int(name: str, value, low: int, high: int | None = None) -> int:
    """Return ``int(value)`` if it is an integer in ``[low, high]``, else raise ParameterError."""
    if isinstance(value, bool) or not _is_number(value) or not float(value).is_integer():
        raise ParameterError(name, value, f"an integer >= {low}"
                             + (f" and <= {high}" if high is not None else ""))
    v = int(value)
    if v < low or (high is not None and v > high):
        raise ParameterError(name, value, f"an integer in [{low}, {high}]" if high is not None
                             else f"an integer >= {low}")
    return v


def check_choice(name: str, value, choices) -> str:
    """Return ``value`` if it is one of ``choices``, else raise ParameterError."""
    if value not in choices:
        raise ParameterError(name, value, "one of " + ", ".join(map(str, choices)))
    return value


def _is_number(value) -> bool:
    try:
        float(value)
    except (TypeError, ValueError):
        return False
    return True


def _as_float(name: str, value) -> float:
    if isinstance(value, bool) or not _is_number(value) or not math.isfinite(float(value)):
        raise ParameterError(name, value, "a finite number")
    return float(value)
