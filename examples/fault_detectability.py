"""How visible are severity-1 faults in one 4096-sample window? (docs/training.md)

Simulates healthy, cracked (0.3-0.8 mm) and spalled (severity-1 sizes) seed_dynamics pinions at
random speeds (800-1200 rpm) and loads (15-45 N·m), 0.2 s each, and prints the kurtosis of the
TSA residual (the FM4 family's statistic: about 3 for Gaussian noise, larger for impulses) without
noise and at 30 and 20 dB SNR. Run: ``python examples/fault_detectability.py [DURATION_S]``.
"""

import numpy as np

import gearsim
from gearsim import Crack, Operating, Spall, signals
from gearsim.dynamics import simulate_batch


def main(n=24, seed=1, duration=0.2, sample_rate=20_000.0):
    pair = gearsim.preset("seed_dynamics")
    r = pair.pinion.pitch_radius
    rng = np.random.default_rng(seed)
    kinds, configs = [], []
    for i in range(n):
        kind = i % 3
        tooth = int(rng.integers(pair.pinion.teeth))
        faults = ([] if kind == 0 else
                  [Crack("pinion", tooth, depth=float(rng.uniform(0.3e-3, 0.8e-3)))] if kind == 1
                  else [Spall("pinion", tooth, center=r, length=float(rng.uniform(0.5e-3, 1e-3)),
                              width=float(rng.uniform(2e-3, 4e-3)),
                              depth=float(rng.uniform(0.1e-3, 0.3e-3)))])
        kinds.append(kind)
        configs.append({"faults": faults, "operating": Operating(float(rng.uniform(800, 1200)),
                                                                 float(rng.uniform(15, 45)))})
    out = simulate_batch(pair, configs, duration=duration, sample_rate=sample_rate)
    names = ["healthy", "crack", "spall"]
    for snr in (None, 30.0, 20.0):
        k = {name: [] for name in names}
        for kind, cfg, x in zip(kinds, configs, out["housing_acceleration"]):
            if snr is not None:
                x = x + rng.standard_normal(x.size) * np.sqrt(np.mean(x ** 2) / 10 ** (snr / 10))
            tsa, _ = signals.time_synchronous_average(
                x, sample_rate, speed_rpm=cfg["operating"].speed_rpm,
                samples_per_rev=pair.pinion.teeth * 32)
            k[names[kind]].append(signals.kurtosis(signals.residual_signal(tsa, pair.pinion.teeth)))
        label = "no noise" if snr is None else f"SNR {snr:g} dB"
        print(f"{label:9s} " + "  ".join(
            f"{name}: {np.mean(v):5.2f} [{np.min(v):5.2f}, {np.max(v):5.2f}]" for name, v in k.items()))


if __name__ == "__main__":
    import sys
    main(duration=float(sys.argv[1]) if len(sys.argv) > 1 else 0.2)
