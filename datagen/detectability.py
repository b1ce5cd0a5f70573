"""How detectable are a dataset's faults at all? An upper bound from the healthy twin.

``python -m datagen.detectability [--plot FILE.png] [--json FILE.json] [OVERRIDE ...]``

For every faulty instance of a dataset config (the same Hydra overrides as ``python -m
datagen``), the instance is simulated twice: as drawn, and as its *healthy twin* (the same
operating point, fluctuations, manufacturing errors, transfer path and initial angle, no
faults). On each window the difference ``s = x_faulty - x_healthy`` of the housing acceleration
is the fault's whole signature, and the domain's measurement chain adds white noise of variance
``sigma^2`` (the instance's SNR relative to the record's mean square, as in
``datagen.generate._acquire``, plus the ADC's quantisation noise ``step^2 / 12``).

An oracle that knows everything about the window except whether the fault is there, and has
only to choose between the healthy twin and this very fault, is the matched filter: its
detection index is ``d' = ||s|| / sigma`` and with equal priors it errs with probability
``Phi(-d'/2)`` (Kay, *Fundamentals of Statistical Signal Processing II*, 1998, sec. 4.3; Van
Trees, *Detection, Estimation and Modulation Theory I*, 1968, sec. 4.2). A real classifier knows
less (not the operating point, not the manufacturing errors, not which tooth), so its error on
these windows is at least as large: a fault-type accuracy of 99 % needs ``d' >= 4.65`` on
nearly every faulty window. The report lists, per fault type and severity, the median ``d'``, the
share of windows below 4.65 and the oracle's mean error.

The same oracle bounds the confusion of a crack + spall with either of its parts: every
crack + spall instance is also simulated without its cracks (the *spall twin*: the same spalls
on the same teeth) and without its spalls (the *crack twin*). ``d'`` against the spall twin says
how visible the crack is beside the spall, ``d'`` against the crack twin the same of the spall;
an oracle that has only to choose between the instance and that twin errs with
``Phi(-d'/2)`` again, and a classifier that must also tell it from every other spall or crack
errs at least as often.

Noise-free domains (``snr_db`` null and no ADC) give ``d' = inf``: there the limit is the
nuisance variation, which this bound does not measure.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
from scipy.special import ndtr

from gearsim import Crack, simulate_batch
from gearsim.cli import exit_on_parameter_error

from .config import validate
from .generate import _acquire, prepare_config
from .sampling import grid_speed_range, sample_instance, speed_bands

__all__ = ["detection_indices", "summarise", "ORACLE_99"]

#: d' at which the equal-prior matched filter errs on 1 % of windows: Phi(-d'/2) = 0.01
ORACLE_99 = 4.6527

FAULT_TYPES = ("healthy", "crack", "spall", "crack_spall")


def _noise_variance(x, inst, adc_bits, rng) -> float:
    """Measurement noise variance (m^2/s^4) of one record: additive noise plus quantisation."""
    var = 0.0
    if inst["snr_db"] is not None:
        var += float(np.mean(x ** 2)) / 10 ** (inst["snr_db"] / 10)
    if adc_bits is not None:
        noisy = _acquire(x, inst, rng)
        full = inst["adc_headroom"] * float(np.max(np.abs(noisy)))
        var += (2 * full / 2 ** int(adc_bits)) ** 2 / 12
    return var


def _index(window, twin, var):
    """Matched-filter index d' of ``window`` against ``twin`` under white noise of variance
    ``var`` (inf where there is no noise), and the difference's energy."""
    energy = float(np.sum((window - twin) ** 2))
    return (math.sqrt(energy / var) if var > 0 else math.inf), energy


def detection_indices(cfg, n_instances: int | None = None) -> dict:
    """Matched-filter detection index ``d'`` of every window of every faulty instance.

    Parameters
    ----------
    cfg : DictConfig or mapping
        A ``python -m datagen`` config (validated here).
    n_instances : int, optional
        Instances to draw (the first ones of the config's seed); default ``cfg.n_instances``.

    Returns
    -------
    dict
        Arrays over the faulty windows: ``d_prime`` (dimensionless, against the healthy
        twin), ``d_prime_vs_spall`` and ``d_prime_vs_crack`` (against the spall twin and the
        crack twin of a crack + spall instance; NaN on the other windows), ``fault_type``,
        ``severity``, ``location`` (label codes of ``docs/dataset.md``), ``instance_id``,
        ``signature_rms`` and ``noise_rms`` (m/s^2).
    """
    validate(cfg)
    cfg = prepare_config(cfg)
    pair = cfg.__dict__["_pair"]
    n = int(cfg.n_instances if n_instances is None else n_instances)
    if n < 1:
        raise ValueError(f"n_instances must be >= 1, got {n}")
    insts = [(i, sample_instance(cfg, i, pair)) for i in range(n)]
    insts = [(i, it) for i, it in insts if it["faults"]]
    edges = speed_bands(cfg)
    groups = {}
    for k, (_, it) in enumerate(insts):
        groups.setdefault(grid_speed_range(edges, it["operating"]), []).append(k)
    record = int(round(cfg.record_duration * cfg.sample_rate))
    S = int(cfg.window_samples)
    out = {key: [] for key in ("d_prime", "d_prime_vs_spall", "d_prime_vs_crack", "fault_type",
                               "severity", "location", "instance_id", "signature_rms",
                               "noise_rms")}
    composite = FAULT_TYPES.index("crack_spall")
    for band, members in groups.items():
        cases, rows = [], []  # rows: per member, its faulty, healthy, spall and crack twin rows
        for k in members:
            it = insts[k][1]
            base = {"operating": it["operating"], "parameters": it["parameters"],
                    "initial_angle": it["initial_angle"]}
            twins = [it["faults"], ()]
            if it["labels"]["fault_type"] == composite:
                twins += [tuple(f for f in it["faults"] if not isinstance(f, Crack)),
                          tuple(f for f in it["faults"] if isinstance(f, Crack))]
            rows.append(range(len(cases), len(cases) + len(twins)))
            cases += [{**base, "faults": f} for f in twins]
        res = simulate_batch(pair, cases, duration=record / cfg.sample_rate,
                             sample_rate=cfg.sample_rate, transient=cfg.transient,
                             body=cfg.body, grid_speed_range=band)
        x = res["housing_acceleration"]
        for j, k in enumerate(members):
            index, it = insts[k]
            faulty, healthy = x[rows[j][0]], x[rows[j][1]]
            var = _noise_variance(faulty, it, cfg.domain.adc_bits,
                                  np.random.default_rng(it["noise_seed"]))
            for start in it["window_starts"]:
                window = slice(start, start + S)
                d, energy = _index(faulty[window], healthy[window], var)
                out["d_prime"].append(d)
                for key, r in (("d_prime_vs_spall", 2), ("d_prime_vs_crack", 3)):
                    out[key].append(_index(faulty[window], x[rows[j][r]][window], var)[0]
                                    if len(rows[j]) > r else math.nan)
                out["signature_rms"].append(math.sqrt(energy / S))
                out["noise_rms"].append(math.sqrt(var))
                for key in ("fault_type", "severity", "location"):
                    out[key].append(it["labels"][key])
                out["instance_id"].append(index)
    return {key: np.asarray(v) for key, v in out.items()}


def _twin_columns(d: dict, k) -> dict:
    """Median d' and mean oracle error against the spall and the crack twin on windows ``k``
    (NaN where none of them is a crack + spall window)."""
    out = {}
    for twin in ("spall", "crack"):
        dp = d[f"d_prime_vs_{twin}"][k]
        dp = dp[~np.isnan(dp)]
        out[f"median_d_prime_vs_{twin}"] = float(np.median(dp)) if dp.size else math.nan
        out[f"oracle_error_vs_{twin}"] = float(np.mean(ndtr(-dp / 2))) if dp.size else math.nan
    return out


def summarise(d: dict) -> list:
    """Rows per fault type and severity: windows, median d', share below :data:`ORACLE_99`,
    the oracle's mean equal-prior error ``Phi(-d'/2)`` against the healthy twin and, for crack
    + spall, the median d' and mean error against the spall twin and the crack twin."""
    rows = []
    for ft in range(1, len(FAULT_TYPES)):
        for sev in sorted(set(d["severity"].tolist())):
            k = (d["fault_type"] == ft) & (d["severity"] == sev)
            if not k.any():
                continue
            dp = d["d_prime"][k]
            rows.append({"fault_type": FAULT_TYPES[ft], "severity": int(sev),
                         "windows": int(k.sum()), "median_d_prime": float(np.median(dp)),
                         "below_99": float(np.mean(dp < ORACLE_99)),
                         "oracle_error": float(np.mean(ndtr(-dp / 2))),
                         "median_signature_to_noise": float(np.median(
                             d["signature_rms"][k] / np.maximum(d["noise_rms"][k], 1e-300))),
                         **_twin_columns(d, k)})
    dp = d["d_prime"]
    rows.append({"fault_type": "all", "severity": 0, "windows": int(dp.size),
                 "median_d_prime": float(np.median(dp)) if dp.size else math.nan,
                 "below_99": float(np.mean(dp < ORACLE_99)) if dp.size else math.nan,
                 "oracle_error": float(np.mean(ndtr(-dp / 2))) if dp.size else math.nan,
                 "median_signature_to_noise": math.nan,
                 **_twin_columns(d, np.ones(dp.size, dtype=bool))})
    return rows


def table(rows) -> str:
    """The rows as a Markdown table."""
    lines = ["| fault type | severity | windows | median d' | d' < 4.65 | oracle error | "
             "median signature / noise (RMS) | median d' against the spall twin | oracle error "
             "| median d' against the crack twin | oracle error |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]

    def twin(r, name):
        if math.isnan(r.get(f"median_d_prime_vs_{name}", math.nan)):
            return " | "
        return (f"{r[f'median_d_prime_vs_{name}']:.3g} | "
                f"{100 * r[f'oracle_error_vs_{name}']:.1f} %")

    for r in rows:
        sev = "all" if r["fault_type"] == "all" else r["severity"]
        lines.append(f"| {r['fault_type']} | {sev} | {r['windows']} | "
                     f"{r['median_d_prime']:.3g} | {100 * r['below_99']:.0f} % | "
                     f"{100 * r['oracle_error']:.1f} % | {r['median_signature_to_noise']:.3g} | "
                     f"{twin(r, 'spall')} | {twin(r, 'crack')} |")
    return "\n".join(lines)


def plot(d: dict, path) -> None:
    """Histograms of log10 d' per severity, with the 1 % oracle-error line."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4))
    finite = np.isfinite(d["d_prime"])
    lo = np.log10(max(1e-2, float(np.min(d["d_prime"][finite])) if finite.any() else 1e-2))
    hi = np.log10(max(10.0, float(np.max(d["d_prime"][finite])) if finite.any() else 10.0))
    bins = np.linspace(lo, hi, 40)
    for sev in sorted(set(d["severity"].tolist())):
        k = (d["severity"] == sev) & finite
        ax.hist(np.log10(d["d_prime"][k]), bins=bins, alpha=0.5, label=f"severity {sev}")
    ax.axvline(np.log10(ORACLE_99), color="k", ls="--", label="d' = 4.65 (oracle error 1 %)")
    ax.set_xlabel("log10 d' (matched filter against the healthy twin)")
    ax.set_ylabel("faulty windows")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _compose(overrides):
    from hydra import compose, initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from gearsim import ParameterError

    from .config import register
    register()
    conf = Path(__file__).resolve().parents[1] / "conf"
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        try:
            return compose(config_name="datagen", overrides=list(overrides))
        except (HydraException, OmegaConfBaseException) as exc:
            raise ParameterError(f"config: {str(exc).splitlines()[0]}") from None


@exit_on_parameter_error
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m datagen.detectability", description=__doc__
                                .split("\n\n")[0])
    p.add_argument("overrides", nargs="*", help="datagen overrides, e.g. domain=rig "
                   "n_instances=200")
    p.add_argument("--plot", help="histogram of d' per severity (PNG)")
    p.add_argument("--json", help="rows and settings as JSON")
    a = p.parse_args(argv)
    cfg = _compose(a.overrides)
    d = detection_indices(cfg)
    rows = summarise(d)
    print(f"domain {cfg.domain.name}, {cfg.n_instances} instances, windows of "
          f"{cfg.window_samples} samples at {cfg.sample_rate:g} Hz")
    print(table(rows))
    if a.plot:
        plot(d, a.plot)
    if a.json:
        Path(a.json).write_text(json.dumps({"overrides": a.overrides, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
