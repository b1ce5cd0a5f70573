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
    op = prep["ops"][0]
    if op.speed_fluctuation:
        raise ParameterError("reference_simulation supports constant speed only")
    if prep["pars"][0].housing.anti_alias_order != 4:
        raise ParameterError("reference_simulation integrates the 4th-order anti-alias filter "
                             "only (housing.anti_alias_order=4)")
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
