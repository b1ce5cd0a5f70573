"""What a training run writes for a person to read: ``report.md`` (the evaluation sets'
metrics, the feature baseline, the quality targets and the breakdowns), the confusion-matrix
and SNR figures, and every window's predictions as CSV."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from datagen.schema import CLASS_NAMES
from gearsim._io import atomic_write

from .checks import _monitored_tasks
from .data import TASKS


def _report(out_dir: Path, metrics: dict, evals: dict, cfg):
    """``report.md`` of a training run: what was trained, the table of the evaluation sets
    (``evals``, name -> (path, split)), the feature baseline, the quality targets, the figures
    and the breakdowns by SNR, fault size and arrangement."""
    lines = _summary_lines(metrics, evals, cfg)
    lines += _baseline_lines(metrics)
    lines += _target_lines(metrics, evals, cfg)
    lines += _calibration_lines(metrics, evals)
    lines += [""]
    for name, (p, split) in evals.items():
        lines.append(f"![confusion {name}](confusion_{Path(p).stem}_{_figure_split(name, split)}"
                     ".png)")
    lines += _snr_lines(metrics, evals)
    lines += _size_lines(metrics, evals)
    lines += _arrangement_lines(metrics, evals)
    with atomic_write(out_dir / "report.md", "w", what="report.md", own=written_by_train) as fh:
        fh.write("\n".join(lines) + "\n")


def _figure_split(name: str, split: str) -> str:
    """The split part of an evaluation's figure names (``train.metrics.evaluate`` adds
    ``_reference`` for the evaluations against reference records)."""
    return f"{split}_reference" if name.endswith("+reference") else split


def _calibration_lines(metrics: dict, evals: dict) -> list:
    """Each set's expected calibration error per task, with the validation split's
    temperatures and without them, and its share of windows out of the training data's
    ranges."""
    rows = [(name, metrics[name]) for name in evals if "calibration" in metrics.get(name, {})]
    if not rows:
        return []
    lines = ["", "Calibration (expected calibration error over 15 bins of the top probability; "
             "temperatures fitted on the validation split, `train/calibration.py`) and the "
             "windows flagged out of the training data's ranges (`train/ood.py`):", "",
             "| evaluation set | " + " | ".join(f"{t} ECE (uncalibrated)" for t in TASKS)
             + " | out of distribution |", "|---|" + "---|" * (len(TASKS) + 1)]
    for name, m in rows:
        cal = m["calibration"]
        ood = m.get("out_of_distribution")
        lines.append(f"| {name} | " + " | ".join(
            f"{cal[t]['ece']:.3f} ({cal[t]['ece_uncalibrated']:.3f})" for t in TASKS)
            + f" | {'' if ood is None else f'{ood:.1%}'} |")
    return lines


def _summary_lines(metrics: dict, evals: dict, cfg) -> list:
    """The report's title, what was trained on what, and each evaluation set's metrics beside
    the feature baseline's."""
    lines = ["# Training report", "", f"Model `{cfg.model._target_}`, data `{cfg.data.path}`, "
             f"seed {cfg.seed}; best epoch {metrics['best_epoch']} ({_monitor_words(cfg)})"
             + (f"; trained on a random {metrics['train_windows']} of the training split's "
                f"{metrics['train_split_windows']} windows (data.train_windows)"
                if OmegaConf.select(cfg, "data.train_windows", default=None) is not None
                else "") + ".", "",
             "| evaluation set | fault type acc. | fault type macro-F1 | severity macro-F1 | "
             "location acc. | feature baseline: fault type acc. | severity macro-F1 |",
             "|---|---|---|---|---|---|---|"]
    base = metrics.get("baseline_fault_type_accuracy", {})
    base_severity = metrics.get("baseline_severity_macro_f1", {})
    for name in evals:
        m = metrics[name]
        lines.append(f"| {name} | {m['fault_type']['accuracy']:.3f} | "
                     f"{m['fault_type']['macro_f1']:.3f} | {m['severity']['macro_f1']:.3f} | "
                     f"{m['location']['accuracy']:.3f} | "
                     + (f"{base[name]:.3f} | {base_severity[name]:.3f} |" if name in base
                        else "not run (baseline=false) | |"))
    return lines


def _baseline_lines(metrics: dict) -> list:
    """What the feature baseline read (none where it did not run)."""
    if "baseline_features" not in metrics:
        return []
    averaged = any(".pinion.fm4" in n for n in metrics["baseline_features"])
    lines = ["", f"Feature baseline: a random forest per task on "
             f"{len(metrics['baseline_features'])} condition indicators of "
             "`gearsim.signals` per window (RMS, kurtosis, crest factor and 16 log band "
             "energies of each vibration channel"
             + ("; FM0, FM4, NA4, M6A, M8A and the energy ratio of the pinion's and the "
                "gear's synchronous averages" if averaged else "")
             + "; `train/baseline.py`)."]
    missing = {k: v for k, v in metrics.get("baseline_windows_without_averages", {}).items()
               if v}
    if averaged and missing:
        lines += ["", "Windows whose synchronous averages the baseline could not take (less "
                  "than a revolution, or an encoder that stalls), their indicators 0: "
                  + ", ".join(f"{k} {v}" for k, v in missing.items()) + "."]
    return lines


def _snr_lines(metrics: dict, evals: dict) -> list:
    """Each set's fault-type accuracy by severity and SNR band, and its figure."""
    lines = []
    for name, (p, split) in evals.items():
        by = metrics[name].get("by_snr")
        if not by:
            continue
        lines += ["", f"Fault-type accuracy on `{name}` by severity and SNR band (windows; "
                  "share called healthy):", "",
                  "| severity | " + " | ".join(f"{a:g}-{b:g} dB" for a, b in
                                               zip(by["band_edges_db"][:-1],
                                                   by["band_edges_db"][1:])) + " |",
                  "|---|" + "---|" * (len(by["band_edges_db"]) - 1)]
        for sev in CLASS_NAMES["severity"]:
            cells = {tuple(r["snr_db"]): r for r in by["rows"] if r["severity"] == sev}
            if not cells:
                continue
            row = []
            for a, b in zip(by["band_edges_db"][:-1], by["band_edges_db"][1:]):
                r = cells.get((a, b))
                row.append("" if r is None else f"{r['fault_type_accuracy']:.2f} "
                           f"({r['windows']}; {r['called_healthy']:.2f})")
            lines.append(f"| {sev} | " + " | ".join(row) + " |")
        lines += ["", f"![by SNR {name}](by_snr_{Path(p).stem}_{_figure_split(name, split)}.png)"]
    return lines


def _size_lines(metrics: dict, evals: dict) -> list:
    """The fault-size head's errors on each set that has them."""
    lines = []
    for name in evals:
        sizes = metrics[name].get("fault_size")
        if not sizes:
            continue
        lines += ["", f"Fault sizes estimated on `{name}` (the windows with that kind of fault; "
                  "m, the spall width as a share of the face width):", "",
                  "| size | windows | mean | mean absolute error | error of always the mean |",
                  "|---|---|---|---|---|"]
        for key, r in sizes.items():
            lines.append(f"| {key} | {r['windows']} | {r['mean']:.3g} | "
                         f"{r['mean_absolute_error']:.3g} | {r['error_of_the_mean']:.3g} |")
    return lines


def _arrangement_lines(metrics: dict, evals: dict) -> list:
    """Each set's fault type by where the faults sit, with the counts of each prediction."""
    lines = []
    for name in evals:
        by = metrics[name].get("by_arrangement")
        if not by or not by["rows"]:
            continue
        names = CLASS_NAMES["fault_type"]
        lines += ["", f"Fault type on `{name}` by where the faults sit (windows predicted as "
                  "each type):", "",
                  "| fault type | arrangement | windows | accuracy | " + " | ".join(names) + " |",
                  "|---|---|---|---|" + "---|" * len(names)]
        for r in by["rows"]:
            lines.append(f"| {r['fault_type']} | {r['arrangement']} | {r['windows']} | "
                         f"{r['fault_type_accuracy']:.2f} | "
                         + " | ".join(str(r["predicted"][c]) for c in names) + " |")
    return lines


def _monitor_words(cfg) -> str:
    """How the report says what chose the checkpoint."""
    tasks = _monitored_tasks(cfg)
    if len(tasks) == 1:
        return f"by the validation macro-F1 of {tasks[0]}"
    return f"by the mean of the validation macro-F1s of {' and '.join(tasks)}"


def _target_lines(metrics: dict, evals: dict, cfg) -> list:
    """report.md's section on the quality targets: each one, what was measured, met or not;
    a target whose set was not evaluated says so; and the CNN against the feature baseline on
    every set."""
    targets = OmegaConf.select(cfg, "targets", default=None)
    if targets is None:
        return []
    rows, missing = [], []
    base = metrics.get("baseline_fault_type_accuracy", {})
    sets = {"": "test", "shifted_": targets.get("shifted_set"),
            "heldout_": targets.get("heldout_set")}
    for prefix, name in sets.items():
        if name is None:
            continue
        for ref in ("", "reference_"):
            tasks = [("fault_type", "accuracy")] + ([("severity", "macro_f1")] if not prefix
                                                    else [])
            for task, what in tasks:
                key = f"{prefix}{ref}{task}_{'accuracy' if what == 'accuracy' else 'macro_f1'}"
                goal = targets.get(key)
                if goal is None:
                    continue
                label = (f"{name}{' + reference' if ref else ''}: {task.replace('_', ' ')} "
                         f"{what.replace('_', '-')} >= {goal:g}")
                set_name = f"{name}+reference" if ref else name
                if set_name not in metrics:
                    missing.append(label)
                    continue
                value = metrics[set_name][task][what]
                rows.append((label, value, value >= goal))
    for name in evals:
        if name in base and name in metrics:
            acc = metrics[name]["fault_type"]["accuracy"]
            rows.append((f"{name}: fault type ahead of the feature baseline ({base[name]:.3f})",
                         acc, acc > base[name]))
    lines = ["", "Against the project's quality targets (`targets` in the config):", "",
             "| target | measured | met |", "|---|---|---|"]
    lines += [f"| {name} | {value:.3f} | {'yes' if ok else '**no**'} |"
              for name, value, ok in rows]
    lines += [f"| {label} | not evaluated (no such set{' with reference records' if '+' in label else ''}) | |"
              for label in missing]
    if not all(ok for _, _, ok in rows):
        lines += [""] + [f"- {line}" for name in evals if name in metrics
                         for line in [fault_type_errors(name, metrics[name])] if line]
        lines += ["", "Where such losses come from and what was tried: `docs/results.md`."]
    return lines


def fault_type_errors(name: str, metrics: dict) -> str:
    """One sentence on where a set's fault-type errors lie, from its confusion matrix (rows
    true, columns predicted, in :data:`CLASS_NAMES` order) and, where recorded, its breakdown
    by severity and SNR: faulty windows called healthy (how many of level 1), a spall and a
    crack + spall taken for each other, a crack and a crack + spall, the rest; "" for none."""
    names = list(CLASS_NAMES["fault_type"])
    c = np.asarray(metrics.get("fault_type", {}).get("confusion", []))
    if c.shape != (len(names), len(names)):
        return ""
    h, crack, spall, both = (names.index(k) for k in ("healthy", "crack", "spall", "crack_spall"))
    errors = int(c.sum() - np.trace(c))
    if errors == 0:
        return f"On `{name}` no fault-type errors."

    def windows(k):
        return f"{k} window{'' if k == 1 else 's'}"

    called_healthy = int(c[[crack, spall, both], h].sum())
    parts = [f"{windows(called_healthy)} with a fault called healthy"]
    by = metrics.get("by_snr")
    if by and called_healthy:
        level1 = sum(r["called_healthy"] * r["windows"] for r in by["rows"]
                     if r["severity"] == "1")
        parts[0] += f" ({int(round(level1))} of them level 1)"
    pairs = (("a spall and a crack + spall taken for each other", spall, both),
             ("a crack and a crack + spall taken for each other", crack, both),
             ("a crack and a spall taken for each other", crack, spall))
    false_alarms = int(c[h, [crack, spall, both]].sum())
    if false_alarms:
        parts.append(f"{windows(false_alarms)} without a fault called faulty")
    for words, a, b in pairs:  # with the two above, every off-diagonal cell once
        k = int(c[a, b] + c[b, a])
        if k:
            parts.append(f"{windows(k)}: {words}")
    return (f"Of the {errors} fault-type errors on `{name}` ({errors / c.sum():.1%} of its "
            f"{int(c.sum())} windows): " + ", ".join(parts) + ".")


def written_by_train(path) -> bool:
    """Whether the file at ``path`` is one that training or evaluation writes, recognised by
    its content (for files written before their folder's list of them,
    :data:`gearsim._io.MANIFEST`): a gearsim checkpoint, a matplotlib PNG, the training
    report, a predictions CSV or a metrics JSON of this package. A file that is none of these
    is not replaced (:func:`gearsim._io.check_replaceable`)."""
    import json

    path = Path(path)
    with open(path, "rb") as fh:
        head = fh.read(1 << 12)
    if path.suffix == ".pt":
        from .checkpoint import is_checkpoint
        return is_checkpoint(path)
    if path.suffix == ".png":
        return head.startswith(b"\x89PNG\r\n\x1a\n") and b"Matplotlib" in head
    first = head.split(b"\n", 1)[0].strip()
    if path.name == "report.md":
        return first == b"# Training report"
    if path.suffix == ".csv":
        return first.startswith(b"window,instance_id,true_fault_type,")
    if path.suffix == ".json" and path.stat().st_size < 1 << 26:
        data = json.loads(path.read_text(encoding="utf-8"))
        return isinstance(data, dict) and ({"best_epoch", "history"} <= set(data)
                                           or {"checkpoint", "dataset", "split"} <= set(data))
    return False


def _save_figure(fig, path: Path) -> None:
    """A figure written whole or not at all (PNG unless the name says otherwise), closed;
    an existing file there is replaced only if the project wrote it."""
    import matplotlib.pyplot as plt
    try:
        with atomic_write(path, "wb", what="the figure", own=written_by_train) as fh:
            fig.savefig(fh, dpi=110, format=Path(path).suffix.lstrip(".").lower() or "png")
    finally:
        plt.close(fig)


def _plot_confusion(metrics: dict, path: Path, title: str):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(TASKS), figsize=(5 * len(TASKS), 4.2))
    for ax, t in zip(axes, TASKS):
        cm = np.array(metrics[t]["confusion"])
        # cividis: readable with any colour vision; each count white on the dark half of
        # the scale, black on the light half
        ax.imshow(cm, cmap="cividis", vmin=0, vmax=max(int(cm.max()), 1))
        names = CLASS_NAMES[t]
        ax.set_xticks(range(len(names)), names, rotation=45, ha="right", fontsize=7)
        ax.set_yticks(range(len(names)), names, fontsize=7)
        for i in range(cm.shape[0]):
            for j in range(cm.shape[1]):
                ax.text(j, i, str(cm[i, j]), ha="center", va="center", fontsize=7,
                        color="white" if cm[i, j] < 0.5 * cm.max() else "black")
        ax.set_title(f"{t}: acc {metrics[t]['accuracy']:.3f}", fontsize=9)
        ax.set_xlabel("predicted class (windows)")
        ax.set_ylabel("true class")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    _save_figure(fig, path)


def _plot_by_snr(by_snr: dict, path: Path, title: str):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for sev in CLASS_NAMES["severity"]:
        rows = [r for r in by_snr["rows"] if r["severity"] == sev]
        if rows:
            ax.plot([0.5 * sum(r["snr_db"]) for r in rows],
                    [r["fault_type_accuracy"] for r in rows], "o-", label=f"severity {sev}")
    ax.set_xlabel("SNR of the record, band centre (dB)")
    ax.set_ylabel("fault-type accuracy (fraction of windows)")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    _save_figure(fig, path)


def _write_predictions(path: Path, data_path, idx, pred, probs, truth) -> None:
    """One CSV row per window: its index in the dataset, its instance, and per task the true
    and the predicted class and the class probabilities (an ensemble's mean)."""
    import csv

    import h5py
    with h5py.File(data_path, "r") as f:
        instance = f["labels/instance_id"][()][idx]
    header = ["window", "instance_id"]
    for t in TASKS:
        header += [f"true_{t}", f"predicted_{t}"] + [f"p_{t}_{c}" for c in CLASS_NAMES[t]]
    with atomic_write(path, "w", what="the predictions", own=written_by_train) as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for j, (window, inst) in enumerate(zip(idx, instance)):
            row = [int(window), int(inst)]
            for t in TASKS:
                row += [CLASS_NAMES[t][truth[t][j]], CLASS_NAMES[t][pred[t][j]]]
                row += [f"{p:.6g}" for p in probs[t][j]]
            w.writerow(row)
