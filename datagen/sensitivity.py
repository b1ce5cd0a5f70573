"""How far each randomised part of a domain moves the housing signal, against a level-1 fault.

``python -m datagen.sensitivity [--instances N] [--json FILE] [--plot FILE.png] [OVERRIDE ...]``

Every instance is simulated noise-free at the *nominal* machine (``domain=rig_nominal``
without its noise and ADC: the rig's housing at the middle of its ranges, no fluctuation, no
manufacturing error), healthy and with its level-1 fault (the scenario's crack or spall at
severity 1), and then healthy with one part at a time taken from the same instance drawn in
another domain (:data:`PARTS`: mostly ``domain=broad``), everything else nominal: the
instances keep their operating points and initial angles across the rows. Two distances per
instance, over the record after the transient:

* the relative RMS difference ``||x_part - x_nominal|| / ||x_nominal||`` (a part that changes
  the signal's phase, as a speed fluctuation does, counts in full);
* the RMS difference of the two records' power spectra in dB (Welch, 100 Hz to 0.4 fs), which
  a change of phase does not move.

The fault's row is the same distances between the faulty and the healthy nominal record: a
part's distance divided by it says how many level-1 faults' worth of change that part makes.
The noise's row is analytic: the noise's RMS over the signal's at the domain's SNR range.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from gearsim.overrides import exit_on_parameter_error

__all__ = ["PARTS", "distances", "table", "plot"]

def _housing(inst, **changes):
    import dataclasses
    par = inst["parameters"]
    return dataclasses.replace(par, housing=dataclasses.replace(par.housing, **changes))


def _graft_modes(nom, other):
    import dataclasses
    h, n = other["parameters"].housing, nom["parameters"].housing
    return {"parameters": dataclasses.replace(nom["parameters"], housing=dataclasses.replace(
        h, sensor_angle=n.sensor_angle, bearing_weights=n.bearing_weights,
        anti_alias_cutoff=n.anti_alias_cutoff, anti_alias_order=n.anti_alias_order))}


def _graft_operating(nom, other, field):
    import dataclasses
    return {"operating": dataclasses.replace(nom["operating"],
                                             **{field: getattr(other["operating"], field)})}


def _graft_parameters(nom, other, field):
    import dataclasses
    return {"parameters": dataclasses.replace(nom["parameters"],
                                              **{field: getattr(other["parameters"], field)})}


PARTS = {
    "transfer path: 1-6 random modes (broad)": ("broad", _graft_modes),
    "transfer path: rig's housing scaled +-15 % (rig)": ("rig", _graft_modes),
    "transfer path: a mode below 500 Hz, damping 0.4-1 % (rig_heldout)": ("rig_heldout",
                                                                          _graft_modes),
    "sensor: bearing housing, direction, far bearing's weight": ("broad", lambda n, o: {
        "parameters": _housing(n, sensor_angle=o["parameters"].housing.sensor_angle,
                               bearing_weights=o["parameters"].housing.bearing_weights)}),
    "anti-alias filter: corner 0.3-0.45 fs, order 2-8": ("broad", lambda n, o: {
        "parameters": _housing(n, anti_alias_cutoff=o["parameters"].housing.anti_alias_cutoff,
                               anti_alias_order=o["parameters"].housing.anti_alias_order)}),
    "speed: once per revolution, drift, orders 2-3, random": (
        "broad", lambda n, o: _graft_operating(n, o, "speed_fluctuation")),
    "load fluctuation": ("broad", lambda n, o: _graft_operating(n, o, "load_fluctuation")),
    "manufacturing: run-out and pitch errors (terms, rig)": (
        "rig", lambda n, o: _graft_parameters(n, o, "transmission_error_terms")),
    "manufacturing: ISO 1328-1 classes 5-8, per tooth (broad)": (
        "broad", lambda n, o: {"tooth_separation": o["tooth_separation"]}),
    "mesh damping ratio 0.03-0.15": (
        "broad", lambda n, o: _graft_parameters(n, o, "mesh_damping_ratio")),
    "bearing stiffness and damping x 0.5-2": ("broad", lambda n, o: {
        "parameters": __import__("dataclasses").replace(
            n["parameters"], bearing_stiffness_scale=o["parameters"].bearing_stiffness_scale,
            bearing_damping_scale=o["parameters"].bearing_damping_scale)}),
    "body model: classic instead of improved": ("rig_heldout", lambda n, o: {
        "body": o["body"]}),
    "contact law: Palmgren's at the mean load instead of the constant one": (
        "rig_heldout", lambda n, o: {"hertz": o["hertz"]}),
}
"""The rows: a part's name, the domain it is drawn from, and how it is put on the nominal
instance (what of that domain's instance replaces the nominal one's)."""

NOMINAL = ["domain=rig_nominal", "domain.snr_db=null", "domain.adc_bits=null"]


def _compose(overrides):
    from .detectability import _compose as compose
    return compose(overrides)


def _instances(cfg):
    from .config import validate
    from .generate import prepare_config
    from .sampling import sample_instance
    validate(cfg)
    cfg = prepare_config(cfg)
    pair = cfg.__dict__["_pair"]
    return cfg, [sample_instance(cfg, i, pair) for i in range(cfg.n_instances)]


def _records(cfg, insts, faults: bool):
    """Noise-free housing records of the instances ``insts`` (faulty or healthy)."""
    from .generate import simulate_cases
    cases = [(it, {"operating": it["operating"], "parameters": it["parameters"],
                   "initial_angle": it["initial_angle"],
                   "faults": it["faults"] if faults else (),
                   **({"tooth_separation": it["tooth_separation"]}
                      if "tooth_separation" in it else {})}) for it in insts]
    return np.stack([r["housing_acceleration"] for r in
                     simulate_cases(cfg, cfg.__dict__["_pair"], cases)])


SPECTRUM_FLOOR_DB = -60.0
"""Floor of a power spectrum below its peak (dB) in the spectral distance: the valleys
between the mesh harmonics hold little power, and a change there (where a fault's sidebands
lie) counts at most down to this floor."""


def _psd_db(x, fs):
    from scipy.signal import welch
    f, p = welch(x, fs, nperseg=2048, axis=-1)
    band = (f >= 100.0) & (f <= 0.4 * fs)
    p = p[..., band]
    floor = p.max(axis=-1, keepdims=True) * 10 ** (SPECTRUM_FLOOR_DB / 10)
    return 10 * np.log10(np.maximum(p, floor))


def _distance(x, base, fs):
    return {"relative_rms": np.linalg.norm(x - base, axis=1) / np.linalg.norm(base, axis=1),
            "psd_db": np.sqrt(np.mean((_psd_db(x, fs) - _psd_db(base, fs)) ** 2, axis=1))}


def distances(base_overrides, n_instances: int = 24) -> dict:
    """Per part (and the level-1 fault), the per-instance distances of the module docstring.

    Returns a dict of part name to ``{"relative_rms": array, "psd_db": array}``
    (dimensionless, dB), with the fault under ``"level-1 fault"``, the noise of broad's SNR
    range under ``"noise (broad's SNR 3-30 dB)"`` (relative RMS only), and the settings
    under ``"settings"``."""
    common = [f"n_instances={int(n_instances)}", "scenario.fault_type_probabilities={healthy: "
              "0.0, crack: 0.5, spall: 0.5, crack_spall: 0.0}",
              "scenario.severity_probabilities=[1,0,0]", *base_overrides]
    _, nominal = _instances(_compose([*common, *NOMINAL]))
    # every record on the integration grids of broad's speed range (its bands hold the
    # grafted speed fluctuations too)
    cfg = _instances(_compose([*common, "domain=broad", "n_instances=1"]))[0]
    fs = float(cfg.sample_rate)
    healthy = _records(cfg, nominal, False)
    out = {"level-1 fault": _distance(_records(cfg, nominal, True), healthy, fs)}
    drawn = {}
    for name, (domain, graft) in PARTS.items():
        if domain not in drawn:
            drawn[domain] = _instances(_compose([*common, f"domain={domain}"]))[1]
        insts = [{**n, **graft(n, o)} for n, o in zip(nominal, drawn[domain])]
        out[name] = _distance(_records(cfg, insts, False), healthy, fs)
    broad = _compose(["domain=broad"]).domain.snr_db
    db = np.linspace(float(broad[0]), float(broad[1]), n_instances)
    out["noise (broad's SNR 3-30 dB)"] = {"relative_rms": 10 ** (-db / 20),
                                          "psd_db": np.full(n_instances, np.nan)}
    out["settings"] = {"n_instances": int(n_instances), "overrides": list(base_overrides),
                       "sample_rate": fs, "record_duration": float(cfg.record_duration)}
    return out


def table(d: dict) -> str:
    """The distances as a Markdown table: the median and 90th percentile of the relative RMS
    change and the median spectral change, each also against the level-1 fault's median."""
    fault = d["level-1 fault"]
    f_rms, f_psd = float(np.median(fault["relative_rms"])), float(np.median(fault["psd_db"]))
    lines = ["| part | relative RMS change, median (90th percentile) | in level-1 faults "
             "(median) | power spectrum change, dB RMS (median) | in level-1 faults |",
             "|---|---|---|---|---|"]
    for name, v in d.items():
        if name == "settings":
            continue
        rms, psd = v["relative_rms"], v["psd_db"]
        med, p90 = float(np.median(rms)), float(np.percentile(rms, 90))
        psd_med = float(np.nanmedian(psd)) if np.isfinite(psd).any() else math.nan
        lines.append(f"| {name} | {med:.3g} ({p90:.3g}) | {med / f_rms:.3g} | "
                     + (f"{psd_med:.3g} | {psd_med / f_psd:.3g} |" if math.isfinite(psd_med)
                        else " | |"))
    return "\n".join(lines)


def plot(d: dict, path) -> None:
    """Bars of each part's median relative RMS change (log scale), the fault's as a line."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = [n for n in d if n not in ("settings", "level-1 fault")]
    med = [float(np.median(d[n]["relative_rms"])) for n in names]
    fig, ax = plt.subplots(figsize=(10, 0.45 * len(names) + 1.5))
    ax.barh(names, med, color="tab:blue", label="part drawn alone (median)")
    ax.axvline(float(np.median(d["level-1 fault"]["relative_rms"])), color="tab:red", ls="--",
               label="level-1 fault (median)")
    ax.set_xscale("log")
    ax.set_xlabel("relative RMS change of the housing acceleration (-)")
    ax.set_ylabel("randomised part")
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


@exit_on_parameter_error
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m datagen.sensitivity",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("overrides", nargs="*", help="datagen overrides of the instances, e.g. "
                   "record_duration=1.0 (not the domain: it is nominal, then one part)")
    p.add_argument("--instances", type=int, default=24)
    p.add_argument("--json", help="the per-instance distances as JSON")
    p.add_argument("--plot", help="a bar chart (PNG)")
    a = p.parse_args(argv)
    d = distances(a.overrides, a.instances)
    print(f"{a.instances} instances, noise-free: the nominal machine against one part at a "
          "time (docs/dataset.md)")
    print(table(d))
    if a.plot:
        plot(d, a.plot)
    if a.json:
        Path(a.json).write_text(json.dumps(
            {k: ({kk: [None if not math.isfinite(x) else x for x in np.asarray(vv).tolist()]
                  for kk, vv in v.items()} if k != "settings" else v) for k, v in d.items()},
            indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
