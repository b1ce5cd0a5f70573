"""The housing accelerometer: transfer path from the bearing forces to the sensor, and the
acquisition's anti-alias filter, as an exact discrete filter of the bearing motion.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import TYPE_CHECKING, Sequence

import numpy as np

from .._validation import ParameterError, check_finite, check_positive, check_range
from ..geometry import GearPair
from .linear import _bearings

if TYPE_CHECKING:
    from .parameters import DynamicParameters

__all__ = ["HousingModel"]


def _check_sequence(name, values):
    if (isinstance(values, (str, bytes, dict))
            or not isinstance(values, (Sequence, np.ndarray)) or np.ndim(values) != 1):
        raise ParameterError(f"{name} must be a sequence of numbers, got {values!r}")
    return values


@dataclasses.dataclass(frozen=True)
class HousingModel:
    """Transfer path from the bearing forces to a housing accelerometer.

    Parameters
    ----------
    frequencies : sequence of float
        Housing resonance frequencies (Hz).
    damping_ratios : sequence of float
        Modal damping ratios.
    modal_masses : sequence of float
        Modal masses (kg).
    sensor_angle : float
        Direction of the accelerometer axis from the x axis (rad); default pi/2 (vertical, y).
    bearing_weights : (float, float)
        Share of the pinion-side and gear-side bearing forces that reaches the sensor; default
        (1.0, 0.5), a sensor on the pinion-side bearing seat. Equal weights make the two
        opposite support forces cancel below the bearing resonances (the mesh force is internal
        to the gearbox), so an accelerometer sees mostly its nearest bearing.
    anti_alias_cutoff : float
        Cut-off of the acquisition's analogue anti-alias filter (Butterworth, part of the
        integrated model) as a fraction of the sample rate; default 0.4. The mesh-stiffness
        jumps put energy far above the Nyquist frequency into the bearing forces; without the
        filter it would alias into the band.
    mode_signs : sequence of +1 or -1, optional
        Sign of each mode's gain (the product of its shape at the bearings and at the sensor:
        a mode can move the sensor against the force that drives it); empty (default) is +1
        for every mode.
    anti_alias_order : int
        Order of the Butterworth anti-alias filter, even, 2 to 8 (cascaded second-order
        sections); default 4. :func:`gearsim.dynamics.reference_simulation` takes order 4
        only.
    """

    frequencies: tuple = (1500.0, 3200.0, 5600.0)
    damping_ratios: tuple = (0.03, 0.03, 0.03)
    modal_masses: tuple = (2.0, 2.0, 2.0)
    sensor_angle: float = math.pi / 2
    bearing_weights: tuple = (1.0, 0.5)
    anti_alias_cutoff: float = 0.4
    mode_signs: tuple = ()
    anti_alias_order: int = 4

    def __post_init__(self):
        for name in ("frequencies", "damping_ratios", "modal_masses", "bearing_weights"):
            _check_sequence(f"housing.{name}", getattr(self, name))
        n = len(self.frequencies)
        if n == 0 or len(self.damping_ratios) != n or len(self.modal_masses) != n:
            raise ParameterError("housing frequencies, damping_ratios and modal_masses must be "
                                 "non-empty and of equal length")
        object.__setattr__(self, "frequencies", tuple(
            check_positive(f"housing.frequencies[{i}]", f) for i, f in enumerate(self.frequencies)))
        object.__setattr__(self, "damping_ratios", tuple(
            check_range(f"housing.damping_ratios[{i}]", z, 0.0, 1.0)
            for i, z in enumerate(self.damping_ratios)))
        object.__setattr__(self, "modal_masses", tuple(
            check_positive(f"housing.modal_masses[{i}]", m) for i, m in enumerate(self.modal_masses)))
        check_range("housing.anti_alias_cutoff", self.anti_alias_cutoff, 0.05, 0.5)
        check_finite("housing.sensor_angle", self.sensor_angle)
        if len(self.bearing_weights) != 2:
            raise ParameterError("housing.bearing_weights must be (pinion, gear)")
        object.__setattr__(self, "bearing_weights", tuple(
            check_range(f"housing.bearing_weights[{i}]", w, 0.0, 1.0)
            for i, w in enumerate(self.bearing_weights)))
        _check_sequence("housing.mode_signs", self.mode_signs)
        if len(self.mode_signs) not in (0, n) or any(v not in (1, -1, 1.0, -1.0)
                                                     for v in self.mode_signs):
            raise ParameterError(f"housing.mode_signs must be empty or one +1 or -1 per mode "
                                 f"({n}), got {tuple(self.mode_signs)!r}")
        object.__setattr__(self, "mode_signs", tuple(int(v) for v in self.mode_signs))
        order = self.anti_alias_order
        if isinstance(order, bool) or order not in (2, 4, 6, 8):
            raise ParameterError(f"housing.anti_alias_order must be 2, 4, 6 or 8, got {order!r}")
        object.__setattr__(self, "anti_alias_order", int(order))

    @property
    def signed_modal_masses(self) -> tuple:
        """The modal masses (kg) with their mode's sign (``mode_signs``): the gain of mode i
        is 1 / that."""
        if not self.mode_signs:
            return self.modal_masses
        return tuple(m * s for m, s in zip(self.modal_masses, self.mode_signs))


def _sensor_matrices(pair: GearPair, par: DynamicParameters, anti_alias_rate: float):
    """Continuous state-space form of the housing path and the anti-alias filter (SI).

    State z = (x_1, v_1, ..., x_n, v_n, y_1, v_1', ..., y_K, v_K'): housing modal
    displacements and velocities, then the K = order / 2 second-order sections of the
    Butterworth anti-alias filter (damping ratios cos((N - 2k + 1) pi / 2N), k = 1..K, for
    order N); z' = A z + b f_s with f_s the sensor force; the reading is y_K (m/s^2). At
    order 4 the same equations as :func:`._rk4_kernel.deriv`'s.
    """
    hm = par.housing
    n = len(hm.frequencies)
    K = hm.anti_alias_order // 2
    N = 2 * n + 2 * K
    A = np.zeros((N, N))
    b = np.zeros(N)
    acc = np.zeros(N)  # the modal accelerations' sum: acc . z + f_s sum(1 / m_i)
    masses = hm.signed_modal_masses
    for i, (f, zeta, m) in enumerate(zip(hm.frequencies, hm.damping_ratios, masses)):
        w = 2 * math.pi * f
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i] = acc[2 * i] = -w * w
        A[2 * i + 1, 2 * i + 1] = acc[2 * i + 1] = -2.0 * zeta * w
        b[2 * i + 1] = 1.0 / m
    wa = 2 * math.pi * hm.anti_alias_cutoff * anti_alias_rate
    order = 2 * K
    for k in range(K):
        zeta = math.cos((order - 2 * k - 1) * math.pi / (2 * order))  # 4th: cos 3pi/8, pi/8
        j = 2 * n + 2 * k
        A[j, j + 1] = 1.0
        if k == 0:  # the first section reads the modal accelerations' sum
            A[j + 1] = wa * wa * acc
            b[j + 1] = wa * wa * sum(1.0 / m for m in masses)
        else:
            A[j + 1, j - 2] = wa * wa
        A[j + 1, j] -= wa * wa
        A[j + 1, j + 1] = -2.0 * zeta * wa
    return A, b


def _sensor_force_weights(pair: GearPair, par: DynamicParameters):
    """Weights of the sensor force f_s = P + dQ/dt on (x_p, y_p, x_g, y_g): P the bearing
    stiffness forces, Q the bearing damping coefficients times the displacements, each on the
    sensor axis and weighted by its support's share (``HousingModel.bearing_weights``)."""
    b = _bearings(pair, par)
    wp, wg = par.housing.bearing_weights
    sc, ss = math.cos(par.housing.sensor_angle), math.sin(par.housing.sensor_angle)
    axis = np.array([wp * sc, wp * ss, wg * sc, wg * ss])
    return axis * b[:, :2].ravel(), axis * b[:, 2:].ravel()


@functools.lru_cache(maxsize=64)
def _sensor_chain(pair: GearPair, par: DynamicParameters, rate: float, anti_alias_rate: float):
    """The housing path and the anti-alias filter as an exact discrete filter on a uniform
    grid of ``rate`` (Hz), in the layout of ``_rk4_kernel._sensor_chain``.

    The path is linear and time-invariant, z' = A z + b f_s with f_s = P + dQ/dt
    (:func:`_sensor_force_weights`); with w = z - b Q it reads w' = A w + b P + A b Q and the
    reading y_2 = c w (c b = 0: the force does not reach y_2 directly), so no derivative of the
    input is needed. P and Q are cubic Hermite polynomials between the output instants (their
    values and rates there, from the interpolated state), and each mode of A is propagated
    exactly over the interval (diagonal form; the integrals of e^(lambda (T - s)) times the
    Hermite basis by 32-point Gauss-Legendre quadrature, exact to rounding for |lambda T| below
    about 10). One of each conjugate pair is kept (its output weight doubled).

    Returns (number of modes retained, coefficient vector).
    """
    from scipy.linalg import matrix_balance

    from ._rk4_kernel import CHAIN_MODE  # the layout the kernel reads

    A, b = _sensor_matrices(pair, par, anti_alias_rate)
    # eigenvectors of the balanced matrix (the states' scales differ by 1e12): A = T B T^-1
    B, (scale, _) = matrix_balance(A, permute=False, separate=True)
    lam, Vb = np.linalg.eig(B)
    if np.linalg.cond(Vb) > 1e8:
        raise ParameterError("housing: the housing modes and the anti-alias filter have "
                             "(nearly) coincident poles (a housing mode with damping ratio 1, "
                             "or at the filter's own frequency and damping): choose "
                             "housing.frequencies or housing.damping_ratios apart from them")
    V = scale[:, None] * Vb
    Vinv = np.linalg.inv(Vb) / scale[None, :]
    beta = Vinv @ np.column_stack([b, A @ b])  # modal input of P and Q
    out_w = V[-2]  # y_2 in modal coordinates
    # one of each conjugate pair (imag > 0: its output weight doubled); real eigenvalues once
    keep = np.flatnonzero(lam.imag >= -1e-9 * np.abs(lam))
    keep = keep[np.argsort(-lam[keep].imag)]
    pos = lam[keep].imag > 1e-9 * np.abs(lam[keep])
    T = 1.0 / rate
    x, wq = np.polynomial.legendre.leggauss(32)
    tau = 0.5 * (x + 1.0)
    wq = 0.5 * wq
    basis = np.stack([2 * tau ** 3 - 3 * tau ** 2 + 1, tau ** 3 - 2 * tau ** 2 + tau,
                      -2 * tau ** 3 + 3 * tau ** 2, tau ** 3 - tau ** 2])  # h00 h10 h01 h11
    WP, WQ = _sensor_force_weights(pair, par)
    nm = keep.size
    ch = np.zeros(CHAIN_MODE * nm + 20)
    D = np.zeros(4)
    for q, (m, two) in enumerate(zip(keep, pos)):
        mu = np.exp(lam[m] * T)
        I = T * (np.exp(lam[m] * T * (1.0 - tau)) * basis) @ wq  # (4,) complex
        bp, bq = beta[m]
        # inputs a = (P, Q, T P', T Q'): G0 multiplies a_n, G1 a_(n+1)
        G0 = np.array([bp * I[0], bq * I[0], bp * I[1], bq * I[1]])
        G1 = np.array([bp * I[2], bq * I[2], bp * I[3], bq * I[3]])
        E = mu * G1 + G0
        w = out_w[m] * (2.0 if two else 1.0)
        S = np.array([-bp / lam[m], -bq / lam[m]])
        o = CHAIN_MODE * q
        ch[o:o + 2] = mu.real, mu.imag
        ch[o + 2:o + 10] = np.column_stack([E.real, E.imag]).ravel()
        ch[o + 10:o + 12] = w.real, w.imag
        ch[o + 12:o + 16] = np.column_stack([S.real, S.imag]).ravel()
        ch[o + 16:o + 24] = np.column_stack([G1.real, G1.imag]).ravel()
        D += (w * G1).real
    o = CHAIN_MODE * nm
    ch[o:o + 4] = D
    ch[o + 4:o + 8] = WP
    ch[o + 8:o + 12] = WQ
    ch[o + 12:o + 16] = T * WP
    ch[o + 16:o + 20] = T * WQ
    ch.flags.writeable = False
    return nm, ch
