"""Set-up of the exponential integrator (``method="exponential"``), and the tooth separations
it accepts.

The method (``docs/dynamics.md``): steps of the internal output sample in time; over a step
the linear model is frozen at a tabulated stiffness node (:mod:`.propagator`) and the rest of
the mesh force is an input along the mesh direction, so the stiff bearing modes and the mesh
mode are propagated exactly whatever the step; steps are split exactly at every stiffness
breakpoint (:mod:`.stiffness`) and at every contact loss or re-contact (:mod:`._exp_kernel`).
Nothing in a configuration's integration depends on the rest of its batch.

Tooth separations (per-pair contact): a configuration key ``tooth_separation`` holds an object
with

* ``separation(angle)``: for pinion angles ``angle`` (rad, any shape), the unloaded separation
  of every pair slot along the line of action, shape ``angle.shape + (pair.max_pairs,)`` (m):
  positive where material is missing (the pair touches later). Pair slots as in
  :func:`gearsim.mesh.mesh_positions` (slot k holds the pair that entered contact k mesh cycles
  ago). It must be smooth in the angle while a pair stays in contact (within a mesh cycle it is
  read through a 17-point Chebyshev interpolant per slot);
* ``key()``: a string that identifies it (for datagen's reproducibility and caches).

The mesh force is then F = sum_i [k_i (delta - e_i) + c_i (delta' - e_i')] over the pairs in
contact (delta - e_i > 0 and no tension), k_i the pair's stiffness share
``MeshStiffness.pair_stiffness`` at equal approach, c_i = c k_i / k_A with c from the stiffness
k_A of the pairs in contact; the common terms of e(t) (``transmission_error_*``) stay in delta.
Without body coupling (``body="classic"``) the pair stiffnesses are independent and this is
exact; with the improved body's coupling between simultaneous pairs it is an approximation:
each pair keeps its share at equal approach, whatever the other pair's separation.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .._validation import ParameterError, check_integer, check_nonnegative, check_positive
from ..geometry import GearPair
from . import _exp_kernel as K
from .linear import _bearings, equivalent_mass
from .prepare import (_P, _batch_arrays, _configurations, _contact_law, _speed_range,
                      _without_bearings, spall_torque)
from .propagator import (TABLE_RANGE, dense_layout, linear_model, propagator_tables,
                         table_layout)
from .stiffness import CELLS_PER_MESH, concatenate_rows, fault_rows, healthy_rows
from .tables import _healthy_stiffness_summary, _normalised_faults

for _name, _index in (("m_e", K.I_M_E), ("J_eq", K.I_J_EQ), ("omega0", K.I_OMEGA0),
                      ("torque_g", K.I_TORQUE_G), ("e0", K.I_E0),
                      ("contact_loss", K.I_CONTACT_LOSS), ("ratio", K.I_RATIO),
                      ("f0_p", K.I_F0_P), ("f0_g", K.I_F0_G),
                      ("damping_factor", K.I_DAMPING)):
    assert _P[_name] == _index, _name

STEP_SAMPLES = 4
"""Small steps (of the internal output sample, divided by ``substeps``) per step: the table
step spans them and gives the states inside it as dense output, exactly as the table's
propagators over a part of the step; where a breakpoint or a contact change lies in it, its
small steps are taken one by one (``docs/dynamics.md``)."""

INPUT_TOLERANCE = 1e-7
"""Largest error, relative to the static mesh force, of the quintic Hermite polynomial of the
transmission-error input k e + c e' over a step of ``STEP_SAMPLES`` samples (estimated from
its terms, sum k_max a (o Omega H)^6 / 46080): a configuration whose transmission error is
larger or faster is integrated sample by sample (its error falls 4^6 times)."""

CONTACT_MARGIN = 0.3
"""Share of the static mesh deflection that the transmission error may move the deflection by
(its quasi-static estimate) before a configuration is taken sample by sample
(:func:`_samples_per_step`)."""

SEPARATION_POINTS = 17
"""Chebyshev-Lobatto points per mesh cycle and pair slot at which a tooth separation is read."""


def _check_separation(pair: GearPair, obj, where: str):
    if obj is None:
        return None
    if not callable(getattr(obj, "separation", None)) or not callable(getattr(obj, "key", None)):
        raise ParameterError(f"{where}.tooth_separation must have methods separation(angle) "
                             f"and key(), got {type(obj).__name__}")
    probe = np.linspace(0.0, 2 * pair.mesh_angle, 7).reshape(7, 1)
    try:
        out = np.asarray(obj.separation(probe), dtype=float)
    except Exception as exc:  # noqa: BLE001 - the object is the caller's
        raise ParameterError(f"{where}.tooth_separation.separation failed: {exc}") from None
    if out.shape != probe.shape + (pair.max_pairs,):
        raise ParameterError(f"{where}.tooth_separation.separation(angle) must have shape "
                             f"angle.shape + (max_pairs,) = {probe.shape + (pair.max_pairs,)},"
                             f" got {out.shape}")
    if not np.all(np.isfinite(out)):
        raise ParameterError(f"{where}.tooth_separation.separation must be finite (m)")
    return obj


def slot_contact_ends(pair: GearPair) -> np.ndarray:
    """Local angle (rad) at which each pair slot leaves contact, at most theta_m."""
    k = np.arange(pair.max_pairs)
    end = (pair.end_of_contact - pair.start_of_contact - k * pair.base_pitch) / (
        pair.pinion.base_radius)
    return np.minimum(end, pair.mesh_angle)


@functools.lru_cache(maxsize=1)
def _chebyshev_from_lobatto(d: int):
    """(values at the d + 1 Lobatto points of [-1, 1], increasing) -> Chebyshev coefficients."""
    x = -np.cos(np.pi * np.arange(d + 1) / d)
    return np.linalg.inv(np.polynomial.chebyshev.chebvander(x, d)), x


def separation_coefficients(pair: GearPair, obj, first_cycle: int, cycles: int, where: str):
    """Chebyshev coefficients (cycles, max_pairs, 2, SEPARATION_POINTS) of each slot's
    separation (m) and of its angle derivative (m/rad) over the slot's contact interval
    [0, psi_end] of mesh cycles first_cycle .. first_cycle + cycles - 1."""
    d = SEPARATION_POINTS - 1
    Vinv, x = _chebyshev_from_lobatto(d)
    ends = slot_contact_ends(pair)
    theta_m = pair.mesh_angle
    eps = 1e-9 * theta_m
    K_ = pair.max_pairs
    local = (x[None, :] + 1.0) / 2.0 * (ends[:, None] - 2 * eps) + eps      # (K, d + 1)
    cyc = first_cycle + np.arange(cycles)
    angles = cyc[:, None, None] * theta_m + local[None]                        # (C, K, d + 1)
    values = np.asarray(obj.separation(angles), dtype=float)                    # (C, K, d+1, K)
    if values.shape != angles.shape + (K_,) or not np.all(np.isfinite(values)):
        raise ParameterError(f"{where}.tooth_separation.separation must return finite values "
                             f"of shape angle.shape + (max_pairs,)")
    own = values[:, np.arange(K_), :, np.arange(K_)].transpose(1, 0, 2)      # (C, K, d + 1)
    coef = own @ Vinv.T
    scale = np.max(np.abs(own)) + 1e-15
    if np.max(np.abs(coef[..., -2:])) > 1e-8 * scale:
        raise ParameterError(f"{where}.tooth_separation varies too fast along a mesh cycle: a "
                             f"{SEPARATION_POINTS}-point Chebyshev interpolant per pair slot "
                             "does not resolve it (it must be smooth while a pair is in contact)")
    der = np.zeros_like(coef)
    der[..., :-1] = np.polynomial.chebyshev.chebder(coef, axis=-1) * (
        2.0 / (ends[None, :, None] - 2 * eps))
    return np.ascontiguousarray(np.stack([coef, der], axis=2))


def _rows_arrays(rows):
    """Kernel arrays of a StiffnessRows: start, 1/len, coef, first, bins, next breakpoint."""
    nxt = np.empty(rows.start.size)
    for r in range(rows.rows):
        lo, hi = rows.first[r], rows.first[r + 1]
        brk = np.flatnonzero(rows.brk[lo:hi])
        angle = np.append(rows.start[lo:hi][brk], rows.theta_m)
        # per cell: the first breakpoint after its start (brk cells start at one)
        pos = np.searchsorted(brk, np.arange(hi - lo), side="right")
        nxt[lo:hi] = angle[pos]
    return (rows.start, rows.inv_len, rows.coef, rows.first, rows.bins, nxt)


def _samples_per_step(pair, op, par, k_max, k_mean, H):
    """STEP_SAMPLES, or 1 (the configuration is integrated sample by sample) where

    * the transmission error's input would not meet :data:`INPUT_TOLERANCE` over a step of
      H (s), or
    * the transmission error can open the contact: its quasi-static effect on the mesh
      deflection, sum a r^2 / |1 - r^2| with r the term's frequency over the mesh mode's
      sqrt(k_mean / m_e), reaches :data:`CONTACT_MARGIN` of the static deflection at the
      lowest load (near contact loss the dynamics amplify a step's error: each contact
      change is located on the sample's own scan).
    """
    top = op.speed_rpm * (1 + sum(a for _, a, _ in op.speed_fluctuation)) * 2 * math.pi / 60
    terms = [(pair.pinion.teeth, par.transmission_error_amplitude)] + [
        (o, a) for o, a, _ in par.transmission_error_terms]
    force = op.load_torque * (1 - sum(a for _, a, _ in op.load_fluctuation)) / (
        pair.gear.base_radius)
    err = sum(k_max * a * (o * top * H) ** 6 / 46080.0 for o, a in terms)
    if err > INPUT_TOLERANCE * force:
        return 1
    w_mesh = math.sqrt(k_mean / equivalent_mass(pair))
    swing = 0.0
    for o, a in terms:
        r2 = (o * top / w_mesh) ** 2
        swing += a * r2 / max(abs(1.0 - r2), 1e-6)
    if par.contact_loss and swing > CONTACT_MARGIN * force / k_max:
        return 1
    return STEP_SAMPLES


def prepare_exponential(pair: GearPair, configurations, duration, sample_rate, transient,
                        substeps, body, anti_alias_rate=None, grid_speed_range=None):
    """Validated inputs, stiffness rows, propagator tables and kernel arguments of a batch.
    The stiffness rows are those of the pair without its bearings (the stiffness does not
    depend on them: pairs that differ in their bearings alone share them)."""
    duration = check_positive("duration", duration)
    sample_rate = check_positive("sample_rate", sample_rate)
    transient = check_nonnegative("transient", transient)
    ops, pars, faults_list, phis, extra = _configurations(pair, configurations,
                                                          ("tooth_separation", "hertz"))
    for par in pars:
        _bearings(pair, par)
    n_h = len(pars[0].housing.frequencies)
    rate = anti_alias_rate or sample_rate
    _speed_range(pair, ops, rate, grid_speed_range)  # its checks; the step needs no range
    substeps = check_integer("substeps", substeps, minimum=1)
    B = len(ops)
    seps = [_check_separation(pair, e["tooth_separation"], f"configurations[{i}]")
            for i, e in enumerate(extra)]
    laws = [_contact_law(pair, op, e["hertz"], i) for i, (op, e) in enumerate(zip(ops, extra))]
    stiff = _without_bearings(pair)
    k_max, k_mean = _healthy_stiffness_summary(stiff, body)
    # per configuration the healthy peak and mean stiffness of its contact law (N/m)
    summaries = [(k_max, k_mean) if law is None else _healthy_stiffness_summary(stiff, body, *law)
                 for law in laws]
    arr = _batch_arrays(pair, ops, pars, sample_rate, anti_alias_rate, duration, transient,
                        [m for _, m in summaries], n_h)
    h = 1.0 / (sample_rate * substeps)
    theta_m = pair.mesh_angle

    # propagator tables: one per distinct (shaft dampers, mesh damping, bearing factors)
    params = arr["params"]
    keys, table_of = {}, np.empty(B, dtype=np.int64)
    for b in range(B):
        key = (float(params[_P["c_q"], b]), float(params[_P["damping_factor"], b]),
               float(pars[b].bearing_stiffness_scale), float(pars[b].bearing_damping_scale))
        table_of[b] = keys.setdefault(key, len(keys))
    # the constant law's range, widened only where a contact law's healthy peak exceeds it
    # (so that the constant law's configurations keep their tables in a mixed batch)
    peak = max(k for k, _ in summaries)
    k_top = TABLE_RANGE * (k_max if peak <= TABLE_RANGE * k_max else peak)
    P = STEP_SAMPLES
    models, big, small, dense = [], [], [], []
    for (c_q, damping_factor, k_scale, c_scale) in keys:
        model = linear_model(pair, c_q, k_scale, c_scale)
        tb, ts, ds, td = propagator_tables(model, damping_factor, k_top, h, P)
        models.append(model)
        big.append(tb)
        small.append(ts)
        dense.append(td)
    model = models[0]
    lay = table_layout(model.n)
    lay_d = dense_layout(model.n)
    A0s = np.ascontiguousarray(np.stack([m.A0 for m in models]))
    A0fs = np.ascontiguousarray(np.stack([m.A0_full for m in models]))
    rate_max = np.array([_rate_max(m, key[1], k_top) for m, key in zip(models, keys)])

    # stiffness rows: the healthy row first, then per configuration the healthy row of its
    # contact law (a load-dependent one) and its fault rows
    want_pairs = any(s is not None for s in seps)
    total_parts = [healthy_rows(stiff, body)]
    pair_parts = [healthy_rows(stiff, body, True)] if want_pairs else []
    period = np.zeros(B, dtype=np.int64)
    row_start = np.zeros(B, dtype=np.int64)
    row_of_all = []
    n_rows = {False: 1, True: 1}
    n_pairs_cfg = np.ones(B, dtype=np.int64)
    for b, faults in enumerate(faults_list):
        use_pairs = seps[b] is not None
        if use_pairs:
            n_pairs_cfg[b] = pair.max_pairs
        parts = pair_parts if use_pairs else total_parts
        healthy = 0  # the row of a healthy cycle: the constant law's, or its law's own
        if laws[b] is not None:
            healthy = n_rows[use_pairs]
            parts.append(healthy_rows(stiff, body, use_pairs, *laws[b]))
            n_rows[use_pairs] += 1
        rows = None
        if faults:
            faults, shift = _normalised_faults(faults)
            torque = spall_torque(pair, faults, ops[b]) if laws[b] is None else laws[b][1]
            law = () if laws[b] is None else (laws[b][0],)
            row_of, rows = fault_rows(stiff, faults, body, torque, use_pairs, *law)
        if rows is None:
            if healthy:
                period[b] = 1
                row_start[b] = sum(r.size for r in row_of_all)
                row_of_all.append(np.array([healthy], dtype=np.int64))
            continue
        period[b] = row_of.size
        row_start[b] = sum(r.size for r in row_of_all)
        base = n_rows[use_pairs]
        row_of_all.append(np.where(row_of >= 0, row_of + base, healthy)[
            (np.arange(row_of.size) - shift) % row_of.size])
        (pair_parts if use_pairs else total_parts).append(rows)
        n_rows[use_pairs] += rows.rows
    row_of_cycle = (np.concatenate(row_of_all) if row_of_all
                    else np.zeros(1, dtype=np.int64)).astype(np.int64)
    t_obj = concatenate_rows(total_parts)
    p_obj = concatenate_rows(pair_parts) if want_pairs else t_obj
    t_rows = _rows_arrays(t_obj)
    p_rows = _rows_arrays(p_obj) if want_pairs else t_rows

    # tooth separations, per mesh cycle that a configuration's record can reach
    t_all = arr["t_all"]
    sep_off = np.full(B, -1, dtype=np.int64)
    sep_cyc0 = np.zeros(B, dtype=np.int64)
    blocks, offset = [], 0
    stride = pair.max_pairs * 2 * SEPARATION_POINTS
    for b, sep in enumerate(seps):
        if sep is None:
            continue
        op = ops[b]
        top = op.speed_rpm * (1 + sum(a for _, a, _ in op.speed_fluctuation)) * 2 * math.pi / 60
        lo = int(math.floor(phis[b] / theta_m)) - 1
        hi = int(math.floor((phis[b] + top * (t_all[-1] + 2 * h)) / theta_m)) + 2
        coef = separation_coefficients(pair, sep, lo, hi - lo, f"configurations[{b}]")
        blocks.append(coef.ravel())
        sep_off[b] = offset
        sep_cyc0[b] = lo
        offset += coef.size
    sep_arr = np.concatenate(blocks) if blocks else np.zeros(1)

    per_step = np.array([_samples_per_step(pair, ops[b], pars[b], *summaries[b], P * h)
                         for b in range(B)], dtype=np.int64)
    state_full = arr["state0"][:, :10]
    state0 = np.ascontiguousarray((state_full @ model.lift).T)  # (n, B), reduced coordinates
    return dict(
        model=model, A0s=A0s, A0fs=A0fs, rate_max=rate_max, tab_big=np.stack(big),
        tab_small=np.stack(small), tab_dense=np.stack(dense), per_step=per_step, table_of=table_of,
        ds=ds, layout=lay, layout_dense=lay_d, t_rows=t_rows, p_rows=p_rows, t_obj=t_obj,
        p_obj=p_obj,
        n_bins=CELLS_PER_MESH, theta_m=theta_m, period=period, row_start=row_start,
        row_of_cycle=row_of_cycle, n_pairs_cfg=n_pairs_cfg, sep=sep_arr, sep_off=sep_off,
        sep_cyc0=sep_cyc0, sep_stride=stride, psi_end=slot_contact_ends(pair),
        params=params, terms=arr["terms"], n_sp=arr["n_sp"], n_ld=arr["n_ld"],
        n_te=arr["n_te"], chain=arr["chain"], n_modes=arr["n_modes"], state0=state0,
        phi0=np.array(phis, dtype=float), h=h, substeps=substeps, n_pre=arr["n_pre"],
        t_all=t_all, t_out=arr["t_out"], ops=ops, pars=pars, transient=transient,
        separations=seps)


def _rate_max(model, damping_factor, k_top):
    """The largest eigenvalue modulus (1/s) of the frozen model over the table's range."""
    out = 0.0
    for k in (0.0, 0.25 * k_top, k_top):
        A = model.A0 + np.outer(model.w, k * model.vx + damping_factor * math.sqrt(k) * model.vv)
        out = max(out, float(np.max(np.abs(np.linalg.eigvals(A)))))
    return out


def run_chunk(prep, first, out_sig, out_state, store_state, mesh_out, stats=None):
    """Integrate configurations first .. first + len(out_sig) - 1 (``_exp_kernel.run``);
    ``stats`` (len(out_sig), 5), if given, counts per configuration the small table steps,
    the split steps, their sub-steps, the contact changes located and the (multi-sample)
    table steps."""
    if stats is None:
        stats = np.zeros((out_sig.shape[0], 5), dtype=np.int64)
    m = prep["model"]
    lay, lay_d = prep["layout"], prep["layout_dense"]
    orders, amplitudes, phases = prep["terms"]
    K.run(prep["A0s"], m.w, m.vx, m.vv, m.bq, m.lift, prep["A0fs"], m.w_full, m.bq_full,
          prep["rate_max"], prep["tab_big"], prep["tab_small"], prep["tab_dense"],
          prep["table_of"], prep["ds"],
          (lay["m0"], lay["mq"], lay["gx"], lay["gv"]), (lay_d["m0"], lay_d["mq"]),
          prep["t_rows"],
          prep["p_rows"], prep["n_bins"], prep["theta_m"], prep["period"], prep["row_start"],
          prep["row_of_cycle"], prep["n_pairs_cfg"], prep["sep"], prep["sep_off"],
          prep["sep_cyc0"], prep["sep_stride"], SEPARATION_POINTS, prep["psi_end"],
          prep["params"], orders, amplitudes, phases, prep["n_sp"], prep["n_ld"],
          prep["n_te"], prep["chain"], prep["n_modes"], prep["state0"], prep["phi0"],
          float(prep["t_all"][0]), prep["h"], prep["per_step"], prep["substeps"],
          prep["t_all"].size, prep["n_pre"], out_sig, out_state, store_state, mesh_out,
          first, stats)
