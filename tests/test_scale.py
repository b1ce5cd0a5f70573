"""Scale-out (issue 8): the Dask executor of the generator, DDP training, the SLURM launcher."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from datagen.config import register
from datagen.generate import config_hash, generate_shard, run
from gearsim import ParameterError

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["n_instances=8", "shard_size=1", "windows_per_instance=2", "window_samples=1024",
         "record_duration=0.1", "transient=0.02", "progress=false"]


def make_cfg(tmp_path, *overrides, name="d.h5"):
    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="datagen",
                       overrides=[f"out={tmp_path / name}", *SMALL, *overrides])


def read(path):
    with h5py.File(path, "r") as f:
        return {"signals": f["signals"][()], **{k: f[f"labels/{k}"][()] for k in f["labels"]},
                **{f"instances/{k}": f[f"instances/{k}"][()] for k in f["instances"]}}


def assert_same_data(a_path, b_path):
    a, b = read(a_path), read(b_path)
    assert a.keys() == b.keys()
    for key in a:
        assert np.array_equal(a[key], b[key]), key


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The dataset of the processes executor with two workers."""
    tmp = tmp_path_factory.mktemp("ref")
    run(make_cfg(tmp, "workers=2", name="ref.h5"))
    return tmp / "ref.h5"


# ------------------------------------------------------------------------------------ Dask
@pytest.mark.parametrize("write", ["workers", "client"])
def test_local_dask_cluster_gives_the_same_bytes(reference, tmp_path, write):
    pytest.importorskip("distributed")
    out = run(make_cfg(tmp_path, "executor=dask", "workers=2", f"dask.write={write}"))
    assert out["status"] == "written" and out["generated_shards"] == 8
    assert_same_data(reference, tmp_path / "d.h5")
    assert not (tmp_path / "d.h5.parts").exists()


def test_killed_dask_worker_costs_only_its_unfinished_block(reference, tmp_path):
    """One worker dies (os._exit) in the middle of writing its second shard, after leaving a
    partial temporary file; the scheduler resubmits that shard alone and the dataset is the same.
    Shard 0 comes from an earlier run of the processes executor (resume across executors)."""
    pytest.importorskip("distributed")
    from distributed import Client, LocalCluster, WorkerPlugin

    marker, log = tmp_path / "killed", tmp_path / "writes.log"

    class KillSecondWrite(WorkerPlugin):  # defined here: cloudpickle ships it by value
        def setup(self, worker):
            import datagen.dask_executor as ex
            real, calls = ex.write_shard, []

            def write_shard(cfg, shard, data, parts):
                calls.append(shard)
                with open(log, "a") as fh:
                    fh.write(f"{shard}\n")
                if len(calls) == 2:
                    try:  # the first worker at its second shard, once per cluster
                        os.close(os.open(marker, os.O_CREAT | os.O_EXCL))
                    except FileExistsError:
                        pass
                    else:
                        partial = Path(parts) / f".shard_{shard:05d}.h5.tmpkilled"
                        partial.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 100)
                        os._exit(1)
                return real(cfg, shard, data, parts)
            ex.write_shard = write_shard

    cfg = make_cfg(tmp_path, "executor=dask", "keep_parts=true")
    parts = tmp_path / "d.h5.parts"
    parts.mkdir()
    (parts / "config_hash").write_text(config_hash(cfg))
    generate_shard(cfg, 0, parts)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        client.register_plugin(KillSecondWrite())
        out = run(make_cfg(tmp_path, "executor=dask", "keep_parts=true",
                           f"dask.address={cluster.scheduler_address}"))
    assert marker.exists(), "no worker was killed"
    assert out["resumed_shards"] == 1 and out["generated_shards"] == 7
    writes = sorted(int(s) for s in log.read_text().split())
    repeated = [s for s in set(writes) if writes.count(s) > 1]
    assert len(writes) == 8 and len(repeated) == 1, writes  # 7 shards, one of them twice
    assert set(writes) == set(range(1, 8))
    assert_same_data(reference, tmp_path / "d.h5")


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    pytest.importorskip("distributed")
    t0 = time.perf_counter()
    with pytest.raises(ParameterError, match=r"dask.address 'tcp://127.0.0.1:9'.*2 s"):
        run(make_cfg(tmp_path, "executor=dask", "dask.address=tcp://127.0.0.1:9",
                     "dask.connect_timeout=2"))
    assert time.perf_counter() - t0 < 30
    assert not (tmp_path / "d.h5").exists()


@pytest.mark.parametrize("override, words", [
    ("executor=threads", "executor must be one of processes, dask"),
    ("dask.write=disk", "dask.write must be one of workers, client"),
    ("dask.n_workers=0", "dask.n_workers must be >= 1"),
    ("dask.connect_timeout=0", "dask.connect_timeout must be > 0"),
])
def test_bad_executor_settings_name_the_field(tmp_path, override, words):
    with pytest.raises(ParameterError, match=words):
        run(make_cfg(tmp_path, override))


def test_dask_key_typo_is_refused(tmp_path):
    from hydra.errors import ConfigCompositionException
    with pytest.raises(ConfigCompositionException, match="adress"):
        make_cfg(tmp_path, "dask.adress=tcp://x:1")
