"""Speed of the stiffness model: healthy and faulty TVMS.

Prints figures in words and, as the last line, one JSON object. Run on one core:
``OMP_NUM_THREADS=1 python benchmarks/bench_stiffness.py``.
"""

from __future__ import annotations

import json
import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import gearsim  # noqa: E402


def timed(fn, repeats=30):
    fn()  # first call: caches (half-plane matrices, Gauss nodes)
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples) * 1e3, min(samples) * 1e3


def main():
    pair = gearsim.preset("seed_dynamics")
    figures = {}
    for body in ("improved", "classic"):
        med, best = timed(lambda: gearsim.mesh_stiffness(pair, body=body, points_per_mesh=100,
                                                          revolutions=1))
        key = "healthy_revolution_ms" if body == "improved" else "healthy_revolution_classic_ms"
        figures[key] = round(med, 3)
        print(f"healthy TVMS, seed_dynamics, one pinion revolution (2600 angles), body={body}: "
              f"median {med:.2f} ms, best {best:.2f} ms (target <= 20 ms)")
    med, _ = timed(lambda: gearsim.mesh_stiffness(pair, hertz="load_dependent", torque=30.0,
                                                  points_per_mesh=100, revolutions=1), 10)
    figures["healthy_revolution_load_dependent_ms"] = round(med, 3)
    print(f"same with the load-dependent Hertz law at 30 N·m: median {med:.2f} ms")
    figures["healthy_target_ratio"] = round(20.0 / figures["healthy_revolution_ms"], 2)

    # four faulty pinion teeth (two cracks needing 40 slices, a spall, a crack+spall)
    r_p = pair.pinion.pitch_radius
    faults = [gearsim.Crack("pinion", 0, depth=1.5e-3, front="parabolic"),
              gearsim.Crack("pinion", 5, depth=1.0e-3, length=12e-3),
              gearsim.Spall("pinion", 10, center=r_p, length=2e-3, width=6e-3, depth=0.5e-3,
                            offset=4e-3),
              gearsim.Crack("pinion", 15, depth=1.0e-3),
              gearsim.Spall("pinion", 15, center=r_p, length=2e-3, width=4e-3, depth=0.3e-3)]
    result = gearsim.mesh_stiffness(pair, faults=faults, points_per_mesh=100)
    med, best = timed(lambda: gearsim.mesh_stiffness(pair, faults=faults, points_per_mesh=100),
                      10)
    figures["faulty_period_ms"] = round(med, 3)
    figures["faulty_target_ratio"] = round(100.0 / med, 2)
    print(f"faulty TVMS, seed_dynamics, 4 faulty pinion teeth ({result.slices} slices), full "
          f"repeat period ({result.stiffness.size} angles): median {med:.2f} ms, best "
          f"{best:.2f} ms (target <= 100 ms)")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
