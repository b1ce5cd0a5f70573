"""How detectable are a dataset's faults at all? An upper bound from the healthy twin.

``python -m datagen.detectability [--plot FILE.png] [--json FILE.json] [--nearest] [--severity]
[OVERRIDE ...]``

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

A twin is the part the composite was made from, not the single fault nearest it: a larger
spall, or a spall elsewhere on the flank, may come closer to a crack + spall than its own spall
does. With ``--nearest`` every crack + spall instance is also simulated with its *nearest
spall* and its *nearest crack* (:func:`nearest_single_type`): the instance's spalls (or cracks)
alone, their sizes and positions refitted, within the scenario's ranges of every severity, so
that the mesh stiffness comes nearest (least squares over the angles where a faulty tooth is in
contact) to the composite's. The fit is made on the stiffness, not on the vibration (a
thousand times cheaper), so the vibration of the refitted fault is near the composite's
nearest, not the nearest itself: the oracle error against it is still a lower bound on a
classifier's error on those windows (a classifier must tell the composite from that spall too),
and a tighter one than the twin's wherever the refit comes closer.

The severity is bounded alike. With ``--severity`` every faulty instance is also simulated
with its *nearest other severity* (:func:`nearest_at_severity`): its faults with their sizes
refitted within the ranges of the severity above and of the one below (a crack's angle and a
spall's centre free as the scenario draws them), the nearer of the two in stiffness. The
levels' ranges touch, and a crack's depth trades against its angle (a deeper crack at a
smaller angle to the centreline weakens the tooth like a shallower one at a larger angle), so
for many instances a fault of another severity is near. The larger of the oracle's errors
against the healthy twin and against this fault is the window's *severity oracle error*:
each is the equal-prior error of the matched filter between the window and one alternative
(of severity 0 or another level), so any classifier's two errors on such a pair average at
least that much. The mean over the windows is not a bound on a class's recall (a classifier
that always answers one level gets all of that level right), and the refitted faults are
not drawn from the dataset.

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

from gearsim import Crack, ParameterError, simulate_batch
from gearsim._io import atomic_write
from gearsim._validation import check_output_file
from gearsim.overrides import exit_on_parameter_error

from .config import validate
from .acquisition import acquire, bin_variance
from .generate import prepare_config
from .records import _with_contact_law, stiffness_law
from .refit import (_by_loss, _contact_angles, _refit_bounds, nearest_at_severity,  # noqa: F401
                    nearest_single_type)
from .records import integrator_options
from .sampling import batch_key, sample_instance, speed_bands

__all__ = ["detection_indices", "summarise", "nearest_single_type", "ORACLE_99"]

#: d' at which the equal-prior matched filter errs on 1 % of windows: Phi(-d'/2) = 0.01
ORACLE_99 = 4.6527

FAULT_TYPES = ("healthy", "crack", "spall", "crack_spall")


def _noise_parts(x, inst, adc_bits, rng, sample_rate):
    """The measurement noise of one record: the broadband noise's variance (m^2/s^4) at the
    instance's SNR and the ADC's quantisation noise variance ``step^2 / 12``."""
    broad = 0.0
    if inst["snr_db"] is not None:
        broad = float(np.mean(x ** 2)) / 10 ** (inst["snr_db"] / 10)
    quantisation = 0.0
    if adc_bits is not None:
        noisy = acquire(x, inst["snr_db"], inst.get("noise"), sample_rate, rng)[0]
        full = inst["adc_headroom"] * float(np.max(np.abs(noisy)))
        quantisation = (2 * full / 2 ** int(adc_bits)) ** 2 / 12
    return broad, quantisation


def _noise_variance(x, inst, adc_bits, rng, sample_rate: float = 20_000.0) -> float:
    """Measurement noise variance (m^2/s^4) of one record: additive noise plus quantisation
    (white noise; a coloured noise or a hum: its broadband variance, :func:`_noise_parts`)."""
    return sum(_noise_parts(x, inst, adc_bits, rng, sample_rate))


def _index(window, twin, var):
    """Matched-filter index d' of ``window`` against ``twin`` under white noise of variance
    ``var`` (inf where there is no noise), or under a stationary noise of variance ``var``
    per DFT bin (an array, ``datagen.acquisition.bin_variance``: the whitened matched filter,
    d'^2 = sum_k |S_k|^2 / (n v_k)); and the difference's energy."""
    diff = window - twin
    energy = float(np.sum(diff ** 2))
    if np.ndim(var) == 0:
        return (math.sqrt(energy / var) if var > 0 else math.inf), energy
    n = diff.size
    spec = np.abs(np.fft.rfft(diff)) ** 2 / var
    weight = np.full(spec.size, 2.0)
    weight[0] = 1.0
    if n % 2 == 0:
        weight[-1] = 1.0
    return math.sqrt(float(np.sum(weight * spec)) / n), energy


def detection_indices(cfg, n_instances: int | None = None, nearest: bool = False,
                      severity: bool = False) -> dict:
    """Matched-filter detection index ``d'`` of every window of every faulty instance.

    Parameters
    ----------
    cfg : DictConfig or mapping
        A ``python -m datagen`` config (validated here).
    n_instances : int, optional
        Instances to draw (the first ones of the config's seed); default ``cfg.n_instances``.
    nearest : bool
        Also against the nearest spall and the nearest crack of every crack + spall instance
        (:func:`nearest_single_type`; about two seconds of fitting per instance).
    severity : bool
        Also against the *nearest other severity* of every faulty instance: its faults with
        their sizes refitted within the ranges of the severity above and of the one below
        (:func:`nearest_at_severity`), the nearer in stiffness simulated on the same instance.
        The oracle error against it bounds the confusion of this severity with that one, as
        the twins bound the fault type (a few seconds of fitting per instance).

    Returns
    -------
    dict
        Arrays over the faulty windows: ``d_prime`` (dimensionless, against the healthy
        twin), ``d_prime_vs_spall`` and ``d_prime_vs_crack`` (against the spall twin and the
        crack twin of a crack + spall instance; NaN on the other windows), with ``nearest``
        ``d_prime_vs_nearest_spall`` and ``d_prime_vs_nearest_crack`` and the stiffness fits'
        relative residuals ``nearest_spall_residual`` and ``nearest_crack_residual`` (NaN
        likewise), with ``severity`` ``d_prime_vs_other_severity``, its stiffness residual
        ``other_severity_residual`` and its severity ``other_severity`` (NaN, NaN and -1 where
        no fault of another severity fits on the teeth), ``fault_type``,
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
        groups.setdefault(batch_key(cfg, edges, it, it["operating"]), []).append(k)
    record = int(round(cfg.record_duration * cfg.sample_rate))
    S = int(cfg.window_samples)
    twin_keys = ("d_prime_vs_spall", "d_prime_vs_crack")
    if nearest:
        twin_keys += ("d_prime_vs_nearest_spall", "d_prime_vs_nearest_crack")
    if severity:
        twin_keys += ("d_prime_vs_other_severity",)
    out = {key: [] for key in ("d_prime", *twin_keys, "fault_type", "severity", "location",
                               "instance_id", "signature_rms", "noise_rms")}
    if nearest:
        out["nearest_spall_residual"], out["nearest_crack_residual"] = [], []
    if severity:
        out["other_severity_residual"], out["other_severity"] = [], []
    n_levels = len(cfg.scenario.crack_depth)
    composite = FAULT_TYPES.index("crack_spall")
    for (band, body, *_), members in groups.items():
        cases, rows = [], []  # rows: per member, the row in cases of its faulty instance,
        # healthy twin, then spall and crack twin, nearest spall and crack, other severity
        # (None where it has no such alternative)
        residuals = {}  # per member: the nearest spall's and crack's stiffness residuals
        other = {}  # per member: the nearest other severity's residual and level
        for k in members:
            it = insts[k][1]
            base = {"operating": it["operating"], "parameters": it["parameters"],
                    "initial_angle": it["initial_angle"],
                    **({"tooth_separation": it["tooth_separation"]}
                       if "tooth_separation" in it else {})}
            twins = [it["faults"], ()]
            if it["labels"]["fault_type"] == composite:
                twins += [tuple(f for f in it["faults"] if not isinstance(f, Crack)),
                          tuple(f for f in it["faults"] if isinstance(f, Crack))]
                if nearest:
                    fits = [nearest_single_type(pair, it["faults"], twin, cfg.scenario,
                                                body=body, law=stiffness_law(pair, it))
                            for twin in twins[2:4]]
                    # a refit that found nothing on the tooth: no alternative (NaN)
                    twins += [f if math.isfinite(r) else None for f, r in fits]
                    residuals[k] = [r if math.isfinite(r) else math.nan for _, r in fits]
            if severity:
                while len(twins) < 4 + 2 * nearest:  # its column comes after the others
                    twins.append(None)
                level = it["labels"]["severity"]
                fits = [(nearest_at_severity(pair, it["faults"], lv, cfg.scenario,
                                             body=body, own_level=level,
                                             law=stiffness_law(pair, it)), lv)
                        for lv in (level - 1, level + 1) if 1 <= lv <= n_levels]
                fits = [fit for fit in fits if math.isfinite(fit[0][1])]
                if fits:
                    (faults, residual), lv = min(fits, key=lambda fit: fit[0][1])
                    twins.append(faults)
                    other[k] = (residual, lv)
                else:  # one severity, or none other fits on the tooth: no alternative
                    twins.append(None)
                    other[k] = (math.nan, -1)
            rows.append([None if f is None else len(cases) + sum(g is not None
                                                                  for g in twins[:r])
                         for r, f in enumerate(twins)])
            # the instance's contact law in every one of its records (datagen.records)
            cases += [_with_contact_law(it, {**base, "faults": f}) for f in twins
                      if f is not None]
        res = simulate_batch(pair, cases, duration=record / cfg.sample_rate,
                             **integrator_options(cfg, pair, body, band),
                             sample_rate=cfg.sample_rate, transient=cfg.transient,
                             body=body, grid_speed_range=band,
                             outputs=["housing_acceleration"])
        x = res["housing_acceleration"]
        for j, k in enumerate(members):
            index, it = insts[k]
            faulty, healthy = x[rows[j][0]], x[rows[j][1]]
            broad, quant = _noise_parts(faulty, it, cfg.domain.adc_bits,
                                        np.random.default_rng(it["noise_seed"]),
                                        cfg.sample_rate)
            var = broad + quant
            if it.get("noise") is not None and var > 0:  # coloured: the variance per bin
                var = bin_variance(S, math.sqrt(broad), it["noise"], cfg.sample_rate,
                                   extra=quant)
            for start in it["window_starts"]:
                window = slice(start, start + S)
                d, energy = _index(faulty[window], healthy[window], var)
                out["d_prime"].append(d)
                for r, key in enumerate(twin_keys, start=2):
                    row = rows[j][r] if len(rows[j]) > r else None
                    out[key].append(math.nan if row is None
                                    else _index(faulty[window], x[row][window], var)[0])
                if nearest:
                    res = residuals.get(k, (math.nan, math.nan))
                    out["nearest_spall_residual"].append(res[0])
                    out["nearest_crack_residual"].append(res[1])
                if severity:
                    res, lv = other[k]
                    out["other_severity_residual"].append(res)
                    out["other_severity"].append(lv)
                out["signature_rms"].append(math.sqrt(energy / S))
                out["noise_rms"].append(math.sqrt(float(np.mean(var))))
                for key in ("fault_type", "severity", "location"):
                    out[key].append(it["labels"][key])
                out["instance_id"].append(index)
    return {key: np.asarray(v) for key, v in out.items()}


TWINS = ("spall", "crack", "nearest_spall", "nearest_crack")
"""The alternatives of a crack + spall: its spall and crack twins, its nearest spall and crack."""

ALTERNATIVES = TWINS + ("other_severity",)
"""Every alternative a window is measured against besides the healthy twin: the twins of a
crack + spall and, for every faulty window, its nearest fault of another severity."""


def _twin_columns(d: dict, k) -> dict:
    """Median d' and mean oracle error against each alternative of :data:`ALTERNATIVES` that
    ``d`` holds, on windows ``k`` (NaN where none of them has it: the twins on windows that are
    not a crack + spall), with the median stiffness residual of the refitted ones; and with
    the other severity the *severity oracle error*, per window the larger of its errors
    against the healthy twin and against the other severity (the healthy twin's alone where
    no other severity fits, counted as ``without_other_severity``)."""
    out = {}
    for twin in (t for t in ALTERNATIVES if f"d_prime_vs_{t}" in d):
        dp = d[f"d_prime_vs_{twin}"][k]
        dp = dp[~np.isnan(dp)]
        out[f"median_d_prime_vs_{twin}"] = float(np.median(dp)) if dp.size else math.nan
        out[f"oracle_error_vs_{twin}"] = float(np.mean(ndtr(-dp / 2))) if dp.size else math.nan
        if f"{twin}_residual" in d:
            res = d[f"{twin}_residual"][k]
            res = res[~np.isnan(res)]
            out[f"median_{twin}_residual"] = float(np.median(res)) if res.size else math.nan
    if "d_prime_vs_other_severity" in d:  # a window without another severity: its error
        other, healthy = d["d_prime_vs_other_severity"][k], d["d_prime"][k]  # against the
        error = ndtr(-healthy / 2)  # healthy twin alone
        ok = ~np.isnan(other)
        error[ok] = np.maximum(error[ok], ndtr(-other[ok] / 2))
        out["severity_oracle_error"] = float(np.mean(error)) if error.size else math.nan
        out["without_other_severity"] = int(np.sum(~ok))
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
    """The rows as a Markdown table (the nearest spall and crack, and the nearest other
    severity, where the rows have them: their stiffness residual, median d' and oracle error;
    with the other severity also the severity oracle error)."""
    nearest = bool(rows) and "median_d_prime_vs_nearest_spall" in rows[0]
    severity = bool(rows) and "median_d_prime_vs_other_severity" in rows[0]
    lines = ["| fault type | severity | windows | median d' | d' < 4.65 | oracle error | "
             "median signature / noise (RMS) | median d' against the spall twin | oracle error "
             "| median d' against the crack twin | oracle error |"
             + (" nearest spall: stiffness residual | median d' | oracle error | nearest "
                "crack: stiffness residual | median d' | oracle error |" if nearest else "")
             + (" other severity: stiffness residual | median d' | oracle error | severity "
                "oracle error |" if severity else ""),
             "|---|---|---|---|---|---|---|---|---|---|---|" + ("---|" * 6 if nearest else "")
             + ("---|" * 4 if severity else "")]

    def twin(r, name):
        residual = (f"{r[f'median_{name}_residual']:.3g} | "
                    if f"median_{name}_residual" in r else "")
        if math.isnan(r.get(f"median_d_prime_vs_{name}", math.nan)):
            return " | | " if residual else " | "
        return (f"{residual}{r[f'median_d_prime_vs_{name}']:.3g} | "
                f"{100 * r[f'oracle_error_vs_{name}']:.1f} %")

    for r in rows:
        sev = "all" if r["fault_type"] == "all" else r["severity"]
        lines.append(f"| {r['fault_type']} | {sev} | {r['windows']} | "
                     f"{r['median_d_prime']:.3g} | {100 * r['below_99']:.0f} % | "
                     f"{100 * r['oracle_error']:.1f} % | {r['median_signature_to_noise']:.3g} | "
                     f"{twin(r, 'spall')} | {twin(r, 'crack')} |"
                     + (f" {twin(r, 'nearest_spall')} | {twin(r, 'nearest_crack')} |"
                        if nearest else "")
                     + (f" {twin(r, 'other_severity')} | "
                        f"{100 * r['severity_oracle_error']:.1f} % |" if severity else ""))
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
    ax.set_xlabel("log10 d', matched filter against the healthy twin (-)")
    ax.set_ylabel("faulty windows (count)")
    ax.legend()
    fig.tight_layout()
    try:
        with atomic_write(path, what="--plot") as fh:
            fig.savefig(fh, dpi=120, format=Path(path).suffix.lstrip(".").lower() or "png")
    finally:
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
    p.add_argument("--nearest", action="store_true", help="also against the nearest spall and "
                   "crack of every crack + spall (a stiffness fit each, about 2 s)")
    p.add_argument("--severity", action="store_true", help="also against the nearest fault of "
                   "another severity of every faulty instance (two stiffness fits each)")
    p.add_argument("--reference", action="store_true", help="also the contrast of the faults "
                   "against the healthy variation in the synchronous averages, with and "
                   "without a reference record (datagen.contrast)")
    a = p.parse_args(argv)
    if a.plot:  # checked before minutes of computation: a typo costs nothing
        from .inspect import check_figure_path
        check_figure_path(a.plot)
    if a.json:
        check_output_file("--json", a.json)
    cfg = _compose(a.overrides)
    if a.reference:
        from . import contrast
        c = contrast.contrasts(cfg)
        print(f"domain {cfg.domain.name}, {cfg.n_instances} instances, records of "
              f"{cfg.record_duration:g} s: synchronous averages, noise-free (datagen.contrast)")
        print(contrast.table(c))
    d = detection_indices(cfg, nearest=a.nearest, severity=a.severity)
    rows = summarise(d)
    print(f"domain {cfg.domain.name}, {cfg.n_instances} instances, windows of "
          f"{cfg.window_samples} samples at {cfg.sample_rate:g} Hz")
    print(table(rows))
    if a.plot:
        plot(d, a.plot)
    if a.json:
        def finite(v):  # JSON has no NaN: a value that is not defined is null
            if isinstance(v, dict):
                return {k: finite(x) for k, x in v.items()}
            if isinstance(v, list):
                return [finite(x) for x in v]
            return None if isinstance(v, float) and not math.isfinite(v) else v
        with atomic_write(a.json, "w", what="--json") as fh:
            fh.write(json.dumps({"overrides": a.overrides, "rows": finite(rows)}, indent=1,
                                allow_nan=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
