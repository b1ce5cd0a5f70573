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
           "check_output_file", "excerpt"]

#: the longest text of a value that an error message quotes (:func:`excerpt`)
EXCERPT_CHARS = 160


class ParameterError(ValueError):
    """An input parameter is missing, of the wrong type, or outside its physical limits."""


class ValidityWarning(UserWarning):
    """An input lies outside the range in which a fitted (published) formula was validated."""


def excerpt(value, limit: int = EXCERPT_CHARS) -> str:
    """``repr(value)`` cut to at most ``limit`` characters, for error messages.

    Containers are abbreviated while they are printed (a few items of each, three levels
    deep; :mod:`reprlib`), so the cost is bounded too: a YAML document whose aliases share one
    list many times over is not expanded (``repr`` of it would take memory without bound).
    """
    import reprlib

    r = reprlib.Repr()
    r.maxlevel, r.maxtuple, r.maxlist, r.maxarray, r.maxdict = 3, 6, 6, 6, 6
    r.maxset = r.maxfrozenset = r.maxdeque = 6
    r.maxstring = r.maxother = r.maxlong = max(limit // 2, 8)
    try:
        text = r.repr(value)
    except Exception:  # a value whose repr fails is named by its type
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def check_finite(name: str, value) -> float:
    """Return ``value`` as a float, raising if it is not a finite real number."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} must be a real number, got {excerpt(value)}")
    try:
        as_float = float(value)
    except OverflowError:  # an integer beyond any float
        as_float = math.inf
    if not math.isfinite(as_float):
        raise ParameterError(f"{name} must be finite, got {excerpt(value)}")
    return as_float


def check_positive(name: str, value) -> float:
    """Return ``value`` as a float, raising unless it is finite and > 0."""
    value = check_finite(name, value)
    if value <= 0.0:
        raise ParameterError(f"{name} must be > 0, got {excerpt(value)}")
    return value


def check_nonnegative(name: str, value) -> float:
    """Return ``value`` as a float, raising unless it is finite and >= 0."""
    value = check_finite(name, value)
    if value < 0.0:
        raise ParameterError(f"{name} must be >= 0, got {excerpt(value)}")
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
            f"got {excerpt(value)}")
    return value


def check_integer(name: str, value, minimum: int | None = None) -> int:
    """Return ``value`` as an int, raising unless it is an integer >= ``minimum``."""
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be an integer, got {excerpt(value)}")
    if not isinstance(value, numbers.Integral):
        if isinstance(value, numbers.Real) and float(value).is_integer():
            value = int(value)
        else:
            raise ParameterError(f"{name} must be an integer, got {excerpt(value)}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise ParameterError(f"{name} must be an integer >= {minimum}, got {value}")
    return value


def check_choice(name: str, value, choices) -> str:
    """Return ``value``, raising unless it is one of ``choices`` (no silent fallback)."""
    try:
        known = value in choices
    except TypeError:  # an unhashable value (a list from YAML) against a set of names
        known = False
    if not known:
        raise ParameterError(f"{name} must be one of {', '.join(repr(c) for c in choices)}, "
                             f"got {excerpt(value)}")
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
