"""Dataset generation: plan, compute shards in worker processes, assemble, resume.

Work is cut into shards of ``shard_size`` consecutive instances. A worker simulates a shard's
instances as one batch (on an integration grid fixed by the config, so an instance does not depend
on its batch), writes the shard to a temporary file, and renames it into ``<out>.parts/`` only when
complete; a SHA-256 sidecar written after the rename marks it valid. The main process writes
nothing but the final file, which it assembles from valid shards into a temporary name and renames
at the end: nothing is ever half-written under a final name, and no two processes write one file.
A rerun of the same command skips valid shards (resume), regenerates missing or corrupt ones, and
says so when the dataset is already complete.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

import gearsim
from gearsim import ParameterError
from gearsim._io import WriteError, check_free_space, describe_os_error
from gearsim._compile import announce_compiles
from gearsim._validation import excerpt
from gearsim.dynamics import simulate_batch

from . import shards as _shards
from .assemble import _signals_dataset
from .assemble import assemble as _assemble
from .config import validate
from .h5output import H5Output
from .records import _windows, reference_table, simulate_cases, write_reference_records
from .sampling import build_pair, sample_instance
from .schema import (FORMAT_NAME, DatasetError, check_dataset, create_dataset, dataset_format,
                     describe_format)

__all__ = ["run", "generate_shard", "compute_shard", "write_shard", "config_hash"]

_RUNTIME_KEYS = ("workers", "overwrite", "keep_parts", "progress", "out", "hydra", "executor",
                 "dask")


def config_hash(cfg) -> str:
    """Hash of everything that changes the data (not workers, paths or progress display)."""
    cached = getattr(cfg, "__dict__", {}).get("_hash") if isinstance(cfg, _Plain) else None
    if cached is not None:
        return cached
    c = dict(cfg) if isinstance(cfg, _Plain) else OmegaConf.to_container(cfg, resolve=True)
    for k in _RUNTIME_KEYS:
        c.pop(k, None)
    return hashlib.sha256(json.dumps(c, sort_keys=True).encode()).hexdigest()[:16]


_sha256 = _shards.sha256


def _quantise(x, bits, headroom):
    full = headroom * np.max(np.abs(x)) if np.any(x) else 1.0
    step = 2 * full / 2 ** bits
    return np.clip(np.round(x / step) * step, -full, full - step)


def generate_shard(cfg, shard: int, parts: Path) -> Path:
    """Compute shard ``shard`` and write it atomically to ``parts``; return its path."""
    cfg = prepare_config(cfg)
    return write_shard(cfg, shard, compute_shard(cfg, shard), parts)


class _Plain(dict):
    """A mapping whose keys also read as attributes (a resolved config, without OmegaConf)."""

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None


def _plain(value):
    if isinstance(value, dict):
        return _Plain({k: _plain(v) for k, v in value.items()})
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def prepare_config(cfg) -> _Plain:
    """The resolved config as plain objects, with its hash and gear pair kept alongside.

    Reading an OmegaConf node costs microseconds and a shard reads many, and the hash and the
    pair are the same for every shard: a worker prepares its config once (an already prepared
    one is returned as it is)."""
    if isinstance(cfg, _Plain) and "_hash" in cfg.__dict__:
        return cfg
    plain = cfg if isinstance(cfg, _Plain) else _plain(OmegaConf.to_container(cfg, resolve=True))
    plain.__dict__["_hash"] = config_hash(plain)
    plain.__dict__["_pair"] = build_pair(plain)
    return plain


@functools.lru_cache(maxsize=4)
def config_from_yaml(cfg_yaml: str) -> _Plain:
    """:func:`prepare_config` of a config sent to a worker as YAML (cached: a worker gets the
    same text with every shard)."""
    return prepare_config(OmegaConf.create(cfg_yaml))


def compute_shard(cfg, shard: int) -> dict:
    """Arrays of shard ``shard``: ``signals``, ``labels/*``, ``instances/*`` and, with
    ``reference.record``, ``twin_signals`` and ``reference_*`` (pure: no I/O)."""
    cfg = prepare_config(cfg)
    pair = cfg.__dict__["_pair"]
    n = cfg.n_instances
    first = shard * cfg.shard_size
    indices = list(range(first, min(first + cfg.shard_size, n)))
    insts = [sample_instance(cfg, i, pair) for i in indices]
    record = int(round(cfg.record_duration * cfg.sample_rate))
    with_reference = bool(cfg.reference.record)
    cases = []  # (instance, kind, configuration)
    for k, it in enumerate(insts):
        base = {"operating": it["operating"], "parameters": it["parameters"],
                "initial_angle": it["initial_angle"]}
        if "tooth_separation" in it:  # the manufacturing deviations of the gears
            base["tooth_separation"] = it["tooth_separation"]
        cases.append((k, "signal", {**base, "faults": it["faults"]}))
        if with_reference:
            if it["faults"]:  # a healthy instance is its own twin
                cases.append((k, "twin", {**base, "faults": ()}))
            ref = it["reference"]
            cases.append((k, "reference", {**base, "faults": (), "operating": ref["operating"],
                                           "initial_angle": ref["initial_angle"]}))
    out = simulate_cases(cfg, pair, [(insts[k], c) for k, _, c in cases])
    records = {(k, kind): out[j] for j, (k, kind, _) in enumerate(cases)}
    W, S, C = cfg.windows_per_instance, cfg.window_samples, len(cfg.channels)
    signals = np.empty((len(insts) * W, C, S), dtype=np.float32)
    if with_reference:
        twins = np.empty((len(insts) * W, C, S), dtype=np.float32)
        refs = np.empty((len(insts), C, S), dtype=np.float32)
    for k, it in enumerate(insts):
        sigma = _windows(cfg, it, records[(k, "signal")], it["noise_seed"], it["window_starts"],
                         signals[k * W:(k + 1) * W])
        if with_reference:
            ref = it["reference"]
            twin = records.get((k, "twin"), records[(k, "signal")])
            _windows(cfg, it, twin, ref["twin_noise_seed"], it["window_starts"],
                     twins[k * W:(k + 1) * W], sigma=sigma)
            _windows(cfg, it, records[(k, "reference")], ref["noise_seed"],
                     [ref["window_start"]], refs[k:k + 1], sigma=sigma,
                     speed_ratio=ref["operating"].speed_rpm / it["operating"].speed_rpm)
    labels = {key: np.repeat([it["labels"][key] for it in insts], W).astype(np.int8)
              for key in ("fault_type", "severity", "location", "split")}
    labels["instance_id"] = np.repeat(indices, W).astype(np.int64)
    table = {key: np.array([it["table"][key] for it in insts], dtype=float)
             for key in insts[0]["table"]}
    for key in ("fault_type", "severity", "location", "split"):
        table[key] = np.array([it["labels"][key] for it in insts], dtype=np.int8)
    table["instance_id"] = np.array(indices, dtype=np.int64)
    table["initial_angle"] = np.array([it["initial_angle"] for it in insts])
    faults_json = [json.dumps([_fault_dict(f) for f in it["faults"]]) for it in insts]
    data = {"signals": signals, "labels": labels, "instances": table, "faults": faults_json}
    if with_reference:
        data["twin_signals"] = twins
        data["reference_signals"] = refs
        data["reference"] = reference_table(insts, indices)
    return data


def shard_bytes(cfg, instances: int | None = None) -> int:
    """An estimate of a shard's file (bytes): its windows as float32, uncompressed (gzip
    saves about a tenth of the bytes of a noisy float32 signal), its tables and 64 kB of
    HDF5 metadata (with ``reference.record``, the twins' and the references' windows too).
    ``instances`` defaults to ``shard_size``."""
    n = cfg.shard_size if instances is None else instances
    windows = n * cfg.windows_per_instance
    if _reference(cfg):  # the healthy twin of every window and one reference window each
        windows = 2 * windows + n
    return (windows * len(cfg.channels) * cfg.window_samples * 4 + windows * 5 * 8
            + n * 64 * 8 + (1 << 16))


def _reference(cfg) -> bool:
    ref = cfg.get("reference") if hasattr(cfg, "get") else None
    return bool(ref is not None and ref.get("record"))


def write_shard(cfg, shard: int, data: dict, parts: Path) -> Path:
    """Write the arrays of :func:`compute_shard` as ``parts/shard_NNNNN.h5``, atomically.

    The file is written under a temporary name unique to this host and process, fsynced and
    renamed (:class:`datagen.h5output.H5Output`); its SHA-256 sidecar is written (also by
    rename) only after that, so a writer killed at any point leaves no valid-looking shard.
    The shard carries its number, the config hash and its instance ids, which a resume
    checks (:func:`datagen.shards.shard_problem`). Writing the same shard twice is harmless.
    A full disk or a read-only folder is a :class:`gearsim._io.WriteError`.
    """
    parts = Path(parts)
    final = _shards.shard_path(parts, shard)
    n = int(data["instances"]["instance_id"].shape[0])
    with H5Output(final, what=f"shard {shard}", expected_size=shard_bytes(cfg, n)) as out:
        f = out.file
        _signals_dataset(f, data["signals"].shape, data["signals"])
        for key, v in data["labels"].items():
            create_dataset(f, f"labels/{key}", v)
        for key, v in data["instances"].items():
            create_dataset(f, f"instances/{key}", v)
        create_dataset(f, "instances/faults", np.array(data["faults"], dtype=object))
        write_reference_records(f, data)
        f.attrs["format"] = _shards.SHARD_FORMAT
        f.attrs["config_hash"] = config_hash(cfg)
        f.attrs["shard"] = shard
    _shards.write_sidecar(parts, shard)
    return final


def _fault_dict(f):
    import dataclasses
    d = {"type": type(f).__name__.lower()}
    for fld in dataclasses.fields(f):
        v = getattr(f, fld.name)
        d[fld.name] = v.tolist() if isinstance(v, np.ndarray) else v
    return d


def shard_problem(cfg, shard: int, parts: Path) -> str | None:
    """Why ``parts`` does not hold shard ``shard`` of ``cfg`` complete, or None
    (:func:`datagen.shards.shard_problem`)."""
    return _shards.shard_problem(Path(parts), shard, config_hash(cfg),
                                _shards.expected_ids(cfg.n_instances, cfg.shard_size, shard),
                                cfg.windows_per_instance)


def _watch_parent(parent: int, interval: float = 0.5) -> None:
    """Pool initializer: end this worker once its main process is gone. A main process killed
    outright (SIGKILL, the out-of-memory killer) cannot stop its pool, and a forked worker
    holds its own ends of the task pipes, so it would wait for the next task for ever; a shard
    half written is a temporary file that the next run writes anew."""
    import threading

    def watch():
        while os.getppid() == parent:
            time.sleep(interval)
        os._exit(1)

    threading.Thread(target=watch, name="watch-parent", daemon=True).start()


def _worker(args):
    cfg_yaml, shard, parts = args
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the main process handles interruption
    generate_shard(config_from_yaml(cfg_yaml), shard, Path(parts))
    return shard


# --------------------------------------------------------------------- executors
def warm_up(cfg) -> None:
    """Load what every shard needs once: h5py, the compiled kernel (numba reads its cache and
    its own registries on the first call, about 0.7 s) and the pair's cached tables, by a tiny
    simulation of the config's pair (its result is discarded)."""
    import h5py  # noqa: F401
    simulate_batch(build_pair(cfg), [{}], duration=2.0 / cfg.sample_rate,
                   sample_rate=cfg.sample_rate, transient=0.0, body=cfg.body,
                   outputs=cfg.channels, method=cfg.method)


def _start_method() -> str:
    """``fork`` on Linux: the workers inherit the warmed-up main process, so they start at once
    (a spawned worker spends about 1.5 s importing and loading the kernel before its first
    shard). ``spawn`` elsewhere, since forking is unsafe with some system libraries (macOS), and
    wherever the calling process runs other Python threads (a notebook kernel, a Dask client):
    a fork copies their locks in whatever state they are."""
    import threading
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return "fork"
    return "spawn"


# An executor computes and writes every shard in ``todo`` into ``parts`` (each one atomically,
# with its checksum) and calls ``done(shard)`` as each completes, in any order. This one uses the
# current process for one worker and a Pool otherwise (forked from the warmed-up main process on
# Linux, see _start_method); datagen.dask_executor is the other.
def map_shards_processes(cfg, todo, parts: Path, done) -> None:
    if cfg.workers == 1 or len(todo) <= 1:
        plain = prepare_config(cfg)
        for s in todo:
            generate_shard(plain, s, parts)
            done(s)
        return
    import multiprocessing as mp
    cfg_yaml = OmegaConf.to_yaml(cfg)
    method = _start_method()
    if method == "fork":
        warm_up(cfg)  # no HDF5 file is open in the main process here
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool
    # not multiprocessing.Pool: a worker killed there (out of memory, a signal) loses its task
    # and the run waits for it for ever; here the pool breaks and the run says so
    with ProcessPoolExecutor(max_workers=cfg.workers, mp_context=mp.get_context(method),
                             initializer=_watch_parent, initargs=(os.getpid(),)) as pool:
        futures = [pool.submit(_worker, (cfg_yaml, s, str(parts))) for s in todo]
        try:
            for future in as_completed(futures):
                done(future.result())
        except BrokenProcessPool:
            for future in futures:
                future.cancel()
            raise ParameterError(
                f"a worker process died (killed by a signal or for memory, workers="
                f"{cfg.workers}); the shards written so far are kept under {parts}: run the "
                "same command again to resume, with fewer workers if memory ran out") from None
        except BaseException:
            for future in futures:
                future.cancel()
            raise


def _existing_hash(out: Path):
    import h5py
    try:
        with h5py.File(out, "r") as f:
            return f.attrs.get("config_hash")
    except OSError:
        return None


def _check_out(value) -> Path:
    """``out``: a file name whose folder is (or can be made) a folder."""
    text = "" if value is None else str(value)
    if not text.strip():
        raise ParameterError("out must name the dataset file to write (out=PATH.h5), got an "
                             "empty path")
    out = Path(text)
    if out.is_dir():
        raise ParameterError(f"out={out} is a folder; give the dataset's file name")
    for folder in [out.parent, *out.parent.parents]:
        if folder.exists() and not folder.is_dir():
            raise ParameterError(f"out={out}: {folder} is a file, not a folder")
    return out


def _replaceable(out: Path, h: str, overwrite: bool):
    """Whether the run goes on with ``out`` in place: ``"complete"`` (the same config,
    readable), True (a gearsim dataset to replace with ``overwrite``); ParameterError for a
    file the project did not write, whatever ``overwrite`` says."""
    fmt = dataset_format(out)
    if fmt != FORMAT_NAME:
        raise ParameterError(f"out={out} exists and is not a gearsim dataset ("
                             f"{describe_format(fmt)}"
                             "): the project replaces only datasets it wrote, even with "
                             "overwrite=true; move it or choose another out")
    existing = _existing_hash(out)
    if isinstance(existing, bytes):
        existing = existing.decode(errors="replace")
    if existing == h and not overwrite:
        try:
            check_dataset(out)
        except DatasetError as exc:
            raise ParameterError(f"{out} was written for this config but does not read "
                                 f"back ({exc}); pass overwrite=true to generate it "
                                 "again") from None
        return "complete"
    if not overwrite:
        raise ParameterError(f"{out} exists with a different config (hash "
                             f"{excerpt(existing, 40)}, now {h}); pass overwrite=true to "
                             "replace it")
    return True


def run(cfg) -> dict:
    """Generate the dataset described by ``cfg`` (resumable); return a summary dict.

    Writes only ``out`` (atomically) and its shard folder ``<out>.parts/``; refuses, before
    anything is computed, a file at ``out`` or a folder at ``<out>.parts`` that the project
    did not write, and a request larger than the free space (the shards and the final file,
    uncompressed) or the memory (:func:`datagen.config.validate`). A full disk or a
    read-only folder is a :class:`gearsim._io.WriteError`; the complete shards stay for a
    resume, which checks every shard against its name before using it."""
    validate(cfg)
    out = _check_out(cfg.out)
    parts = _shards.parts_folder(out)
    h = config_hash(cfg)
    if out.exists():
        # kept until the new file replaces it (atomically, at the end): a run that fails or
        # is interrupted leaves the old dataset as it was
        if _replaceable(out, h, cfg.overwrite) == "complete":
            print(f"{out}: already complete for this config, nothing to do")
            return {"status": "complete", "out": str(out), "generated_shards": 0}
    old = _shards.check_parts_folder(parts)
    stale_shards = old is not None and old != h  # of another config: discarded below
    if stale_shards and not cfg.overwrite and any(parts.glob("shard_*.h5")):
        raise ParameterError(f"{parts} holds shards of another config; pass "
                             "overwrite=true to discard them")
    n_shards = math.ceil(cfg.n_instances / cfg.shard_size)
    n_last = cfg.n_instances - (n_shards - 1) * cfg.shard_size
    full = (n_shards - 1) * shard_bytes(cfg) + shard_bytes(cfg, n_last)  # every shard once
    freed = (sum(p.stat().st_size for p in parts.glob("shard_*.h5") if p.is_file())
             if stale_shards else 0)
    check_free_space(out, full, "the dataset", "the assembled file alone, uncompressed",
                     reclaimable=freed)
    reasons = {}
    if old == h:
        for s in range(n_shards):
            why = shard_problem(cfg, s, parts)
            if why is not None and why != "missing":
                reasons[s] = why
    todo = [s for s in range(n_shards)
            if old != h or s in reasons or not _shards.shard_path(parts, s).exists()]
    needed = full + sum(shard_bytes(cfg, n_last if s == n_shards - 1 else None) for s in todo)
    check_free_space(out, needed, "the dataset",
                     f"{len(todo)} shards to write and the assembled file, uncompressed",
                     reclaimable=freed)
    if stale_shards:  # nothing was refused: the other config's shards go now
        _shards.clear_parts(parts, keep_folder=True)
    _shards.mark_parts(parts, h)
    for stale in _shards.stale_temporaries(parts):
        stale.unlink(missing_ok=True)
    for s, why in reasons.items():
        print(f"{_shards.shard_path(parts, s)}: {why}; generated again", file=sys.stderr)
    resumed = n_shards - len(todo)
    if resumed:
        print(f"resuming: {resumed} of {n_shards} shards already complete", file=sys.stderr)
    announce_compiles()  # a line if this process compiles a kernel (the forked workers' too)
    # counted in this process as each shard completes, whichever process or Dask worker wrote
    # it: the workers print nothing. No tqdm monitor thread: a process with other threads is
    # not forked (_start_method), and the bar is refreshed at each shard anyway
    from tqdm import tqdm
    tqdm.monitor_interval = 0
    progress = tqdm(total=cfg.n_instances, initial=min(resumed * cfg.shard_size,
                                                       cfg.n_instances),
                    unit="instance", desc=out.name, disable=not cfg.progress, file=sys.stderr,
                    dynamic_ncols=True)
    t0 = time.perf_counter()

    def done(s):
        progress.update(min(cfg.shard_size, cfg.n_instances - s * cfg.shard_size))

    if cfg.executor == "dask":
        from .dask_executor import map_shards
    else:
        map_shards = map_shards_processes

    def kept():
        return len(list(parts.glob("shard_*.sha256")))

    try:
        with progress:
            map_shards(cfg, todo, parts, done)
    except KeyboardInterrupt:
        print(f"\ninterrupted: {kept()} of {n_shards} shards complete; run the same command "
              "again to resume", file=sys.stderr)
        raise SystemExit(130) from None
    except WriteError as exc:
        raise WriteError(f"{exc}; {kept()} of {n_shards} complete shards are kept under "
                         f"{parts}: make room and run the same command again to resume") \
            from None
    except OSError as exc:
        raise WriteError(f"writing shards failed: {describe_os_error(exc, parts)}; {kept()} "
                         f"of {n_shards} complete shards are kept under {parts}: run the same "
                         "command again to resume") from None
    except MemoryError:
        raise ParameterError(f"out of memory computing a shard of {cfg.shard_size} instances "
                             f"({cfg.workers} workers); {kept()} of {n_shards} complete "
                             f"shards are kept under {parts}: run again with fewer workers "
                             "or a smaller shard_size (a new config) to go on") from None
    wall = time.perf_counter() - t0
    try:
        _assemble(cfg, parts, n_shards, out)
    except WriteError as exc:
        raise WriteError(f"{exc}; the {n_shards} shards are kept under {parts}: make room "
                         "and run the same command again to assemble them") from None
    except OSError as exc:
        raise WriteError(f"writing {out} failed: {describe_os_error(exc, out)}; no partial "
                         f"file was left under that name, the shards are kept under {parts}") \
            from None
    if not cfg.keep_parts:
        try:
            left = _shards.clear_parts(parts)
        except OSError as exc:
            left = [describe_os_error(exc)]
        if left:
            print(f"note: {parts} is left in place: it holds what gearsim did not write "
                  f"({excerpt(left, 120)})", file=sys.stderr)
    generated = len(todo) * cfg.shard_size
    windows = min(generated, cfg.n_instances) * cfg.windows_per_instance
    rate = windows / wall if wall > 0 else float("nan")
    how = f"{cfg.workers} workers" if cfg.executor == "processes" else "dask executor"
    print(f"wrote {out}: {cfg.n_instances * cfg.windows_per_instance} windows from "
          f"{cfg.n_instances} instances; {windows} windows generated in {wall:.1f} s "
          f"({rate:.1f} windows/s, {how})")
    return {"status": "written", "out": str(out), "generated_shards": len(todo),
            "resumed_shards": resumed, "windows_per_second": rate, "wall_seconds": wall}
