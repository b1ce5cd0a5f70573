"""Compliances of healthy tooth pairs along the path of contact (the energy integrals of
:mod:`gearsim.tooth`, Hertz and the gear body), and their Chebyshev interpolant, which the
mesh stiffness of faulty pairs calls for its healthy pairs and mates."""

from __future__ import annotations

import functools
import math

import numpy as np

from ._chebyshev import barycentric_matrix, lobatto
from ._validation import ParameterError
from .body import BODY_TOOTH_RATIO_LIMIT, body_model
from .geometry import GearPair
from .hertz import hertz_stiffness_constant
from .tooth import tooth_compliance

__all__ = ["HEALTHY_TABLE_POINTS", "HEALTHY_TABLE_TOLERANCE"]


def _pair_compliances_direct(pair: GearPair, position, body: str, nodes: int):
    """Own compliances of healthy pairs at line-of-action ``position`` (any shape), by
    component, from the energy integrals."""
    p, g = pair.pinion, pair.gear
    roll_p = position / p.base_radius
    roll_g = (pair.line_of_action_length - position) / g.base_radius
    out = {"hertz": np.full(position.shape, 1.0 / hertz_stiffness_constant(pair))}
    for name, member, roll in (("pinion", p, roll_p), ("gear", g, roll_g)):
        tc = tooth_compliance(member, roll, nodes=nodes)
        out[f"{name}_bending"] = tc.bending
        out[f"{name}_shear"] = tc.shear
        out[f"{name}_axial"] = tc.axial
        out[f"{name}_torsion"] = np.zeros(position.shape)
        out[f"{name}_body"] = _body_self(member, roll, body)
        _check_body_ratio(member, name, body, out[f"{name}_body"],
                          tc.bending + tc.shear + tc.axial)
    return out, roll_p, roll_g


def _check_body_ratio(member, name, body, body_c, tooth_c):
    """Refuse a body compliance that is not positive or dwarfs the tooth's: the body fit is
    then far outside its range and the stiffness meaningless."""
    ratio = body_c / tooth_c
    if np.all((body_c > 0) & (ratio <= BODY_TOOTH_RATIO_LIMIT)):
        return
    h_f = member.root_radius / member.bore_radius if member.bore_radius else math.inf
    what = ("not positive" if np.any(body_c <= 0)
            else f"{float(np.max(ratio)):.3g} times as compliant as its tooth")
    raise ParameterError(
        f"the {name}'s gear body ({body!r} model) is {what} at theta_f = "
        f"{member.root_half_angle:.4g} rad ({member.teeth} teeth), h_f = r_f / r_int = "
        f"{h_f:.3g}: the body fit is meaningless there (more than {BODY_TOOTH_RATIO_LIMIT:g} "
        "times the tooth's compliance is refused; fit ranges in gearsim.body)")


HEALTHY_TABLE_POINTS = 64
"""Chebyshev-Lobatto points of the healthy pair compliances over the path of contact."""

HEALTHY_TABLE_TOLERANCE = 1e-11
"""Largest error of that interpolant (relative to each component's largest value), checked
at the midpoints between its points when it is built; a pair whose compliances it does not
reach is evaluated directly."""


@functools.lru_cache(maxsize=32)
def _healthy_table(pair: GearPair, body: str, nodes: int):
    """Chebyshev interpolant of the healthy pair compliances over the path of contact, or None.

    The compliances are smooth (analytic) functions of the contact position; the slice model
    of a faulty pair calls for its healthy pairs and mates at a few dozen new positions each
    time, and at those sizes the integrals cost their numpy calls, not their arithmetic. The
    interpolant is checked against the integrals when it is built (``HEALTHY_TABLE_TOLERANCE``).
    """
    lo, hi = pair.start_of_contact, pair.end_of_contact
    x, w = lobatto(HEALTHY_TABLE_POINTS)  # on [0, 1]
    pos = lo + (hi - lo) * x
    values, _, _ = _pair_compliances_direct(pair, pos, body, nodes)
    names = [k for k in values if k != "hertz"]
    table = (lo, hi, x, w, names, np.stack([values[k] for k in names]))
    mid = 0.5 * (pos[1:] + pos[:-1])
    exact, _, _ = _pair_compliances_direct(pair, mid, body, nodes)
    approx = _interpolate_healthy(table, mid)
    for k in names:
        scale = np.max(np.abs(values[k]))
        if scale > 0 and np.max(np.abs(approx[k] - exact[k])) > HEALTHY_TABLE_TOLERANCE * scale:
            return None
    return table


def _interpolate_healthy(table, position):
    """The components of ``table`` at ``position`` (1-D, inside its range), barycentric."""
    lo, hi, x, w, names, vals = table
    out = barycentric_matrix(x, w, (position - lo) / (hi - lo)) @ vals.T
    return {k: out[:, j] for j, k in enumerate(names)}


def _pair_compliances(pair: GearPair, position, body: str, nodes: int):
    """Own compliances of healthy pairs at line-of-action ``position`` (any shape), by component:
    from the checked interpolant of :func:`_healthy_table` on the path of contact, else from the
    integrals."""
    position = np.asarray(position, dtype=float)
    table = _healthy_table(pair, body, nodes)
    if table is None or np.any((position < table[0]) | (position > table[1])):
        return _pair_compliances_direct(pair, position, body, nodes)
    flat = _interpolate_healthy(table, position.ravel())
    out = {"hertz": np.full(position.shape, 1.0 / hertz_stiffness_constant(pair))}
    out.update({k: v.reshape(position.shape) for k, v in flat.items()})
    return (out, position / pair.pinion.base_radius,
            (pair.line_of_action_length - position) / pair.gear.base_radius)


def _body_self(member, roll, body, root_factor=1.0):
    return body_model(member, body).self_compliance(roll, root_factor=root_factor)
