"""Set-up of a batch: validated inputs, the angle grid, the stiffness tables, the kernel's
constants and the initial states.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Sequence

import numpy as np

from .._validation import ParameterError, check_finite, check_integer, check_nonnegative, check_positive
from ..geometry import GearPair
from ..hertz import HERTZ_LAWS
from ..presets import OPERATING_POINTS
from .grid import ACCURATE_STEP, STABLE_STEP, _angle_grid, _continuous_nodes
from .linear import _bearings, _fastest_rates, equivalent_mass
from .parameters import DynamicParameters, Operating
from .sensor import _sensor_chain
from .tables import (_checked_faults, _fault_table, _healthy_stage_table, _healthy_stiffness_summary,
                     _normalised_faults)


# parameter vector layout (per sample)
_P = {name: i for i, name in enumerate([
    "m_p", "m_g", "m_e", "kx_p", "ky_p", "kx_g", "ky_g", "cx_p", "cy_p", "cx_g", "cy_g", "c_q",
    "xi", "m_red", "cos_a", "sin_a", "r_bp", "r_bg", "I_p", "I_g", "J_eq", "omega0", "torque_g",
    "e0", "er", "ephase", "z_p", "sensor_c", "sensor_s", "contact_loss", "inv_m_p", "inv_m_g",
    "inv_m_e", "ratio", "f0_p", "f0_g", "damping_factor", "weight_p", "weight_g",
    "aa_omega", "aa_zeta1", "aa_zeta2",
    # derived, so that the kernel multiplies by one constant: aa_omega^2, 2 aa_zeta aa_omega
    "aa_omega2", "aa_damping1", "aa_damping2"])}
N_FIXED = len(_P)
N_MECH = 10  # x_p, y_p, x_g, y_g, q and their velocities


def spall_torque(pair, faults, op):
    """The pinion torque (N·m) that sets the contact band at a spall's edges (the mean load's,
    T_g r_bp / r_bg, :func:`gearsim.mesh.contact_band`); None without spalls (a crack's
    stiffness does not depend on it, and its tables are shared across loads)."""
    from ..faults import Spall
    if any(isinstance(f, Spall) for f in faults):
        return op.load_torque * pair.pinion.base_radius / pair.gear.base_radius
    return None


def _operating_default(pair, operating):
    if operating is not None:
        if not isinstance(operating, Operating):
            raise ParameterError("operating must be a gearsim.Operating")
        return operating
    op = OPERATING_POINTS.get(pair.name, {})
    return Operating(speed_rpm=op.get("speed_rpm", 1000.0),
                     load_torque=op.get("torque", 30.0))


def _param_vector(pair: GearPair, op: Operating, par: DynamicParameters, sample_rate: float):
    p, g = pair.pinion, pair.gear
    b = _bearings(pair, par)
    a = pair.working_pressure_angle
    m_e = equivalent_mass(pair)
    D = g.inertia * p.base_radius ** 2 + p.inertia * g.base_radius ** 2
    # the kernel solves m_e q'' = f0 - F - c_q q': the shaft dampers' torques -c theta' with
    # theta_p' = (I_g r_bp / D) q' + ..., theta_g' = -(I_p r_bg / D) q' + ... give q'' a term
    # -(c_p r_bp^2 I_g / (I_p D) + c_g r_bg^2 I_p / (I_g D)) q', so c_q is m_e = I_p I_g / D
    # times that
    c_q = (par.torsional_damping_pinion * (p.base_radius * g.inertia / D) ** 2
           + par.torsional_damping_gear * (g.base_radius * p.inertia / D) ** 2)
    J_eq = p.inertia + g.inertia * (p.base_radius / g.base_radius) ** 2
    v = np.zeros(N_FIXED)
    vals = dict(m_p=p.mass, m_g=g.mass, m_e=m_e, kx_p=b[0, 0], ky_p=b[0, 1], kx_g=b[1, 0],
                ky_g=b[1, 1], cx_p=b[0, 2], cy_p=b[0, 3], cx_g=b[1, 2], cy_g=b[1, 3], c_q=c_q,
                xi=par.mesh_damping_ratio, m_red=p.mass * g.mass / (p.mass + g.mass),
                cos_a=math.cos(a), sin_a=math.sin(a), r_bp=p.base_radius, r_bg=g.base_radius,
                I_p=p.inertia, I_g=g.inertia, J_eq=J_eq,
                omega0=op.speed_rpm * 2 * math.pi / 60.0, torque_g=op.load_torque,
                e0=par.transmission_error_mean, er=par.transmission_error_amplitude,
                ephase=par.transmission_error_phase, z_p=p.teeth,
                sensor_c=math.cos(par.housing.sensor_angle),
                sensor_s=math.sin(par.housing.sensor_angle),
                contact_loss=1.0 if par.contact_loss else 0.0, inv_m_p=1.0 / p.mass,
                inv_m_g=1.0 / g.mass, inv_m_e=1.0 / m_e,
                # derived: T_p = J Omega dOmega/dphi + T_g r_bp/r_bg,
                # F_0 = m_e (T_p r_bp / I_p + T_g r_bg / I_g), c = 2 xi sqrt(m_red) sqrt(k)
                ratio=p.base_radius / g.base_radius, f0_p=m_e * p.base_radius / p.inertia,
                f0_g=m_e * g.base_radius / g.inertia,
                damping_factor=2.0 * par.mesh_damping_ratio * math.sqrt(
                    p.mass * g.mass / (p.mass + g.mass)))
    v[_P["weight_p"]], v[_P["weight_g"]] = par.housing.bearing_weights
    # 4th-order Butterworth low-pass as two sections (damping ratios cos(pi/8), cos(3 pi/8))
    v[_P["aa_omega"]] = 2 * math.pi * par.housing.anti_alias_cutoff * sample_rate
    v[_P["aa_zeta1"]], v[_P["aa_zeta2"]] = math.cos(3 * math.pi / 8), math.cos(math.pi / 8)
    w = v[_P["aa_omega"]]
    v[_P["aa_omega2"]] = w * w
    v[_P["aa_damping1"]] = 2.0 * v[_P["aa_zeta1"]] * w
    v[_P["aa_damping2"]] = 2.0 * v[_P["aa_zeta2"]] * w
    for k, val in vals.items():
        v[_P[k]] = val
    return v


def _terms(terms, n):
    """(order, amplitude, phase) rows, zero-padded to n."""
    out = np.zeros((n, 3))
    for i, t in enumerate(terms):
        out[i] = t
    return out


def _initial_state(pair, op, par, k_mean, n_h, hm):
    """Static equilibrium at the mean stiffness (no start-up jolt)."""
    g_ = pair.gear
    b = _bearings(pair, par)
    a = pair.working_pressure_angle
    W = op.load_torque / g_.base_radius  # = T_p / r_bp
    s = np.zeros(11 + 2 * n_h + 4)
    s[0] = -W * math.cos(a) / b[0, 0]
    s[1] = -W * math.sin(a) / b[0, 1]
    s[2] = W * math.cos(a) / b[1, 0]
    s[3] = W * math.sin(a) / b[1, 1]
    delta0 = W / k_mean
    s[4] = delta0 - (s[0] - s[2]) * math.cos(a) - (s[1] - s[3]) * math.sin(a) \
        + par.transmission_error_mean
    wp, wg = par.housing.bearing_weights
    fs = ((wp * b[0, 0] * s[0] + wg * b[1, 0] * s[2]) * math.cos(par.housing.sensor_angle)
          + (wp * b[0, 1] * s[1] + wg * b[1, 1] * s[3]) * math.sin(par.housing.sensor_angle))
    for i in range(n_h):
        s[11 + 2 * i] = fs / (hm[i, 2] * hm[i, 0] ** 2)
    return s


@functools.lru_cache(maxsize=64)
def _without_bearings(pair: GearPair) -> GearPair:
    """``pair`` with its bearing data removed (what its mesh stiffness depends on)."""
    names = ("bearing_stiffness_x", "bearing_stiffness_y", "bearing_damping_x",
             "bearing_damping_y")
    return dataclasses.replace(
        pair, pinion=dataclasses.replace(pair.pinion, **dict.fromkeys(names)),
        gear=dataclasses.replace(pair.gear, **dict.fromkeys(names)))


def design_steps_per_mesh(pair: GearPair, k_max: float, omega_min: float, pars) -> int:
    """Integration steps per mesh cycle that configurations of parameters ``pars``
    (DynamicParameters) need at the slowest speed ``omega_min`` (rad/s): RK4 stability for the
    decaying modes of the linearised model (the overdamped bearing modes are stiff), RK4
    accuracy for the oscillatory ones (STABLE_STEP, ACCURATE_STEP), at the largest mesh
    damping ratio and bearing factors of ``pars``, and at least 8."""
    scale = DynamicParameters(
        bearing_stiffness_scale=max(p.bearing_stiffness_scale for p in pars),
        bearing_damping_scale=max(p.bearing_damping_scale for p in pars))
    lam_real, lam_osc = _fastest_rates(pair, k_max, max(p.mesh_damping_ratio for p in pars),
                                       scale)
    return max(8, int(math.ceil(
        pair.mesh_angle / omega_min * max(lam_real / STABLE_STEP, lam_osc / ACCURATE_STEP))))


def _contact_law(pair: GearPair, op: Operating, hertz, i: int):
    """A configuration's contact law as the stiffness tables take it: None for the constant
    Hertz law (the tables shared by every configuration), else ``(law, pinion torque in N·m)``,
    the torque of the mean load, ``op.load_torque r_bp / r_bg`` (the stiffness follows the
    load's mean, not its fluctuation)."""
    if hertz is None or hertz == "constant":
        return None
    from .._validation import check_choice
    check_choice(f"configurations[{i}].hertz", hertz, HERTZ_LAWS)
    return hertz, float(op.load_torque * pair.pinion.base_radius / pair.gear.base_radius)


CONFIGURATION_KEYS = ("faults", "operating", "parameters", "initial_angle")


def _configurations(pair: GearPair, configurations, extra_keys=()):
    """Validated configurations: their operating points, parameters, fault objects, initial
    angles and the values of ``extra_keys`` (None where absent)."""
    if isinstance(configurations, (dict, str)) or not isinstance(configurations, Sequence):
        raise ParameterError("configurations must be a sequence (list or tuple) of dicts, got "
                             f"{type(configurations).__name__}")
    if not configurations:
        raise ParameterError("configurations must not be empty")
    ops, pars, faults_list, phis, extra = [], [], [], [], []
    for i, cfg in enumerate(configurations):
        if not isinstance(cfg, dict):
            raise ParameterError(f"configurations[{i}] must be a dict, got "
                                 f"{type(cfg).__name__}")
        unknown = set(cfg) - set(CONFIGURATION_KEYS) - set(extra_keys)
        if unknown:
            raise ParameterError(f"configurations[{i}]: unknown key(s) {sorted(unknown)}")
        ops.append(_operating_default(pair, cfg.get("operating")))
        par = cfg.get("parameters") or DynamicParameters()
        if not isinstance(par, DynamicParameters):
            raise ParameterError(f"configurations[{i}].parameters must be DynamicParameters")
        pars.append(par)
        faults_list.append(_checked_faults(pair, cfg.get("faults"), f"configurations[{i}]"))
        phis.append(check_finite(f"configurations[{i}].initial_angle",
                                 cfg.get("initial_angle", 0.0)))
        extra.append({k: cfg.get(k) for k in extra_keys})
    n_h = len(pars[0].housing.frequencies)
    if any(len(p.housing.frequencies) != n_h for p in pars):
        raise ParameterError("all configurations must have the same number of housing modes")
    return ops, pars, faults_list, phis, extra


def _batch_arrays(pair: GearPair, ops, pars, sample_rate, anti_alias_rate, duration,
                  transient, k_means, n_h):
    """The per-configuration arrays both integrators read: constants, housing modes, shaft-angle
    terms, initial states (at the configurations' healthy mean stiffnesses ``k_means``, N/m),
    the output grid and the sensor chains."""
    params = np.stack([_param_vector(pair, op, par, anti_alias_rate or sample_rate)
                       for op, par in zip(ops, pars)])
    housing = np.stack([np.column_stack([2 * np.pi * np.array(p.housing.frequencies),
                                         p.housing.damping_ratios,
                                         p.housing.signed_modal_masses])
                        for p in pars])
    # kernel layout: the batch is the last, contiguous axis
    params_k = np.ascontiguousarray(params.T)
    # per housing mode: omega_i^2, 2 zeta_i omega_i, 1 / m_i
    housing_k = np.ascontiguousarray(housing.transpose(2, 1, 0))
    housing_k[1] = 2.0 * housing_k[1] * housing_k[0]
    housing_k[0] = housing_k[0] * housing_k[0]
    housing_k[2] = 1.0 / housing_k[2]
    n_sp = max(len(op.speed_fluctuation) for op in ops)
    n_ld = max(len(op.load_fluctuation) for op in ops)
    n_te = max(len(p.transmission_error_terms) for p in pars)
    # shaft-angle terms (order, amplitude, phase) in the rows _rk4_kernel.angle_terms
    # reads: speed, load, the mesh-order transmission error, the shaft-order ones
    terms = np.stack([np.concatenate([
        _terms(op.speed_fluctuation, n_sp), _terms(op.load_fluctuation, n_ld),
        [[pair.pinion.teeth, par.transmission_error_amplitude, par.transmission_error_phase]],
        _terms(par.transmission_error_terms, n_te)]) for op, par in zip(ops, pars)])
    terms_k = np.ascontiguousarray(terms.transpose(2, 1, 0))  # (3, n_terms, B)
    # initial state at the mean stiffness of a fixed grid (not of the integration grid, so that
    # runs on different grids start identically)
    state0 = np.stack([_initial_state(pair, op, par, k_means[i], n_h, housing[i])
                       for i, (op, par) in enumerate(zip(ops, pars))])
    n_out = int(round(duration * sample_rate))
    # the sensor chain runs on the output grid from t = 0 on (n_pre instants before the record)
    n_pre = int(math.floor(transient * sample_rate * (1 + 1e-12)))
    t_all = transient + np.arange(-n_pre, n_out) / sample_rate
    t_out = t_all[n_pre:]
    chains = [_sensor_chain(pair, par, sample_rate, anti_alias_rate or sample_rate)
              for par in pars]
    n_modes = chains[0][0]
    if any(nm != n_modes for nm, _ in chains):
        raise ParameterError("all configurations' housing paths must have the same number of "
                             "modes")
    chain = np.ascontiguousarray(np.stack([c_ for _, c_ in chains], axis=1))  # (n_chain, B)
    return dict(params=params_k, housing=housing, housing_k=housing_k, terms=terms_k,
                n_sp=n_sp, n_ld=n_ld, n_te=n_te, state0=state0, n_pre=n_pre, t_all=t_all,
                t_out=t_out, chain=chain, n_modes=n_modes)


def _speed_range(pair: GearPair, ops, rate, grid_speed_range):
    """Slowest and fastest speeds (rpm) of the batch, or ``[grid_speed_range]`` (checked to
    contain them); the output rate ``rate`` must exceed twice the fastest mesh frequency."""
    speeds = [(op.speed_rpm * (1 - sum(a for _, a, _ in op.speed_fluctuation)),
               op.speed_rpm * (1 + sum(a for _, a, _ in op.speed_fluctuation))) for op in ops]
    top = max(s_[1] for s_ in speeds)
    if rate <= 2 * pair.pinion.teeth * top / 60:
        raise ParameterError(f"sample_rate {rate:g} Hz must exceed twice the mesh frequency "
                             f"({pair.pinion.teeth * top / 60:g} Hz at {top:g} rpm, the batch's "
                             "fastest speed)")
    if grid_speed_range is not None:
        try:
            lo, hi = (check_positive("grid_speed_range", v) for v in grid_speed_range)
        except (TypeError, ValueError):
            raise ParameterError(f"grid_speed_range must be (low, high) in rpm with 0 < low <= "
                                 f"high, got {grid_speed_range!r}") from None
        if not lo <= hi:
            raise ParameterError(f"grid_speed_range must be (low, high) in rpm with 0 < low <= "
                                 f"high, got {grid_speed_range!r}")
        if min(s_[0] for s_ in speeds) < lo * (1 - 1e-12) or max(
                s_[1] for s_ in speeds) > hi * (1 + 1e-12):
            raise ParameterError(f"grid_speed_range {grid_speed_range} rpm must contain every "
                                 "configuration's speed range")
        speeds = [(lo, hi)]
    return speeds


def _prepare(pair: GearPair, configurations, duration, sample_rate, transient, substeps, body,
             anti_alias_rate=None, grid_speed_range=None, steps_per_mesh=None):
    """Validated inputs, angle grid, stiffness tables and initial states of a batch."""
    duration = check_positive("duration", duration)
    sample_rate = check_positive("sample_rate", sample_rate)
    transient = check_nonnegative("transient", transient)
    ops, pars, faults_list, phis, extra = _configurations(pair, configurations, ("hertz",))
    laws = [_contact_law(pair, op, e["hertz"], i) for i, (op, e) in enumerate(zip(ops, extra))]
    for par in pars:
        _bearings(pair, par)
    B = len(configurations)
    n_h = len(pars[0].housing.frequencies)
    # angle grid: fine enough for the fastest sample; nodes on the contact events
    speeds = _speed_range(pair, ops, anti_alias_rate or sample_rate, grid_speed_range)
    omega_max = max(s_[1] for s_ in speeds) * 2 * math.pi / 60
    substeps = check_integer("substeps", substeps, minimum=1)
    # the step in time is set by the modes of the mechanical model at the slowest speed of the
    # batch: RK4 stability for the decaying ones (the overdamped bearing modes are stiff), RK4
    # accuracy for the oscillatory ones; substeps refines that grid. The housing path and the
    # anti-alias filter are not integrated by RK4 (an exact discrete filter, _sensor_chain),
    # and the outputs are interpolated (several per step), so neither sets the step.
    omega_min = min(s_[0] for s_ in speeds) * 2 * math.pi / 60
    # the stiffness does not depend on the bearings: its tables are computed (and cached) for
    # the pair without them, shared by pairs that differ in their bearings alone
    stiff = _without_bearings(pair)
    k_max, k_mean = _healthy_stiffness_summary(stiff, body)
    k_means = [k_mean if law is None else _healthy_stiffness_summary(stiff, body, *law)[1]
               for law in laws]
    for law in set(laws) - {None}:  # a contact law stiffer than the constant one
        k_max = max(k_max, _healthy_stiffness_summary(stiff, body, *law)[0])
    design = substeps * design_steps_per_mesh(pair, k_max, omega_min, pars)
    if steps_per_mesh is None:
        steps_per_mesh = design
    else:
        steps_per_mesh = check_integer("steps_per_mesh", steps_per_mesh, minimum=1)
        if steps_per_mesh < design:
            raise ParameterError(f"steps_per_mesh {steps_per_mesh} is below the {design} steps "
                                 "per mesh cycle the batch's stiffest configuration needs "
                                 "(RK4 stability and accuracy at its slowest speed)")
    nodes, theta_m = _angle_grid(pair, steps_per_mesh)
    n_m = nodes.size
    hs = np.diff(np.append(nodes, theta_m))

    # stiffness at the stage angles: healthy table, and per faulty sample the cycles that differ
    continuous = _continuous_nodes(pair, nodes)
    k_h = _healthy_stage_table(stiff, body, steps_per_mesh).copy()
    period = np.zeros(B, dtype=np.int64)
    row_start = np.zeros(B, dtype=np.int64)
    rows_all, dk_rows = [], []
    for b, faults in enumerate(faults_list):
        law = laws[b] or ()
        base = None  # the row of a healthy cycle: none (k_h), or the contact law's difference
        if law:
            base = len(dk_rows)
            dk_rows.append(_healthy_stage_table(stiff, body, steps_per_mesh, *law) - k_h)
        if not faults:
            if base is not None:
                period[b] = 1
                row_start[b] = sum(len(r) for r in rows_all)
                rows_all.append(np.array([base], dtype=np.int64))
            continue
        faults, shift = _normalised_faults(faults)  # fault objects (_checked_faults)
        # the mean load's torque: a spall's contact band, and the load-dependent law's load
        args = (spall_torque(pair, faults, ops[b]),) if not law else (law[1], law[0])
        try:
            hash(faults)
        except TypeError:  # a fault given by an array or a function: not cached
            row_of, diff = _fault_table.__wrapped__(stiff, faults, body, steps_per_mesh, *args)
        else:
            row_of, diff = _fault_table(stiff, faults, body, steps_per_mesh, *args)
        period[b] = row_of.size
        row_start[b] = sum(len(r) for r in rows_all)
        # the cycle of the table's faults c - shift is cycle c of this configuration's
        rows_all.append(np.where(row_of >= 0, row_of + len(dk_rows),
                                 -1 if base is None else base)[
            (np.arange(row_of.size) - shift) % row_of.size])
        dk_rows.extend(diff if base is None else diff + dk_rows[base])
    row_of_cycle = np.concatenate(rows_all) if rows_all else np.zeros(1, dtype=np.int64)
    dk = np.stack(dk_rows) if dk_rows else np.zeros((1, n_m, 3))

    arr = _batch_arrays(pair, ops, pars, sample_rate, anti_alias_rate, duration, transient,
                        k_means, n_h)
    terms_k, n_te, n_sp, n_ld = arr["terms"], arr["n_te"], arr["n_sp"], arr["n_ld"]
    state0, params_k, housing_k = arr["state0"], arr["params"], arr["housing_k"]
    chain, n_modes, n_pre = arr["chain"], arr["n_modes"], arr["n_pre"]
    t_all, t_out = arr["t_all"], arr["t_out"]
    # the initial angle is moved onto the nearest grid node
    n0 = np.array([int(np.argmin(np.abs(np.append(nodes, theta_m) - (ph % theta_m))))
                   + int(ph // theta_m) * n_m for ph in phis], dtype=np.int64)

    t_end = t_out[-1] + 2.0 / sample_rate
    n_steps = int(math.ceil(t_end * omega_max / hs.min())) + 2
    return dict(terms=terms_k, n_te=n_te, state0=state0, n0=n0, nodes=nodes, hs=hs,
                continuous=continuous,
                n_steps=n_steps, k_h=k_h, period=period, row_start=row_start,
                row_of_cycle=row_of_cycle, dk=dk, params=params_k, n_sp=n_sp, n_ld=n_ld,
                housing=housing_k, chain=chain, n_modes=n_modes, n_pre=n_pre, t_all=t_all,
                t_out=t_out, ops=ops, pars=pars, theta_m=theta_m,
                transient=transient, steps_per_mesh=n_m)
