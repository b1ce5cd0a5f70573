"""Metrics of a checkpoint on a dataset (:func:`evaluate`): accuracy, macro-F1, precision,
recall and the confusion matrix per task, and the breakdowns by severity and SNR, by where the
faults sit and of the fault sizes estimated."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from datagen.schema import CLASS_NAMES, DatasetError, check_dataset
from gearsim import ParameterError
from gearsim._io import WriteError, describe_os_error

from .checkpoint import load_checkpoint, set_eval_turns
from .checks import ANGLE_CHANNELS, _device
from .data import (SIZE_TARGETS, TASKS, GearWindows, _batch_size, _loader, _to,
                   fault_size_targets, instance_column, pair_teeth, split_indices)
from .integrity import check_finite_outputs, check_inputs
from .datasets import _same_file, generation_seed
from .report import _plot_by_snr, _plot_confusion, _write_predictions


def _logits(model, loader, device, ood=None, where="the model", scales=None):
    """Every window's logits per task (and the fault-size head's outputs), the true labels
    and, with ``ood`` (``(channels, sample_rate, ranges)`` of :func:`train.ood.ood_flags`),
    each raw window's out-of-distribution reasons. The model's outputs must be finite
    (:func:`train.integrity.check_finite_outputs`: a broken model is an error naming
    ``where``, not a column of class 0). ``scales``, a list, gets each batch's window
    standard deviations and means per channel in normalised units."""
    model.eval()
    logits = {t: [] for t in TASKS}
    truth = {t: [] for t in TASKS}
    sizes, flags = [], []
    seen = 0
    with torch.no_grad():
        for x, y in loader:
            raw = x.get("signal") if isinstance(x, dict) else x
            if scales is not None and isinstance(raw, torch.Tensor):
                scales.append((raw.double().std(dim=-1, unbiased=False).numpy(),
                               raw.double().mean(dim=-1).numpy()))
            out = model(_to(x, device))
            check_finite_outputs(out, where, seen)
            seen += _batch_size(x)
            for t in TASKS:
                logits[t].append(out[t].float().cpu())
                truth[t].append(y[t])
            if "fault_size" in out:
                sizes.append(out["fault_size"].float().cpu())
            if ood is not None and raw is not None:
                from .ood import ood_flags
                flags += ood_flags(raw.numpy(), *ood)
    out = {t: torch.cat(logits[t]).numpy() for t in TASKS}
    if sizes:
        out["fault_size"] = torch.cat(sizes).numpy()
    return out, {t: torch.cat(truth[t]).numpy() for t in TASKS}, flags


def _predict(model, loader, device, temperature=None, where="the model"):
    """Predicted classes, class probabilities (the logits over the task's ``temperature``,
    a dict; 1 where not given) and the true labels of every window of ``loader``; the
    outputs must be finite (:func:`_logits`)."""
    from .calibration import softmax
    logits, truth, _ = _logits(model, loader, device, where=where)
    temperature = temperature or {}
    probs = {t: softmax(logits[t], temperature.get(t, 1.0)) for t in TASKS}
    if "fault_size" in logits:  # a model with the fault-size head: its estimates ride along
        probs["fault_size"] = logits["fault_size"]
    return {t: probs[t].argmax(1) for t in TASKS}, probs, truth


def _metrics(pred, truth) -> dict:
    from sklearn.metrics import accuracy_score, confusion_matrix, f1_score, precision_recall_fscore_support

    out = {}
    for t in TASKS:
        labels = list(range(len(CLASS_NAMES[t])))
        p, r, _, support = precision_recall_fscore_support(truth[t], pred[t], labels=labels,
                                                           zero_division=0)
        # the classes with windows or predictions (scikit-learn's default): a class that the
        # split lacks but the model predicts counts with its F1 of 0, and shows its precision
        present = (support > 0) | np.isin(labels, pred[t])
        out[t] = {
            "accuracy": float(accuracy_score(truth[t], pred[t])),
            "macro_f1": float(f1_score(truth[t], pred[t], labels=np.array(labels)[present],
                                       average="macro", zero_division=0)),
            "precision": {CLASS_NAMES[t][i]: float(p[i]) for i in labels if present[i]},
            "recall": {CLASS_NAMES[t][i]: float(r[i]) for i in labels if support[i] > 0},
            "confusion": confusion_matrix(truth[t], pred[t], labels=labels).tolist(),
        }
    return out


def evaluation_split(checkpoint, path, split="auto") -> str:
    """The split that :func:`evaluate` scores: ``split`` itself, or for ``"auto"`` ``"test"``
    where ``path`` is the training data of one of the checkpoints (the file, or one generated
    from the same config: the same ``config_hash``) and ``"all"`` for any other dataset."""
    if split != "auto":
        return split
    paths = [checkpoint] if isinstance(checkpoint, (str, Path)) else list(checkpoint)
    return _resolve_split(split, path, check_dataset(path), paths,
                          [load_checkpoint(c)[1] for c in paths])


def _trained_on(path, info, ck) -> bool:
    """Whether the dataset at ``path`` is the checkpoint's training data."""
    if info.get("config_hash") is not None and info["config_hash"] == ck.get("data_config_hash"):
        return True
    trained = OmegaConf.select(OmegaConf.create(ck["config"]), "data.path", default=None)
    return trained is not None and _same_file(path, trained)


def _resolve_split(split, path, info, paths, checkpoints) -> str:
    """``split`` with ``auto`` resolved (:func:`evaluation_split`); a warning where the
    windows asked for include some that a checkpoint was trained or validated on."""
    own = [c for c, ck in zip(paths, checkpoints) if _trained_on(path, info, ck)]
    if split == "auto":
        split = "test" if own else "all"
    seed = generation_seed(path)
    kin = [c for c, ck in zip(paths, checkpoints) if c not in own and seed is not None
           and ck.get("data_seed") == seed]
    if kin:
        warnings.warn(f"{path} was generated with seed {seed}, like the training data of "
                      f"{', '.join(map(str, kin))}: its instances have the faults, speeds and "
                      "loads of that file's (whatever the domain), and most of those were "
                      "trained on; a dataset of another seed measures generalisation",
                      stacklevel=3)
    if own and split in ("all", "train", "val"):
        warnings.warn(f"{path} is the training data of {', '.join(map(str, own))}: its "
                      f"{split!r} windows include ones it was trained or validated on, so "
                      "these metrics overstate it (data.split=test scores the held-out ones)",
                      stacklevel=3)
    return split


def evaluate(checkpoint, path, split="test", batch_size=64, out_dir=None,
             eval_turns=None, device="auto", reference="auto") -> dict:
    """Metrics of a checkpoint on a dataset split; with ``out_dir`` the figures and every
    window's predictions (``predictions_<dataset>_<split>.csv``) written there.

    ``checkpoint`` may be a sequence of checkpoints: an ensemble, whose class probabilities
    are the mean of the members' (each with its own normalisation statistics); the metrics
    are those of its most probable classes. Every member must read the dataset's windows.
    ``eval_turns`` (synchronous-average models only) overrides the checkpoint's number of
    turns of the averages whose logits are averaged (``SynchronousAverages.eval_turns``).
    ``device``: ``auto`` (CUDA when present, else the CPU), ``cpu``, ``cuda`` or ``cuda:N``.
    ``reference``: diagnose each window against its instance's healthy reference record
    (``/reference/signals``; ``True``), without (``False``), or ``"auto"``: with, where the
    checkpoints were trained with references and the dataset holds them.

    The class probabilities are the logits over the checkpoint's temperatures (fitted on its
    validation split after training, with or without references as evaluated; 1 for
    checkpoints without): ``calibration`` gives per task the expected calibration error with
    them and without (``ece``, ``ece_uncalibrated``). Where the checkpoint holds the training
    data's input ranges, ``out_of_distribution`` is the share of windows that :func:`train.ood.
    ood_flags` flags.
    """
    from .calibration import expected_calibration_error, softmax
    device = _device(device, "device")
    paths = [checkpoint] if isinstance(checkpoint, (str, Path)) else list(checkpoint)
    if not paths:
        raise ParameterError("checkpoint: give a path, or a non-empty list of paths")
    info = check_dataset(path)
    models = [load_checkpoint(c) for c in paths]
    split = _resolve_split(split, path, info, paths, [ck for _, ck in models])
    idx = split_indices(path, split)
    use_reference = _use_reference(reference, models, paths, info, path)
    summed, plain, truth = None, None, None  # the members' probabilities summed: the mean's argmax
    sizes = []  # the fault-size estimates of the members that have the head
    flags = None
    if out_dir is not None and Path(out_dir).exists() and not Path(out_dir).is_dir():
        raise ParameterError(f"out_dir={out_dir} is a file, not a directory")
    set_eval_turns([m for m, _ in models], eval_turns, paths)
    notes = []
    for c, (model, ck) in zip(paths, models):
        _check_reads(ck, c, info, path)
        ds = GearWindows(path, idx, ck["mean"], ck["std"], reference=use_reference)
        ranges = ck.get("input_ranges") if flags is None else None
        scales = []
        logits, truth, member_flags = _logits(
            model.to(device), _loader(ds, batch_size, False, 0, 0), device,
            (info["channels"], info["sample_rate"], ranges, ck) if ranges else None,
            f"checkpoint {c} on {path}", scales)
        if ranges:
            flags = member_flags
        std = np.asarray(ck["std"])[None, :]  # back in the signals' units
        raw_scales = np.concatenate([s for s, _ in scales]) * std
        means = np.concatenate([m for _, m in scales]) * std + np.asarray(ck["mean"])[None, :]
        angles = [i for i, n in enumerate(info["channels"]) if n in ANGLE_CHANNELS]
        notes += [f"{path} against checkpoint {c}: {w}" for w in
                  check_inputs(raw_scales, ck, f"{path} [{split}]", skip=angles, means=means)]
        temperature = ck.get("temperature_reference" if use_reference else "temperature") or {}
        probs = {t: softmax(logits[t], temperature.get(t, 1.0)) for t in TASKS}
        raw = {t: softmax(logits[t]) for t in TASKS}
        if "fault_size" in logits:
            sizes.append(fault_sizes_in_si(logits["fault_size"], ck))
        summed = probs if summed is None else {t: summed[t] + probs[t] for t in TASKS}
        plain = raw if plain is None else {t: plain[t] + raw[t] for t in TASKS}
    pred = {t: np.argmax(summed[t], axis=1) for t in TASKS}
    m = _metrics(pred, truth)
    k = len(paths)
    m["calibration"] = {t: {"ece": expected_calibration_error(summed[t] / k, truth[t]),
                            "ece_uncalibrated": expected_calibration_error(plain[t] / k,
                                                                           truth[t])}
                        for t in TASKS}
    m["reference"] = bool(use_reference)
    if flags is not None:
        m["out_of_distribution"] = float(np.mean([bool(f) for f in flags])) if flags else 0.0
    if sizes and instance_column(path, idx, "faults") is not None:
        target, scales = fault_size_targets(path, idx)
        m["fault_size"] = _size_errors(np.mean(sizes, axis=0), target * scales)
    snr = _window_snr(path, idx)
    if snr is not None:
        m["by_snr"] = _by_snr(pred, truth, snr)
    arrangement = _window_arrangements(path, idx)
    if arrangement is not None:
        m["by_arrangement"] = _by_arrangement(pred, truth, arrangement)
    for note in notes:
        warnings.warn(note, stacklevel=2)
    if notes:
        m["warnings"] = notes
    if out_dir is not None:
        _write_evaluation(Path(out_dir), m, path, split + ("_reference" if use_reference else ""),
                          idx, pred, {t: summed[t] / k for t in TASKS}, truth)
    return m


def _use_reference(reference, models, paths, info, path) -> bool:
    """Whether :func:`evaluate` diagnoses against the reference records (its ``reference``:
    ``"auto"``, ``True`` or ``False``); a ParameterError where it is asked to and a model
    cannot or the dataset has none."""
    if reference not in ("auto", True, False):
        raise ParameterError(f"reference must be auto, true or false, got {reference!r}")
    able = [getattr(m, "accepts_reference", False) and getattr(m, "reference", False)
            for m, _ in models]
    trained = [bool(ck.get("reference")) for _, ck in models]
    if reference == "auto":
        return bool(info.get("reference")) and all(a and t for a, t in zip(able, trained))
    if reference and not all(able):
        bad = [str(c) for c, a in zip(paths, able) if not a]
        raise ParameterError(f"reference=true: {', '.join(bad)} cannot compare with a reference "
                             "record (only model=tooth_cnn with model.reference=true can)")
    if reference and not info.get("reference"):
        raise ParameterError(f"reference=true: {path} holds no reference records (generate it "
                             "with reference.record=true)")
    return bool(reference)


def _check_reads(ck, checkpoint, info, path) -> None:
    """A DatasetError (a ParameterError for the classes) where the checkpoint ``ck`` (from
    the file ``checkpoint``) cannot read the windows of the dataset at ``path`` (``info``:
    :func:`datagen.schema.check_dataset`'s): their length, channels, sampling rate or the
    classes of the schema differ."""
    c = checkpoint
    if info["samples"] != ck["window_samples"] or len(info["channels"]) != ck["in_channels"]:
        raise DatasetError(f"{path}: windows of {info['samples']} samples x "
                           f"{len(info['channels'])} channels, the checkpoint {c} expects "
                           f"{ck['window_samples']} x {ck['in_channels']}")
    if ck.get("channel_names") and list(info["channels"]) != list(ck["channel_names"]):
        raise DatasetError(f"{path}: channels {', '.join(info['channels'])}, the checkpoint "
                           f"{c} was trained on {', '.join(ck['channel_names'])} (in this "
                           "order; datagen.ingest --channels names a recording's)")
    if abs(info["sample_rate"] - ck["sample_rate"]) > 1e-9 * ck["sample_rate"]:
        raise DatasetError(f"{path}: sampled at {info['sample_rate']:g} Hz, the checkpoint "
                           f"{c} was trained at {ck['sample_rate']:g} Hz")
    names = {t: list(ck["class_names"].get(t, ())) for t in TASKS}
    if names != {t: list(CLASS_NAMES[t]) for t in TASKS}:
        raise ParameterError(f"checkpoint {c} has the classes {names}, this code's dataset "
                             f"schema {dict((t, list(CLASS_NAMES[t])) for t in TASKS)}")


def _write_evaluation(out_dir: Path, m: dict, path, split, idx, pred, probs, truth) -> None:
    """An evaluation's files in ``out_dir``: every window's predictions and probabilities
    (CSV), the confusion matrices and, where the dataset has SNRs, the accuracy by SNR
    (figures)."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WriteError(f"cannot make out_dir {describe_os_error(exc, out_dir)}") from None
    _write_predictions(out_dir / f"predictions_{Path(path).stem}_{split}.csv", path, idx,
                       pred, probs, truth)
    _plot_confusion(m, out_dir / f"confusion_{Path(path).stem}_{split}.png",
                    f"{Path(path).name} [{split}]")
    if "by_snr" in m:
        _plot_by_snr(m["by_snr"], out_dir / f"by_snr_{Path(path).stem}_{split}.png",
                     f"{Path(path).name} [{split}]")


#: SNR bands (dB) of the breakdown in :func:`evaluate`: ``SNR_BAND_WIDTH`` wide from a
#: multiple of it (the domains draw their SNR uniformly over 3-30 dB ranges)
SNR_BAND_WIDTH = 5.0


def fault_sizes_in_si(outputs, ck) -> np.ndarray:
    """The fault-size head's outputs (windows, :data:`SIZE_TARGETS`), fractions of the largest
    sizes of the checkpoint's training scenario, in m (the spall width as a share of the face
    width); negative outputs read as 0."""
    scales = np.array(list(ck["fault_size_scales"].values()))
    return np.clip(np.asarray(outputs), 0.0, None) * scales


def _size_errors(estimate, true_sizes) -> dict:
    """Mean absolute error of the fault-size estimates (windows, :data:`SIZE_TARGETS`; m, the
    spall width as a share of the face width) against the true sizes, per size on the windows
    whose instance has that kind of fault, next to the mean size there and the error of always
    guessing that mean."""
    out = {}
    for j, name in enumerate(SIZE_TARGETS):
        present = true_sizes[:, j] > 0
        if not present.any():
            continue
        true = true_sizes[present, j]
        est = estimate[present, j]
        out[name] = {"windows": int(present.sum()), "mean": float(true.mean()),
                     "mean_absolute_error": float(np.mean(np.abs(est - true))),
                     "error_of_the_mean": float(np.mean(np.abs(true - true.mean())))}
    return out


def _window_snr(path, idx):
    """SNR (dB) of each window's instance, or None where the dataset has none (noise-free
    domains, recordings)."""
    snr = instance_column(path, idx, "snr_db")
    if snr is None:
        return None
    out = snr.astype(float)
    return out if np.all(np.isfinite(out)) else None


def _by_snr(pred, truth, snr) -> dict:
    """Fault-type accuracy and the share called healthy, per true severity and SNR band.

    Where a classifier fails is where it matters what to change: a loss that grows as the SNR
    falls is the noise's (longer averages, more revolutions), one that does not is the
    model's or a nuisance's.
    """
    w = SNR_BAND_WIDTH
    lo = math.floor(float(snr.min()) / w) * w
    edges = np.arange(lo, float(snr.max()) + w, w)
    if edges[-1] <= snr.max():
        edges = np.append(edges, edges[-1] + w)
    band = np.clip(np.searchsorted(edges, snr, side="right") - 1, 0, edges.size - 2)
    rows = []
    ok = pred["fault_type"] == truth["fault_type"]
    healthy = pred["fault_type"] == 0
    for sev in range(len(CLASS_NAMES["severity"])):
        for b in range(edges.size - 1):
            sel = (truth["severity"] == sev) & (band == b)
            if not sel.any():
                continue
            rows.append({"severity": CLASS_NAMES["severity"][sev],
                         "snr_db": [float(edges[b]), float(edges[b + 1])], "windows": int(sel.sum()),
                         "fault_type_accuracy": float(ok[sel].mean()),
                         "called_healthy": float(healthy[sel].mean())})
    return {"band_edges_db": edges.tolist(), "rows": rows}


#: where the faults of an instance sit (:func:`fault_arrangement`)
ARRANGEMENTS = ("one tooth", "adjacent teeth", "separate teeth", "pinion and gear")


def fault_arrangement(faults, pinion_teeth: int, gear_teeth: int) -> str | None:
    """Where an instance's faults sit: one of :data:`ARRANGEMENTS`, None without faults.

    ``faults`` is the instance's fault list as the dataset stores it (dicts with ``member``
    and ``tooth``). All on one tooth of one member: "one tooth"; on several teeth of one
    member that follow each other round the gear (tooth z - 1 is next to tooth 0):
    "adjacent teeth"; otherwise on one member "separate teeth"; on both members "pinion and
    gear".
    """
    if not faults:
        return None
    members = {f["member"] for f in faults}
    if len(members) > 1:
        return "pinion and gear"
    z = pinion_teeth if members == {"pinion"} else gear_teeth
    teeth = sorted({int(f["tooth"]) % z for f in faults})
    if len(teeth) == 1:
        return "one tooth"
    gaps = np.diff(teeth + [teeth[0] + z])  # round the gear: one gap is the rest of it
    return "adjacent teeth" if np.sum(gaps > 1) <= 1 else "separate teeth"


def _window_arrangements(path, idx):
    """:func:`fault_arrangement` of each window's instance ("" for healthy ones), or None
    where the dataset has no fault lists (recordings)."""
    stored = instance_column(path, idx, "faults")
    teeth = pair_teeth(path)
    if stored is None or teeth is None:
        return None
    cache = {}
    out = []
    for s in stored:
        s = s.decode() if isinstance(s, bytes) else str(s)
        if s not in cache:
            cache[s] = fault_arrangement(json.loads(s), *teeth) or ""
        out.append(cache[s])
    return np.array(out, dtype=object)


def _by_arrangement(pred, truth, arrangement) -> dict:
    """Fault-type accuracy per true fault type and :func:`fault_arrangement`, with the counts
    of each predicted type: where a composite fault is taken for one of its parts, whether
    the parts share a tooth or sit on different teeth or members."""
    names = CLASS_NAMES["fault_type"]
    rows = []
    for ft in range(1, len(names)):
        for arr in ARRANGEMENTS:
            sel = (truth["fault_type"] == ft) & (arrangement == arr)
            if not sel.any():
                continue
            counts = np.bincount(pred["fault_type"][sel], minlength=len(names))
            rows.append({"fault_type": names[ft], "arrangement": arr, "windows": int(sel.sum()),
                         "fault_type_accuracy": float(counts[ft] / sel.sum()),
                         "predicted": {names[i]: int(c) for i, c in enumerate(counts)}})
    return {"rows": rows}
