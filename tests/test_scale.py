"""Scale-out: the Dask executor of the generator, DDP training, the SLURM launcher."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from datagen.generate import config_hash, generate_shard, run
from gearsim import ParameterError
from train.config import register

from _datasets import compose_datagen, read_dataset, tiny_training_dataset

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["n_instances=8", "shard_size=1", "windows_per_instance=2", "window_samples=1024",
         "record_duration=0.1", "transient=0.02", "progress=false"]


def make_cfg(tmp_path, *overrides, name="d.h5"):
    return compose_datagen(tmp_path / name, *SMALL, *overrides)


def assert_same_data(a_path, b_path):
    a, b = read_dataset(a_path), read_dataset(b_path)
    assert a.keys() == b.keys()
    for key in a:  # the same bytes (a column of NaN, "none", too)
        assert a[key].dtype == b[key].dtype and a[key].tobytes() == b[key].tobytes(), key


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The dataset of the processes executor with two workers."""
    tmp = tmp_path_factory.mktemp("ref")
    run(make_cfg(tmp, "workers=2", name="ref.h5"))
    return tmp / "ref.h5"


# ------------------------------------------------------------------------------------ Dask
@pytest.mark.slow
@pytest.mark.parametrize("write", ["workers", "client"])
def test_local_dask_cluster_gives_the_same_bytes(reference, tmp_path, write):
    pytest.importorskip("distributed")
    out = run(make_cfg(tmp_path, "executor=dask", "workers=2", f"dask.write={write}"))
    assert out["status"] == "written" and out["generated_shards"] == 8
    assert_same_data(reference, tmp_path / "d.h5")
    assert not (tmp_path / "d.h5.parts").exists()


@pytest.mark.slow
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
    assert list(parts.glob(".shard_*.h5.tmpkilled"))  # the partial file it left is not a shard
    assert_same_data(reference, tmp_path / "d.h5")


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    pytest.importorskip("distributed")
    t0 = time.perf_counter()
    with pytest.raises(ParameterError, match=r"dask.address 'tcp://127.0.0.1:9'.*2 s"):
        run(make_cfg(tmp_path, "executor=dask", "dask.address=tcp://127.0.0.1:9",
                     "dask.connect_timeout=2"))
    assert time.perf_counter() - t0 < 30
    assert not (tmp_path / "d.h5").exists()


@pytest.mark.parametrize("address", ["garbage", "http://127.0.0.1:8786", "'tcp://[::1:9'",
                                     "tcp://127.0.0.1:0", "''"])
def test_malformed_scheduler_address_is_refused_before_anything_is_written(tmp_path, address):
    # a Client built on such an address raised, then hung the process at exit
    with pytest.raises(ParameterError, match=r"dask.address must be \[SCHEME://\]HOST:PORT"):
        run(make_cfg(tmp_path, "executor=dask", f"dask.address={address}"))
    assert not (tmp_path / "d.h5.parts").exists()


def test_scheduler_address_with_local_worker_count_is_refused(tmp_path):
    with pytest.raises(ParameterError, match="dask.n_workers sizes the local cluster"):
        run(make_cfg(tmp_path, "executor=dask", "dask.address=tcp://127.0.0.1:8786",
                     "dask.n_workers=2"))


@pytest.mark.parametrize("answer", [None, b"HTTP/1.0 400 Bad Request\r\n\r\n"])
def test_something_else_than_a_scheduler_is_a_clear_error_within_the_timeout(answer):
    """A port that accepts the connection but is no scheduler (silent, or a web server: the
    dashboard's 8787 for the scheduler's 8786) gave a Client that waited for ever."""
    pytest.importorskip("distributed")
    import socket
    import threading

    from datagen.dask_executor import _connect
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    held, stop = [], threading.Event()

    def serve():
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            held.append(conn)
            if answer is not None:
                conn.sendall(answer)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
    t0 = time.perf_counter()
    try:
        with pytest.raises(ParameterError, match=rf"dask.address '{address}': no Dask "
                           r"scheduler answered within 1.5 s"):
            _connect(address, 1.5)
    finally:
        stop.set()
        thread.join()
        for conn in held:
            conn.close()
        server.close()
    assert time.perf_counter() - t0 < 15


@pytest.mark.slow
def test_scheduler_reached_from_a_running_event_loop():
    """In a notebook the calling thread runs an event loop: the address is still asked who
    it is (the request runs in a thread of its own)."""
    pytest.importorskip("distributed")
    import asyncio

    from distributed import LocalCluster

    from datagen.dask_executor import _connect
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                      dashboard_address=None) as cluster:
        async def inside_a_loop():
            return _connect(cluster.scheduler_address, 10.0)
        client = asyncio.run(inside_a_loop())
        try:
            assert client.scheduler_info()["type"] == "Scheduler"
        finally:
            client.close()


@pytest.mark.slow
@pytest.mark.parametrize("write, error, words", [
    ("client", OSError(28, "No space left on device"),
     r"shard \d: the task failed on a Dask worker: OSError: \[Errno 28\] No space"),
    ("workers", OSError(28, "No space left on device"),
     r"shard \d: a Dask worker could not write under .*shares"),
    ("client", ValueError("NaN in the integration"),
     r"shard \d: the task failed on a Dask worker: ValueError: NaN in the integration"),
    ("client", ParameterError("a bad draw"), r"^shard \d: a bad draw$"),
])
def test_a_task_that_fails_on_a_worker_names_its_shard(tmp_path, monkeypatch, write, error,
                                                      words):
    pytest.importorskip("distributed")
    from distributed import LocalCluster

    import datagen.dask_executor as ex

    def failing(cfg, shard):
        raise error

    monkeypatch.setattr(ex, "compute_shard", failing)  # the in-process workers run it
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster:
        with pytest.raises(ParameterError, match=words):
            run(make_cfg(tmp_path, "executor=dask", f"dask.write={write}",
                         f"dask.address={cluster.scheduler_address}"))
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


# ------------------------------------------------------------------------------------- DDP
@pytest.fixture(scope="module")
def train_data(tmp_path_factory):
    """The tiny dataset of the training tests (tests/_datasets.py)."""
    return tiny_training_dataset(tmp_path_factory.mktemp("train_data"))


DDP_ARGS = ["trainer.max_epochs=1", "data.batch_size=8", "baseline=false", "model.dropout=0",
            "trainer.device=cpu"]


def test_the_distributed_sampler_deals_the_one_process_batches():
    """Global step b of W ranks (batch B / W each) holds exactly one-process batch b."""
    torch = pytest.importorskip("torch")

    from train.distributed import Context
    from train.data import _loader

    data = list(range(22))
    for epoch in (0, 3):
        one = [b.tolist() for b in _loader(data, 8, True, 0, 5 + epoch)]
        ranks = []
        for r in range(2):
            ctx = Context(rank=r, world_size=2)
            ranks.append([b.tolist() for b in _loader(data, ctx.per_rank_batch(8), True, 0,
                                                      5 + epoch,
                                                      ctx.train_sampler(data, 5, epoch))])
        assert len(ranks[0]) == len(ranks[1]) == len(one) == 3
        for b, batch in enumerate(one):
            assert sorted(ranks[0][b] + ranks[1][b]) == sorted(batch)
    assert isinstance(ctx.train_sampler(data, 5, 0), torch.utils.data.DistributedSampler)
    with pytest.raises(ParameterError, match=r"data.batch_size \(7\) is the global batch"):
        Context(world_size=2).per_rank_batch(7)


@pytest.mark.slow
def test_torchrun_two_processes_match_one_process(train_data, tmp_path):
    """One epoch under ``torchrun --nproc_per_node=2`` (gloo, CPU) against one process with the
    same global batch (8 = 2 x 4) and dropout off (its masks are drawn per process).

    Why they agree, and how closely: the shares of each global step are the one-process batch;
    batch norm is synchronised, so it normalises with the statistics of the global batch; DDP
    averages the two ranks' mean-loss gradients, which is the global mean gradient. What is left
    is float summation order (measured: loss 4e-7 relative, weights 3e-7): tolerance 1e-5. One
    exception: the convolution biases that a batch norm follows have a true gradient of zero (the
    norm removes them), so Adam turns round-off into steps of about +-lr in either run; those
    biases and the running means that absorb them are only bounded by 2 lr x steps (measured
    9e-3 against 1.2e-2). The outputs do not depend on them in training, and the test predictions
    (confusion matrices) must agree exactly.
    """
    torch = pytest.importorskip("torch")
    from hydra.core.global_hydra import GlobalHydra

    from train.loop import run as train

    GlobalHydra.instance().clear()
    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="train", overrides=[
            f"data.path={train_data}", f"output_dir={tmp_path / 'one'}", *DDP_ARGS])
    one = train(cfg)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    for key in ("WORLD_SIZE", "RANK", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT"):
        env.pop(key, None)
    proc = subprocess.run(
        [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
         "-m", "train", f"data.path={train_data}", f"output_dir={tmp_path / 'two'}",
         f"hydra.run.dir={tmp_path / 'hydra'}", *DDP_ARGS],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.count("epoch 0: loss") == 1  # printed by rank 0 only
    two = json.loads((tmp_path / "two" / "metrics.json").read_text())
    h1, h2 = one["history"][0], two["history"][0]
    assert h2["loss"] == pytest.approx(h1["loss"], rel=1e-5)
    assert h2["val_fault_type_macro_f1"] == h1["val_fault_type_macro_f1"]
    for task in ("fault_type", "severity", "location"):
        assert two["test"][task]["confusion"] == one["test"][task]["confusion"], task
    a = torch.load(tmp_path / "one" / "best.pt", weights_only=True)["model_state"]
    b = torch.load(tmp_path / "two" / "best.pt", weights_only=True)["model_state"]
    assert a.keys() == b.keys()
    lr, steps = 0.002, 3
    norm_follows = {k for k in a if k.endswith(".bias") and k.startswith("features.")
                    and f"features.{int(k.split('.')[1]) + 1}.running_mean" in a}
    for k in a:
        if not a[k].is_floating_point():
            assert torch.equal(a[k], b[k]), k
            continue
        loose = k in norm_follows or k.endswith("running_mean")
        tol = 2 * lr * steps if loose else 1e-5
        assert float((a[k] - b[k]).abs().max()) <= tol, k
    assert not list((tmp_path / "two").glob("*.tmp*"))


# ---------------------------------------------------------------------------- SLURM sweeps
def test_slurm_launcher_config_composes_into_an_sbatch_script(tmp_path, monkeypatch):
    """hydra/launcher=slurm composes with the train config, and submitit accepts every one of its
    parameters (the script is built, nothing is submitted; a dummy srun stands in for SLURM)."""
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    submitit = pytest.importorskip("submitit")
    from hydra.core.global_hydra import GlobalHydra
    from hydra_plugins.hydra_submitit_launcher.config import BaseQueueConf
    from omegaconf import OmegaConf

    GlobalHydra.instance().clear()
    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="train", return_hydra_config=True, overrides=[
            "hydra/launcher=slurm", "data.path=x.h5", "hydra.launcher.partition=gpu",
            f"hydra.launcher.submitit_folder={tmp_path / 'sub'}"])
    launcher = OmegaConf.to_container(cfg.hydra.launcher)
    assert launcher["_target_"].endswith("submitit_launcher.SlurmLauncher")
    (tmp_path / "bin").mkdir()
    (tmp_path / "bin" / "srun").write_text("#!/bin/sh\nexit 1\n")
    (tmp_path / "bin" / "srun").chmod(0o755)
    monkeypatch.setenv("PATH", f"{tmp_path / 'bin'}{os.pathsep}{os.environ['PATH']}")
    launcher.pop("_target_")
    launcher["name"] = "train"
    ex = submitit.AutoExecutor(cluster="slurm", folder=launcher.pop("submitit_folder"),
                               slurm_max_num_timeout=launcher.pop("max_num_timeout"))
    base = set(OmegaConf.structured(BaseQueueConf).keys())  # the launcher's own mapping
    ex.update_parameters(**{k if k in base else f"slurm_{k}": v for k, v in launcher.items()})
    script = ex._executor._make_submission_file_text("python -m train", "uid")
    for line in ("--partition=gpu", "--gpus-per-node=1", "--cpus-per-task=8", "--time=120",
                 "--signal=USR2@120", "--mem=32GB"):
        assert f"#SBATCH {line}" in script, line
    with pytest.raises(Exception, match="partion"):
        with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
            compose(config_name="train", return_hydra_config=True,
                    overrides=["hydra/launcher=slurm", "hydra.launcher.partion=gpu"])


def test_several_slurm_tasks_without_torchrun_are_refused(monkeypatch):
    # submitit's tasks_per_node > 1 starts that many copies of one run, each a rank 0 of its
    # own writing the same checkpoints: refused; a torchrun rank (WORLD_SIZE set) and a single
    # task are fine
    import torch

    from gearsim import ParameterError
    from train import distributed
    for key in ("WORLD_SIZE", "RANK", "LOCAL_RANK"):
        monkeypatch.delenv(key, raising=False)
    monkeypatch.setenv("SLURM_STEP_NUM_TASKS", "4")
    with pytest.raises(ParameterError, match="SLURM started 4 tasks but WORLD_SIZE is not set"):
        distributed.setup(torch.device("cpu"))
    monkeypatch.setenv("WORLD_SIZE", "1")
    assert distributed.setup(torch.device("cpu")).world_size == 1
    monkeypatch.delenv("WORLD_SIZE")
    monkeypatch.setenv("SLURM_STEP_NUM_TASKS", "1")
    assert distributed.setup(torch.device("cpu")).world_size == 1
    # the batch shell of an allocation of 4 tasks runs one process: not refused
    monkeypatch.delenv("SLURM_STEP_NUM_TASKS")
    monkeypatch.setenv("SLURM_NTASKS", "4")
    assert distributed.setup(torch.device("cpu")).world_size == 1
