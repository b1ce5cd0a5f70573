"""Storing windows and assembling the final dataset from its shards.

The shards (``<out>.parts/shard_*.h5``, written by the workers) and the final file store
``/signals`` alike (:data:`SIGNAL_STORAGE`), so :func:`assemble` copies the compressed chunks
byte for byte; each shard is checked again against its name (shard number, config, instance
ids) as it is copied, and the file is written whole or not at all.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

import gearsim

from . import shards as _shards
from .h5output import H5Output
from .records import _assemble_reference_records
from .schema import (CHANNEL_UNITS, CLASS_NAMES, FORMAT_NAME, SCHEMA_VERSION, DatasetError,
                     create_dataset, write_attributes_digest)

__all__ = ["SIGNAL_STORAGE", "assemble"]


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


def _git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).resolve().parent, timeout=5)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


# ------------------------------------------------------------------------- shards
def assemble(cfg, parts: Path, n_shards: int, out: Path):
    """The final file from the shards, each checked again against its name (shard number,
    config, instance ids) as it is copied; written whole or not at all."""
    import h5py

    W, S, C = cfg.windows_per_instance, cfg.window_samples, len(cfg.channels)
    n_windows = cfg.n_instances * W
    from .generate import config_hash
    h = config_hash(cfg)
    size = sum(_shards.shard_path(parts, s).stat().st_size for s in range(n_shards))
    with H5Output(out, what="the dataset", expected_size=size) as output:
        f = output.file
        sig = _signals_dataset(f, (n_windows, C, S))
        row, tables = 0, {}
        label_parts = {k: [] for k in ("fault_type", "severity", "location", "split",
                                       "instance_id")}
        for shard in range(n_shards):
            path = _shards.shard_path(parts, shard)
            ids = _shards.expected_ids(cfg.n_instances, cfg.shard_size, shard)
            with h5py.File(path, "r") as p:
                held = p.attrs.get("shard")
                if p.attrs.get("config_hash") != h or held is None or int(held) != shard:
                    raise DatasetError(f"{path} holds shard {held} of the config "
                                       f"{p.attrs.get('config_hash')}, not shard {shard} of "
                                       f"{h}: run the same command again to regenerate it")
                part = p["signals"]
                if part.shape != (ids.size * W, C, S) or row + part.shape[0] > n_windows:
                    raise DatasetError(f"{path} holds /signals of shape {part.shape}, "
                                       f"expected ({ids.size * W}, {C}, {S})")
                if not np.array_equal(p["instances/instance_id"][()], ids):
                    raise DatasetError(f"{path} does not hold the instances {int(ids[0])} to "
                                       f"{int(ids[-1])}: run the same command again to "
                                       "regenerate it")
                if _same_storage(part, sig):  # the compressed chunks, byte for byte
                    for i in range(part.shape[0]):
                        mask, chunk = part.id.read_direct_chunk((i, 0, 0))
                        sig.id.write_direct_chunk((row + i, 0, 0), chunk, mask)
                else:  # a shard stored otherwise (from an earlier version): recompressed
                    sig[row:row + part.shape[0]] = part[()]
                output.check()  # a full disk stops the copy here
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
        output.check()
        f.attrs["format"] = FORMAT_NAME
        f.attrs["schema_version"] = SCHEMA_VERSION
        f.attrs["package_version"] = gearsim.__version__
        f.attrs["git_commit"] = _git_commit()
        f.attrs["config"] = OmegaConf.to_yaml(cfg)
        f.attrs["config_hash"] = h
        f.attrs["sample_rate"] = float(cfg.sample_rate)
        f.attrs["channel_names"] = list(cfg.channels)
        f.attrs["channel_units"] = [CHANNEL_UNITS[c] for c in cfg.channels]
        f.attrs["domain"] = str(cfg.domain.name)
        f.attrs["reference"] = bool(cfg.reference.record)
        f.attrs["severity_definition"] = str(cfg.scenario.severity_definition)
        write_attributes_digest(f)
