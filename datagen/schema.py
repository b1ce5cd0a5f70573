"""The dataset file format (see docs/dataset.md) and its checker.

Readers call :func:`check_dataset` (or :func:`open_dataset`), which raises
:class:`DatasetError` naming the HDF5 path for a foreign, corrupt or incomplete file.
"""

from __future__ import annotations

import os

import numpy as np

from gearsim import ParameterError

from .config import FAULT_TYPES, LOCATIONS, SPLITS

__all__ = ["SCHEMA_VERSION", "FORMAT_NAME", "DatasetError", "check_dataset", "open_dataset",
           "LABELS", "CLASS_NAMES"]

SCHEMA_VERSION = 1
FORMAT_NAME = "gearsim-dataset"
LABELS = ("fault_type", "severity", "location", "instance_id", "split")
CLASS_NAMES = {"fault_type": FAULT_TYPES, "severity": ("0", "1", "2", "3"),
               "location": LOCATIONS, "split": SPLITS}


class DatasetError(ParameterError):
    """A file is not a valid gearsim dataset (foreign, corrupt, truncated or of another version)."""


def open_dataset(path):
    """Open a dataset read-only after checking it; returns an ``h5py.File``."""
    check_dataset(path)
    import h5py
    return h5py.File(path, "r")


def check_dataset(path) -> dict:
    """Validate the file against the schema; return a summary dict (counts, attributes)."""
    import h5py

    if not os.path.exists(path):
        raise DatasetError(f"{path}: no such file")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise DatasetError(f"{path}: not a readable HDF5 file ({exc})") from None
    with f:
        fmt = f.attrs.get("format")
        if fmt != FORMAT_NAME:
            raise DatasetError(f"{path}: attribute /format is {fmt!r}, not {FORMAT_NAME!r} "
                               "(a foreign HDF5 file)")
        try:
            version = int(f.attrs.get("schema_version", -1))
        except (TypeError, ValueError):
            version = f.attrs.get("schema_version")
        if version != SCHEMA_VERSION:
            raise DatasetError(f"{path}: /schema_version is {version}, this reader reads "
                               f"{SCHEMA_VERSION}")
        if "signals" not in f:
            raise DatasetError(f"{path}: missing dataset /signals")
        sig = f["signals"]
        if not isinstance(sig, h5py.Dataset) or sig.ndim != 3 or sig.dtype != np.float32:
            raise DatasetError(f"{path}: /signals must be float32 (N, channels, samples), got "
                               + (f"{sig.dtype} {sig.shape}" if isinstance(sig, h5py.Dataset)
                                  else "a group"))
        n = sig.shape[0]
        for name in LABELS:
            key = f"labels/{name}"
            if key not in f:
                raise DatasetError(f"{path}: missing dataset /{key}")
            if not isinstance(f[key], h5py.Dataset) or not np.issubdtype(f[key].dtype,
                                                                          np.integer):
                raise DatasetError(f"{path}: /{key} must be a dataset of integer codes")
            if f[key].shape != (n,):
                raise DatasetError(f"{path}: /{key} has shape {f[key].shape}, expected ({n},)")
        raw = f.attrs.get("channel_names", [])
        if np.ndim(raw) != 1:
            raise DatasetError(f"{path}: /channel_names must be a list of names, got {raw!r}")
        names = [s.decode() if isinstance(s, bytes) else str(s) for s in raw]
        if len(names) != sig.shape[1]:
            raise DatasetError(f"{path}: /channel_names lists {len(names)} channels, /signals "
                               f"has {sig.shape[1]}")
        try:  # touch the first and last chunk: a truncated file fails here
            if n:
                sig[0]
                sig[n - 1]
        except (OSError, RuntimeError) as exc:
            raise DatasetError(f"{path}: /signals cannot be read ({exc})") from None
        if "instances" not in f or "instance_id" not in f["instances"]:
            raise DatasetError(f"{path}: missing /instances/instance_id")
        for name, classes in CLASS_NAMES.items():  # codes inside the schema's classes
            d = f[f"labels/{name}"]
            stored = d.attrs.get("class_names")
            if stored is not None and [c.decode() if isinstance(c, bytes) else str(c)
                                       for c in stored] != list(classes):
                raise DatasetError(f"{path}: /labels/{name} has the classes {list(stored)}, "
                                   f"the schema {list(classes)}")
            codes = d[()]
            if codes.size and (codes.min() < 0 or codes.max() >= len(classes)):
                raise DatasetError(f"{path}: /labels/{name} holds codes {int(codes.min())} to "
                                   f"{int(codes.max())}; the schema's are 0 to "
                                   f"{len(classes) - 1} ({', '.join(classes)})")
        try:
            rate = float(f.attrs["sample_rate"])
        except (KeyError, TypeError, ValueError):
            raise DatasetError(f"{path}: /sample_rate must be a number of Hz, got "
                               f"{f.attrs.get('sample_rate')!r}") from None
        if not (np.isfinite(rate) and rate > 0):
            raise DatasetError(f"{path}: /sample_rate must be > 0 Hz, got {rate!r}")
        return {"windows": n, "channels": names, "samples": sig.shape[2],
                "sample_rate": rate,
                "instances": int(f["instances/instance_id"].shape[0])}
