"""Parameters of the dynamic model: the operating condition and the model's own constants.

The housing transfer path (:class:`HousingModel`) lives with the sensor chain in
:mod:`gearsim.dynamics.sensor`.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np

from .._validation import (ParameterError, check_finite, check_nonnegative, check_positive,
                           check_range)
from .sensor import HousingModel

__all__ = ["Operating", "DynamicParameters"]


N_TE_TERMS = 8  # shaft-order transmission-error terms per configuration


def _term_triples(name, terms, what="relative amplitude"):
    """The (order, amplitude, phase) triples of a sequence, as sequences of length 3."""
    if terms is None:
        return ()
    if isinstance(terms, (str, bytes, dict)) or not isinstance(terms, (Sequence, np.ndarray)):
        raise ParameterError(f"{name} must be a sequence of (order, {what}, phase), got "
                             f"{terms!r}")
    for i, t in enumerate(terms):
        if (isinstance(t, (str, bytes)) or not isinstance(t, (Sequence, np.ndarray))
                or np.shape(t) != (3,)):
            raise ParameterError(f"{name}[{i}] must be (order, {what}, phase), got {t!r}")
    return terms


def _check_terms(name, terms):
    out = []
    for i, t in enumerate(_term_triples(name, terms)):
        order = check_positive(f"{name}[{i}].order", t[0])
        amp = check_range(f"{name}[{i}].amplitude", t[1], 0.0, 0.5)
        out.append((order, amp, check_finite(f"{name}[{i}].phase", t[2])))
    return tuple(out)


@dataclasses.dataclass(frozen=True)
class Operating:
    """Operating condition.

    Parameters
    ----------
    speed_rpm : float
        Nominal pinion (input) speed Omega_0 (rpm), > 0: the mean speed over the pinion angle.
        With a speed fluctuation the mean over time is lower, by the factor sqrt(1 - a^2) for
        one term of amplitude a (the time per revolution is the mean of 1 / Omega over the
        angle): 0.9999875 for the rig domain's a <= 0.005.
    load_torque : float
        Mean load torque on the gear (output) (N·m), > 0.
    speed_fluctuation : sequence of (order, amplitude, phase)
        Omega(phi) = Omega_0 [1 + sum a_k sin(o_k phi + psi_k)], phi the pinion angle (rad):
        relative amplitudes a_k at pinion orders o_k (an order below 1 is a slow drift).
    load_fluctuation : sequence of (order, amplitude, phase)
        The same for the load torque.
    """

    speed_rpm: float = 1000.0
    load_torque: float = 30.0
    speed_fluctuation: tuple = ()
    load_fluctuation: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "speed_rpm", check_positive("speed_rpm", self.speed_rpm))
        object.__setattr__(self, "load_torque", check_positive("load_torque", self.load_torque))
        object.__setattr__(self, "speed_fluctuation",
                           _check_terms("speed_fluctuation", self.speed_fluctuation))
        object.__setattr__(self, "load_fluctuation",
                           _check_terms("load_fluctuation", self.load_fluctuation))
        if sum(a for _, a, _ in self.speed_fluctuation) >= 0.9:
            raise ParameterError("speed_fluctuation amplitudes must sum to < 0.9 (the speed "
                                 "must stay positive)")
        if sum(a for _, a, _ in self.load_fluctuation) >= 1.0:
            raise ParameterError("load_fluctuation amplitudes must sum to < 1 (the load must "
                                 "stay positive: the model has no back-flank contact)")

    @property
    def shaft_frequency(self) -> float:
        """Mean pinion shaft frequency (Hz)."""
        return self.speed_rpm / 60.0


@dataclasses.dataclass(frozen=True)
class DynamicParameters:
    """Parameters of the dynamic model beyond the geometry.

    Parameters
    ----------
    mesh_damping_ratio : float
        xi of the thesis's mesh damping c = 2 xi sqrt(k m_p m_g / (m_p + m_g)); default 0.1.
    transmission_error_mean, transmission_error_amplitude : float
        e_0 and e_r of e(t) = e_0 + e_r sin(omega_m t + phi_m) (m). The thesis gives no values;
        the default 0 is a perfect profile (ISO 1328-1 grade 6 at m = 3 mm would allow a profile
        deviation of about 7e-6 m).
    transmission_error_phase : float
        phi_m (rad).
    transmission_error_terms : sequence of (order, amplitude, phase)
        Further static transmission error along the line of action, sum a sin(o phi + psi)
        with phi the pinion angle: manufacturing errors at shaft orders (pinion run-out at order
        1, gear run-out at order z_p/z_g, tooth pitch errors at higher shaft orders), which give
        shaft-order sidebands even on a healthy pair. At most 8 terms (m, rad).
    torsional_damping_pinion, torsional_damping_gear : float
        c_p, c_g on the vibratory rotations (N·m·s/rad); the thesis names them without values,
        default 0.
    housing : HousingModel
    contact_loss : bool
        Teeth separate when delta < 0 (the thesis's non-linearity); default True.
    bearing_stiffness_scale, bearing_damping_scale : float
        Factors (> 0) on both gears' bearing stiffness and on their bearing damping (x and
        y) of the pair: one gearbox's bearings against the pair's nominal ones; default 1.
    """

    mesh_damping_ratio: float = 0.1
    transmission_error_mean: float = 0.0
    transmission_error_amplitude: float = 0.0
    transmission_error_phase: float = 0.0
    transmission_error_terms: tuple = ()
    torsional_damping_pinion: float = 0.0
    torsional_damping_gear: float = 0.0
    housing: HousingModel = dataclasses.field(default_factory=HousingModel)
    contact_loss: bool = True
    bearing_stiffness_scale: float = 1.0
    bearing_damping_scale: float = 1.0

    def __post_init__(self):
        check_range("mesh_damping_ratio", self.mesh_damping_ratio, 0.0, 1.0)
        check_positive("bearing_stiffness_scale", self.bearing_stiffness_scale)
        check_positive("bearing_damping_scale", self.bearing_damping_scale)
        check_finite("transmission_error_mean", self.transmission_error_mean)
        check_nonnegative("transmission_error_amplitude", self.transmission_error_amplitude)
        check_finite("transmission_error_phase", self.transmission_error_phase)
        check_nonnegative("torsional_damping_pinion", self.torsional_damping_pinion)
        if not isinstance(self.contact_loss, bool):
            raise ParameterError(f"contact_loss must be True or False, got "
                                 f"{self.contact_loss!r}")
        terms = []
        for i, t in enumerate(_term_triples("transmission_error_terms",
                                            self.transmission_error_terms, "amplitude")):
            terms.append((check_positive(f"transmission_error_terms[{i}].order", t[0]),
                          check_nonnegative(f"transmission_error_terms[{i}].amplitude", t[1]),
                          check_finite(f"transmission_error_terms[{i}].phase", t[2])))
        if len(terms) > N_TE_TERMS:
            raise ParameterError(f"at most {N_TE_TERMS} transmission_error_terms")
        object.__setattr__(self, "transmission_error_terms", tuple(terms))
        check_nonnegative("torsional_damping_gear", self.torsional_damping_gear)
        if not isinstance(self.housing, HousingModel):
            raise ParameterError("housing must be a gearsim.dynamics.HousingModel")
