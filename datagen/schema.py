"""The dataset file format (see docs/dataset.md) and its checker.

Readers call :func:`check_dataset` (or :func:`open_dataset`), which raises
:class:`DatasetError` naming the HDF5 path for a foreign, corrupt or incomplete file.

Integrity: every file the package writes (:data:`LIBVER`, :func:`create_dataset`,
:func:`write_attributes_digest`) carries checksums on all its bytes that hold information:
the HDF5 1.10 formats checksum the metadata (superblock, object headers, chunk indexes),
every dataset has a Fletcher-32 checksum per chunk (text as fixed-length UTF-8, which the
filter takes), and the attributes, whose text lies in HDF5's global heap without a
checksum, have their SHA-256 digest in the dataset ``/attributes_sha256``.
A flipped bit (any single-bit error, and almost every longer one) is then an error when the
part that holds it is read, not a wrong value:
:func:`check_dataset` reads the metadata and every table except ``/signals``, and
:func:`read_window` turns a damaged chunk of ``/signals`` into a :class:`DatasetError`.
Files written before (no chunk checksums) are still read; for them a flipped bit in an
uncompressed table can pass unseen.
"""

from __future__ import annotations

import math
import os

import numpy as np

from gearsim import ParameterError

from .config import CHANNEL_UNITS, FAULT_TYPES, LOCATIONS, SPLITS

__all__ = ["SCHEMA_VERSION", "READABLE_VERSIONS", "WINDOW_DATASETS", "FORMAT_NAME", "DatasetError", "check_dataset", "open_dataset",
           "read_window", "create_dataset", "attributes_digest", "write_attributes_digest",
           "LIBVER", "LABELS", "CLASS_NAMES", "dataset_format", "describe_format", "stored_config",
           "MAX_CONFIG_BYTES"]

SCHEMA_VERSION = 2
READABLE_VERSIONS = (1, 2)
"""Schema versions this reader reads: version 1 (no reference records; severity levels of
size ranges, ``scenario=sizes``) reads as version 2 without references (docs/dataset.md)."""
FORMAT_NAME = "gearsim-dataset"
WINDOW_DATASETS = ("signals", "twin/signals", "reference/signals")
"""The datasets of windows (checked by their first and last chunk, not read whole)."""
LABELS = ("fault_type", "severity", "location", "instance_id", "split")
CLASS_NAMES = {"fault_type": FAULT_TYPES, "severity": ("0", "1", "2", "3"),
               "location": LOCATIONS, "split": SPLITS}


#: ``h5py.File(..., libver=LIBVER)`` for every file written: the 1.10 file formats, whose
#: metadata is checksummed (readable by HDF5 1.10 and later)
LIBVER = ("v110", "v110")


class DatasetError(ParameterError):
    """A file is not a valid gearsim dataset (foreign, corrupt, truncated or of another version)."""


#: the largest stored ``config`` text read (bytes; a generator's config is about 3 kB)
MAX_CONFIG_BYTES = 1 << 18


def describe_format(fmt) -> str:
    """What :func:`dataset_format` found, in words (for a refusal)."""
    from gearsim._validation import excerpt
    if fmt is None:
        return "not an HDF5 file"
    if fmt == "":
        return "an HDF5 file without a /format attribute"
    return f"an HDF5 file of format {excerpt(fmt, 40)}"


def dataset_format(path):
    """The ``/format`` attribute of the HDF5 file at ``path`` as text, ``""`` for an HDF5
    file without one, None for a file that is not HDF5 (or cannot be read): how the project
    tells its own datasets (:data:`FORMAT_NAME`) from files it must not replace."""
    import h5py

    try:
        if not h5py.is_hdf5(path):
            return None
        with h5py.File(path, "r") as f:
            fmt = f.attrs.get("format", "")
    except (OSError, RuntimeError, ValueError, TypeError):
        return None
    if isinstance(fmt, bytes):
        fmt = fmt.decode(errors="replace")
    return fmt if isinstance(fmt, str) else repr(fmt)


def create_dataset(group, name, data=None, **kwargs):
    """``group.create_dataset`` with a Fletcher-32 checksum on every chunk.

    Text (an object or str array) is stored as fixed-length UTF-8 bytes, since HDF5 cannot
    filter variable-length data; readers get ``bytes`` either way and decode them.
    """
    if data is not None:
        data = np.asarray(data)
        if data.dtype.kind in "OUS":
            import h5py
            enc = []
            for v in data.ravel():
                if not isinstance(v, (str, bytes)):
                    raise TypeError(f"{name}: a text dataset holds str or bytes, got "
                                    f"{type(v).__name__}")
                enc.append(v.encode() if isinstance(v, str) else v)
            width = max((len(b) for b in enc), default=1) or 1
            data = np.array(enc, dtype=h5py.string_dtype("utf-8", width)).reshape(data.shape)
    return group.create_dataset(name, data=data, fletcher32=True, **kwargs)


DIGEST = "attributes_sha256"


def _plain(value):
    """An attribute's value as JSON-able Python (bytes as hex, floats by repr: exact)."""
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return _plain(value.item())
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, bytes):
        return "0x" + value.hex()
    if isinstance(value, float):
        return repr(value)
    return value


def attributes_digest(f) -> str:
    """SHA-256 (hex) of every attribute of every object of an open file, as read back."""
    import hashlib
    import json

    objects = [("/", f)]
    f.visititems(lambda name, obj: objects.append((name, obj)) if name != DIGEST else None)
    items = [[name, key, _plain(obj.attrs[key])] for name, obj in objects
             for key in sorted(obj.attrs)]
    return hashlib.sha256(json.dumps(items, sort_keys=True).encode()).hexdigest()


def write_attributes_digest(f) -> None:
    """Store :func:`attributes_digest` as ``/attributes_sha256`` (replacing one there): the
    last write of a file, and what signs an intended edit of its attributes (open the file
    with ``h5py.File(path, "r+", libver=LIBVER)``, so that the new digest's object header is
    checksummed too)."""
    if DIGEST in f:
        del f[DIGEST]
    create_dataset(f, DIGEST, np.array([attributes_digest(f).encode()]))


def read_window(signals, j: int, path) -> np.ndarray:
    """Window ``j`` of an open ``/signals`` (channels, samples); a damaged chunk (its
    checksum or its compression fails) is a :class:`DatasetError` naming the file."""
    try:
        return signals[j]
    except (OSError, RuntimeError, ValueError) as exc:
        raise DatasetError(f"{path}: window {j} of /signals cannot be read ({exc})") from None


def open_dataset(path):
    """Open a dataset read-only after checking it; returns an ``h5py.File``."""
    check_dataset(path)
    import h5py
    return h5py.File(path, "r")


def check_dataset(path) -> dict:
    """Validate the file against the schema; return a summary dict (counts, attributes).

    Reads every attribute and every dataset except ``/signals`` (of which the first and last
    window), so that a damaged or truncated file fails here, as a :class:`DatasetError`,
    rather than later in a reader.
    """
    import h5py

    if not os.path.exists(path):
        raise DatasetError(f"{path}: no such file")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise DatasetError(f"{path}: not a readable HDF5 file ({exc})") from None
    try:
        with f:
            return _check_open(f, path, h5py)
    except DatasetError:
        raise
    except (OSError, RuntimeError, KeyError, ValueError, TypeError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path}: damaged HDF5 file ({type(exc).__name__}: {exc})") from None


def _read_everything_but_signals(f, path, h5py):
    """Read all attributes and all datasets but /signals: each checksum is verified on read;
    a failure names the dataset or attribute."""
    def read_attributes(name, obj):
        for key in obj.attrs:
            try:
                obj.attrs[key]
            except (OSError, RuntimeError, ValueError, TypeError) as exc:
                raise DatasetError(f"{path}: attribute {key!r} of /{name.lstrip('/')} cannot "
                                   f"be read ({exc})") from None

    def visit(name, obj):
        read_attributes(name, obj)
        if isinstance(obj, h5py.Dataset) and name not in WINDOW_DATASETS:
            try:
                obj[()]
            except (OSError, RuntimeError, ValueError) as exc:
                raise DatasetError(f"{path}: /{name} cannot be read ({exc})") from None
    read_attributes("/", f)
    f.visititems(visit)


def _check_digest(f, path, h5py) -> None:
    """The attributes against ``/attributes_sha256``, where the file has one (files written
    before it have none)."""
    if DIGEST not in f:
        return
    try:
        stored = f[DIGEST][()].tolist()
        now = attributes_digest(f)
    except (OSError, RuntimeError, ValueError, TypeError) as exc:
        raise DatasetError(f"{path}: /{DIGEST} or an attribute cannot be read ({exc})") from None
    if stored != [now.encode()]:
        raise DatasetError(f"{path}: damaged HDF5 file (its attributes do not match their "
                           f"SHA-256 digest in /{DIGEST}; if they were edited on purpose, "
                           "datagen.schema.write_attributes_digest signs the edit)")


def _check_instances_agree(f, path, n: int) -> None:
    """Every window's instance is a row of /instances, and the windows of one instance carry
    one split and one fault type, severity and location (datagen draws them per instance)."""
    ids = f["labels/instance_id"][()]
    known = f["instances/instance_id"][()]
    unique, counts = np.unique(known, return_counts=True)
    if unique.size != known.size:
        twice = unique[counts > 1]
        raise DatasetError(f"{path}: /instances/instance_id names {twice.size} instance(s) "
                           f"more than once (e.g. {int(twice[0])}, {int(counts.max())} "
                           "times): shards that overlap")
    if not n:
        return
    without = ~np.isin(known, ids)
    if without.any():
        raise DatasetError(f"{path}: {int(without.sum())} instance(s) of /instances have no "
                           f"window (e.g. {int(known[without][0])})")
    missing = ~np.isin(ids, known)
    if missing.any():
        raise DatasetError(f"{path}: /labels/instance_id holds {int(missing.sum())} window(s) "
                           f"of instances not in /instances/instance_id (e.g. "
                           f"{int(ids[missing][0])})")
    order = np.argsort(ids, kind="stable")
    first = np.r_[True, ids[order][1:] != ids[order][:-1]]  # each instance's first window
    group = np.cumsum(first) - 1
    for name in ("split", "fault_type", "severity", "location"):
        codes = f[f"labels/{name}"][()][order]
        lead = codes[first][group]  # each window's instance's first code
        bad = codes != lead
        if bad.any():
            raise DatasetError(f"{path}: instance {int(ids[order][bad][0])} has windows of "
                               f"several /labels/{name} codes ({int(lead[bad][0])} and "
                               f"{int(codes[bad][0])}); the windows of one instance share "
                               "their labels and split")


def _check_stored_config(f, path) -> None:
    """The ``config`` attribute, where there is one, is text within the bounds of
    :func:`gearsim._yaml.check_yaml` when it reads as YAML (the generator's config; an
    ingested file's is a sentence): a reader parses it, and a document of nested aliases
    would take memory without bound there."""
    from gearsim._yaml import check_yaml

    text = f.attrs.get("config")
    if text is None:
        return
    if isinstance(text, bytes):
        text = text.decode("utf-8", errors="replace")
    if not isinstance(text, str):
        raise DatasetError(f"{path}: /config must be text, got {type(text).__name__}")
    if len(text) > MAX_CONFIG_BYTES:
        raise DatasetError(f"{path}: /config is {len(text)} characters, more than the "
                           f"{MAX_CONFIG_BYTES} a stored config may hold")
    try:  # text that is not YAML is no generator config (readers take it as none)
        check_yaml(text, what=f"{path}: /config", max_bytes=MAX_CONFIG_BYTES, invalid_ok=True)
    except ParameterError as exc:
        raise DatasetError(str(exc)) from None


def stored_config(path):
    """The generator's config stored in the dataset at ``path``, as an OmegaConf
    ``DictConfig``, or None for a file without one (an ingested recording's ``config`` says
    where it came from); :class:`DatasetError` for a stored text beyond the bounds of
    :func:`gearsim._yaml.check_yaml` (it is checked before OmegaConf reads it)."""
    import h5py
    from omegaconf import DictConfig, OmegaConf

    try:
        with h5py.File(path, "r") as f:
            text = f.attrs.get("config")
            if text is None:
                return None
            _check_stored_config(f, path)
    except DatasetError:
        raise
    except (OSError, RuntimeError, ValueError, TypeError) as exc:
        raise DatasetError(f"{path}: not a readable HDF5 file ({exc})") from None
    if isinstance(text, bytes):
        text = text.decode("utf-8", errors="replace")
    try:
        parsed = OmegaConf.create(str(text))
    except Exception:  # noqa: BLE001 - text that is not YAML is no generator config
        return None
    if not isinstance(parsed, DictConfig) or "pair" not in parsed:
        return None
    return parsed


def _check_open(f, path, h5py) -> dict:
    """The checks of :func:`check_dataset` on the open file."""
    _check_digest(f, path, h5py)  # first: a damaged /format is damage, not a foreign file
    fmt = f.attrs.get("format")
    if fmt != FORMAT_NAME:
        raise DatasetError(f"{path}: attribute /format is {fmt!r}, not {FORMAT_NAME!r} "
                           "(a foreign HDF5 file)")
    try:
        version = int(f.attrs.get("schema_version", -1))
    except (TypeError, ValueError):
        version = f.attrs.get("schema_version")
    if version not in READABLE_VERSIONS:
        raise DatasetError(f"{path}: /schema_version is {version}, this reader reads "
                           f"{', '.join(map(str, READABLE_VERSIONS))}")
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
    if n:  # touch the first and last chunk: a truncated file fails here
        read_window(sig, 0, path)
        read_window(sig, n - 1, path)
    _read_everything_but_signals(f, path, h5py)
    if "instances" not in f or "instance_id" not in f["instances"]:
        raise DatasetError(f"{path}: missing /instances/instance_id")
    n_instances = f["instances/instance_id"].shape[0]
    for key, table in f["instances"].items():
        if not isinstance(table, h5py.Dataset) or table.ndim < 1 or table.shape[0] != n_instances:
            raise DatasetError(f"{path}: /instances/{key} must hold one row per instance "
                               f"({n_instances}), got "
                               + (str(table.shape) if isinstance(table, h5py.Dataset)
                                  else "a group"))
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
    _check_instances_agree(f, path, n)
    if sig.chunks is not None and n:  # a window never written reads back as zeros
        per = [math.ceil(a / c) for a, c in zip(sig.shape, sig.chunks)]
        expected, stored = math.prod(per), sig.id.get_num_chunks()
        if stored < expected:
            raise DatasetError(f"{path}: /signals has {stored} of its {expected} chunks: "
                               "windows that were never written (an interrupted or damaged "
                               "file)")
    try:
        rate = float(f.attrs["sample_rate"])
    except (KeyError, TypeError, ValueError):
        raise DatasetError(f"{path}: /sample_rate must be a number of Hz, got "
                           f"{f.attrs.get('sample_rate')!r}") from None
    if not (np.isfinite(rate) and rate > 0):
        raise DatasetError(f"{path}: /sample_rate must be > 0 Hz, got {rate!r}")
    reference = _check_references(f, path, h5py, version, sig, n_instances)
    digest = f.attrs.get("config_hash")  # generated files: what the data was drawn from
    if digest is not None:  # a generated file holds its instances 0 .. n-1, once each
        known = f["instances/instance_id"][()]
        if not np.array_equal(np.sort(known), np.arange(known.size)):
            gap = np.setdiff1d(np.arange(known.size), known)
            raise DatasetError(f"{path}: /instances/instance_id should be the instances 0 to "
                               f"{known.size - 1} of the generator; "
                               + (f"{gap.size} are missing (e.g. {int(gap[0])})" if gap.size
                                  else "it holds others"))
    _check_stored_config(f, path)
    return {"windows": n, "channels": names, "samples": sig.shape[2],
            "sample_rate": rate,
            "instances": int(n_instances), "schema_version": version, "reference": reference,
            "config_hash": None if digest is None else
            (digest.decode() if isinstance(digest, bytes) else str(digest))}


def _check_windows(f, path, name, shape):
    """``/name``: float32 windows of ``shape``, its first and last chunk readable and every
    chunk written."""
    import h5py
    if name not in f or not isinstance(f[name], h5py.Dataset):
        raise DatasetError(f"{path}: missing dataset /{name}")
    d = f[name]
    if d.dtype != np.float32 or d.shape != shape:
        raise DatasetError(f"{path}: /{name} must be float32 of shape {shape}, got {d.dtype} "
                           f"{d.shape}")
    if shape[0]:
        read_window(d, 0, path)
        read_window(d, shape[0] - 1, path)
        if d.chunks is not None:
            per = [math.ceil(a / c) for a, c in zip(d.shape, d.chunks)]
            if d.id.get_num_chunks() < math.prod(per):
                raise DatasetError(f"{path}: /{name} has windows that were never written")


def _check_references(f, path, h5py, version, sig, n_instances) -> bool:
    """The reference records of a version-2 file that says it has them (``/reference`` attr):
    ``/twin/signals`` of /signals' shape, ``/reference/signals`` one window per instance and
    ``/reference/instance_id`` the instances of ``/instances``. Returns whether it has them."""
    if version < 2:
        return False
    if "reference" not in f.attrs:
        raise DatasetError(f"{path}: a schema-2 file needs the attribute /reference "
                           "(whether it holds reference records)")
    if not bool(f.attrs["reference"]):
        return False
    _check_windows(f, path, "twin/signals", sig.shape)
    _check_windows(f, path, "reference/signals", (n_instances, *sig.shape[1:]))
    if "reference/instance_id" not in f:
        raise DatasetError(f"{path}: missing dataset /reference/instance_id")
    ids = f["reference/instance_id"][()]
    if not np.array_equal(ids, f["instances/instance_id"][()]):
        raise DatasetError(f"{path}: /reference/instance_id does not list the instances of "
                           "/instances/instance_id in their order")
    for key, table in f["reference"].items():
        if key != "signals" and (not isinstance(table, h5py.Dataset)
                                 or table.shape[:1] != (n_instances,)):
            raise DatasetError(f"{path}: /reference/{key} must hold one row per instance "
                               f"({n_instances})")
    return True
