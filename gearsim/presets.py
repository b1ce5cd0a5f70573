"""Named gear pairs from the thesis (``../shared/seeds``), as :class:`~gearsim.GearPair`.

``seed_validation``
    Table 1: both gears z = 40, m = 3 mm, L = 20 mm, alpha_0 = 20°, E = 206 GPa, nu = 0.3,
    bore radius 20 mm, mass 1.226 kg, I = 2.577e-3 kg·m²; standard full-depth teeth (addendum
    1 m, dedendum 1.25 m), as the thesis gives no other proportions.
``seed_dynamics``
    Table 6: z = 26 / 31, m = 3 mm, L = 25 mm, alpha_0 = 20°, masses 0.988 / 1.02 kg, inertias
    1.81e-3 / 1.87e-3 kg·m², bearing stiffness 3e8 N/m and damping 1.5e5 N·s/m in both directions.
    Table 6 gives no material and no bore: we take Table 1's steel (E = 206 GPa, nu = 0.3) and bore
    radius (20 mm), the only values the thesis states. The operating point of Section 6 (1000 rpm,
    30 N·m) is in :data:`OPERATING_POINTS`.
"""

from __future__ import annotations

import math

from ._validation import ParameterError
from .geometry import Gear, GearPair

__all__ = ["preset", "PRESETS", "OPERATING_POINTS"]

_STEEL = {"youngs_modulus": 206e9, "poisson_ratio": 0.3}


def _seed_validation() -> GearPair:
    gear = Gear(teeth=40, module=3e-3, face_width=20e-3, pressure_angle=math.radians(20.0),
                bore_radius=20e-3, mass=1.226, inertia=2.577e-3, **_STEEL)
    return GearPair(pinion=gear, gear=gear, name="seed_validation")


def _seed_dynamics() -> GearPair:
    common = dict(module=3e-3, face_width=25e-3, pressure_angle=math.radians(20.0),
                  bore_radius=20e-3, bearing_stiffness_x=3e8, bearing_stiffness_y=3e8,
                  bearing_damping_x=1.5e5, bearing_damping_y=1.5e5, **_STEEL)
    pinion = Gear(teeth=26, mass=0.988, inertia=1.81e-3, **common)
    gear = Gear(teeth=31, mass=1.02, inertia=1.87e-3, **common)
    return GearPair(pinion=pinion, gear=gear, name="seed_dynamics")


PRESETS = {"seed_validation": _seed_validation, "seed_dynamics": _seed_dynamics}

OPERATING_POINTS = {
    # Section 6: input speed 1000 rpm, load torque about 30 N·m, sampling 20 kHz, mesh damping 0.1
    "seed_dynamics": {"speed_rpm": 1000.0, "torque": 30.0, "sample_rate": 20_000.0,
                      "mesh_damping_ratio": 0.1},
    "seed_validation": {"speed_rpm": 1000.0, "torque": 30.0, "sample_rate": 20_000.0,
                        "mesh_damping_ratio": 0.1},
}


def preset(name: str) -> GearPair:
    """Return the named gear pair (see the module docstring for the values and their sources).

    Examples
    --------
    >>> pair = preset("seed_dynamics")
    >>> pair.pinion.teeth, pair.gear.teeth, round(pair.contact_ratio, 4)
    (26, 31, 1.6408)
    >>> round(360 / pair.pinion.teeth, 4) == round(math.degrees(pair.mesh_angle), 4)
    True
    """
    try:
        return PRESETS[name]()
    except (KeyError, TypeError):  # an unknown or an unhashable name
        raise ParameterError(f"preset must be one of {', '.join(sorted(PRESETS))}, got {name!r}"
                             ) from None
