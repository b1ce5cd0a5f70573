"""Tooth stiffness by ISO 6336-1:2019, Section 9 (method B), for comparison.

The single stiffness c' (maximum stiffness of one tooth pair per unit face width) and the mesh
stiffness c_gamma_alpha (mean of the TVMS per unit face width) of spur gears::

    q'      = C1 + C2/z_n1 + C3/z_n2 + C4 x1 + C5 x1/z_n1 + C6 x2 + C7 x2/z_n2 + C8 x1^2 + C9 x2^2
    c'_th   = 1 / q'                                   (N/(mm·um))
    c'      = c'_th C_M C_R C_B cos(beta) (E / E_steel)
    c_gamma_alpha = c' (0.75 eps_alpha + 0.25)

with C1...C9 the standard's Table 3 constants, C_M = 0.8, C_R = 1 (solid gear blanks),
C_B = 0.5 (C_B1 + C_B2), C_Bi = [1 + 0.5 (1.2 - h_fPi/m)] [1 - 0.02 (20° - alpha_n)] for the
basic rack dedendum h_fPi of each gear, and E_steel = 206 GPa. The standard's
load correction for F_t K_A / b < 100 N/mm, c' x ((F_t K_A / b) / 100)^0.25, is applied when a
torque is given.
"""

from __future__ import annotations

import math

from .geometry import GearPair
from .hertz import contact_width

__all__ = ["iso6336_stiffness", "ISO_Q_COEFFICIENTS"]

ISO_Q_COEFFICIENTS = (0.04723, 0.15551, 0.25791, -0.00635, -0.11654, -0.00193, -0.24188,
                      0.00529, 0.00182)
"""C1...C9 of ISO 6336-1 Table 3 (mm·um/N)."""

THEORETICAL_CORRECTION = 0.8  # C_M
STEEL_MODULUS = 206e9  # Pa, the standard's reference


def iso6336_stiffness(pair: GearPair, torque: float | None = None) -> dict:
    """ISO 6336-1 single stiffness c' and mesh stiffness c_gamma_alpha of ``pair``.

    Parameters
    ----------
    pair : GearPair
    torque : float, optional
        Pinion torque (N·m) for the standard's low-load correction; none by default.

    Returns
    -------
    dict
        ``single_stiffness_per_width`` and ``mesh_stiffness_per_width`` (N/(mm·um)), and
        ``single_stiffness`` and ``mesh_stiffness`` (N/m) for the common face width.
    """
    p, g = pair.pinion, pair.gear
    c1, c2, c3, c4, c5, c6, c7, c8, c9 = ISO_Q_COEFFICIENTS
    z1, z2, x1, x2 = p.teeth, g.teeth, p.profile_shift, g.profile_shift
    q = c1 + c2 / z1 + c3 / z2 + c4 * x1 + c5 * x1 / z1 + c6 * x2 + c7 * x2 / z2 + c8 * x1 ** 2 \
        + c9 * x2 ** 2
    c_th = 1.0 / q
    # 9.3.2.5: the pair's basic rack factor is the mean of the two gears' C_B1 and C_B2
    c_b = 0.5 * sum((1 + 0.5 * (1.2 - w.dedendum_coefficient))
                    * (1 - 0.02 * (20.0 - math.degrees(w.pressure_angle))) for w in (p, g))
    e_mean = 2 * p.youngs_modulus * g.youngs_modulus / (p.youngs_modulus + g.youngs_modulus)
    c_single = c_th * THEORETICAL_CORRECTION * 1.0 * c_b * (e_mean / STEEL_MODULUS)
    width = contact_width(pair)
    if torque is not None:
        line_load = torque / p.pitch_radius / (width * 1e3)  # F_t / b in N/mm
        if line_load < 100.0:
            c_single *= (line_load / 100.0) ** 0.25
    c_mesh = c_single * (0.75 * pair.contact_ratio + 0.25)
    to_si = width * 1e3 * 1e6  # N/(mm·um) x mm -> N/um -> N/m
    return {"single_stiffness_per_width": c_single, "mesh_stiffness_per_width": c_mesh,
            "single_stiffness": c_single * to_si, "mesh_stiffness": c_mesh * to_si,
            "theoretical_single_stiffness_per_width": c_th, "C_B": c_b,
            "C_M": THEORETICAL_CORRECTION, "C_R": 1.0}
