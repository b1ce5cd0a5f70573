"""Summaries of FEM sweeps against the analytical model: relative differences per body model
and per component, the coupling, and a cracked tooth against the healthy one."""

from __future__ import annotations

import math

import numpy as np

from .._validation import ParameterError
from .check import ToothSweep

__all__ = ["sweep_summary", "crack_summary", "CRACK_BAND"]

CRACK_BAND = 0.05
"""The band (5 %, the requirement) within which :func:`crack_summary` counts points."""


def _stats(rel):
    rel = np.asarray(rel, dtype=float)
    rel = rel[np.isfinite(rel)]
    if rel.size == 0:
        return {"max_rel_diff": None, "mean_rel_diff": None, "min_signed": None,
                "max_signed": None, "mean_signed": None, "points": 0}
    return {"max_rel_diff": float(np.max(np.abs(rel))), "mean_rel_diff": float(np.mean(np.abs(rel))),
            "min_signed": float(np.min(rel)), "max_signed": float(np.max(rel)),
            "mean_signed": float(np.mean(rel)), "points": int(rel.size)}


def sweep_summary(sweeps) -> dict:
    """Summary over healthy sweeps (e.g. pinion and gear): rel. differences per body model.

    ``max_rel_diff`` and ``mean_rel_diff`` are the largest and mean |analytical - FEM| / FEM;
    ``min_signed``/``max_signed`` the signed range. ``tooth`` compares the analytical tooth with
    the FEM tooth (root-section split, and the tooth alone where solved); ``body_root`` each body
    model's self term with the FEM's root-section body reading; ``coupling`` each coupled model's
    coupling term with the FEM deflection of the neighbours in double contact.
    """
    sweeps = list(sweeps)
    names = tuple(sweeps[0].body)
    out = {name: _stats(np.concatenate([s.rel_diff(name) for s in sweeps])) for name in names}
    out["tooth"] = {"root": _stats(np.concatenate(
        [s.analytical_tooth / s.fem_tooth("root") - 1 for s in sweeps]))}
    if all(s.fem_tooth_alone is not None for s in sweeps):
        out["tooth"]["alone"] = _stats(np.concatenate(
            [s.analytical_tooth / s.fem_tooth_alone - 1 for s in sweeps]))
    out["body_root"] = {name: _stats(np.concatenate(
        [s.body[name] / s.fem_body_root - 1 for s in sweeps])) for name in names}
    fem = np.concatenate([s.neighbour_fem[side][s.neighbour_active[side]]
                          for s in sweeps for side in (1, -1)])
    own = np.concatenate([s.fem for s in sweeps])
    out["coupling"] = {"fem_mean_m_per_n": float(np.mean(fem)) if fem.size else None,
                       "fem_ratio_to_own_mean": float(np.mean(fem) / np.mean(own))
                       if fem.size else None}
    for name in sweeps[0].coupling:
        model = np.concatenate([s.coupling[name][side][s.neighbour_active[side]]
                                for s in sweeps for side in (1, -1)])
        rel = np.concatenate([s.coupling_rel_diff(name, side) for s in sweeps for side in (1, -1)])
        out["coupling"][name] = {**_stats(rel), "mean_m_per_n": float(np.mean(model))
                                 if model.size else None}
    out["other_measure"] = {"measure": "pc" if sweeps[0].measure == "section" else "section",
                            **{name: _stats(np.concatenate(
                                [s.analytical(name) / s.fem_alt - 1.0 for s in sweeps]))
                               for name in names}}
    out["point_load_vs_patch_max_rel"] = float(max(np.nanmax(np.abs(s.fem_point_load / s.fem - 1))
                                                   for s in sweeps))
    return out


def crack_summary(cracked: ToothSweep, healthy: ToothSweep) -> dict:
    """Cracked against healthy sweep (same pair, member and positions), FEM and analytical.

    ``fem_increase`` and ``analytical_increase`` are the relative compliance increases caused by
    the crack (mean and largest over the valid points); each body model's entry the relative
    differences of the cracked analytical model to the cracked FEM.
    """
    if cracked.crack is None or healthy.crack is not None:
        raise ParameterError("crack_summary needs a cracked and a healthy sweep")
    if cracked.position.shape != healthy.position.shape or not np.allclose(
            cracked.position, healthy.position) or cracked.member != healthy.member:
        raise ParameterError("the cracked and healthy sweeps must share member and positions")
    for what, a, b in (("plane", cracked.plane, healthy.plane),
                       ("measure", cracked.measure, healthy.measure),
                       ("mesh size", cracked.mesh["mesh_size_m"], healthy.mesh["mesh_size_m"]),
                       ("teeth", cracked.mesh["teeth"], healthy.mesh["teeth"]),
                       ("sides", cracked.mesh["sides"], healthy.mesh["sides"])):
        if a != b:  # the crack's effect would be mixed with the other model's difference
            raise ParameterError(f"the cracked and healthy sweeps must share the {what}, got "
                                 f"{a!r} and {b!r}")
    ok = cracked.valid
    c = cracked.crack
    fem_inc = cracked.fem[ok] / healthy.fem[ok] - 1.0
    out = {"member": cracked.member, "depth_m": c.depth, "angle_deg": math.degrees(c.angle),
           "start_m": c.start, "mouth": getattr(c, "mouth", "root"),
           "mouth_xy_m": list(_mouth_of(cracked)), "excluded_points": int(np.sum(~ok)),
           "fem_increase_mean": float(np.mean(fem_inc)), "fem_increase_max": float(np.max(fem_inc)),
           "tooth_analytical_increase_mean": float(np.mean(
               cracked.analytical_tooth[ok] / healthy.analytical_tooth[ok] - 1.0))}
    if cracked.fem_body_root is not None and healthy.fem_body_root is not None:
        out["fem_tooth_increase_mean"] = float(np.mean(
            cracked.fem_tooth("root")[ok] / healthy.fem_tooth("root")[ok] - 1.0))
    for body in cracked.body:
        inc = cracked.analytical(body)[ok] / healthy.analytical(body)[ok] - 1.0
        out[f"analytical_increase_mean_{body}"] = float(np.mean(inc))
        rel = cracked.rel_diff(body)[ok]
        out[body] = {**_stats(rel), "within": int(np.sum(np.abs(rel) <= CRACK_BAND))}
    return out


def _mouth_of(sweep):
    from .sector import crack_mouth_xy
    return crack_mouth_xy(sweep.gear, sweep.crack)


