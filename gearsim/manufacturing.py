"""Manufacturing deviations of spur gears as ISO 1328-1 defines them, and the tooth pairs'
separation they cause along the line of action.

Tolerances (ISO 1328-1:2013, *Cylindrical gears - ISO system of flank tolerance
classification - Part 1: Definitions and allowable values of deviations relevant to flanks of
gear teeth*, clause 5.3), in micrometres, for the flank tolerance class (accuracy grade) ``A``
(1 to 11) with the step factor ``(sqrt 2)^(A - 5)`` between classes, the reference diameter
``d`` and the normal module ``m_n`` in millimetres:

* single pitch tolerance (eq. 5):            f_pT  = (0.001 d + 0.4 m_n + 5) (sqrt 2)^(A-5)
* total cumulative pitch tolerance (eq. 6):  F_pT  = (0.002 d + 0.55 sqrt(d) + 0.7 m_n + 12)
  (sqrt 2)^(A-5)
* profile form tolerance:                    f_fαT = (0.55 m_n + 5) (sqrt 2)^(A-5)
* profile slope tolerance:                   f_HαT = (0.4 m_n + 0.001 d + 4) (sqrt 2)^(A-5)
* total profile tolerance:                   F_αT  = sqrt(f_HαT^2 + f_fαT^2)
* radial runout tolerance (ISO 1328-1:2013, informative annex on runout):  F_rT = 0.9 F_pT

each rounded (values below 10 µm to 0.1 µm, others to 1 µm). The formulas hold for
0.5 <= m_n <= 70 mm, 5 <= d <= 15 000 mm and 5 <= z <= 1000; :func:`tolerances` refuses a
gear outside them.

Deviations of one gear (:func:`draw_deviations`), for a gear that meets class ``A`` and uses
a drawn share of each tolerance (a gear of class A lies anywhere between the class above and
its own limit):

* single pitch deviations f_p,i (the difference between the actual and the theoretical pitch
  from tooth i-1 to tooth i on the reference circle, right flanks): random tooth to tooth,
  independent Gaussian draws less their mean, so that they close over the revolution (they
  sum to zero), scaled so that the largest |f_p,i| is the drawn share of f_pT;
* cumulative pitch deviations F_p,k = f_p,1 + ... + f_p,k, closed (F_p,z = 0), their range
  the total cumulative pitch deviation; an eccentricity ``e`` of the teeth's axis against the
  axis of rotation (the runout's cause) adds e sin(2 pi k / z + phi) to them;
* radial runout F_r = 2 e (a probe in every tooth space follows the eccentric circle);
* per tooth, a profile slope deviation f_Hα,i (the mean profile line's tilt over the
  evaluation range: a part common to all teeth, the machine's setting, and a part of their
  own) and a profile form deviation (a smooth waviness of a few harmonics along the roll
  length, its range f_fα,i).

Every share is kept within its tolerance: the deviations as a whole are scaled down where
they exceed one (the eccentricity's part of the single pitch deviations, 2 pi e / z, adds to
the random part).

The separation of a tooth pair along the line of action (:class:`ToothSeparation`): a flank
deviation is counted positive where it adds material on the loaded flank (the flank lies
nearer the mating flank, so the pair touches earlier), and the unloaded separation of a pair
is minus the sum of its two flanks' deviations at the contact point:

* pitch: the tooth's random cumulative pitch deviation, an arc on the reference circle, is a
  rotation of its flank by F_p / r, so r_b F_p / r = F_p cos(alpha) along the line of action;
* eccentricity: the gear's centre displaced by ``e`` moves every flank by its projection on
  the line of action, e sin(theta + phi') at the gear's angle theta (the amplitude e, not
  e cos(alpha): the radial part of the displacement counts too), once per revolution;
* profile: the tooth's slope and form deviations at the contact point's roll length.

All lengths are SI (m) inside; the tolerances are returned in metres too.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math

import numpy as np

from ._validation import ParameterError, check_integer, check_range
from .geometry import Gear, GearPair

__all__ = ["Tolerances", "tolerances", "GearDeviations", "draw_deviations", "ToothSeparation",
           "tooth_separation", "ACCURACY_GRADES", "PROFILE_HARMONICS"]

ACCURACY_GRADES = tuple(range(1, 12))
"""The flank tolerance classes of ISO 1328-1:2013."""

PROFILE_HARMONICS = 3
"""Harmonics of a tooth's profile form deviation along the evaluation range."""


def _round_tolerance(value_um: float) -> float:
    """ISO 1328-1:2013's rounding of a tolerance (µm): to 0.1 µm below 10 µm, else to 1 µm."""
    return round(value_um, 1) if value_um < 10.0 else float(round(value_um))


@dataclasses.dataclass(frozen=True)
class Tolerances:
    """Flank tolerances of one gear (m): ``single_pitch`` f_pT, ``cumulative_pitch`` F_pT,
    ``profile_form`` f_fαT, ``profile_slope`` f_HαT, ``profile_total`` F_αT, ``runout``
    F_rT; the class ``grade`` they belong to."""

    grade: int
    single_pitch: float
    cumulative_pitch: float
    profile_form: float
    profile_slope: float
    profile_total: float
    runout: float


def tolerances(gear: Gear, grade: int) -> Tolerances:
    """The ISO 1328-1:2013 tolerances of ``gear`` for flank tolerance class ``grade``.

    Parameters
    ----------
    gear : Gear
        Its module (m, the normal module of a spur gear) and teeth give the reference
        diameter d = m z.
    grade : int
        Flank tolerance class A, 1 (finest) to 11.

    Returns
    -------
    Tolerances
        In metres (module docstring: the formulas, in µm and mm, and their rounding).
    """
    grade = check_integer("grade", grade, minimum=1)
    if grade not in ACCURACY_GRADES:
        raise ParameterError(f"grade must be an ISO 1328-1:2013 flank tolerance class, 1 to 11, "
                             f"got {grade}")
    m = gear.module * 1e3
    d = m * gear.teeth
    if not 0.5 <= m <= 70.0 or not 5.0 <= d <= 15000.0 or not 5 <= gear.teeth <= 1000:
        raise ParameterError(f"ISO 1328-1:2013's formulas hold for a module of 0.5 to 70 mm, a "
                             f"reference diameter of 5 to 15000 mm and 5 to 1000 teeth; got "
                             f"{m:g} mm, {d:g} mm, {gear.teeth} teeth")
    step = math.sqrt(2.0) ** (grade - 5)
    f_pt = _round_tolerance((0.001 * d + 0.4 * m + 5.0) * step)
    f_p = _round_tolerance((0.002 * d + 0.55 * math.sqrt(d) + 0.7 * m + 12.0) * step)
    f_form = (0.55 * m + 5.0) * step
    f_slope = (0.4 * m + 0.001 * d + 4.0) * step
    total = _round_tolerance(math.hypot(f_form, f_slope))
    return Tolerances(grade=grade, single_pitch=f_pt * 1e-6, cumulative_pitch=f_p * 1e-6,
                      profile_form=_round_tolerance(f_form) * 1e-6,
                      profile_slope=_round_tolerance(f_slope) * 1e-6, profile_total=total * 1e-6,
                      runout=_round_tolerance(0.9 * f_p) * 1e-6)


@dataclasses.dataclass(frozen=True, eq=False)
class GearDeviations:
    """Deviations of one gear's loaded flanks (m).

    Attributes
    ----------
    single_pitch : ndarray (z,)
        f_p,i: tooth i's pitch from tooth i-1 less the theoretical one (reference-circle arc),
        the random part (without the eccentricity's); sums to 0.
    cumulative_pitch : ndarray (z,)
        The random part of F_p,k (the running sum of ``single_pitch``; F_p,z-1 = 0 for the
        last tooth before the first again).
    eccentricity, eccentricity_phase : float
        e (m) and phi (rad): the eccentricity adds e sin(2 pi k / z + phi) to F_p,k.
    profile_slope : ndarray (z,)
        f_Hα,i: the rise of tooth i's mean profile line over the evaluation range (m).
    profile_form : ndarray (z, FORM_GRID)
        Tooth i's form deviation (m) at FORM_GRID equidistant relative roll lengths 0 ... 1
        of the evaluation range (linear between them): no mean and no slope over the range
        (measured from the mean profile line).
    tolerances : Tolerances
        Of the gear's class.
    """

    single_pitch: np.ndarray
    cumulative_pitch: np.ndarray
    eccentricity: float
    eccentricity_phase: float
    profile_slope: np.ndarray
    profile_form: np.ndarray
    tolerances: Tolerances

    @property
    def teeth(self) -> int:
        return int(self.single_pitch.size)

    def total_cumulative_pitch(self) -> np.ndarray:
        """F_p,k with the eccentricity's part (m)."""
        k = np.arange(self.teeth)
        return self.cumulative_pitch + self.eccentricity * np.sin(
            2 * np.pi * k / self.teeth + self.eccentricity_phase)

    def measured(self) -> dict:
        """The deviations a gear measuring machine reports (m): the largest single pitch
        deviation, the total cumulative pitch deviation F_p (the range of F_p,k), the radial
        runout F_r = 2 e, and the largest profile slope and form deviations."""
        total = self.total_cumulative_pitch()
        single = np.diff(np.r_[total[-1], total])  # f_p,i = F_p,i - F_p,i-1, closed
        return {"single_pitch": float(np.max(np.abs(single))),
                "cumulative_pitch": float(np.ptp(total)),
                "runout": 2.0 * self.eccentricity,
                "profile_slope": float(np.max(np.abs(self.profile_slope))),
                "profile_form": float(np.max(np.ptp(self.profile_form, axis=-1)))}


FORM_GRID = 33
"""Samples of a tooth's profile form deviation along its evaluation range."""


def _profile_grid():
    return np.linspace(0.0, 1.0, FORM_GRID)


def _form_basis(u):
    """The functions a profile form deviation is read in, at relative roll lengths ``u``
    (shape u.shape + (2 PROFILE_HARMONICS + 2,)): sin and cos (pi h u), h = 1 ..
    PROFILE_HARMONICS, and the line 1, u."""
    u = np.asarray(u, dtype=float)[..., None]
    h = np.arange(1, PROFILE_HARMONICS + 1)
    return np.concatenate([np.sin(np.pi * u * h), np.cos(np.pi * u * h), np.ones_like(u), u],
                          axis=-1)


@functools.lru_cache(maxsize=1)
def _form_projection():
    """(FORM_GRID, basis) least-squares map of the grid's samples to :func:`_form_basis`'s
    coefficients."""
    return np.linalg.pinv(_form_basis(_profile_grid())).T


def _interpolate(samples, u):
    """Values of per-tooth samples (..., FORM_GRID) on :func:`_profile_grid` at relative roll
    lengths ``u`` (same leading shape), clamped to [0, 1]: the samples' least-squares fit by
    :func:`_form_basis` (exact for :func:`draw_deviations`' waviness, which lies in it; a
    smooth function of u, as the dynamics' per-pair contact needs, where linear
    interpolation between the samples would put a kink at each)."""
    coef = np.asarray(samples, dtype=float) @ _form_projection()
    x = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    return np.sum(coef * _form_basis(x), axis=-1)


def draw_deviations(gear: Gear, grade: int, rng, usage=(0.5, 1.0)) -> GearDeviations:
    """Deviations of a gear of class ``grade`` drawn with ``rng`` (module docstring).

    Parameters
    ----------
    gear : Gear
    grade : int
        Flank tolerance class (1-11).
    rng : numpy.random.Generator
    usage : (float, float)
        Range of the share of each tolerance the gear uses (drawn uniformly per gear and
        deviation): 0.5 to 1 by default, a gear between the class above and its own limit.

    Returns
    -------
    GearDeviations
        Within every tolerance of the class.
    """
    lo, hi = (check_range("usage", u, 0.0, 1.0) for u in usage)
    if lo > hi:
        raise ParameterError(f"usage must be (low, high) with low <= high, got {usage!r}")
    tol = tolerances(gear, grade)
    z = gear.teeth
    share = rng.uniform(lo, hi, size=5)  # single pitch, cumulative, runout, slope, form
    raw = rng.standard_normal(z)
    raw -= raw.mean()  # closed over the revolution
    single = raw * share[0] * tol.single_pitch / np.max(np.abs(raw))
    e = 0.5 * share[2] * tol.runout
    phase = float(rng.uniform(0.0, 2 * math.pi))
    cumulative = np.cumsum(single)
    k = np.arange(z)
    total = cumulative + e * np.sin(2 * np.pi * k / z + phase)
    # the whole pitch pattern within its tolerances (the eccentricity adds to both)
    scale = min(1.0, share[1] * tol.cumulative_pitch / np.ptp(total),
                tol.single_pitch / np.max(np.abs(np.diff(np.r_[total[-1], total]))))
    single, cumulative, e = single * scale, cumulative * scale, e * scale
    # profile slope: the machine's setting (common) and each tooth's own part
    common = rng.uniform(-1.0, 1.0) * 0.7
    own = np.clip(rng.normal(0.0, 0.15, size=z), -0.3, 0.3)
    slope = (common + own) * share[3] * tol.profile_slope
    # profile form: a waviness of PROFILE_HARMONICS harmonics along the roll length (the
    # amplitude of harmonic h falling as 1/h), less its least-squares line (ISO's form
    # deviation is measured from the mean profile line), each tooth's range a share
    u = _profile_grid()
    h = np.arange(1, PROFILE_HARMONICS + 1)
    basis = np.concatenate([np.sin(np.pi * u[:, None] * h), np.cos(np.pi * u[:, None] * h)],
                           axis=1)
    coef = rng.standard_normal((z, 2 * PROFILE_HARMONICS)) / np.r_[h, h]
    form = coef @ basis.T
    line = np.polynomial.polynomial.polyvander(u, 1)
    form -= (form @ line) @ np.linalg.solve(line.T @ line, line.T)
    target = share[4] * tol.profile_form * rng.uniform(0.6, 1.0, size=z)
    form *= (target / np.ptp(form, axis=1))[:, None]
    return GearDeviations(single_pitch=single, cumulative_pitch=cumulative, eccentricity=e,
                          eccentricity_phase=phase, profile_slope=slope, profile_form=form,
                          tolerances=tol)


@dataclasses.dataclass(frozen=True, eq=False)
class ToothSeparation:
    """The unloaded separation of every tooth pair along the line of action that the two
    gears' manufacturing deviations cause (module docstring).

    Attributes
    ----------
    pair : GearPair
    pinion, gear : GearDeviations
        Each gear's deviations (as many teeth as the gear).
    """

    pair: GearPair
    pinion: GearDeviations
    gear: GearDeviations

    def __post_init__(self):
        for name in ("pinion", "gear"):
            dev, member = getattr(self, name), getattr(self.pair, name)
            if not isinstance(dev, GearDeviations) or dev.teeth != member.teeth:
                raise ParameterError(f"{name} must be the GearDeviations of the {name}'s "
                                     f"{member.teeth} teeth")
        for dev in (self.pinion, self.gear):
            for arr in (dev.single_pitch, dev.cumulative_pitch, dev.profile_slope,
                        dev.profile_form):
                arr.setflags(write=False)

    def key(self) -> str:
        """A stable digest (hex) of the deviations and the pair: equal for equal objects,
        across processes, for caching and reproducibility."""
        h = hashlib.sha256(repr(self.pair).encode())
        for dev in (self.pinion, self.gear):
            for arr in (dev.single_pitch, dev.cumulative_pitch, dev.profile_slope,
                        dev.profile_form):
                h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
            h.update(np.array([dev.eccentricity, dev.eccentricity_phase]).tobytes())
        return h.hexdigest()[:32]

    def separation(self, angle) -> np.ndarray:
        """Unloaded separation (m) of each pair slot of ``gearsim.mesh.mesh_positions`` at
        pinion angles ``angle`` (rad): shape ``angle.shape + (pair.max_pairs,)``; positive
        where material is missing (the pair touches later)."""
        from .mesh import mesh_positions

        pair = self.pair
        angle = np.asarray(angle, dtype=float)
        geo = mesh_positions(pair, angle)
        cycle, position = geo["cycle"], geo["position"]
        length = pair.end_of_contact - pair.start_of_contact
        u_p = (position - pair.start_of_contact) / length   # pinion root (0) to tip (1)
        u_g = 1.0 - u_p                                       # gear root (0) to tip (1)
        a_w = pair.working_pressure_angle
        cycles = angle / pair.mesh_angle  # the pinion's rotation in mesh cycles
        out = np.zeros(position.shape)
        for name, u in (("pinion", u_p), ("gear", u_g)):
            dev, member = getattr(self, name), getattr(pair, name)
            tooth = np.mod(cycle, member.teeth)
            pitch = dev.cumulative_pitch[tooth] * (member.base_radius / member.pitch_radius)
            ecc = dev.eccentricity * np.sin(2 * np.pi * cycles / member.teeth
                                            + dev.eccentricity_phase + a_w)[..., None]
            profile = (dev.profile_slope[tooth] * (u - 0.5)
                       + _interpolate(dev.profile_form[tooth], u))
            out -= pitch + ecc + profile
        return out


def tooth_separation(pair: GearPair, grade: int | tuple, rng, usage=(0.5, 1.0)):
    """:class:`ToothSeparation` of a pair whose gears are of class ``grade`` (one class for
    both, or (pinion, gear)), their deviations drawn with ``rng`` (:func:`draw_deviations`)."""
    grades = (grade, grade) if np.ndim(grade) == 0 else tuple(grade)
    if len(grades) != 2:
        raise ParameterError(f"grade must be one class or (pinion, gear), got {grade!r}")
    return ToothSeparation(pair, draw_deviations(pair.pinion, grades[0], rng, usage),
                           draw_deviations(pair.gear, grades[1], rng, usage))
