"""The randomised parts of a domain beyond ``domain=rig``'s: transfer path, sensor, noise,
operation, physics (docs/dataset.md, "Domains").

Each part draws from a stream of its own, ``numpy.random.default_rng([seed, index, 1,
part])`` (:func:`part_rng`), so that an instance's draws of one part do not depend on which
other parts the domain randomises: two domains that differ in one part hold the same instances
in every other (what the signal-distance table of ``docs/dataset.md`` measures with), and a
part at its default draws nothing and leaves ``domain=rig`` as it was.
"""

from __future__ import annotations

import math

import numpy as np

from gearsim import HousingModel

__all__ = ["PARTS", "part_rng", "draw_housing", "speed_terms", "load_terms", "draw_physics",
           "BASE_MODAL_MASS"]

PARTS = {"housing": 1, "sensor": 2, "noise": 3, "operation": 4, "physics": 5,
         "manufacturing": 6, "reference": 7, "load": 8}
"""Stream numbers of the parts (:func:`part_rng`)."""

BASE_MODAL_MASS = 2.0
"""Modal mass (kg) of a mode of gain 0 dB: the default housing's (``gearsim.HousingModel``)."""

MODE_SEPARATION = 1.03
"""Smallest ratio between two random modes' frequencies (two modes closer than 3 % with
damping of a few per cent act as one, and the exact discrete sensor filter's modal form
needs distinct poles)."""


def part_rng(seed: int, index: int, part: str) -> np.random.Generator:
    """The generator of ``part`` (a key of :data:`PARTS`) of instance ``index``."""
    return np.random.default_rng([int(seed), int(index), 1, PARTS[part]])


def _uniform(rng, r):
    lo, hi = float(r[0]), float(r[1])
    return lo if hi == lo else float(rng.uniform(lo, hi))


def _log_uniform(rng, r, size=None):
    """Log-uniform in the range ``r`` (a float, or an array of ``size``); its low end, without
    a draw, where the range is one value."""
    lo, hi = math.log(float(r[0])), math.log(float(r[1]))
    if hi == lo:
        return float(r[0]) if size is None else np.full(size, float(r[0]))
    v = np.exp(rng.uniform(lo, hi, size=size))
    return float(v) if size is None else v


def _integer(rng, r):
    lo, hi = int(r[0]), int(r[1])
    return lo if hi == lo else int(rng.integers(lo, hi + 1))


def _frequencies(rng, n, band):
    """``n`` frequencies log-uniform in ``band`` (Hz), at least :data:`MODE_SEPARATION` apart
    (drawn again where two come closer)."""
    for _ in range(200):
        f = np.sort(_log_uniform(rng, band, size=n))
        if n < 2 or np.all(f[1:] / f[:-1] >= MODE_SEPARATION):
            return f
    raise ValueError(f"{n} modes do not fit {MODE_SEPARATION} apart in {list(band)} Hz")


def draw_housing(seed, index, dom, base: HousingModel, scaled: HousingModel) -> tuple:
    """The instance's transfer path: ``(HousingModel, table columns)``.

    ``housing_kind: scaled`` keeps the rig's housing (``scaled``: the default housing with
    every frequency scaled, drawn by the caller from the main stream); ``modes`` draws
    ``housing_modes`` modes log-uniform in ``housing_mode_band`` and ``housing_low_modes``
    more in ``housing_low_band`` (Hz), each with its damping ratio (log-uniform in
    ``housing_mode_damping``) and gain (uniform in dB in ``housing_gain_db``: modal mass
    ``BASE_MODAL_MASS`` / 10^(gain/20)). Then the sensor (its own stream): the bearing housing
    it sits on, the far one's weight as the caller drew it (``gear_bearing_weight``), its
    direction (``sensor_angle_deg`` from the x axis, the tangential direction of the mesh:
    90° reads along the line of centres), and the anti-alias filter's corner
    (``anti_alias_cutoff`` times the sample rate)."""
    cols = {}
    if dom.housing_kind == "modes":
        rng = part_rng(seed, index, "housing")
        n = _integer(rng, dom.housing_modes)
        n_low = _integer(rng, dom.housing_low_modes)
        f = np.concatenate([_frequencies(rng, n_low, dom.housing_low_band) if n_low else [],
                            _frequencies(rng, n, dom.housing_mode_band)])
        f = np.sort(f)
        if f.size > 1 and np.any(f[1:] / f[:-1] < MODE_SEPARATION):  # across the two bands
            f[1:] = np.maximum(f[1:], f[:-1] * MODE_SEPARATION)
        zeta = _log_uniform(rng, dom.housing_mode_damping, size=f.size)
        gain = rng.uniform(float(dom.housing_gain_db[0]), float(dom.housing_gain_db[1]),
                           size=f.size)
        masses = BASE_MODAL_MASS / 10 ** (gain / 20)
        p_neg = float(dom.housing_negative_probability)
        signs = (tuple(np.where(rng.uniform(size=f.size) < p_neg, -1, 1).tolist())
                 if p_neg > 0 else ())
        housing = HousingModel(frequencies=tuple(f.tolist()),
                               damping_ratios=tuple(zeta.tolist()),
                               modal_masses=tuple(masses.tolist()),
                               bearing_weights=scaled.bearing_weights, mode_signs=signs)
        cols.update(housing_modes=float(f.size), housing_lowest_mode=float(f[0]),
                    housing_highest_mode=float(f[-1]), housing_mean_damping=float(zeta.mean()))
    else:
        housing = scaled
        cols.update(housing_modes=float(len(housing.frequencies)),
                    housing_lowest_mode=float(min(housing.frequencies)),
                    housing_highest_mode=float(max(housing.frequencies)),
                    housing_mean_damping=float(np.mean(housing.damping_ratios)))
    rng = part_rng(seed, index, "sensor")
    probs = dict(dom.sensor_bearing_probabilities)
    side = "pinion"
    if float(probs.get("gear", 0.0)) > 0:
        side = "gear" if float(probs.get("pinion", 0.0)) <= 0 or \
            rng.uniform() < float(probs["gear"]) else "pinion"
    near, far = 1.0, housing.bearing_weights[1]  # the far housing's weight as drawn
    weights = (near, far) if side == "pinion" else (far, near)
    angle = _uniform(rng, dom.sensor_angle_deg)
    cutoff = _uniform(rng, dom.anti_alias_cutoff)
    orders = [int(v) for v in dom.anti_alias_orders]
    order = orders[int(rng.integers(len(orders)))] if len(orders) > 1 else orders[0]
    changes = {}
    if order != base.anti_alias_order:
        changes["anti_alias_order"] = order
    if weights != housing.bearing_weights:
        changes["bearing_weights"] = weights
    if angle != 90.0:
        changes["sensor_angle"] = math.radians(angle)
    if cutoff != base.anti_alias_cutoff:
        changes["anti_alias_cutoff"] = cutoff
    if changes:
        import dataclasses
        housing = dataclasses.replace(housing, **changes)
    cols.update(sensor_on_gear_housing=float(side == "gear"), sensor_angle_deg=angle,
                anti_alias_cutoff=cutoff, anti_alias_order=float(order),
                housing_negative_modes=float(sum(v < 0 for v in housing.mode_signs)))
    return housing, cols


def _random_terms(rng, rms, orders, n_terms):
    """A random-phase multisine: ``n_terms`` terms at orders log-uniform in ``orders``, their
    amplitudes from a spectrum falling as 1/order (a red, drifting process), scaled to the
    relative RMS ``rms`` (the amplitudes' sum of squares over 2)."""
    if rms <= 0 or n_terms <= 0:
        return []
    o = np.sort(_log_uniform(rng, orders, size=n_terms))
    a = 1.0 / o
    a *= rms * math.sqrt(2.0 / np.sum(a ** 2))
    ph = rng.uniform(0, 2 * math.pi, size=n_terms)
    return [(float(x), float(y), float(z)) for x, y, z in zip(o, a, ph)]


def speed_terms(rng, dom) -> tuple:
    """The speed's spectrum beyond rig's two terms, from ``rng`` (the instance's
    ``part_rng(..., "operation")``): ``(terms, table columns)``; orders 2 and 3 of the pinion
    (``speed_harmonics``: relative amplitude of order 2, order 3 a random share of it) and a
    broadband random part (``speed_random``: its relative RMS, over
    ``speed_random_orders``)."""
    terms = []
    h = _uniform(rng, dom.speed_harmonics)
    if h > 0:
        terms += [(2.0, h, float(rng.uniform(0, 2 * math.pi))),
                  (3.0, h * float(rng.uniform(0.2, 1.0)), float(rng.uniform(0, 2 * math.pi)))]
    r = _uniform(rng, dom.speed_random)
    terms += _random_terms(rng, r, dom.speed_random_orders, int(dom.speed_random_terms))
    return terms, {"speed_harmonics": h, "speed_random": r}


def load_terms(rng, dom) -> tuple:
    """The load's random part (``load_random``: relative RMS over ``load_random_orders``),
    from ``rng`` (the instance's ``part_rng(..., "load")``)."""
    r = _uniform(rng, dom.load_random)
    return _random_terms(rng, r, dom.load_random_orders, int(dom.load_random_terms)), \
        {"load_random": r}


def _one_of(rng, probs: dict) -> str:
    """A key of ``probs`` drawn by its probability; the only one with a positive probability
    without a draw."""
    from .sampling import _choice
    probs = dict(probs)
    if sum(float(p) > 0 for p in probs.values()) > 1:
        return _choice(rng, probs)
    return max(probs, key=lambda k: float(probs[k]))


def draw_physics(seed, index, dom, default_body: str) -> dict:
    """The instance's model: body (``body_probabilities``; empty: ``default_body``), crack
    mouth (``crack_mouth_probabilities``), mesh damping ratio and bearing factors (stiffness,
    damping: log-uniform in their ranges), then the Hertz law of its mesh stiffness
    (``hertz_probabilities``, ``gearsim.hertz``) and its cracks' path
    (``crack_path_probabilities``, ``gearsim.Crack.path``): drawn last, so that a domain that
    draws them keeps the other physics of the domain that does not."""
    from .sampling import _choice

    rng = part_rng(seed, index, "physics")
    probs = dict(dom.body_probabilities)
    body = _choice(rng, probs) if probs else default_body
    mouths = dict(dom.crack_mouth_probabilities)
    mouth = _choice(rng, mouths) if sum(float(p) > 0 for p in mouths.values()) > 1 else \
        max(mouths, key=lambda k: float(mouths[k]))  # one mouth: no draw
    xi = _uniform(rng, dom.mesh_damping_ratio)
    ks = _log_uniform(rng, dom.bearing_stiffness_factor)
    cs = _log_uniform(rng, dom.bearing_damping_factor)
    hertz = _one_of(rng, dom.hertz_probabilities)
    path = _one_of(rng, dom.crack_path_probabilities)
    return {"body": body, "crack_mouth": mouth, "mesh_damping_ratio": xi,
            "bearing_stiffness_factor": ks, "bearing_damping_factor": cs, "hertz": hertz,
            "crack_path": path}


# ------------------------------------------------------------------------- validation
HOUSING_KINDS = ("scaled", "modes")
MANUFACTURING_KINDS = ("terms", "iso1328")
MAX_HOUSING_MODES = 8


def check_domain(d, sample_rate: float, default_body: str) -> None:
    """Ranges, choices and probabilities of the parts (ParameterError naming the field)."""
    from gearsim import ParameterError
    from gearsim._validation import check_choice
    from gearsim.mesh import BODY_MODELS

    from .acquisition import NOISE_COLOURS
    from .config import _probabilities, _range

    check_choice("domain.housing_kind", d.housing_kind, HOUSING_KINDS)
    n_lo, n_hi = _range("domain.housing_modes", d.housing_modes, low=1, high=MAX_HOUSING_MODES)
    l_lo, l_hi = _range("domain.housing_low_modes", d.housing_low_modes, low=0,
                        high=MAX_HOUSING_MODES)
    for name in ("housing_modes", "housing_low_modes", "anti_alias_orders", "accuracy_grades"):
        if any(float(v) != int(v) for v in getattr(d, name)):
            raise ParameterError(f"domain.{name} must be whole numbers, got "
                                 f"{list(getattr(d, name))}")
    if n_hi + l_hi > MAX_HOUSING_MODES:
        raise ParameterError(f"domain.housing_modes + domain.housing_low_modes must stay <= "
                             f"{MAX_HOUSING_MODES}")
    nyquist = 0.5 * sample_rate
    if d.housing_kind == "modes":
        _range("domain.housing_mode_band", d.housing_mode_band, low=1.0, high=nyquist)
        _range("domain.housing_low_band", d.housing_low_band, low=1.0, high=nyquist)
    _range("domain.housing_mode_damping", d.housing_mode_damping, low=1e-4, high=0.5)
    _range("domain.housing_gain_db", d.housing_gain_db, low=-60.0, high=20.0)
    p = float(d.housing_negative_probability)
    if not 0 <= p <= 1:
        raise ParameterError(f"domain.housing_negative_probability must lie in [0, 1], got {p}")
    _probabilities("domain.sensor_bearing_probabilities", d.sensor_bearing_probabilities,
                   ("pinion", "gear"))
    _range("domain.sensor_angle_deg", d.sensor_angle_deg, low=-180.0, high=180.0)
    _range("domain.anti_alias_cutoff", d.anti_alias_cutoff, low=0.05, high=0.5)
    if not d.anti_alias_orders or any(int(v) not in (2, 4, 6, 8) for v in d.anti_alias_orders):
        raise ParameterError(f"domain.anti_alias_orders must list orders among 2, 4, 6, 8 "
                             f"(Butterworth), got {list(d.anti_alias_orders)}")
    _probabilities("domain.noise_colour_probabilities", d.noise_colour_probabilities,
                   NOISE_COLOURS)
    if not 0 < float(d.pink_low_hz):
        raise ParameterError(f"domain.pink_low_hz must be > 0 Hz, got {d.pink_low_hz}")
    if not 0 <= float(d.hum_probability) <= 1:
        raise ParameterError(f"domain.hum_probability must lie in [0, 1], got "
                             f"{d.hum_probability}")
    _range("domain.hum_to_noise_db", d.hum_to_noise_db, low=-60.0, high=40.0)
    if float(d.hum_probability) > 0 and (not d.mains_hz or any(
            not 0 < float(f) < nyquist for f in d.mains_hz)):
        raise ParameterError(f"domain.mains_hz must list frequencies in (0, {nyquist:g}) Hz, "
                             f"got {list(d.mains_hz)}")
    if not 0 <= int(d.hum_harmonics) <= 20:
        raise ParameterError(f"domain.hum_harmonics must lie in [0, 20], got {d.hum_harmonics}")
    _range("domain.speed_harmonics", d.speed_harmonics, low=0.0, high=0.05)
    _range("domain.speed_drift_order", d.speed_drift_order, low=1e-3, high=1.0)
    for name in ("speed_random", "load_random"):
        _range(f"domain.{name}", getattr(d, name), low=0.0, high=0.1)
        _range(f"domain.{name}_orders", getattr(d, f"{name}_orders"), low=1e-3, high=200.0)
        n = int(getattr(d, f"{name}_terms"))
        if not 1 <= n <= 32:
            raise ParameterError(f"domain.{name}_terms must lie in [1, 32], got {n}")
    if dict(d.body_probabilities):
        _probabilities("domain.body_probabilities", d.body_probabilities, BODY_MODELS)
    from gearsim.faults import CRACK_MOUTHS
    _probabilities("domain.crack_mouth_probabilities", d.crack_mouth_probabilities,
                   CRACK_MOUTHS)
    from gearsim.faults import CRACK_PATHS
    from gearsim.hertz import HERTZ_LAWS
    _probabilities("domain.hertz_probabilities", d.hertz_probabilities, HERTZ_LAWS)
    _probabilities("domain.crack_path_probabilities", d.crack_path_probabilities, CRACK_PATHS)
    _range("domain.mesh_damping_ratio", d.mesh_damping_ratio, low=0.0, high=0.5)
    for name in ("bearing_stiffness_factor", "bearing_damping_factor"):
        lo, _ = _range(f"domain.{name}", getattr(d, name), low=0.1, high=10.0)
    check_choice("domain.manufacturing", d.manufacturing, MANUFACTURING_KINDS)
    if not d.accuracy_grades or any(not 1 <= int(g) <= 11 for g in d.accuracy_grades):
        raise ParameterError(f"domain.accuracy_grades must list ISO 1328-1 flank tolerance "
                             f"classes 1 to 11, got {list(d.accuracy_grades)}")
    # the speed's fluctuation in all: below the 20 % the integration grid's bands allow
    total = (float(d.speed_fluctuation[1]) + float(d.speed_drift[1])
             + 2 * float(d.speed_harmonics[1])
             + float(d.speed_random[1]) * math.sqrt(2 * int(d.speed_random_terms)))
    if total > 0.2:
        raise ParameterError(f"the speed fluctuation's amplitudes (domain.speed_fluctuation + "
                             f"speed_drift + twice speed_harmonics + speed_random x "
                             f"sqrt(2 speed_random_terms)) must stay <= 0.2, got {total:.3g}")
    load = (float(d.load_fluctuation[1])
            + float(d.load_random[1]) * math.sqrt(2 * int(d.load_random_terms)))
    if load >= 0.9:
        raise ParameterError(f"the load fluctuation's amplitudes (domain.load_fluctuation + "
                             f"load_random x sqrt(2 load_random_terms)) must stay < 0.9, got "
                             f"{load:.3g}")
