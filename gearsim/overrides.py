"""Input from outside the library: ``member.field=value`` overrides of a gear pair (the CLI's
``--set``, the dataset generator's ``pair.overrides``), and an entry point's exit on a
:class:`~gearsim.ParameterError`.

Units are SI like the library, with one convenience: a value may carry the suffix ``deg`` for
angles (``both.pressure_angle=25deg``).
"""

from __future__ import annotations

import ast
import dataclasses
import math
import sys

from ._validation import ParameterError
from .geometry import Gear, GearPair

__all__ = ["apply_overrides", "exit_on_parameter_error"]


def exit_on_parameter_error(fn):
    """Decorate an entry point: a ParameterError, an ``OSError`` (a file that cannot be read
    or written) or a ``MemoryError`` becomes ``error: ...`` on stderr (one line,
    :func:`gearsim._io.error_line`) and exit 2."""
    import functools

    from ._io import error_line

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (ParameterError, OSError, MemoryError) as exc:
            print(f"error: {error_line(exc)}", file=sys.stderr)
            sys.exit(2)
    return wrapper


def _parse_value(text: str, key: str = ""):
    text = text.strip()
    if text.endswith("deg"):
        if not key.endswith("angle"):
            raise ParameterError(f"--set {key}: the suffix deg is for angles (fields ending in "
                                 f"_angle), got {text!r}; give {key.split('.')[-1]} in SI units")
        try:
            return math.radians(float(text[:-3]))
        except ValueError:
            raise ParameterError(f"cannot read {text!r} as an angle in degrees") from None
    if text.lower() in ("none", "null"):
        return None
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def apply_overrides(pair: GearPair, assignments) -> GearPair:
    """Apply ``member.field=value`` assignments (member: pinion, gear, both, or pair).

    Raises :class:`ParameterError` naming the key for an unknown member or field.
    """
    gear_fields = set(Gear.field_names())
    pair_fields = {f.name for f in dataclasses.fields(GearPair)} - {"pinion", "gear"}
    changes = {"pinion": {}, "gear": {}, "pair": {}}
    for item in assignments:
        if "=" not in item:
            raise ParameterError(f"--set expects member.field=value, got {item!r}")
        key, value = item.split("=", 1)
        if "." not in key:
            raise ParameterError(f"--set key {key!r} must be member.field, member one of "
                                 "pinion, gear, both, pair")
        member, field = key.split(".", 1)
        value = _parse_value(value, key)
        if member in ("pinion", "gear", "both"):
            if field not in gear_fields:
                raise ParameterError(f"--set {key}: unknown gear field {field!r}; known: "
                                     f"{', '.join(sorted(gear_fields))}")
            for m in (("pinion", "gear") if member == "both" else (member,)):
                changes[m][field] = value
        elif member == "pair":
            if field not in pair_fields:
                raise ParameterError(f"--set {key}: unknown pair field {field!r}; known: "
                                     f"{', '.join(sorted(pair_fields))}")
            changes["pair"][field] = value
        else:
            raise ParameterError(f"--set {key}: unknown member {member!r}; use pinion, gear, "
                                 "both or pair")
    try:
        pinion = pair.pinion.replace(**changes["pinion"]) if changes["pinion"] else pair.pinion
        gear = pair.gear.replace(**changes["gear"]) if changes["gear"] else pair.gear
        return pair.replace(pinion=pinion, gear=gear, **changes["pair"])
    except TypeError as exc:  # a value of a type no check expected (a list for a name)
        raise ParameterError(f"--set: a value of the wrong type ({exc})") from None
