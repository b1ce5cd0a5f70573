"""The linearised six-DOF model: mass and stiffness matrices, natural frequencies, the
equivalent mass of the mesh and the fastest rates of its modes.
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import ParameterError
from ..geometry import GearPair

__all__ = ["equivalent_mass", "linear_matrices", "natural_frequencies"]


def equivalent_mass(pair: GearPair) -> float:
    """Torsional equivalent mass of the mesh, I_p I_g / (I_p r_bg^2 + I_g r_bp^2) (kg)."""
    p, g = pair.pinion, pair.gear
    return p.inertia * g.inertia / (p.inertia * g.base_radius ** 2 + g.inertia * p.base_radius ** 2)


def _bearings(pair: GearPair, par=None):
    """Bearing stiffness and damping (rows pinion, gear: kx, ky, cx, cy; SI), scaled by the
    ``DynamicParameters`` ``par``'s bearing factors where given."""
    vals = []
    for member in (pair.pinion, pair.gear):
        for name in ("bearing_stiffness_x", "bearing_stiffness_y", "bearing_damping_x",
                     "bearing_damping_y"):
            v = getattr(member, name)
            label = f"{'pinion' if member is pair.pinion else 'gear'}.{name}"
            if v is None:
                raise ParameterError(f"{label} must be set for the dynamic model")
            if name.startswith("bearing_stiffness") and not v > 0:
                # a free support has no static equilibrium under the mesh force
                raise ParameterError(f"{label} must be > 0 for the dynamic model, got {v!r}")
            vals.append(v)
    b = np.array(vals).reshape(2, 4)  # rows pinion, gear: kx, ky, cx, cy
    if par is not None and (par.bearing_stiffness_scale != 1.0
                            or par.bearing_damping_scale != 1.0):
        b = b * np.array([par.bearing_stiffness_scale] * 2 + [par.bearing_damping_scale] * 2)
    return b


def linear_matrices(pair: GearPair, mesh_stiffness_value: float, par=None):
    """Mass and stiffness matrices of the full six-DOF model, linearised at stiffness k (SI).

    DOF order: x_p, y_p, theta_p, x_g, y_g, theta_g. The stiffness matrix is
    K = K_bearings + k v v^T with v = d delta / d q = (cos a, sin a, r_bp, -cos a, -sin a, -r_bg).
    """
    p, g = pair.pinion, pair.gear
    b = _bearings(pair, par)
    a = pair.working_pressure_angle
    M = np.diag([p.mass, p.mass, p.inertia, g.mass, g.mass, g.inertia])
    v = np.array([math.cos(a), math.sin(a), p.base_radius, -math.cos(a), -math.sin(a),
                  -g.base_radius])
    K = np.diag([b[0, 0], b[0, 1], 0.0, b[1, 0], b[1, 1], 0.0]) + mesh_stiffness_value * np.outer(v, v)
    return M, K


def natural_frequencies(pair: GearPair, mesh_stiffness_value: float) -> np.ndarray:
    """Undamped natural frequencies (Hz) of the linearised six-DOF model, rigid mode (0) first."""
    from scipy.linalg import eigh

    M, K = linear_matrices(pair, mesh_stiffness_value)
    w2 = eigh(K, M, eigvals_only=True)
    return np.sqrt(np.clip(w2, 0.0, None)) / (2 * math.pi)


def _fastest_rates(pair: GearPair, k: float, mesh_damping_ratio: float, par=None):
    """Largest |eigenvalue| (1/s) of the decaying (real) and of the oscillatory modes of the
    linearised damped six-DOF model at stiffness k (an eigenvalue is oscillatory where its
    imaginary part exceeds a tenth of its modulus); the bearings scaled by ``par``'s factors
    where given."""
    M, K = linear_matrices(pair, k, par)
    b = _bearings(pair, par)
    p, g = pair.pinion, pair.gear
    v = K - np.diag([b[0, 0], b[0, 1], 0.0, b[1, 0], b[1, 1], 0.0])
    c_mesh = 2 * mesh_damping_ratio * math.sqrt(k * p.mass * g.mass / (p.mass + g.mass))
    C = np.diag([b[0, 2], b[0, 3], 0.0, b[1, 2], b[1, 3], 0.0]) + c_mesh / k * v
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((6, 6)), np.eye(6)], [-Minv @ K, -Minv @ C]])
    lam = np.linalg.eigvals(A)
    osc = np.abs(lam.imag) > 0.1 * np.abs(lam)
    return (float(np.max(np.abs(lam[~osc]), initial=0.0)),
            float(np.max(np.abs(lam[osc]), initial=0.0)))
