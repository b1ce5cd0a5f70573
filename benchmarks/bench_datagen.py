"""End-to-end dataset generation speed: windows per second with 1 and 2 workers, the broad
training domain against domain=rig, and the exponential integrator (the default) against
``method=rk4``, all in the same run.

4096-sample windows at 20 kHz, the default scenario; domain=rig with 1 and 2 workers, then
domain=broad (the datagen default: random transfer paths, sensors, noise, operation, bearings
and mesh damping per instance) with 1 worker, whose rate over rig's with 1 worker is the
ratio the broad domain is held to (>= 0.8); then domain=rig with 2 workers and domain=broad
with 1 worker again with ``method=rk4`` (broad with ``domain.manufacturing=terms``, which rk4
takes, and the exponential integrator on the same): the ratio of the 2-worker rig rates is
the integrator's end-to-end gain (target >= 3). Each run is a fresh ``python -m datagen`` process,
so every figure pays the same start-up (imports, loading the compiled kernel); the rate is
the generator's own figure (windows over the wall time of the generation, from planning to
the last shard; assembly excluded), the process wall time is printed next to it. Prints
figures in words and, as the last line, one JSON object.
"""

from __future__ import annotations

import json
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def measure(workers: int, n_instances: int, tmp: Path, domain: str = "rig",
            method: str = "exponential", *extra: str):
    """(windows/s as the generator reports it, process wall time in s)."""
    cmd = [sys.executable, "-m", "datagen", f"out={tmp / f'{domain}_w{workers}_{method}.h5'}",
           f"n_instances={n_instances}", f"workers={workers}", f"domain={domain}",
           f"method={method}", *extra,
           "progress=false", "overwrite=true", f"hydra.run.dir={tmp / 'hydra'}"]
    t0 = time.perf_counter()
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    rate = re.search(r"\(([\d.]+) windows/s", res.stdout)
    if rate is None:
        raise RuntimeError(f"no throughput line in the output of {' '.join(cmd)}:\n{res.stdout}")
    return float(rate.group(1)), wall


def main(n_instances: int = 384):
    tmp = Path(tempfile.mkdtemp())
    try:
        for method in ("exponential", "rk4"):  # compile the kernels into numba's cache
            measure(1, 4, tmp, method=method)
        w1, wall1 = measure(1, n_instances, tmp)
        b1, wall_b = measure(1, n_instances, tmp, "broad")  # next to rig's: the same load
        w2, wall2 = measure(2, n_instances, tmp)
        r2, wall_r2 = measure(2, n_instances, tmp, method="rk4")
        # rk4 cannot take broad's ISO 1328-1 deviations: both integrators on broad with the
        # shaft-order manufacturing terms instead
        terms = "domain.manufacturing=terms"
        bt1, wall_bt = measure(1, n_instances, tmp, "broad", "exponential", terms)
        rb1, wall_rb = measure(1, n_instances, tmp, "broad", "rk4", terms)
        peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"{n_instances} instances x 4 windows of 4096 samples, domain=rig, a fresh process per "
          f"run: {w1:.1f} windows/s with 1 worker ({wall1:.1f} s in all), {w2:.1f} windows/s with "
          f"2 workers ({wall2:.1f} s in all; target >= 200), scaling {w2 / w1:.2f} "
          f"(target >= 1.7), peak memory of the largest process {peak:.0f} MB (any child of "
          f"this script: the main and worker processes of every run; target < 1024)")
    print(f"domain=broad with 1 worker: {b1:.1f} windows/s ({wall_b:.1f} s in all), "
          f"{b1 / w1:.2f} times domain=rig's (target >= 0.8)")
    print(f"method=rk4: domain=rig with 2 workers {r2:.1f} windows/s ({wall_r2:.1f} s in all); "
          f"domain=broad with the manufacturing terms, 1 worker: rk4 {rb1:.1f} ({wall_rb:.1f} "
          f"s), exponential {bt1:.1f} ({wall_bt:.1f} s); the exponential integrator generates "
          f"{w2 / r2:.2f} times as fast on rig (target >= 3), {bt1 / rb1:.2f} times on broad")
    print(json.dumps({"windows_per_second_1_worker": round(w1, 2),
                      "windows_per_second_2_workers": round(w2, 2),
                      "scaling": round(w2 / w1, 3), "peak_memory_mb_largest_process": round(peak, 1),
                      "process_wall_seconds_1_worker": round(wall1, 2),
                      "process_wall_seconds_2_workers": round(wall2, 2),
                      "broad_windows_per_second_1_worker": round(b1, 2),
                      "broad_over_rig": round(b1 / w1, 3),
                      "rk4_windows_per_second_2_workers": round(r2, 2),
                      "rk4_broad_windows_per_second_1_worker": round(rb1, 2),
                      "broad_terms_windows_per_second_1_worker": round(bt1, 2),
                      "ratio": round(w2 / r2, 3), "broad_ratio": round(bt1 / rb1, 3),
                      "n_instances": n_instances}))


if __name__ == "__main__":
    # python benchmarks/bench_datagen.py [N_INSTANCES]: 384 instances (1536 windows, about 8 s
    # with 2 workers) by default; in a shorter run the fixed start-up (about 0.8 s before the
    # first shard: numba's import and cache, shared by the forked workers) weighs on the scaling
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 384)
