"""One error type for bad input, with one-line messages naming the parameter, value and range.

The checks take real numbers only (ints and floats, NumPy's too): a string such as ``"5"`` or a
bool is refused as out of range, since a config value from TOML or JSON must be a number (the
command line converts its own flags).
"""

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
    """Return ``float(value)`` if it is a finite real number > 0, else raise ParameterError."""
    v = _as_float(value)
    if not v > 0:
        raise ParameterError(name, value, f"a finite value > 0{(' ' + unit) if unit else ''}")
    return v


def check_non_negative(name: str, value, unit: str = "") -> float:
    """Return ``float(value)`` if it is a finite real number >= 0, else raise ParameterError."""
    v = _as_float(value)
    if not v >= 0:
        raise ParameterError(name, value, f"a finite value >= 0{(' ' + unit) if unit else ''}")
    return v


def check_range(name: str, value, low: float, high: float, *, low_open: bool = False,
                high_open: bool = False, unit: str = "") -> float:
    """Return ``float(value)`` if it is a real number in the interval, else raise ParameterError."""
    v = _as_float(value)
    ok_low = v > low if low_open else v >= low
    ok_high = v < high if high_open else v <= high
    if not (ok_low and ok_high):
        lb, hb = ("(" if low_open else "["), (")" if high_open else "]")
        raise ParameterError(name, value, f"a value in {lb}{low:g}, {high:g}{hb}"
                             f"{(' ' + unit) if unit else ''}")
    return v


def check_int(name: str, value, low: int, high: int | None = None) -> int:
    """Return ``int(value)`` if it is an integer in ``[low, high]`` (an integral float such as
    ``5.0`` included; not a bool or a string), else raise ParameterError."""
    if not is_real(value) or not math.isfinite(float(value)) or not float(value).is_integer():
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


def _as_float(value) -> float:
    """``float(value)`` of a finite real number, else NaN (which every range check refuses)."""
    return float(value) if is_real(value) and math.isfinite(float(value)) else math.nan


def is_real(value) -> bool:
    """Whether ``value`` is a real number: an int or float (NumPy's too), not a bool or a string."""
    import numbers

    import numpy as np

    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def check_value(name: str, value, kind: str = "number", low: float | None = None,
                high: float | None = None, *, unit: str = "", low_open: bool = False,
                high_open: bool = False):
    """``value`` as a float (``kind="number"``) or an int (``kind="integer"``, integral floats
    such as ``320.0`` included) if it is a finite real number in the interval, else a
    :class:`ParameterError` naming ``name``, the value and the allowed range.

    Stricter than :func:`check_range`: a bool, a string (even ``"320"``), NaN and ±inf are
    refused. ``low``/``high`` of None leave that side open-ended.
    """
    if kind not in ("number", "integer"):
        raise ValueError(f"kind={kind!r}: expected 'number' or 'integer'")
    what = "a finite number" if kind == "number" else "an integer"
    lb, hb = ("(" if low_open else "["), (")" if high_open else "]")
    if low is not None and high is not None:
        what += f" in {lb}{_bound(low)}, {_bound(high)}{hb}"
    elif low is not None:
        what += f" {'>' if low_open else '>='} {_bound(low)}"
    elif high is not None:
        what += f" {'<' if high_open else '<='} {_bound(high)}"
    what += f" {unit}" if unit else ""
    if not is_real(value) or not math.isfinite(float(value)):
        raise ParameterError(name, value, what)
    if kind == "integer":
        if not float(value).is_integer():
            raise ParameterError(name, value, what)
        v = int(value)
    else:
        v = float(value)
    if low is not None and not (v > low if low_open else v >= low):
        raise ParameterError(name, value, what)
    if high is not None and not (v < high if high_open else v <= high):
        raise ParameterError(name, value, what)
    return v


def _bound(x) -> str:
    """A bound as written: integers below 10⁷ in full (``1048576``), others as ``%g``."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e7 else f"{x:g}"


def check_finite_number(name: str, value, unit: str = "") -> float:
    """``float(value)`` if it is a finite real number (not a bool or string), else an error."""
    return check_value(name, value, "number", unit=unit)


def check_numbers(name: str, value, counts, kind: str = "number", low: float | None = None,
                  high: float | None = None, *, unit: str = "", low_open: bool = False,
                  high_open: bool = False) -> list:
    """The numbers of a list (nested lists of equal length flattened row by row: ``K`` as
    ``[[fx, 0, cx], …]``) if there are ``counts`` (an int or a tuple of allowed counts) of
    them and each passes :func:`check_value`; else a one-line error naming ``name``."""
    counts = (counts,) if isinstance(counts, int) else tuple(counts)
    expected = f"{' or '.join(map(str, counts))} numbers"
    flat = _flatten(value)
    if flat is None or len(flat) not in counts:
        raise ParameterError(name, value, expected + (f" ({unit})" if unit else ""))
    return [check_value(f"{name}[{i}]", v, kind, low, high, unit=unit, low_open=low_open,
                        high_open=high_open) for i, v in enumerate(flat)]


def _flatten(value) -> list | None:
    """Items of a list/tuple/array, nested rows of one length flattened; None if ragged or not
    a list."""
    import numpy as np

    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        return None
    if all(isinstance(v, (list, tuple, np.ndarray)) for v in value) and value:
        rows = [_flatten(v) for v in value]
        if any(r is None for r in rows) or len({len(r) for r in rows}) != 1:
            return None
        return [x for r in rows for x in r]
    if any(isinstance(v, (list, tuple, dict, np.ndarray)) for v in value):
        return None
    return list(value)
