"""The same model integrated by :func:`scipy.integrate.solve_ivp`, for validation.
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import ParameterError
from ..geometry import GearPair
from .grid import _event_nodes
from .prepare import _prepare
from .simulation import _kernel


def reference_simulation(pair: GearPair, configuration: dict | None = None,
                         duration: float = 0.1, sample_rate: float = 20_000.0,
                         transient: float = 0.05, body: str = "improved",
                         method: str = "DOP853", rtol: float = 1e-10, atol: float | None = None,
                         substeps: int = 8):
    """The same model integrated by :func:`scipy.integrate.solve_ivp` (for validation).

    Same stiffness (the step tables of :func:`simulate_batch` read as a piecewise quadratic
    function of the angle), same equations, adaptive steps. Constant speed only (the output
    angles are then phi_0 + Omega t). Returns a dict with ``time``, ``dte``, ``mesh_force``,
    ``housing_acceleration`` and ``nfev``.
    """
    from scipy.integrate import solve_ivp

    prep = _prepare(pair, [configuration or {}], duration, sample_rate, transient, substeps,
                    body)
    op = _check_reference_case(prep, "reference_simulation")
    deriv, _ = _kernel()
    c = np.ascontiguousarray(prep["params"][:, 0])
    hk, hc, hinv = (np.ascontiguousarray(prep["housing"][i, :, 0]) for i in range(3))
    nh = hk.size
    nodes, hs, theta_m = prep["nodes"], prep["hs"], prep["theta_m"]
    n_m = nodes.size
    k_h, dk, period = prep["k_h"], prep["dk"], int(prep["period"][0])
    rows = prep["row_of_cycle"]
    n0 = int(prep["n0"][0])
    phi0 = (n0 // n_m) * theta_m + nodes[n0 % n_m]
    omega = c[21]
    from ._rk4_kernel import angle_terms

    # the shaft-angle terms evaluated directly at phi (base angle 0, no tables)
    ORD, AMP, PH = (np.ascontiguousarray(a[:, 0]) for a in prep["terms"])
    BS, BC, no_table = np.sin(PH), np.cos(PH), np.zeros((1, ORD.size))

    def terms_at(phi):
        return angle_terms(-1, phi, BS, BC, no_table, no_table, ORD, AMP, 0, prep["n_ld"],
                           prep["n_te"], c)

    segment = [0.0, 0.0]  # the segment being integrated (no jump inside it)

    def stiffness(phi):
        # inside the segment, off its ends by a hair: rounding of phi near a jump at the end
        # must not read the next step's table (DOP853 then cannot meet its tolerance)
        phi = min(max(phi, segment[0] + 1e-12 * theta_m), segment[1] - 1e-12 * theta_m)
        cyc = int(math.floor(phi / theta_m + 1e-13))
        local = phi - cyc * theta_m
        j = min(max(int(np.searchsorted(nodes, local, side="right")) - 1, 0), n_m - 1)
        u = (local - nodes[j]) / hs[j]
        ka, km, kb = k_h[j]
        if period > 0 and rows[cyc % period] >= 0:
            r = rows[cyc % period]
            ka, km, kb = ka + dk[r, j, 0], km + dk[r, j, 1], kb + dk[r, j, 2]
        return ka * (1 - u) * (1 - 2 * u) + km * 4 * u * (1 - u) + kb * u * (2 * u - 1)

    out = np.empty(prep["state0"].shape[1])

    def rhs(phi, y):
        _, _, tg, e, de = terms_at(phi)
        k = stiffness(phi)
        deriv(y, k, c[36] * math.sqrt(k), omega, 1.0 / omega, 0.0, tg, e, de, c, out, nh, hk,
              hc, hinv)
        return out.copy()

    t_out = prep["t_out"]
    phi_out = phi0 + omega * t_out
    # integrate step by step between the grid nodes so that every jump is a segment end
    events = np.arange(n0, n0 + int(math.ceil((phi_out[-1] - phi0) / hs.min())) + 2)
    phi_nodes = (events // n_m) * theta_m + nodes[events % n_m]
    phi_nodes = phi_nodes[phi_nodes <= phi_out[-1] + hs.max()]
    # merge the grid into segments that contain no jump of the stiffness: the contact events
    jump = np.isin(events[:phi_nodes.size] % n_m, _event_nodes(pair, nodes, theta_m))
    seg_edges = np.unique(np.concatenate([[phi0], phi_nodes[jump], [phi_out[-1] + 1e-12]]))
    y = prep["state0"][0].copy()
    res_dte, res_force, res_acc = [], [], []
    nfev = 0
    deriv_out = np.empty_like(out)
    for lo, hi in zip(seg_edges[:-1], seg_edges[1:]):
        segment[:] = lo, hi
        sel = (phi_out >= lo) & (phi_out < hi)
        t_eval = np.append(phi_out[sel], hi)
        sol = solve_ivp(rhs, (lo, hi), y, method=method, rtol=rtol,
                        atol=atol if atol is not None else rtol * 1e-6, t_eval=t_eval)
        nfev += sol.nfev
        if not sol.success or sol.t.size != t_eval.size:
            raise RuntimeError(f"solve_ivp failed on [{lo}, {hi}]: {sol.message}")
        for phi, yy in zip(sol.t[:-1], sol.y[:, :-1].T):
            _, _, tg, e, de = terms_at(phi)
            k = stiffness(phi)
            delta, force = deriv(yy, k, c[36] * math.sqrt(k), omega, 1.0 / omega, 0.0, tg, e,
                                 de, c, deriv_out, nh, hk, hc, hinv)
            res_dte.append(delta)
            res_force.append(force)
            res_acc.append(float(yy[13 + 2 * nh]))
        y = sol.y[:, -1]
    return {"time": t_out - prep["transient"], "dte": np.array(res_dte),
            "mesh_force": np.array(res_force), "housing_acceleration": np.array(res_acc),
            "nfev": nfev}


def reference_exponential(pair: GearPair, configuration: dict | None = None,
                          duration: float = 0.1, sample_rate: float = 20_000.0,
                          transient: float = 0.05, body: str = "improved",
                          method: str = "DOP853", rtol: float = 1e-10,
                          atol: float | None = None):
    """The model of ``method="exponential"`` (its stiffness rows, tooth separations and
    per-pair contact) integrated by :func:`scipy.integrate.solve_ivp`, for validation.

    The housing path and the anti-alias filter are states of the ODE (the integrator applies
    them as an exact discrete filter); the integration is cut at every stiffness breakpoint,
    and every contact change is an event of ``solve_ivp`` located to its tolerance, after
    which the pairs in contact switch (a hybrid system: no discontinuity is stepped over).
    Constant speed only. Returns a dict with ``time``, ``dte``, ``mesh_force``,
    ``housing_acceleration``, ``pinion_angle`` and ``nfev``.
    """
    from scipy.integrate import solve_ivp

    from . import exponential as X
    from ._rk4_kernel import angle_terms

    prep = X.prepare_exponential(pair, [configuration or {}], duration, sample_rate, transient,
                                 1, body)
    op = _check_reference_case(prep, "reference_exponential")
    deriv, _ = _kernel()
    c = np.ascontiguousarray(prep["params"][:, 0])
    c_free = c.copy()
    c_free[29] = 0.0  # deriv applies the force given (the contact is decided here)
    par = prep["pars"][0]
    hm = par.housing
    hk = (2 * np.pi * np.array(hm.frequencies)) ** 2
    hc = 2.0 * np.array(hm.damping_ratios) * 2 * np.pi * np.array(hm.frequencies)
    hinv = 1.0 / np.array(hm.signed_modal_masses)
    nh = hk.size
    theta_m = prep["theta_m"]
    omega = c[21]
    damping = c[36]
    contact_loss = c[29] > 0.5
    K = int(prep["n_pairs_cfg"][0])
    rows = prep["p_obj"] if K > 1 else prep["t_obj"]
    period = int(prep["period"][0])
    row_of = prep["row_of_cycle"]
    sep = prep["separations"][0]
    if sep is not None:
        coef = prep["sep"].reshape(-1, pair.max_pairs, 2, X.SEPARATION_POINTS)
        cyc0 = int(prep["sep_cyc0"][0])
    psi_end = prep["psi_end"]
    ORD, AMP, PH = (np.ascontiguousarray(a[:, 0]) for a in prep["terms"])
    BS, BC, no_table = np.sin(PH), np.cos(PH), np.zeros((1, ORD.size))

    def terms_at(phi):
        return angle_terms(-1, phi, BS, BC, no_table, no_table, ORD, AMP, 0, prep["n_ld"],
                           prep["n_te"], c)

    def row_at(cyc):
        return int(row_of[int(prep["row_start"][0]) + cyc % period]) if period > 0 else 0

    def pairs_at(phi, cyc):
        """Stiffness (K,) and separations (K,), rates (K,) of the pairs at angle phi of mesh
        cycle cyc."""
        psi = min(max(phi - cyc * theta_m, 0.0), theta_m)
        r = row_at(cyc)
        k = np.array([max(0.0, float(rows.evaluate(r, psi, channel=i))) for i in range(K)])
        e = np.zeros(K)
        de = np.zeros(K)
        if sep is not None:
            for i in range(K):
                if True:  # the end value beyond the slot's contact interval, as the kernel
                    x = min(max(2.0 * psi / psi_end[i] - 1.0, -1.0), 1.0)
                    cc = coef[cyc - cyc0, i]
                    e[i] = np.polynomial.chebyshev.chebval(x, cc[0])
                    de[i] = np.polynomial.chebyshev.chebval(x, cc[1]) * omega
        return k, e, de

    vx = np.zeros(21)
    vx[:5] = [c[14], c[15], -c[14], -c[15], 1.0]

    def deflection(y, phi):
        _, _, _, e_c, de_c = terms_at(phi)
        dx = float(vx[:5] @ y[:5])
        dv = float(vx[:5] @ y[5:10])
        return dx - e_c, dv - de_c

    def force(y, phi, cyc, act):
        d, dd = deflection(y, phi)
        k, e, de = pairs_at(phi, cyc)
        ka = float(np.sum(k * act))
        if ka <= 0.0:
            return 0.0
        ca = damping * math.sqrt(ka)
        return float(np.sum(act * (k * (d - e) + ca * k / ka * (dd - de))))

    def active(y, phi, cyc):
        d, dd = deflection(y, phi)
        k, e, de = pairs_at(phi, cyc)
        act = (k > 0) & ((d - e > 0) | (not contact_loss))
        if contact_loss:
            for _ in range(K + 1):
                ka = float(np.sum(k * act))
                if ka <= 0:
                    break
                tau = damping / math.sqrt(ka)
                keep = act & (d - e + tau * (dd - de) >= 0.0)
                if np.array_equal(keep, act):
                    break
                act = keep
        return act.astype(float)

    y = _initial_full_state(prep, pair, nh, body)
    out = np.empty(y.size)

    def rhs_factory(cyc, act):
        def rhs(phi, y):
            _, _, tg, e_c, de_c = terms_at(phi)
            F = force(y, phi, cyc, act)
            dx = float(vx[:5] @ y[:5])
            # deriv's force k (delta_x - e) with k = 1, no damping: e = delta_x - F gives F
            deriv(y, 1.0, 0.0, omega, 1.0 / omega, 0.0, tg, dx - F, 0.0, c_free, out, nh, hk,
                  hc, hinv)
            return out.copy()
        return rhs

    def event_factory(cyc, act, i):
        def g(phi, y):
            d, dd = deflection(y, phi)
            k, e, de = pairs_at(phi, cyc)
            trial = act.copy()
            trial[i] = 1.0
            ka = float(np.sum(k * trial))
            tau = damping / math.sqrt(ka) if ka > 0 else 0.0
            di = d - e[i]
            if act[i]:  # leaves when either condition fails
                return min(di, di + tau * (dd - de[i]))
            return min(di, di + tau * (dd - de[i])) if contact_loss else 1.0
        g.terminal = True
        g.direction = -1.0 if act[i] else 1.0
        return g

    t_out = prep["t_out"]
    phi0 = float(prep["phi0"][0])
    phi_out = phi0 + omega * t_out
    # segment edges: every breakpoint of every mesh cycle passed
    cyc = int(math.floor(phi0 / theta_m + 1e-12))
    edges = [phi0]
    c_ = cyc
    while edges[-1] < phi_out[-1]:
        bps = rows.breakpoints(row_at(c_))
        for b_ in list(bps[bps > 0.0]) + [theta_m]:
            a_ = c_ * theta_m + b_
            if a_ > edges[-1]:
                edges.append(a_)
        c_ += 1
    edges = np.array(edges)
    edges = np.append(edges[edges < phi_out[-1]], phi_out[-1] + 1e-9 * theta_m)
    res = {"dte": [], "mesh_force": [], "housing_acceleration": []}
    nfev = 0
    tol = atol if atol is not None else rtol * 1e-6
    for lo, hi in zip(edges[:-1], edges[1:]):
        cyc = int(math.floor(0.5 * (lo + hi) / theta_m))
        a = lo
        act = active(y, lo + 1e-12 * theta_m, cyc)
        while a < hi:
            sel = (phi_out >= a) & (phi_out < hi)
            t_eval = np.append(phi_out[sel], hi)
            evs = [event_factory(cyc, act, i) for i in range(K)] if contact_loss else None
            sol = solve_ivp(rhs_factory(cyc, act), (a, hi), y, method=method, rtol=rtol,
                            atol=tol, t_eval=t_eval, events=evs)
            nfev += sol.nfev
            if sol.status == -1:
                raise RuntimeError(f"solve_ivp failed on [{a}, {hi}]: {sol.message}")
            Y = np.asarray(sol.y, dtype=float).reshape(y.size, -1)
            for phi, yy in zip(np.atleast_1d(sol.t), Y.T):
                if phi >= hi:
                    continue
                d, _ = deflection(yy, phi)
                res["dte"].append(d)
                res["mesh_force"].append(force(yy, phi, cyc, act))
                res["housing_acceleration"].append(float(yy[13 + 2 * nh]))
            if sol.status == 1:  # a contact change: switch that pair, go on
                fired = [i for i in range(K) if sol.t_events[i].size]
                a = float(sol.t_events[fired[0]][0])
                y = sol.y_events[fired[0]][0].copy()
                act = act.copy()
                for i in fired:
                    act[i] = 1.0 - act[i]
            else:
                y = Y[:, -1]
                a = hi
    return {"time": t_out - prep["transient"], "pinion_angle": phi_out,
            **{k: np.array(v) for k, v in res.items()}, "nfev": nfev}


def _check_reference_case(prep, name: str):
    """The one configuration's operating point; a ParameterError naming ``name`` where it is
    not what the reference integrators take (a constant speed, the 4th-order anti-alias
    filter)."""
    op = prep["ops"][0]
    if op.speed_fluctuation:
        raise ParameterError(f"{name} supports constant speed only")
    if prep["pars"][0].housing.anti_alias_order != 4:
        raise ParameterError(f"{name} integrates the 4th-order anti-alias filter "
                             "only (housing.anti_alias_order=4)")
    return op


def _initial_full_state(prep, pair, nh, body):
    """The RK4 kernel's full initial state (mechanics, time, housing path, filter) of the
    configuration of ``prep`` (static equilibrium; the exponential integrator starts there)."""
    from .prepare import _initial_state, _without_bearings
    from .tables import _healthy_stiffness_summary
    op, par = prep["ops"][0], prep["pars"][0]
    hm = par.housing
    housing = np.column_stack([2 * np.pi * np.array(hm.frequencies), hm.damping_ratios,
                               hm.signed_modal_masses])
    _, k_mean = _healthy_stiffness_summary(_without_bearings(pair), body)
    return _initial_state(pair, op, par, k_mean, nh, housing)
