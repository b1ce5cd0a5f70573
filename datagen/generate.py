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
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

import gearsim
from gearsim import ParameterError
from gearsim.dynamics import simulate_batch

from .acquisition import acquire, noise_at_speed
from .config import validate
from .sampling import batch_key, build_pair, grid_steps, sample_instance, speed_bands
from .schema import (CHANNEL_UNITS, CLASS_NAMES, FORMAT_NAME, LIBVER, SCHEMA_VERSION,
                     DatasetError, check_dataset, create_dataset, write_attributes_digest)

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


def _sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).resolve().parent, timeout=5)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


# ------------------------------------------------------------------------- shards
def _quantise(x, bits, headroom):
    full = headroom * np.max(np.abs(x)) if np.any(x) else 1.0
    step = 2 * full / 2 ** bits
    return np.clip(np.round(x / step) * step, -full, full - step)


def generate_shard(cfg, shard: int, parts: Path) -> Path:
    """Compute shard ``shard`` and write it atomically to ``parts``; return its path."""
    cfg = prepare_config(cfg)
    return write_shard(cfg, shard, compute_shard(cfg, shard), parts)


def _fsync_replace(tmp: Path, final: Path) -> None:
    """Flush ``tmp`` to disk, then give it its final name (atomic on one filesystem)."""
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, final)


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


def reference_table(insts, indices) -> dict:
    """The reference records' columns: instance_id, their operating point and window start."""
    out = {"instance_id": np.array(indices, dtype=np.int64),
           "initial_angle": np.array([it["reference"]["initial_angle"] for it in insts]),
           "window_start": np.array([it["reference"]["window_start"] for it in insts],
                                    dtype=np.int64)}
    for key in insts[0]["reference"]["table"]:
        out[key] = np.array([it["reference"]["table"][key] for it in insts], dtype=float)
    return out


def simulate_cases(cfg, pair, cases) -> list:
    """Records of ``cases`` (instance, configuration): one batch per integration grid (the
    speed band of the configuration's operating point), body model and number of housing
    modes, so that a record does not depend on its batch; each record a dict of the config's
    channels (noise-free)."""
    record = int(round(cfg.record_duration * cfg.sample_rate))
    edges = speed_bands(cfg)
    groups = {}
    for j, (it, c) in enumerate(cases):
        groups.setdefault(batch_key(cfg, edges, it, c["operating"]), []).append(j)
    out = [None] * len(cases)
    for (band, body, *_), members in groups.items():
        res = simulate_batch(
            pair, [cases[j][1] for j in members], duration=record / cfg.sample_rate,
            sample_rate=cfg.sample_rate, transient=cfg.transient, body=body,
            grid_speed_range=band, outputs=cfg.channels,
            steps_per_mesh=grid_steps(cfg, pair, body, band))
        for row, j in enumerate(members):
            out[j] = {name: res[name][row] for name in cfg.channels}
    return out


def _windows(cfg, it, rec, noise_seed, starts, dest, sigma=None, speed_ratio=1.0):
    """Cut the windows at ``starts`` of one record into ``dest`` (windows, channels,
    samples), through the measurement chain (noise at the instance's SNR, or of
    standard deviation ``sigma``; the ADC); returns the noise's standard deviation."""
    rng = np.random.default_rng(noise_seed)
    S = cfg.window_samples
    used = 0.0
    for c, name in enumerate(cfg.channels):
        x = rec[name]
        if name == "housing_acceleration":
            noise = it.get("noise")
            if noise is not None and speed_ratio != 1.0:
                noise = noise_at_speed(noise, speed_ratio)
            if it["snr_db"] is not None:
                x, used = acquire(x, it["snr_db"], noise, cfg.sample_rate, rng, sigma=sigma)
            if cfg.domain.adc_bits is not None:
                x = _quantise(x, int(cfg.domain.adc_bits), it["adc_headroom"])
        elif name == "pinion_angle":  # an absolute shaft encoder: the angle in [0, 2 pi)
            x = np.mod(x, 2 * np.pi)
        for w, start in enumerate(starts):
            dest[w, c] = x[start:start + S]
    return used


#: the storage of /signals, in shards and the final file alike: one window a chunk, byte
#: shuffle, gzip level 4 and a Fletcher-32 checksum (datagen.schema.create_dataset). The
#: workers compress; the assembly copies the compressed chunks as they are
SIGNAL_STORAGE = {"compression": "gzip", "compression_opts": 4, "shuffle": True}


def _signals_dataset(f, shape, data=None, name="signals"):
    """``/signals`` (or the windows ``name``) of ``shape`` (windows, channels, samples) with
    :data:`SIGNAL_STORAGE`."""
    return create_dataset(f, name, data, shape=shape, dtype=np.float32,
                          chunks=(1, *shape[1:]), **SIGNAL_STORAGE)


def _same_storage(a, b) -> bool:
    """Whether two /signals datasets store their chunks alike (their bytes can be copied)."""
    return (a.chunks == b.chunks and a.dtype == b.dtype and a.compression == b.compression
            and a.compression_opts == b.compression_opts and a.shuffle == b.shuffle
            and a.fletcher32 == b.fletcher32 and a.scaleoffset == b.scaleoffset)


def write_shard(cfg, shard: int, data: dict, parts: Path) -> Path:
    """Write the arrays of :func:`compute_shard` as ``parts/shard_NNNNN.h5``, atomically.

    The file is written under a temporary name unique to this host and process, fsynced and
    renamed; its SHA-256 sidecar is written (also by rename) only after that, so a writer killed at
    any point leaves no valid-looking shard. Writing the same shard twice is harmless.
    """
    import h5py

    parts = Path(parts)
    final = parts / f"shard_{shard:05d}.h5"
    tag = f"{socket.gethostname()}-{os.getpid()}"
    tmp = parts / f".shard_{shard:05d}.h5.tmp{tag}"
    try:
        with h5py.File(tmp, "w", libver=LIBVER) as f:
            _signals_dataset(f, data["signals"].shape, data["signals"])
            for key, v in data["labels"].items():
                create_dataset(f, f"labels/{key}", v)
            for key, v in data["instances"].items():
                create_dataset(f, f"instances/{key}", v)
            create_dataset(f, "instances/faults", np.array(data["faults"], dtype=object))
            write_reference_records(f, data)
            f.attrs["config_hash"] = config_hash(cfg)
            f.attrs["shard"] = shard
        _fsync_replace(tmp, final)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    side = parts / f".shard_{shard:05d}.sha256.tmp{tag}"
    side.write_text(_sha256(final))
    os.replace(side, final.with_suffix(".sha256"))
    return final


def write_reference_records(f, data) -> None:
    """The reference records of :func:`compute_shard`'s ``data`` into an open shard or final
    file: ``/twin/signals`` (row by row the windows of ``/signals``: the healthy twin) and
    ``/reference/signals`` with its columns (one window per instance); nothing without them."""
    if "reference_signals" not in data:
        return
    _signals_dataset(f, data["twin_signals"].shape, data["twin_signals"], name="twin/signals")
    _signals_dataset(f, data["reference_signals"].shape, data["reference_signals"],
                     name="reference/signals")
    for key, v in data["reference"].items():
        create_dataset(f, f"reference/{key}", v)


def _assemble_reference_records(f, cfg, parts: Path, n_shards: int) -> None:
    """Copy the shards' reference records into the final file ``f`` (after /signals)."""
    import h5py

    if not cfg.reference.record:
        return
    W, S, C = cfg.windows_per_instance, cfg.window_samples, len(cfg.channels)
    twin = _signals_dataset(f, (cfg.n_instances * W, C, S), name="twin/signals")
    ref = _signals_dataset(f, (cfg.n_instances, C, S), name="reference/signals")
    rows = {"twin/signals": 0, "reference/signals": 0}
    columns = {}
    for shard in range(n_shards):
        with h5py.File(parts / f"shard_{shard:05d}.h5", "r") as p:
            if "reference" not in p or "twin" not in p:
                raise DatasetError(f"{parts}/shard_{shard:05d}.h5 has no reference records")
            for name, dest in (("twin/signals", twin), ("reference/signals", ref)):
                part = p[name]
                row = rows[name]
                if part.shape[1:] != (C, S) or row + part.shape[0] > dest.shape[0]:
                    raise DatasetError(f"{parts}/shard_{shard:05d}.h5 holds /{name} of shape "
                                       f"{part.shape}, expected (..., {C}, {S})")
                if _same_storage(part, dest):
                    for i in range(part.shape[0]):
                        mask, chunk = part.id.read_direct_chunk((i, 0, 0))
                        dest.id.write_direct_chunk((row + i, 0, 0), chunk, mask)
                else:
                    dest[row:row + part.shape[0]] = part[()]
                rows[name] = row + part.shape[0]
            for key in p["reference"]:
                if key != "signals":
                    columns.setdefault(key, []).append(p[f"reference/{key}"][()])
    if rows["twin/signals"] != twin.shape[0] or rows["reference/signals"] != ref.shape[0]:
        raise DatasetError(f"assembled {rows} reference rows, expected {twin.shape[0]} and "
                           f"{ref.shape[0]}")
    for key, v in columns.items():
        create_dataset(f, f"reference/{key}", np.concatenate(v))


def _fault_dict(f):
    import dataclasses
    d = {"type": type(f).__name__.lower()}
    for fld in dataclasses.fields(f):
        v = getattr(f, fld.name)
        d[fld.name] = v.tolist() if isinstance(v, np.ndarray) else v
    return d


def _shard_valid(path: Path) -> bool:
    side = path.with_suffix(".sha256")
    if not path.exists() or not side.exists():
        return False
    try:
        return side.read_text().strip() == _sha256(path)
    except OSError:
        return False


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
                   outputs=cfg.channels)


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


# ---------------------------------------------------------------------- assembly
def _assemble(cfg, parts: Path, n_shards: int, out: Path):
    import h5py

    tmp = out.with_name(f".{out.name}.tmp{os.getpid()}")
    W, S, C = cfg.windows_per_instance, cfg.window_samples, len(cfg.channels)
    n_windows = cfg.n_instances * W
    try:
        with h5py.File(tmp, "w", libver=LIBVER) as f:
            sig = _signals_dataset(f, (n_windows, C, S))
            row, tables = 0, {}
            label_parts = {k: [] for k in ("fault_type", "severity", "location", "split",
                                           "instance_id")}
            for shard in range(n_shards):
                with h5py.File(parts / f"shard_{shard:05d}.h5", "r") as p:
                    if p.attrs.get("config_hash") != config_hash(cfg):
                        raise DatasetError(f"{parts}/shard_{shard:05d}.h5 belongs to another "
                                           "config")
                    part = p["signals"]
                    if part.shape[1:] != (C, S) or row + part.shape[0] > n_windows:
                        raise DatasetError(f"{parts}/shard_{shard:05d}.h5 holds /signals of "
                                           f"shape {part.shape}, expected (..., {C}, {S})")
                    if _same_storage(part, sig):  # the compressed chunks, byte for byte
                        for i in range(part.shape[0]):
                            mask, chunk = part.id.read_direct_chunk((i, 0, 0))
                            sig.id.write_direct_chunk((row + i, 0, 0), chunk, mask)
                    else:  # a shard stored otherwise (from an earlier version): recompressed
                        sig[row:row + part.shape[0]] = part[()]
                    row += part.shape[0]
                    for k in label_parts:
                        label_parts[k].append(p[f"labels/{k}"][()])
                    for k in p["instances"]:
                        tables.setdefault(k, []).append(p[f"instances/{k}"][()])
            if row != n_windows:
                raise DatasetError(f"assembled {row} windows, expected {n_windows}")
            for k, v in label_parts.items():
                d = create_dataset(f, f"labels/{k}", np.concatenate(v))
                if k in CLASS_NAMES:
                    d.attrs["class_names"] = list(CLASS_NAMES[k])
            for k, v in tables.items():
                create_dataset(f, f"instances/{k}", np.concatenate(v))
            _assemble_reference_records(f, cfg, parts, n_shards)
            f.attrs["format"] = FORMAT_NAME
            f.attrs["schema_version"] = SCHEMA_VERSION
            f.attrs["package_version"] = gearsim.__version__
            f.attrs["git_commit"] = _git_commit()
            f.attrs["config"] = OmegaConf.to_yaml(cfg)
            f.attrs["config_hash"] = config_hash(cfg)
            f.attrs["sample_rate"] = float(cfg.sample_rate)
            f.attrs["channel_names"] = list(cfg.channels)
            f.attrs["channel_units"] = [CHANNEL_UNITS[c] for c in cfg.channels]
            f.attrs["domain"] = str(cfg.domain.name)
            f.attrs["reference"] = bool(cfg.reference.record)
            f.attrs["severity_definition"] = str(cfg.scenario.severity_definition)
            write_attributes_digest(f)
        _fsync_replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _existing_hash(out: Path):
    import h5py
    try:
        with h5py.File(out, "r") as f:
            return f.attrs.get("config_hash")
    except OSError:
        return None


# --------------------------------------------------------------------------- run
class _Progress:
    def __init__(self, total, enabled):
        self.total, self.enabled, self.done, self.t0 = total, enabled, 0, time.perf_counter()

    def update(self, n):
        self.done += n
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        rate = self.done / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        bar = "#" * int(30 * self.done / max(self.total, 1))
        print(f"\r[{bar:<30}] {self.done}/{self.total} instances  {rate:.1f} inst/s  "
              f"ETA {eta:.0f} s", end="", file=sys.stderr, flush=True)


def run(cfg) -> dict:
    """Generate the dataset described by ``cfg`` (resumable); return a summary dict."""
    validate(cfg)
    out = Path(cfg.out)
    parts = out.with_name(out.name + ".parts")
    h = config_hash(cfg)
    if out.exists():
        existing = _existing_hash(out)
        if existing == h and not cfg.overwrite:
            try:
                check_dataset(out)
            except DatasetError as exc:
                raise ParameterError(f"{out} was written for this config but does not read "
                                     f"back ({exc}); pass overwrite=true to generate it "
                                     "again") from None
            print(f"{out}: already complete for this config, nothing to do")
            return {"status": "complete", "out": str(out), "generated_shards": 0}
        if not cfg.overwrite:
            raise ParameterError(f"{out} exists with a different config (hash {existing}, now "
                                 f"{h}); pass overwrite=true to replace it")
        # kept until the new file replaces it (atomically, at the end): a run that fails or
        # is interrupted leaves the old dataset as it was
    if parts.exists():
        marker = parts / "config_hash"
        old = marker.read_text().strip() if marker.exists() else None
        if old != h:
            # a folder without a shard (a run that stopped before its first) holds no work
            if not cfg.overwrite and any(parts.glob("shard_*.h5")):
                raise ParameterError(f"{parts} holds shards of another config; pass "
                                     "overwrite=true to discard them")
            shutil.rmtree(parts)
    parts.mkdir(parents=True, exist_ok=True)
    (parts / "config_hash").write_text(h)
    for stale in parts.glob(".*tmp*"):
        stale.unlink(missing_ok=True)
    n_shards = math.ceil(cfg.n_instances / cfg.shard_size)
    todo = [s for s in range(n_shards) if not _shard_valid(parts / f"shard_{s:05d}.h5")]
    resumed = n_shards - len(todo)
    if resumed:
        print(f"resuming: {resumed} of {n_shards} shards already complete", file=sys.stderr)
    progress = _Progress(cfg.n_instances, cfg.progress)
    progress.update(resumed * cfg.shard_size if resumed else 0)
    t0 = time.perf_counter()

    def done(s):
        progress.update(min(cfg.shard_size, cfg.n_instances - s * cfg.shard_size))

    if cfg.executor == "dask":
        from .dask_executor import map_shards
    else:
        map_shards = map_shards_processes
    try:
        map_shards(cfg, todo, parts, done)
    except KeyboardInterrupt:
        print(f"\ninterrupted: {len(list(parts.glob('shard_*.sha256')))} of {n_shards} shards "
              "complete; run the same command again to resume", file=sys.stderr)
        raise SystemExit(130) from None
    except OSError as exc:
        raise ParameterError(f"writing shards under {parts} failed: {exc.strerror or exc}; "
                             "nothing was written under the final name") from None
    wall = time.perf_counter() - t0
    try:
        _assemble(cfg, parts, n_shards, out)
    except OSError as exc:
        raise ParameterError(f"writing {out} failed: {exc.strerror or exc}; no partial file was "
                             "left under that name") from None
    if not cfg.keep_parts:
        shutil.rmtree(parts, ignore_errors=True)
    generated = len(todo) * cfg.shard_size
    windows = min(generated, cfg.n_instances) * cfg.windows_per_instance
    rate = windows / wall if wall > 0 else float("nan")
    if cfg.progress:
        print(file=sys.stderr)
    how = f"{cfg.workers} workers" if cfg.executor == "processes" else "dask executor"
    print(f"wrote {out}: {cfg.n_instances * cfg.windows_per_instance} windows from "
          f"{cfg.n_instances} instances; {windows} windows generated in {wall:.1f} s "
          f"({rate:.1f} windows/s, {how})")
    return {"status": "written", "out": str(out), "generated_shards": len(todo),
            "resumed_shards": resumed, "windows_per_second": rate, "wall_seconds": wall}
