"""Dataset generation on the processes executor against the Dask executor.

Two workers each (the processes executor's pool, forked from the warmed-up main process on Linux
and spawned elsewhere: the start method is printed; and a LocalCluster of two single-threaded
spawned processes), 4096-sample windows at 20 kHz, domain=rig, the default scenario; end-to-end
windows per second (the Dask figure includes starting and closing its local cluster and the
workers' imports, which the forked pool does not pay). Checks that the two datasets are the same bytes.
Prints figures in words and, as the last line, one JSON object.

``python benchmarks/bench_scale.py [N_INSTANCES]`` (default 64).
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np
from hydra import compose, initialize_config_dir

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from datagen.config import register  # noqa: E402
from datagen.generate import _start_method, run  # noqa: E402


def measure(tmp: Path, name: str, n_instances: int, *overrides) -> float:
    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="datagen", overrides=[
            f"out={tmp / name}", f"n_instances={n_instances}", "workers=2", "domain=rig",
            "progress=false", "overwrite=true", *overrides])
    t0 = time.perf_counter()
    run(cfg)
    return n_instances * cfg.windows_per_instance / (time.perf_counter() - t0)


def same(a, b) -> bool:
    with h5py.File(a) as fa, h5py.File(b) as fb:
        keys = (["signals"] + [f"labels/{k}" for k in fa["labels"]]
                + [f"instances/{k}" for k in fa["instances"]])
        return all(np.array_equal(fa[k][()], fb[k][()]) for k in keys)


def main(n_instances: int = 64):
    tmp = Path(tempfile.mkdtemp())
    try:
        measure(tmp, "warm.h5", 4, "workers=1")  # the numba cache
        p = measure(tmp, "p.h5", n_instances, "executor=processes")
        d = measure(tmp, "d.h5", n_instances, "executor=dask")
        c = measure(tmp, "c.h5", n_instances, "executor=dask", "dask.write=client")
        identical = same(tmp / "p.h5", tmp / "d.h5") and same(tmp / "p.h5", tmp / "c.h5")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    method = _start_method()
    print(f"{n_instances} instances x 4 windows of 4096 samples, domain=rig, 2 workers: "
          f"processes ({method}) {p:.1f} windows/s, dask (workers write) {d:.1f} windows/s, dask (client "
          f"writes) {c:.1f} windows/s; dask / processes {d / p:.2f}; same bytes: {identical}")
    print(json.dumps({"windows_per_second_processes": round(p, 2), "processes_start": method,
                      "windows_per_second_dask_workers_write": round(d, 2),
                      "windows_per_second_dask_client_writes": round(c, 2),
                      "dask_over_processes": round(d / p, 3), "same_bytes": identical}))


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:2]))
