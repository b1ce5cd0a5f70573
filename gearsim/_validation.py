"""Parameter checks shared by the physics modules.

Every check raises :class:`ParameterError` (a :class:`ValueError`) whose message names the
field and the limit it breaks, so that a config typo or a physically impossible input is
reported where it enters, never as a NaN three modules later.
"""

from __future__ import annotations

import math
import numbers

__all__ = ["ParameterError", "ValidityWarning", "check_finite", "check_positive",
           "check_nonnegative", "check_range", "check_integer", "check_choice",
           "check_output_file"]


class ParameterError(ValueError):
    """An input parameter is missing, of the wrong type, or outside its physical limits."""


class ValidityWarning(UserWarning):
    """An input lies outside the range in which a fitted (published) formula was validated."""


def check_finite(name: str, value) -> float:
    """Return ``value`` as a float, raising if it is not a finite real number."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    return value


def check_positive(name: str, value) -> float:
    """Return ``value`` as a float, raising unless it is finite and > 0."""
    value = check_finite(name, value)
    if value <= 0.0:
        raise ParameterError(f"{name} must be > 0, got {value!r}")
    return value


def check_nonnegative(name: str, value) -> float:
    """Return ``value`` as a float, raising unless it is finite and >= 0."""
    value = check_finite(name, value)
    if value < 0.0:
        raise ParameterError(f"{name} must be >= 0, got {value!r}")
    return value


def check_range(name: str, value, low: float, high: float, *, unit: str = "",
                low_open: bool = False, high_open: bool = False) -> float:
    """Return ``value`` as a float, raising unless ``low <= value <= high``.

    ``low_open``/``high_open`` make the corresponding bound strict.
    """
    value = check_finite(name, value)
    bad_low = value <= low if low_open else value < low
    bad_high = value >= high if high_open else value > high
    if bad_low or bad_high:
        lb = "(" if low_open else "["
        hb = ")" if high_open else "]"
        raise ParameterError(
            f"{name} must lie in {lb}{low:g}, {high:g}{hb}{(' ' + unit) if unit else ''}, "
            f"got {value!r}")
    return value


def check_integer(name: str, value, minimum: int | None = None) -> int:
    """Return ``value`` as an int, raising unless it is an integer >= ``minimum``."""
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    if not isinstance(value, numbers.Integral):
        if isinstance(value, numbers.Real) and float(value).is_integer():
            value = int(value)
        else:
            raise ParameterError(f"{name} must be an integer, got {value!r}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise ParameterError(f"{name} must be an integer >= {minimum}, got {value}")
    return value


def check_choice(name: str, value, choices) -> str:
    """Return ``value``, raising unless it is one of ``choices`` (no silent fallback)."""
    if value not in choices:
        raise ParameterError(
            f"{name} must be one of {', '.join(repr(c) for c in choices)}, got {value!r}")
    return value


def check_output_file(name: str, path):
    """Return ``path`` as a Path, raising unless it names a file in an existing folder (checked
    before a computation, so that a typo in an output path costs no time)."""
    from pathlib import Path
    path = Path(path)
    if path.is_dir():
        raise ParameterError(f"{name} {path} is a directory; give a file name")
    if not path.parent.is_dir():
        raise ParameterError(f"{name} {path}: no such directory {path.parent}")
    return path
