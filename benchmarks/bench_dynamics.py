"""Speed and accuracy of the batched dynamic model: the exponential integrator against RK4
(``method="rk4"``) in the same run, and both against scipy's solve_ivp on the same model.

Prints figures in words and, as the last line, one JSON object. One core:
``OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 taskset -c 0 python benchmarks/bench_dynamics.py``.
The headline figure, ``sim_seconds_per_second_per_core``, is the exponential integrator's on
the faulty rig-like batch, its set-up (the fault stiffness tables) included; its
``speedup_vs_rk4`` is over RK4 on the same batch in the same run.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

import gearsim  # noqa: E402
from gearsim.dynamics import simulation  # noqa: E402
from gearsim.dynamics import _fault_table, reference_simulation, simulate_batch  # noqa: E402
from gearsim.dynamics.reference import reference_exponential  # noqa: E402
from gearsim.dynamics.stiffness import _fault_rows  # noqa: E402

METHODS = ("exponential", "rk4")


def rel_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2) / np.mean(b ** 2)))


def batches(pair, batch, rng):
    """The benchmark's batches: faulty (a quarter healthy), healthy, and both rig-like."""
    r_p = pair.pinion.pitch_radius
    faulty = []
    for i in range(batch):
        tooth = int(rng.integers(0, 26))
        kind = i % 4
        faults = [] if kind == 0 else [gearsim.Crack("pinion", tooth, depth=float(
            rng.uniform(0.5e-3, 2e-3)))] if kind == 1 else [gearsim.Spall(
                "pinion", tooth, center=r_p, length=2e-3, width=6e-3, depth=0.5e-3,
                offset=float(rng.uniform(-4e-3, 4e-3)))] if kind == 2 else [
            gearsim.Crack("gear", tooth, depth=1e-3)]
        faulty.append({"faults": faults, "operating": gearsim.Operating(
            speed_rpm=1000.0, load_torque=float(rng.uniform(20, 40)))})
    healthy = [{"operating": c["operating"]} for c in faulty]
    # the dataset generator's rig domain: speed and load fluctuation, shaft-order errors
    par = gearsim.DynamicParameters(transmission_error_terms=(
        (1.0, 3e-6, 0.1), (26 / 31, 2e-6, 0.4), (3.0, 1e-6, 0.0), (7.0, 1e-6, 1.0),
        (11.0, 1e-6, 2.0)))
    rig = [{**c, "parameters": par, "operating": gearsim.Operating(
        speed_rpm=1000.0, load_torque=c["operating"].load_torque,
        speed_fluctuation=((1.0, 0.003, 0.1), (0.1, 0.005, 0.3)),
        load_fluctuation=((1.0, 0.03, 0.2),))} for c in faulty]
    return {"faulty": faulty, "healthy": healthy, "rig_like": rig}


def timed(pair, configs, duration, method, **kw):
    """(wall s, set-up s) of one simulate_batch, the fault tables computed anew."""
    _fault_table.cache_clear()
    _fault_rows.cache_clear()
    setup = []
    prepare = simulation._prepare
    exp_prepare = simulation._exponential().prepare_exponential

    def wrap(fn):
        def inner(*args, **kwargs):
            t = time.perf_counter()
            out = fn(*args, **kwargs)
            setup.append(time.perf_counter() - t)
            return out
        return inner

    simulation._prepare = wrap(prepare)
    simulation._exponential().prepare_exponential = wrap(exp_prepare)
    try:
        t0 = time.perf_counter()
        simulate_batch(pair, configs, duration=duration, method=method, **kw)
        wall = time.perf_counter() - t0
    finally:
        simulation._prepare = prepare
        simulation._exponential().prepare_exponential = exp_prepare
    return wall, setup[0]


def accuracy(pair):
    """Relative RMS errors against DOP853 at rtol 1e-10 on the same model (each integrator's
    own stiffness tables), at 80 kHz with the anti-alias filter at 8 kHz; solve_ivp
    integrates the housing path and the filter inside its ODE."""
    housing = gearsim.HousingModel(anti_alias_cutoff=0.1)
    cases = {
        "healthy": {},
        "cracked": {"faults": [gearsim.Crack("pinion", 1, depth=1.5e-3)]},
        "spalled": {"faults": [gearsim.Spall("pinion", 1, center=0.0392, length=2e-3,
                                             width=6e-3, depth=5e-4)]},
        "contact_loss": {"operating": gearsim.Operating(load_torque=2.0),
                         "parameters": gearsim.DynamicParameters(
                             transmission_error_amplitude=20e-6)},
    }
    kw = dict(duration=0.006, transient=0.002, sample_rate=80_000.0)
    out = {}
    for name, cfg in cases.items():
        par = cfg.get("parameters", gearsim.DynamicParameters())
        cfg = {**cfg, "parameters": dataclasses.replace(par, housing=housing)}
        ref = reference_exponential(pair, cfg, rtol=1e-10, **kw)
        row = {}
        for sub in (1, 2):
            ours = simulate_batch(pair, [cfg], substeps=sub, oversample=1, **kw)
            row[sub] = (rel_rms(ours["dte"][0], ref["dte"]),
                        rel_rms(ours["housing_acceleration"][0], ref["housing_acceleration"]))
        ref_rk4 = reference_simulation(pair, cfg, method="DOP853", rtol=1e-10, substeps=1, **kw)
        rk4 = simulate_batch(pair, [cfg], substeps=1, oversample=1, method="rk4", **kw)
        row["rk4"] = (rel_rms(rk4["dte"][0], ref_rk4["dte"]),
                      rel_rms(rk4["housing_acceleration"][0], ref_rk4["housing_acceleration"]))
        out[name] = row
        print(f"  {name:13s} exponential DTE {row[1][0]:.2e} (half step {row[2][0]:.2e}, "
              f"order {np.log2(row[1][0] / row[2][0]):.1f}), housing {row[1][1]:.2e}; "
              f"RK4 DTE {row['rk4'][0]:.2e}, housing {row['rk4'][1]:.2e}")
    return out


def main(batch=256, duration=0.5):
    pair = gearsim.preset("seed_dynamics")
    b = batches(pair, batch, np.random.default_rng(0))
    for method in METHODS:  # compile / load the kernels
        simulate_batch(pair, b["faulty"][:4], duration=0.01, method=method)
    rates, setups = {}, {}
    for name, configs in b.items():
        for method in METHODS:
            wall, setup = timed(pair, configs, duration, method)
            rates[(name, method)] = batch * duration / wall
            setups[(name, method)] = setup
        e, r = rates[(name, "exponential")], rates[(name, "rk4")]
        print(f"{name} batch, {batch} x {duration} s of seed_dynamics at 20 kHz: exponential "
              f"{e:.1f}, RK4 {r:.1f} simulated s per wall s per core (x {e / r:.2f}); set-up "
              f"(stiffness tables, grid, constants) {setups[(name, 'exponential')]:.2f} s and "
              f"{setups[(name, 'rk4')]:.2f} s")
    # what the dataset generator asks for: the housing signal and the encoder angle only
    for method in METHODS:
        wall, _ = timed(pair, b["rig_like"], duration, method,
                        outputs=("housing_acceleration", "pinion_angle"))
        rates[("rig_like_dataset_channels", method)] = batch * duration / wall
    e = rates[("rig_like_dataset_channels", "exponential")]
    r = rates[("rig_like_dataset_channels", "rk4")]
    print(f"rig-like batch, the channels a dataset stores: exponential {e:.1f}, RK4 {r:.1f} "
          f"(x {e / r:.2f})")

    # solve_ivp (RK45, rtol 1e-6) on one cracked configuration of the same model
    cfg = {"faults": [gearsim.Crack("pinion", 1, depth=1.5e-3)],
           "parameters": gearsim.DynamicParameters(
               housing=gearsim.HousingModel(anti_alias_cutoff=0.1))}
    kw = dict(duration=0.01, transient=0.002, sample_rate=80_000.0)
    t0 = time.perf_counter()
    rk45 = reference_exponential(pair, cfg, method="RK45", rtol=1e-6, **kw)
    ivp_rate = kw["duration"] / (time.perf_counter() - t0)
    fine = reference_exponential(pair, cfg, method="DOP853", rtol=1e-10, **kw)
    ivp_error = rel_rms(rk45["dte"], fine["dte"])
    print(f"solve_ivp RK45 rtol 1e-6 on the same model: {ivp_rate:.4f} simulated s per wall s "
          f"(DTE error {ivp_error:.1e} against DOP853)")
    print("accuracy against DOP853 at rtol 1e-10 (relative RMS, 6 ms at 80 kHz):")
    acc = accuracy(pair)

    headline = rates[("rig_like", "exponential")]
    speedup = headline / rates[("rig_like", "rk4")]
    print(f"faulty rig-like batch, set-up included: {headline:.1f} simulated s per wall s per "
          f"core (target >= 150), x {speedup:.2f} over RK4 in this run (target >= 5), "
          f"x {headline / ivp_rate:.0f} over solve_ivp")
    print(json.dumps({
        "sim_seconds_per_second_per_core": round(headline, 2),
        "speedup_vs_rk4": round(speedup, 3),
        "rk4_sim_seconds_per_second_per_core": round(rates[("rig_like", "rk4")], 2),
        **{f"{name}_{method}_sim_seconds_per_second_per_core": round(v, 2)
           for (name, method), v in rates.items()},
        **{f"setup_seconds_{name}_{method}": round(v, 3) for (name, method), v in setups.items()},
        "solve_ivp_sim_seconds_per_second": round(ivp_rate, 5),
        "ratio": round(headline / ivp_rate, 1), "solve_ivp_error": ivp_error,
        "error": max(acc[c][1][0] for c in acc),
        "housing_error": max(acc[c][1][1] for c in acc),
        **{f"error_{c}": acc[c][1][0] for c in acc},
        **{f"error_{c}_half_step": acc[c][2][0] for c in acc},
        **{f"housing_error_{c}": acc[c][1][1] for c in acc},
        **{f"rk4_error_{c}": acc[c]["rk4"][0] for c in acc},
        **{f"rk4_housing_error_{c}": acc[c]["rk4"][1] for c in acc},
        "batch": batch, "duration": duration}))


if __name__ == "__main__":
    main()
