"""``python -m datagen.ingest --out FILE --labels LABELS.csv --sample-rate HZ [--window N]
[--channels housing_acceleration,pinion_angle] [--variable NAME]``.

Turns recordings from a real rig plus their labels into the dataset schema (docs/dataset.md), so
they are evaluated like generated data (``python -m train.evaluate``). ``LABELS.csv`` has a header
and the columns ``file, fault_type, severity, location`` and optionally ``split`` (default test)
and ``rpm``; ``file`` is relative to the labels file. Each recording becomes one instance. A
healthy recording has severity 0 and location none, a faulty one neither. ``--channels`` names
the recordings' channels in their order (default: one ``housing_acceleration``); a
``pinion_angle`` channel is checked to be an encoder's angle in rad wrapped to [0, 2 pi),
turning at the row's rpm if one is given. An existing ``--out``
is replaced only with ``--overwrite``; the file is written under a temporary name and renamed,
so an error or an interruption (SIGINT, SIGTERM) leaves nothing under the final name.
"""

from __future__ import annotations

import argparse
import csv
import signal
import sys
from pathlib import Path

import numpy as np

import gearsim
from gearsim import ParameterError
from gearsim._io import error_line
from gearsim._validation import check_integer, check_output_file, check_positive

from .config import FAULT_TYPES, LOCATIONS, SPLITS
from .h5output import H5Output
from .recordings import recording_windows
from .schema import (CHANNEL_UNITS, CLASS_NAMES, FORMAT_NAME, SCHEMA_VERSION, create_dataset,
                     dataset_format, describe_format,
                     write_attributes_digest)

__all__ = ["ingest", "main"]


def _label(row, key, names, line):
    value = (row.get(key) or "").strip()
    if value not in names:
        raise ParameterError(f"labels line {line}: {key} must be one of {', '.join(names)}, "
                             f"got {value!r}")
    return names.index(value)


def _read_labels(labels: Path) -> list:
    """The rows of the labels file as dicts (a BOM and spaces after the commas are allowed)."""
    if not labels.is_file():
        raise ParameterError(f"--labels {labels}: no such file")
    try:
        with open(labels, newline="", encoding="utf-8-sig") as fh:
            reader = csv.DictReader(fh, skipinitialspace=True)
            reader.fieldnames = [h.strip() for h in (reader.fieldnames or [])]
            rows = list(reader)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise ParameterError(f"--labels {labels}: not a CSV text file ({exc})") from None
    if not rows:
        raise ParameterError(f"{labels}: no recordings listed")
    for col in ("file", "fault_type", "severity", "location"):
        if col not in reader.fieldnames:
            raise ParameterError(f"{labels}: missing column {col!r}")
    for i, row in enumerate(rows):
        if None in row or any(row.get(c) is None for c in ("file", "fault_type", "severity",
                                                            "location")):
            raise ParameterError(f"labels line {i + 2}: not the {len(reader.fieldnames)} "
                                 f"fields of the header ({', '.join(reader.fieldnames)})")
    return rows


def _channels(channels) -> list:
    """``--channels``: names of the recordings' channels, each one of the schema's once."""
    if channels is None:
        return ["housing_acceleration"]
    names = [c.strip() for c in (channels.split(",") if isinstance(channels, str)
                                 else channels)]
    unknown = [c for c in names if c not in CHANNEL_UNITS]
    if unknown or len(set(names)) != len(names) or not names:
        raise ParameterError(f"--channels must name each channel once, from "
                             f"{', '.join(CHANNEL_UNITS)}; got {','.join(names)!r}")
    return names


def _check_out(out, overwrite: bool) -> Path:
    """``--out``: a file in an existing folder; an existing one is replaced only with
    ``overwrite`` and only when it is a gearsim dataset (never a file the project did not
    write)."""
    if out is None or not str(out).strip():
        raise ParameterError("--out must name the dataset file to write, got an empty path")
    out = check_output_file("--out", out)
    if out.exists() or out.is_symlink():
        if not overwrite:
            raise ParameterError(f"--out {out} exists; pass --overwrite to replace it")
        fmt = dataset_format(out)
        if fmt != FORMAT_NAME:
            raise ParameterError(
                f"--out {out} exists and is not a gearsim dataset ("
                f"{describe_format(fmt)}): "
                "the project replaces only datasets it wrote, even with --overwrite; move it "
                "or choose another --out")
    return out


def ingest(out, labels, sample_rate: float, window: int = 4096, hop: int | None = None,
           channels=None, variable: str | None = None, overwrite: bool = False) -> dict:
    """Write the dataset; return counts. Nothing is left under ``out`` on error.

    ``sample_rate`` (Hz) is the recordings' (a WAV file's own rate must agree); ``window`` and
    ``hop`` (samples) cut each recording into windows; ``channels`` names the recordings'
    channels in order (a list or a comma-separated string; default one
    ``housing_acceleration``), ``variable`` the signal's variable in MATLAB files;
    ``overwrite`` allows replacing ``out``. A recording that cannot be read or cut, has a
    constant channel, an encoder channel that is not a wrapped angle in rad at the row's rpm,
    or values beyond float32 is an error naming its labels line.
    """
    sample_rate = check_positive("sample_rate", sample_rate)
    window = check_integer("window", window, minimum=1)
    hop = None if hop is None else check_integer("hop", hop, minimum=1)
    names = _channels(channels)
    out = _check_out(out, overwrite)
    labels = Path(labels)
    rows = _read_labels(labels)
    sig, lab, speeds = [], {k: [] for k in ("fault_type", "severity", "location", "split",
                                            "instance_id")}, []
    n_channels = len(names)
    for i, row in enumerate(rows):
        line = i + 2
        rpm = (row.get("rpm") or "").strip()
        if rpm:
            try:
                rpm = float(rpm)
            except ValueError:
                raise ParameterError(f"labels line {line}: rpm must be a number, got "
                                     f"{rpm!r}") from None
            rpm = check_positive(f"labels line {line}: rpm", rpm)
        try:
            w, rpm = _windows(labels.parent / row["file"], sample_rate, window, hop, names,
                              variable, rpm or None)
        except ParameterError as exc:
            raise ParameterError(f"labels line {line}: {exc}") from None
        sig.append(w)
        codes = {"fault_type": _label(row, "fault_type", FAULT_TYPES, line),
                 "severity": _label(row, "severity", ("0", "1", "2", "3"), line),
                 "location": _label(row, "location", LOCATIONS, line),
                 "split": _label({**row, "split": row.get("split") or "test"}, "split",
                                 SPLITS, line)}
        healthy = codes["fault_type"] == FAULT_TYPES.index("healthy")
        if healthy != (codes["severity"] == 0) or healthy != (codes["location"] ==
                                                              LOCATIONS.index("none")):
            raise ParameterError(
                f"labels line {line}: fault_type {row['fault_type'].strip()}, severity "
                f"{row['severity'].strip()} and location {row['location'].strip()} contradict "
                "each other (healthy has severity 0 and location none, a fault neither)")
        for k, v in codes.items():
            lab[k].append(np.full(w.shape[0], v, dtype=np.int8))
        lab["instance_id"].append(np.full(w.shape[0], i, dtype=np.int64))
        speeds.append(np.nan if rpm is None else rpm)
    signals = np.concatenate(sig)
    with H5Output(out, what="--out", expected_size=signals.nbytes + (1 << 16)) as output:
        f = output.file
        create_dataset(f, "signals", signals, chunks=(1, n_channels, window),
                       compression="gzip", compression_opts=4)
        for k, v in lab.items():
            d = create_dataset(f, f"labels/{k}", np.concatenate(v))
            if k in CLASS_NAMES:
                d.attrs["class_names"] = list(CLASS_NAMES[k])
        create_dataset(f, "instances/instance_id", np.arange(len(rows)))
        create_dataset(f, "instances/speed_rpm", np.array(speeds))
        create_dataset(f, "instances/file", np.array([r["file"] for r in rows], dtype=object))
        f.attrs.update({"format": FORMAT_NAME, "schema_version": SCHEMA_VERSION,
                        "package_version": gearsim.__version__, "sample_rate": sample_rate,
                        "channel_names": names,
                        "channel_units": [CHANNEL_UNITS[c] for c in names],
                        "domain": "recorded", "reference": False,
                        "config": f"ingested from {labels}"})
        write_attributes_digest(f)
    return {"recordings": len(rows), "windows": int(signals.shape[0])}


def _windows(path, sample_rate, window, hop, names, variable, rpm):
    """One recording's windows (windows, channels, window) in float32, checked
    (:func:`datagen.recordings.recording_windows`), and its speed (rpm: the row's, else the
    encoder's, else None)."""
    w, speed = recording_windows(path, sample_rate, window, names, hop, variable, rpm,
                                 expected_by="--channels names")
    with np.errstate(over="ignore"):
        w32 = w.astype(np.float32)
    if not np.all(np.isfinite(w32)):
        raise ParameterError(f"input {path}: values up to {np.abs(w).max():.3g} exceed float32 "
                             f"(largest {np.finfo(np.float32).max:.3g}; check the units)")
    return w32, speed


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m datagen.ingest", description=__doc__)
    p.add_argument("--out", required=True)
    p.add_argument("--labels", required=True)
    p.add_argument("--sample-rate", type=float, required=True)
    p.add_argument("--window", type=int, default=4096)
    p.add_argument("--hop", type=int, default=None)
    p.add_argument("--channels", default=None,
                   help="the recordings' channels in order, comma-separated, from "
                   f"{', '.join(CHANNEL_UNITS)} (default: housing_acceleration)")
    p.add_argument("--variable", default=None,
                   help="the signal's variable in MATLAB files with several arrays")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    a = p.parse_args(argv)
    # SIGTERM as an exception, so the temporary file is removed as on any other error
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        r = ingest(a.out, a.labels, a.sample_rate, a.window, a.hop, channels=a.channels,
                   variable=a.variable, overwrite=a.overwrite)
    except (ParameterError, OSError, MemoryError) as exc:
        print(f"error: {error_line(exc)}", file=sys.stderr)
        return 2
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(f"wrote {a.out}: {r['windows']} windows from {r['recordings']} recordings")
    return 0


def _terminate(signum, frame):
    raise SystemExit(128 + signum)


if __name__ == "__main__":
    sys.exit(main())
