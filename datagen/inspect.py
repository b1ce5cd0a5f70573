"""``python -m datagen.inspect FILE [--plot FIG.png]``: counts, config and example windows."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from gearsim import ParameterError

from .schema import CLASS_NAMES, check_dataset, read_window

__all__ = ["summarise", "plot_examples", "main"]


def summarise(path) -> dict:
    """Counts of windows per class of each label, per split; the stored config."""
    import h5py

    info = check_dataset(path)
    with h5py.File(path, "r") as f:
        split = f["labels/split"][()]
        out = {"file": str(path), **info, "domain": str(f.attrs.get("domain", "")),
               "config": str(f.attrs.get("config", "")), "counts": {}}
        for key in ("fault_type", "severity", "location"):
            lab = f[f"labels/{key}"][()]
            names = CLASS_NAMES[key]
            out["counts"][key] = {
                s_name: {names[c]: int(np.sum((lab == c) & (split == s)))
                         for c in range(len(names))}
                for s, s_name in enumerate(CLASS_NAMES["split"])}
    return out


def plot_examples(path, figure_path):
    """One example window and its spectrum per fault type."""
    import h5py
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gearsim.signals import amplitude_spectrum

    check_dataset(path)
    with h5py.File(path, "r") as f:
        fs = float(f.attrs["sample_rate"])
        ft = f["labels/fault_type"][()]
        names = CLASS_NAMES["fault_type"]
        fig, axes = plt.subplots(len(names), 2, figsize=(10, 2.2 * len(names)), squeeze=False)
        for c, (ax0, ax1) in enumerate(axes):
            idx = np.flatnonzero(ft == c)
            ax0.set_title(f"{names[c]}: {idx.size} windows", fontsize=9)
            if idx.size == 0:
                continue
            x = read_window(f["signals"], int(idx[0]), path)[0]
            t = np.arange(x.size) / fs
            ax0.plot(t, x, lw=0.5)
            fr, a = amplitude_spectrum(x, fs, zero_pad=2)
            ax1.semilogy(fr, a, lw=0.5)
            ax1.set_xlim(0, min(fs / 2, 3000))
        axes[-1, 0].set_xlabel("time (s)")
        axes[-1, 1].set_xlabel("frequency (Hz)")
        fig.tight_layout()
        fig.savefig(figure_path, dpi=110)
        plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m datagen.inspect")
    parser.add_argument("file")
    parser.add_argument("--plot", help="figure of example windows (default FILE.png)")
    parser.add_argument("--config", action="store_true", help="also print the stored config")
    args = parser.parse_args(argv)
    try:
        s = summarise(args.file)
        print(f"{s['file']}: {s['windows']} windows x {len(s['channels'])} channel(s) x "
              f"{s['samples']} samples at {s['sample_rate']:g} Hz from {s['instances']} "
              f"instances, domain {s['domain']}")
        for key, per_split in s["counts"].items():
            print(f"{key}:")
            for split, counts in per_split.items():
                print(f"  {split:5s} " + "  ".join(f"{k}={v}" for k, v in counts.items()))
        if args.config:
            print(s["config"])
        plot_examples(args.file, args.plot or f"{args.file}.png")
        print(f"wrote {args.plot or args.file + '.png'}")
    except ParameterError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
