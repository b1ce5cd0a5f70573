"""``python -m datagen.inspect FILE [--plot FIG.png] [--config]``: counts, config and example
windows of a dataset.

Prints the windows, channels and instances of ``FILE``, the windows per class of each label in
each split, and with ``--config`` the stored config; writes a figure of one example window per
fault type and its amplitude spectrum, up to the Nyquist frequency (``--plot``, default
``FILE.png`` beside the dataset). The figure's folder and format are checked before the file is
read, and the figure is written under a temporary name and renamed
(:func:`gearsim._io.atomic_write`), so an error (a full disk, a read-only folder) is one line
and leaves no partial figure.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from gearsim import ParameterError
from gearsim._io import atomic_write, error_line

from .schema import CLASS_NAMES, check_dataset, read_window

__all__ = ["summarise", "plot_examples", "main"]


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def summarise(path, info: dict | None = None) -> dict:
    """Counts of windows per class of each label, per split; the stored config and domain.

    ``info`` is :func:`datagen.schema.check_dataset`'s summary of ``path`` where the caller
    has it (the file is checked here otherwise)."""
    import h5py

    info = check_dataset(path) if info is None else info
    with h5py.File(path, "r") as f:
        split = f["labels/split"][()]
        units = [_text(u) for u in f.attrs.get("channel_units", [])]
        out = {"file": str(path), **info, "domain": _text(f.attrs.get("domain", "")),
               "config": _text(f.attrs.get("config", "")), "channel_units": units,
               "counts": {}}
        for key in ("fault_type", "severity", "location"):
            lab = f[f"labels/{key}"][()]
            names = CLASS_NAMES[key]
            out["counts"][key] = {
                s_name: {names[c]: int(np.sum((lab == c) & (split == s)))
                         for c in range(len(names))}
                for s, s_name in enumerate(CLASS_NAMES["split"])}
    return out


def check_figure_path(figure_path) -> Path:
    """The figure's path, if matplotlib can write its format into an existing folder;
    ParameterError naming ``--plot`` otherwise."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.backend_bases import FigureCanvasBase

    path = Path(figure_path)
    formats = FigureCanvasBase.get_supported_filetypes()
    suffix = path.suffix.lstrip(".").lower()
    if suffix not in formats:
        raise ParameterError(f"--plot {figure_path}: the file name must end in one of "
                             f"{', '.join('.' + k for k in sorted(formats))}")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ParameterError(f"--plot {figure_path}: no folder {folder}")
    if not os.access(folder, os.W_OK):
        raise ParameterError(f"--plot {figure_path}: the folder {folder} is not writable")
    return path


def plot_examples(path, figure_path, info: dict | None = None):
    """One example window per fault type (first channel, in its stored unit) and its
    amplitude spectrum up to the Nyquist frequency (Hz), written to ``figure_path``
    atomically. ``info`` as in :func:`summarise`."""
    import h5py
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gearsim.signals import amplitude_spectrum

    figure_path = check_figure_path(figure_path)
    info = check_dataset(path) if info is None else info
    with h5py.File(path, "r") as f:
        fs = float(f.attrs["sample_rate"])
        ft = f["labels/fault_type"][()]
        units = [_text(u) for u in f.attrs.get("channel_units", [])]
        channel = info["channels"][0]
        unit = units[0] if units else "?"
        names = CLASS_NAMES["fault_type"]
        fig, axes = plt.subplots(len(names), 2, figsize=(10, 2.2 * len(names)), squeeze=False)
        for c, (ax0, ax1) in enumerate(axes):
            idx = np.flatnonzero(ft == c)
            ax0.set_title(f"{names[c]}: {idx.size} windows", fontsize=9)
            ax0.set_ylabel(f"{channel} ({unit})", fontsize=8)
            ax0.set_xlabel("time (s)", fontsize=8)
            ax1.set_xlabel("frequency (Hz)", fontsize=8)
            ax1.set_ylabel(f"amplitude ({unit})", fontsize=8)
            if idx.size == 0:
                continue
            x = read_window(f["signals"], int(idx[0]), path)[0]
            t = np.arange(x.size) / fs
            ax0.plot(t, x, lw=0.5)
            fr, a = amplitude_spectrum(x, fs, zero_pad=2)
            ax1.semilogy(fr, a, lw=0.5)
            ax1.set_xlim(0, fs / 2)
        fig.tight_layout()
    try:
        with atomic_write(figure_path, what="--plot") as fh:
            fig.savefig(fh, dpi=110, format=figure_path.suffix.lstrip(".").lower())
    finally:
        plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m datagen.inspect",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("file")
    parser.add_argument("--plot", help="figure of example windows (default FILE.png)")
    parser.add_argument("--config", action="store_true", help="also print the stored config")
    args = parser.parse_args(argv)
    figure = args.plot or f"{args.file}.png"
    try:
        if args.plot:  # a figure asked for is checked first; the default one beside the file
            check_figure_path(figure)
        info = check_dataset(args.file)
        check_figure_path(figure)
        s = summarise(args.file, info)
        print(f"{s['file']}: {s['windows']} windows x {len(s['channels'])} channel(s) "
              f"({', '.join(s['channels'])}) x {s['samples']} samples at "
              f"{s['sample_rate']:g} Hz from {s['instances']} instances, domain {s['domain']}"
              f", schema {info.get('schema_version')}"
              + (", with reference records (/twin, /reference)" if info.get("reference")
                 else ""))
        for key, per_split in s["counts"].items():
            print(f"{key}:")
            for split, counts in per_split.items():
                print(f"  {split:5s} " + "  ".join(f"{k}={v}" for k, v in counts.items()))
        if args.config:
            print(s["config"])
        plot_examples(args.file, figure, info)
        print(f"wrote {figure}")
    except (ParameterError, OSError, MemoryError) as exc:
        print(f"error: {error_line(exc)}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
