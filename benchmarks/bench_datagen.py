"""End-to-end dataset generation speed (issue 5): windows per second with 1 and 2 workers.

4096-sample windows at 20 kHz, domain=rig, the default scenario. Prints figures in words and, as
the last line, one JSON object.
"""

from __future__ import annotations

import json
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

from hydra import compose, initialize_config_dir

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from datagen.config import register  # noqa: E402
from datagen.generate import run  # noqa: E402


def measure(workers: int, n_instances: int, tmp: Path) -> float:
    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="datagen", overrides=[
            f"out={tmp / f'w{workers}.h5'}", f"n_instances={n_instances}", f"workers={workers}",
            "domain=rig", "progress=false", "overwrite=true"])
    t0 = time.perf_counter()
    run(cfg)
    return n_instances * cfg.windows_per_instance / (time.perf_counter() - t0)


def main(n_instances: int = 96):
    tmp = Path(tempfile.mkdtemp())
    try:
        measure(1, 4, tmp)  # warm the numba cache
        w1 = measure(1, n_instances, tmp)
        self_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        w2 = measure(2, n_instances, tmp)
        child_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    peak = max(self_mb, child_mb)
    print(f"{n_instances} instances x 4 windows of 4096 samples, domain=rig: "
          f"{w1:.1f} windows/s with 1 worker, {w2:.1f} windows/s with 2 workers "
          f"(target >= 200), scaling {w2 / w1:.2f} (target >= 1.7), peak memory per worker "
          f"{peak:.0f} MB (target < 1024)")
    print(json.dumps({"windows_per_second_1_worker": round(w1, 2),
                      "windows_per_second_2_workers": round(w2, 2),
                      "scaling": round(w2 / w1, 3), "peak_memory_mb_per_worker": round(peak, 1)}))


if __name__ == "__main__":
    # python benchmarks/bench_datagen.py [N_INSTANCES]: a longer run amortises the ~1.5 s start of
    # each spawned worker (interpreter, imports, loading the compiled kernel)
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 96)
