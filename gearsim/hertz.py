"""Hertzian contact compliance of a pair of meshing teeth.

Two laws, chosen by name in :func:`gearsim.mesh_stiffness`:

``"constant"`` (the thesis, Section 2)
    k_h = pi E L / (4 (1 - nu^2)) for two bodies of the same material (Yang & Sun 1985),
    written for two materials as k_h = pi L / (2 [(1 - nu_1^2)/E_1 + (1 - nu_2^2)/E_2]),
    which reduces to the printed formula when the materials are equal. Independent of load and
    of the contact position.

``"load_dependent"``
    Palmgren-type line-contact approach delta_h = 1.275 F^0.9 / (E^0.9 L^0.8) (Palmgren 1959,
    as used e.g. by Ma et al. 2015 and in many FEM comparisons), in SI units (F in N, E in Pa, L in
    m, delta in m). E is the two materials' mean 2 E_1 E_2 / (E_1 + E_2). This law is not linear, so
    the load sharing of simultaneous pairs is solved for the applied load.

L is the common face width of the two gears.
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import GearPair

__all__ = ["HERTZ_LAWS", "hertz_stiffness_constant", "hertz_deflection", "contact_width",
           "contact_half_width"]

HERTZ_LAWS = ("constant", "load_dependent")
PALMGREN_COEFFICIENT = 1.275
PALMGREN_FORCE_EXPONENT = 0.9
PALMGREN_WIDTH_EXPONENT = 0.8


def contact_width(pair: GearPair) -> float:
    """Face width in contact, the smaller of the two face widths (m)."""
    return min(pair.pinion.face_width, pair.gear.face_width)


def hertz_stiffness_constant(pair: GearPair) -> float:
    """Load-independent Hertzian contact stiffness k_h (N/m) of one tooth pair."""
    p, g = pair.pinion, pair.gear
    compliance = (1 - p.poisson_ratio ** 2) / p.youngs_modulus + (
        1 - g.poisson_ratio ** 2) / g.youngs_modulus
    return math.pi * contact_width(pair) / (2.0 * compliance)


def _mean_modulus(pair: GearPair) -> float:
    e1, e2 = pair.pinion.youngs_modulus, pair.gear.youngs_modulus
    return 2.0 * e1 * e2 / (e1 + e2)


def hertz_deflection(pair: GearPair, force, width_share=1.0):
    """Palmgren approach delta_h (m) and its derivative d(delta_h)/dF (m/N) at ``force`` (N).

    ``force`` must be positive; zero force gives zero approach and an infinite derivative.
    ``width_share`` (in (0, 1], broadcast with ``force``) is the share of the contact width
    that carries the load, the loaded length of the law being ``width_share`` times the
    common face width (a spall under the contact line shortens it).
    """
    force = np.asarray(force, dtype=float)
    width = contact_width(pair) * np.maximum(np.asarray(width_share, dtype=float), 1e-12)
    scale = PALMGREN_COEFFICIENT / (_mean_modulus(pair) ** PALMGREN_FORCE_EXPONENT
                                   * width ** PALMGREN_WIDTH_EXPONENT)
    f = np.maximum(force, 0.0)
    delta = scale * f ** PALMGREN_FORCE_EXPONENT
    with np.errstate(divide="ignore"):
        slope = PALMGREN_FORCE_EXPONENT * scale * f ** (PALMGREN_FORCE_EXPONENT - 1.0)
    return delta, slope


def contact_half_width(pair: GearPair, force, position):
    """Hertzian half-width b (m) of the contact band of one tooth pair (line contact of two
    cylinders, Johnson 1985, eq. 4.43): b = sqrt(4 F R* / (pi L E*)), with the pair's load
    ``force`` (N), the effective radius of curvature R* = rho_1 rho_2 / (rho_1 + rho_2) of the
    two involutes at the contact ``position`` along the line of action from T1 (m; rho_1 =
    position, rho_2 = T1T2 - position), the contact width L (:func:`contact_width`) and
    1 / E* = (1 - nu_1^2) / E_1 + (1 - nu_2^2) / E_2."""
    p, g = pair.pinion, pair.gear
    position = np.asarray(position, dtype=float)
    r1 = np.maximum(position, 1e-12)
    r2 = np.maximum(pair.line_of_action_length - position, 1e-12)
    r_eff = r1 * r2 / (r1 + r2)
    e_eff = 1.0 / ((1 - p.poisson_ratio ** 2) / p.youngs_modulus
                   + (1 - g.poisson_ratio ** 2) / g.youngs_modulus)
    force = np.maximum(np.asarray(force, dtype=float), 0.0)
    return np.sqrt(4.0 * force * r_eff / (math.pi * contact_width(pair) * e_eff))
