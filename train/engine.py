"""Training and evaluation of the fault classifiers (``python -m train``, ``python -m train.evaluate``).

``run(cfg)`` trains with early stopping on the validation macro-F1s of ``trainer.monitor``
(by default the mean of fault type's and severity's), writes
checkpoints (``state_dict`` plus plain metadata, loadable with ``torch.load(weights_only=True)``),
``metrics.json`` and ``report.md`` with confusion-matrix figures into the output directory, and
returns its metrics. ``evaluate(checkpoint, path, split)`` scores a checkpoint on any dataset in
the schema.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import time
import warnings
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from torch.utils.data import DataLoader

from datagen.schema import CLASS_NAMES, SCHEMA_VERSION, DatasetError, check_dataset, read_window
from gearsim import ParameterError

from . import distributed
from .data import (SIZE_TARGETS, TASKS, GearWindows, channel_statistics,
                   fault_size_targets, instance_column, pair_teeth, split_indices)
from .models import TRUSTED_MODEL_TARGETS

ANGLE_CHANNELS = ("pinion_angle",)

__all__ = ["run", "evaluate", "load_checkpoint", "set_eval_turns", "CHECKPOINT_FORMAT"]

CHECKPOINT_FORMAT = "gearsim-checkpoint-1"
CHECKPOINT_KEYS = ("config", "model_state", "classes", "in_channels", "window_samples",
                   "sample_rate", "mean", "std", "class_names")
"""What every checkpoint holds (besides its format and schema version)."""


def _device(name: str, field: str = "trainer.device") -> torch.device:
    """``auto`` (CUDA when present, else the CPU), ``cpu``, ``cuda`` or ``cuda:N``."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except (RuntimeError, TypeError):
        raise ParameterError(f"{field} must be auto, cpu, cuda or cuda:N, got "
                             f"{name!r}") from None
    if device.type not in ("cpu", "cuda"):
        raise ParameterError(f"{field} must be auto, cpu, cuda or cuda:N, got {name!r}")
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ParameterError(f"{field}={name}: no CUDA device is available here; use "
                             "auto or cpu")
    return device


def _check_training_config(cfg) -> None:
    """The numbers of the training config that nothing downstream would name when wrong."""
    from gearsim._validation import check_integer, check_nonnegative, check_positive

    for name, minimum in (("trainer.max_epochs", 1), ("trainer.patience", 1),
                          ("data.batch_size", 1), ("data.num_workers", 0),
                          ("trainer.noise_realisations", 1), ("data.train_windows", 1)):
        value = OmegaConf.select(cfg, name)
        if value is not None:
            check_integer(name, value, minimum=minimum)
    for name in ("optim.lr",):
        value = OmegaConf.select(cfg, name)
        if value is not None:
            check_positive(name, value)
    for name in ("optim.weight_decay", "data.augment.noise", "data.augment.gain",
                 "data.augment.shift"):
        value = OmegaConf.select(cfg, name)
        if value is not None:
            check_nonnegative(name, value)
    _evaluation_sets(cfg)  # the extra evaluation sets' names: distinct, not the test split's
    _check_targets(cfg)
    weights = OmegaConf.select(cfg, "trainer.loss_weights", default=None) or {}
    for task in _monitored_tasks(cfg):
        if task in weights and not float(weights[task]) > 0:
            raise ParameterError(f"trainer.monitor includes {task}, whose loss weight "
                                 f"trainer.loss_weights.{task} is {weights[task]}: an untrained "
                                 f"head would choose the checkpoint; drop it from the monitor")


TARGET_KEYS = ("fault_type_accuracy", "severity_macro_f1", "shifted_set",
               "shifted_fault_type_accuracy")


def _check_targets(cfg) -> None:
    """``targets``: null, or the known keys with shares in [0, 1] and a set's name."""
    from gearsim._validation import check_range
    targets = OmegaConf.select(cfg, "targets", default=None)
    if targets is None:
        return
    unknown = sorted(set(targets) - set(TARGET_KEYS))
    if unknown:
        raise ParameterError(f"targets: unknown key(s) {', '.join(unknown)}; known: "
                             f"{', '.join(TARGET_KEYS)}")
    for key in TARGET_KEYS:
        value = targets.get(key)
        if value is not None and key != "shifted_set":
            check_range(f"targets.{key}", value, 0.0, 1.0)


def _target_lines(metrics: dict, evals: dict, cfg) -> list:
    """report.md's section on the quality targets: each one, what was measured, met or not."""
    targets = OmegaConf.select(cfg, "targets", default=None)
    if targets is None:
        return []
    rows = []
    test = metrics.get("test")
    base = metrics.get("baseline_fault_type_accuracy", {})
    shifted = targets.get("shifted_set")
    if test is not None:
        for key, task, what in (("fault_type_accuracy", "fault_type", "accuracy"),
                                ("severity_macro_f1", "severity", "macro_f1")):
            if targets.get(key) is not None:
                value = test[task][what]
                rows.append((f"test: {task.replace('_', ' ')} {what.replace('_', '-')} >= "
                             f"{targets[key]:g}", value, value >= targets[key]))
    if shifted is not None and shifted in evals:
        acc = metrics[shifted]["fault_type"]["accuracy"]
        if targets.get("shifted_fault_type_accuracy") is not None:
            goal = targets["shifted_fault_type_accuracy"]
            rows.append((f"{shifted}: fault type accuracy >= {goal:g}", acc, acc >= goal))
        if shifted in base:
            rows.append((f"{shifted}: ahead of the feature baseline ({base[shifted]:.3f})", acc,
                         acc > base[shifted]))
    lines = ["", "Against the project's quality targets (`targets` in the config):", "",
             "| target | measured | met |", "|---|---|---|"]
    lines += [f"| {name} | {value:.3f} | {'yes' if ok else '**no**'} |"
              for name, value, ok in rows]
    if shifted is not None and shifted not in evals:
        lines.append(f"| {shifted}: not evaluated (no data.extra_eval set of that stem) | | |")
    if not all(ok for _, _, ok in rows):
        lines += [""] + [f"- {line}" for name in evals if name in metrics
                         for line in [fault_type_errors(name, metrics[name])] if line]
        lines += ["", "Where such losses come from and what was tried: `docs/training.md`, "
                  "section \"Model quality: where it stands and why\"."]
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


def _evaluation_sets(cfg) -> dict:
    """The final evaluations, name -> (dataset path, split): ``test`` (the training file's
    test split) and each of ``data.extra_eval`` whole, under its file's stem. Two extra files
    of one stem, an extra named ``test`` or the training file itself would overwrite another
    set's metrics, figures and predictions: a ParameterError naming ``data.extra_eval``."""
    evals = {"test": (str(cfg.data.path), "test")}
    extras = OmegaConf.select(cfg, "data.extra_eval", default=None) or []
    seed = generation_seed(cfg.data.path) if extras else None
    for extra in extras:
        name = Path(str(extra)).stem
        if _same_file(extra, cfg.data.path):
            raise ParameterError(f"data.extra_eval: {extra} is the training file data.path, "
                                 "whose test split is evaluated already (and whose other "
                                 "windows were trained on)")
        try:  # now, not after the training
            check_dataset(extra)
        except DatasetError as exc:
            raise ParameterError(f"data.extra_eval: {exc}") from None
        if seed is not None and generation_seed(extra) == seed:
            raise ParameterError(
                f"data.extra_eval: {extra} was generated with seed {seed}, like the training "
                f"file {cfg.data.path}: datagen draws each instance's faults, speed and load "
                "first, whatever the domain, so its instances are the training split's under "
                "other nuisances; generate it with another seed")
        if name in evals:
            raise ParameterError(
                f"data.extra_eval: {extra} would be reported as {name!r}, the name of "
                + ("the training file's test split" if name == "test" else
                   f"{evals[name][0]}") + "; give each extra evaluation set a file name of "
                "its own")
        evals[name] = (str(extra), "all")
    return evals


def generation_seed(path):
    """The ``seed`` that ``python -m datagen`` generated the dataset at ``path`` with (None
    for a file without a generator config, such as an ingested recording). Two datasets of
    one seed share their instances' faults, speeds and loads, whatever their domains."""
    import h5py
    try:
        with h5py.File(path, "r") as f:
            text = f.attrs.get("config")
        parsed = OmegaConf.create(str(text)) if text is not None else None
    except Exception:  # noqa: BLE001 - a missing or foreign file, text that is not YAML
        return None
    if parsed is None or not hasattr(parsed, "get") or "pair" not in parsed:
        return None
    seed = parsed.get("seed")
    return None if seed is None else int(seed)


def _same_file(a, b) -> bool:
    """Whether two paths name one existing file (False where either is missing)."""
    try:
        return Path(a).samefile(b)
    except OSError:
        return False


CLASS_COUNTS = {t: len(CLASS_NAMES[t]) for t in TASKS}


def _monitored_tasks(cfg) -> list:
    """The tasks whose validation macro-F1s, averaged, choose the checkpoint and drive the
    early stopping (``trainer.monitor``: a task name or a list of them)."""
    value = OmegaConf.select(cfg, "trainer.monitor", default="fault_type")
    tasks = [value] if isinstance(value, str) else list(value or [])
    if not tasks or any(t not in TASKS for t in tasks) or len(set(tasks)) != len(tasks):
        raise ParameterError(f"trainer.monitor must be one or more distinct tasks of "
                             f"{', '.join(TASKS)}, got {value}")
    return tasks


def _monitor_words(cfg) -> str:
    """How the report says what chose the checkpoint."""
    tasks = _monitored_tasks(cfg)
    if len(tasks) == 1:
        return f"by the validation macro-F1 of {tasks[0]}"
    return f"by the mean of the validation macro-F1s of {' and '.join(tasks)}"


def _loader(ds, batch_size, shuffle, num_workers, seed, sampler=None):
    g = torch.Generator()
    g.manual_seed(seed)
    return DataLoader(ds, batch_size=batch_size, shuffle=shuffle and sampler is None,
                      sampler=sampler, num_workers=num_workers, generator=g,
                      persistent_workers=False)


def _to(x, device):
    """A batch (a tensor, or a dict of tensors from a cached front end) on ``device``."""
    if isinstance(x, dict):
        return {k: v.to(device) for k, v in x.items()}
    return x.to(device)


def _batch_size(x) -> int:
    return next(iter(x.values())).shape[0] if isinstance(x, dict) else x.shape[0]


def _predict(model, loader, device):
    model.eval()
    preds = {t: [] for t in TASKS}
    probs = {t: [] for t in TASKS}
    truth = {t: [] for t in TASKS}
    sizes = []
    with torch.no_grad():
        for x, y in loader:
            out = model(_to(x, device))
            for t in TASKS:
                p = torch.softmax(out[t].float(), dim=1).cpu()
                probs[t].append(p)
                preds[t].append(p.argmax(1))
                truth[t].append(y[t])
            if "fault_size" in out:
                sizes.append(out["fault_size"].float().cpu())
    probs = {t: torch.cat(probs[t]).numpy() for t in TASKS}
    if sizes:  # a model with the fault-size head: its estimates ride along with the classes'
        probs["fault_size"] = torch.cat(sizes).numpy()
    return ({t: torch.cat(preds[t]).numpy() for t in TASKS}, probs,
            {t: torch.cat(truth[t]).numpy() for t in TASKS})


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


def _plot_confusion(metrics: dict, path: Path, title: str):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(TASKS), figsize=(5 * len(TASKS), 4.2))
    for ax, t in zip(axes, TASKS):
        cm = np.array(metrics[t]["confusion"])
        ax.imshow(cm, cmap="Blues")
        names = CLASS_NAMES[t]
        ax.set_xticks(range(len(names)), names, rotation=45, ha="right", fontsize=7)
        ax.set_yticks(range(len(names)), names, fontsize=7)
        for i in range(cm.shape[0]):
            for j in range(cm.shape[1]):
                ax.text(j, i, str(cm[i, j]), ha="center", va="center", fontsize=7)
        ax.set_title(f"{t}: acc {metrics[t]['accuracy']:.3f}", fontsize=9)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def set_eval_turns(models, eval_turns, paths) -> None:
    """Give ``eval_turns`` (None: leave each as its checkpoint says) to the models of an
    evaluation that turn their averages (``SynchronousAverages``); the others of an ensemble
    keep their single pass. A ParameterError when none of them turns or the value is bad."""
    if eval_turns is None:
        return
    turning = [m for m in models if hasattr(m, "eval_turns")]
    if not turning:
        raise ParameterError(f"eval_turns: only the synchronous-average models (model=tsa_cnn) "
                             f"turn their averages; {', '.join(map(str, paths))} hold(s) "
                             f"{', '.join(sorted({type(m).__name__ for m in models}))}")
    for m in turning:
        try:
            m.eval_turns = eval_turns
        except ValueError as exc:
            raise ParameterError(str(exc)) from None


def load_checkpoint(path, map_location="cpu"):
    """Load a checkpoint safely (``weights_only=True``) and rebuild its model.

    Raises ParameterError for a file that is not a gearsim checkpoint of this version.
    """
    try:
        ck = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # noqa: BLE001 - torch raises many types for foreign files
        raise ParameterError(f"checkpoint {path} cannot be loaded safely: {exc}") from None
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        raise ParameterError(f"checkpoint {path} is not a {CHECKPOINT_FORMAT} checkpoint")
    if ck.get("schema_version") != SCHEMA_VERSION:
        raise ParameterError(f"checkpoint {path} was trained on dataset schema "
                             f"{ck.get('schema_version')}, this code reads {SCHEMA_VERSION}")
    missing = [k for k in CHECKPOINT_KEYS if k not in ck]
    if missing:
        raise ParameterError(f"checkpoint {path} is incomplete: no {', '.join(missing)}")
    try:
        cfg = OmegaConf.create(ck["config"])
        if not isinstance(cfg.get("model"), DictConfig):
            raise ValueError("no model section")
        if (cfg.model.get("_target_") == "train.models.OrderTracked"
                and "interpolation" not in cfg.model):
            # trained before band-limited order tracking: keep the linear interpolation it
            # learnt on
            OmegaConf.update(cfg, "model.interpolation", "linear", force_add=True)
        # resolved first: an interpolation (oc.decode) could otherwise add a node after the check
        model_cfg = OmegaConf.to_container(cfg.model, resolve=True)
    except Exception as exc:  # noqa: BLE001 - a malformed stored config
        raise ParameterError(f"checkpoint {path} holds no readable model config: "
                             f"{str(exc).splitlines()[0]}") from None
    _check_model_targets(model_cfg, path)
    # the two arguments merged into the config: plain numbers of the shapes this code writes
    # (a node in them would be built by Hydra as well)
    heads = dict(CLASS_COUNTS, fault_size=len(SIZE_TARGETS))
    classes = ck["classes"]
    if (not isinstance(classes, dict) or set(classes) - set(heads)
            or any(classes.get(t) != CLASS_COUNTS[t] for t in TASKS)
            or classes.get("fault_size", heads["fault_size"]) != heads["fault_size"]
            or type(ck["in_channels"]) is not int or ck["in_channels"] < 1):
        raise ParameterError(f"checkpoint {path}: its heads {classes!r} or input channels "
                             f"{ck['in_channels']!r} are not those of this code's schema "
                             f"({CLASS_COUNTS}, optionally fault_size "
                             f"{heads['fault_size']}; a whole number of channels)")
    try:
        model = instantiate(model_cfg, in_channels=ck["in_channels"], classes=dict(classes))
        model.load_state_dict(ck["model_state"])
    except Exception as exc:  # noqa: BLE001 - instantiation or state-dict mismatch
        raise ParameterError(f"checkpoint {path} does not match model {cfg.model._target_}: "
                             f"{str(exc).splitlines()[0]}") from None
    return model, ck


#: the only Hydra keys a checkpoint's model config may hold besides parameters
_MODEL_CONFIG_KEYS = {"_target_", "_recursive_"}


def _check_model_targets(node, path, where="model") -> None:
    """Refuse a stored model config that would make Hydra's ``instantiate`` build anything but
    the models of :data:`train.models.TRUSTED_MODEL_TARGETS` (every nested ``_target_`` is
    built too, before the model: a crafted checkpoint could otherwise call any importable
    function; ``weights_only=True`` guards the pickle, not the config)."""
    if isinstance(node, str) and "${" in node:
        # resolved once already: what is left would be resolved again by instantiate (an
        # escaped \${oc.create:...} comes out of the first resolution as one)
        raise ParameterError(f"checkpoint {path}: {where} is an interpolation after its "
                             f"config was resolved ({node!r}); a model parameter is plain data")
    if isinstance(node, dict):
        if "_target_" in node and (not isinstance(node["_target_"], str)
                                   or node["_target_"] not in TRUSTED_MODEL_TARGETS):
            raise ParameterError(
                f"checkpoint {path}: {where}._target_ is {node['_target_']!r}, not one of the "
                f"models it may build ({', '.join(sorted(TRUSTED_MODEL_TARGETS))}; add a model "
                "class of your own to train.models.TRUSTED_MODEL_TARGETS to load it)")
        for key, value in node.items():
            if isinstance(key, str) and key.startswith("_") and key not in _MODEL_CONFIG_KEYS:
                raise ParameterError(f"checkpoint {path}: {where}.{key} is not a model "
                                     f"parameter; a checkpoint's model config may hold only "
                                     f"parameters and {', '.join(sorted(_MODEL_CONFIG_KEYS))}")
            _check_model_targets(value, path, f"{where}.{key}")
    elif isinstance(node, list):
        for i, value in enumerate(node):
            _check_model_targets(value, path, f"{where}[{i}]")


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
             eval_turns=None, device="auto") -> dict:
    """Metrics of a checkpoint on a dataset split; with ``out_dir`` the figures and every
    window's predictions (``predictions_<dataset>_<split>.csv``) written there.

    ``checkpoint`` may be a sequence of checkpoints: an ensemble, whose class probabilities
    are the mean of the members' (each with its own normalisation statistics); the metrics
    are those of its most probable classes. Every member must read the dataset's windows.
    ``eval_turns`` (synchronous-average models only) overrides the checkpoint's number of
    turns of the averages whose logits are averaged (``SynchronousAverages.eval_turns``).
    ``device``: ``auto`` (CUDA when present, else the CPU), ``cpu``, ``cuda`` or ``cuda:N``.
    """
    device = _device(device, "device")
    paths = [checkpoint] if isinstance(checkpoint, (str, Path)) else list(checkpoint)
    if not paths:
        raise ParameterError("checkpoint: give a path, or a non-empty list of paths")
    info = check_dataset(path)
    models = [load_checkpoint(c) for c in paths]
    split = _resolve_split(split, path, info, paths, [ck for _, ck in models])
    idx = split_indices(path, split)
    summed, truth = None, None  # the members' probabilities summed: the mean's argmax
    sizes = []  # the fault-size estimates of the members that have the head
    if out_dir is not None and Path(out_dir).exists() and not Path(out_dir).is_dir():
        raise ParameterError(f"out_dir={out_dir} is a file, not a directory")
    set_eval_turns([m for m, _ in models], eval_turns, paths)
    for c, (model, ck) in zip(paths, models):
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
        ds = GearWindows(path, idx, ck["mean"], ck["std"])
        _, probs, truth = _predict(model.to(device), _loader(ds, batch_size, False, 0, 0),
                                   device)
        if "fault_size" in probs:
            sizes.append(fault_sizes_in_si(probs["fault_size"], ck))
        summed = ({t: probs[t] for t in TASKS} if summed is None
                  else {t: summed[t] + probs[t] for t in TASKS})
    pred = {t: np.argmax(summed[t], axis=1) for t in TASKS}
    m = _metrics(pred, truth)
    if sizes and instance_column(path, idx, "faults") is not None:
        target, scales = fault_size_targets(path, idx)
        m["fault_size"] = _size_errors(np.mean(sizes, axis=0), target * scales)
    snr = _window_snr(path, idx)
    if snr is not None:
        m["by_snr"] = _by_snr(pred, truth, snr)
    arrangement = _window_arrangements(path, idx)
    if arrangement is not None:
        m["by_arrangement"] = _by_arrangement(pred, truth, arrangement)
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        _write_predictions(out_dir / f"predictions_{Path(path).stem}_{split}.csv", path, idx,
                           pred, {t: summed[t] / len(paths) for t in TASKS}, truth)
        _plot_confusion(m, out_dir / f"confusion_{Path(path).stem}_{split}.png",
                        f"{Path(path).name} [{split}]")
        if "by_snr" in m:
            _plot_by_snr(m["by_snr"], out_dir / f"by_snr_{Path(path).stem}_{split}.png",
                         f"{Path(path).name} [{split}]")
    return m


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
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for j, (window, inst) in enumerate(zip(idx, instance)):
            row = [int(window), int(inst)]
            for t in TASKS:
                row += [CLASS_NAMES[t][truth[t][j]], CLASS_NAMES[t][pred[t][j]]]
                row += [f"{p:.6g}" for p in probs[t][j]]
            w.writerow(row)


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
    ax.set_xlabel("SNR of the record (dB), band centre")
    ax.set_ylabel("fault-type accuracy")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _averaged_revolutions(info, speed_range_rpm) -> float:
    """Pinion revolutions a synchronous average can use in the slowest window: the window's
    revolutions at the slowest speed less the interpolation kernel's margins (about 2 x 16 raw
    samples) and 2 % for a speed that fluctuates within the window."""
    revs = info["samples"] / info["sample_rate"] * float(speed_range_rpm[0]) / 60.0
    return revs * max(0.0, 1.0 - 40.0 / info["samples"]) * 0.98


def _resolve_revolutions(cfg, info, path) -> None:
    """``model.pinion_revolutions`` / ``model.gear_revolutions``: ``auto`` becomes every whole
    revolution of that shaft the slowest window holds (:func:`_averaged_revolutions`), so the
    averages use all of a window: the noise power falls with the number of revolutions.
    ``model.max_pinion_revolutions`` / ``model.max_gear_revolutions``: ``auto`` becomes the
    revolutions a window at the fastest instance speed spans (a faster window's averages are
    capped there), never fewer than the fixed counts."""
    keys = [k for k in ("pinion_revolutions", "gear_revolutions")
            if cfg.model.get(k) == "auto"]
    most = [k for k in ("max_pinion_revolutions", "max_gear_revolutions")
            if cfg.model.get(k) == "auto"]
    if not keys and not most:
        return
    speeds = _speed_range(path)
    revs = _averaged_revolutions(info, speeds)
    gear_ratio = int(cfg.model.pinion_teeth) / int(cfg.model.gear_teeth)
    ratio = {"pinion_revolutions": 1.0, "gear_revolutions": gear_ratio}
    for key in keys:
        n = int(math.floor(revs * ratio[key]))
        if n < 1:
            raise ParameterError(f"model.{key}=auto: a window of {info['samples']} samples "
                                 f"holds less than one revolution at the slowest speed; "
                                 f"generate longer windows (window_samples, record_duration)")
        OmegaConf.update(cfg, f"model.{key}", n)
    if most:
        if not math.isfinite(speeds[1]):
            raise ParameterError(f"{path} records no instance speeds, so model.{most[0]}=auto "
                                 f"cannot be resolved: give a number or null")
        fastest = info["samples"] / info["sample_rate"] * speeds[1] / 60.0
        for key in most:
            least = int(cfg.model[key[4:]])
            n = int(math.floor(fastest * ratio[key[4:]]))
            OmegaConf.update(cfg, f"model.{key}", max(least, n))


def _check_angle_channel(model, info) -> None:
    """An order-tracking model reads the shaft angle from ``model.angle_channel``: that must be
    the dataset's encoder channel (``pinion_angle``), not a vibration channel."""
    from .models import OrderTracked, SynchronousAverages
    if not isinstance(model, (OrderTracked, SynchronousAverages)):
        return
    names = list(info["channels"])
    angles = [i for i, name in enumerate(names) if name in ANGLE_CHANNELS]
    if angles != [model.angle_channel]:
        raise ParameterError(
            f"model.angle_channel is channel {model.angle_channel} ({names[model.angle_channel]})"
            f" of {', '.join(names)}; the model needs the encoder there: "
            + (f"model.angle_channel={angles[0]}" if len(angles) == 1 else
               "generate the dataset with channels=[housing_acceleration,pinion_angle]"))


def _check_order_tracking(model, info, speed_range_rpm):
    """Warn when an order-tracking model asks for more revolutions than the slowest window
    has (the rest is padded); a synchronous average that would average padding is an error."""
    from .models import OrderTracked, SynchronousAverages
    revs = info["samples"] / info["sample_rate"] * float(speed_range_rpm[0]) / 60.0
    if isinstance(model, SynchronousAverages):
        revs = _averaged_revolutions(info, speed_range_rpm)
        if revs < model.pinion_revolutions_needed:
            raise ParameterError(
                f"model.pinion_revolutions={model.pinion_revolutions} and "
                f"model.gear_revolutions={model.gear_revolutions} need "
                f"{model.pinion_revolutions_needed:.2f} pinion revolutions per window, but a "
                f"window of {info['samples']} samples holds only {revs:.2f} at the slowest "
                f"speed ({float(speed_range_rpm[0]):g} rpm): lower them or generate longer "
                f"windows (window_samples, record_duration)")
        return
    if not isinstance(model, OrderTracked):
        return
    if revs < model.revolutions:
        warnings.warn(f"model.revolutions={model.revolutions}: a window of {info['samples']} "
                      f"samples covers only {revs:.2f} revolutions at the slowest speed "
                      f"({float(speed_range_rpm[0]):g} rpm); the rest is padded", UserWarning,
                      stacklevel=2)


def _resolve_teeth(cfg, path) -> None:
    """``model.mesh_teeth`` / ``model.pinion_teeth`` / ``model.gear_teeth``: ``auto`` becomes the
    number of teeth of the dataset's gear pair (the encoder is on the pinion); a number given
    by hand must match it."""
    keys = {"mesh_teeth": "pinion", "pinion_teeth": "pinion", "gear_teeth": "gear"}
    wanted = [k for k in keys if cfg.model.get(k) is not None]
    if not wanted:
        return
    teeth_of = pair_teeth(path)
    if teeth_of is None:  # recordings (datagen.ingest) carry no gear pair: numbers as given
        auto = [k for k in wanted if cfg.model[k] == "auto"]
        if auto:
            raise ParameterError(f"{path} holds no generator config, so model.{auto[0]}=auto "
                                 "cannot be read from its gear pair: give the number of teeth")
        return
    teeth_of = dict(zip(("pinion", "gear"), teeth_of))
    for key in wanted:
        teeth = teeth_of[keys[key]]
        given = cfg.model[key]
        if given == "auto":
            OmegaConf.update(cfg, f"model.{key}", teeth)
        elif int(given) != teeth:
            raise ParameterError(f"model.{key}={given} but the dataset's {keys[key]} has "
                                 f"{teeth} teeth: use model.{key}=auto")


def _speed_range(path, windows=None) -> list:
    """The lowest and highest instance speed (rpm) of a dataset, or of the instances of
    ``windows`` (window indices); [0, inf] where none is recorded (a recording ingested
    without rpm or encoder has NaN).

    The front end's sizes (``auto`` revolutions, the check that every window can average them)
    take the range of the whole file: a window's speed is an input that its own encoder
    gives, not a label, and every window of the file must fit. The checkpoint's
    ``speed_range_rpm``, which ``python -m train.predict`` warns against, is the training
    windows' own."""
    import h5py
    with h5py.File(path, "r") as f:
        if "instances/speed_rpm" not in f:
            return [0.0, float("inf")]
        sp = f["instances/speed_rpm"][()]
    if windows is not None:
        sp = instance_column(path, windows, "speed_rpm")
    sp = sp[np.isfinite(sp)]
    if not sp.size:
        return [0.0, float("inf")]
    return [float(sp.min()), float(sp.max())]


#: model keys added after checkpoints were written, with the value that reproduces what those
#: checkpoints did: a saved config without one reads as having it (resume, evaluation)
LATER_MODEL_KEYS = {"padding": "zeros", "max_pinion_revolutions": None,
                    "max_gear_revolutions": None, "noise_scaled_residual": False,
                    "displacement_residual": False,
                    "centred_view_meshes": None, "centred_view_width": 32,
                    "centred_view_features": 128}
#: model keys that only the evaluation reads: they may change on resume
EVALUATION_ONLY_MODEL_KEYS = ("eval_turns",)


def save_checkpoint(checkpoint: dict, path: Path) -> None:
    """``torch.save`` to a temporary file beside ``path``, flushed to disk, then renamed: a
    run killed while it saves (a walltime limit, SIGKILL, a requeue's signal) leaves the
    previous checkpoint, never half of one."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as fh:
            torch.save(checkpoint, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _comparable_model(model: dict) -> dict:
    """A model config as the resume check compares it: without the evaluation-only keys, and
    without later keys at the value that older checkpoints imply (also in ``inner``)."""
    out = {}
    for key, value in model.items():
        if key in EVALUATION_ONLY_MODEL_KEYS:
            continue
        if key in LATER_MODEL_KEYS and value == LATER_MODEL_KEYS[key]:
            continue
        out[key] = _comparable_model(value) if isinstance(value, dict) else value
    return out


def _training_subset(cfg, train_idx):
    """``data.train_windows``: the first N windows of a seeded random permutation of the
    training split, in the split's order (learning curves: for one seed the subsets are nested,
    the smaller inside the larger); ``null`` keeps the whole split. The normalisation
    statistics and the feature baseline use the same subset."""
    from gearsim._validation import check_integer

    n = OmegaConf.select(cfg, "data.train_windows", default=None)
    if n is None:
        return train_idx
    check_integer("data.train_windows", n, minimum=1)
    if int(n) > train_idx.size:
        raise ParameterError(f"data.train_windows must be at most the training split's "
                             f"{train_idx.size} windows of {cfg.data.path}, got {n}")
    order = np.random.default_rng([int(cfg.seed), TRAIN_SUBSET_STREAM]).permutation(
        train_idx.size)
    return train_idx[np.sort(order[:int(n)])]


#: second word of the seed of data.train_windows' permutation (its own stream beside the
#: training's)
TRAIN_SUBSET_STREAM = 0x5E7


def _data_fingerprint(train_idx, val_idx, mean, std) -> str:
    """What a resumed run must train on again: the training and validation windows (their
    indices in the file) and the training split's channel statistics, which differ between
    any two datasets that are not the same data (a hex digest)."""
    h = hashlib.sha256()
    for a in (train_idx, val_idx):
        h.update(np.ascontiguousarray(a, dtype=np.int64).tobytes())
        h.update(b"|")
    for a in (mean, std):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


def _epoch_seed(seed: int, epoch: int, rank: int) -> int:
    """The torch seed of one epoch on one rank (dropout, the averages' random turns): drawn
    from (seed, epoch, rank) alone, so that a run resumed at an epoch draws what the
    uninterrupted run drew there."""
    return int(np.random.SeedSequence([int(seed), int(epoch), int(rank), EPOCH_SEED_STREAM])
               .generate_state(1, dtype=np.uint64)[0] >> 1)


#: fourth word of the per-epoch torch seed (its own stream beside the others of the seed)
EPOCH_SEED_STREAM = 0xE70C


def _check_resumable(ck, cfg, meta, last) -> None:
    """A ``last.pt`` of another model, dataset layout or schema is a clear error, not a
    state-dict mismatch; what may change on resume: epochs, patience, augmentation, schedule."""
    if (not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT
            or ck.get("schema_version") != SCHEMA_VERSION):
        raise ParameterError(f"{last} is not a {CHECKPOINT_FORMAT} checkpoint of schema "
                             f"{SCHEMA_VERSION}: choose another output_dir or trainer.resume=false")
    saved = OmegaConf.create(ck.get("config", "{}"))
    for key, now, before in (
            ("model", _comparable_model(OmegaConf.to_container(cfg.model, resolve=True)),
             _comparable_model(OmegaConf.to_container(saved.get("model", {}), resolve=True))),
            ("in_channels", meta["in_channels"], ck.get("in_channels")),
            ("window_samples", meta["window_samples"], ck.get("window_samples")),
            # another N, or another seed's draw of it: two training sets mixed
            ("training subset (data.train_windows, seed)", meta["train_subset"],
             ck.get("train_subset")),
            # another file (or the same one regenerated otherwise) under the same output_dir
            ("training data (data.path: its training and validation windows and their "
             "channel statistics)", meta["data_fingerprint"],
             ck.get("data_fingerprint", meta["data_fingerprint"])),
            ("heads (trainer.loss_weights.fault_size on or off)", meta["classes"],
             ck.get("classes")),
            # the best score so far is of the metric it was trained on (a mean: in any order)
            ("trainer.monitor", sorted(_monitored_tasks(cfg)), sorted(_monitored_tasks(saved)))):
        if now != before:
            hint = ("trainer.monitor=" + (before[0] if len(before) == 1 else
                                          "[" + ",".join(before) + "]") + " to resume it, "
                    if key == "trainer.monitor" else "")
            raise ParameterError(
                f"{last} was trained with another {key} ({before} against {now} now): {hint}"
                "choose another output_dir, or trainer.resume=false to start afresh there")


def _scheduler(cfg, optimizer):
    """The learning-rate schedule of ``cfg.scheduler`` (``_partial_``; ``set_epoch(e)`` at the
    start of each epoch, train/schedules.py), or None for ``scheduler=none``."""
    if not cfg.get("scheduler"):
        return None
    try:
        return instantiate(cfg.scheduler)(optimizer=optimizer)
    except ValueError as exc:
        raise ParameterError(str(exc)) from None


def _cached(cfg, model, train_ds, val_ds, augment, angles, device, ctx):
    """The training and validation sets through the model's front end, computed once
    (``trainer.cache_front_end``: ``auto`` where the model has one, ``true``, ``false``);
    see train/cache.py. Under torchrun every rank builds the whole cache."""
    from .cache import CachedFrontEnd, supports_cache
    mode = cfg.trainer.get("cache_front_end", "auto")
    if mode not in ("auto", True, False):
        raise ParameterError(f"trainer.cache_front_end must be auto, true or false, got {mode!r}")
    if mode is False or (mode == "auto" and not supports_cache(model)):
        return train_ds, val_ds
    if not supports_cache(model):
        raise ParameterError(f"trainer.cache_front_end=true but model {cfg.model._target_} has "
                             "no cacheable front end (only model=tsa_cnn has)")
    plain = GearWindows(train_ds.path, train_ds.indices, train_ds.mean[:, 0], train_ds.std[:, 0],
                        fixed_channels=angles, fault_sizes=train_ds.labels.get("fault_size"))
    cached_train = CachedFrontEnd(model, plain, augment, cfg.seed,
                                  cfg.trainer.get("noise_realisations", 4), device=device)
    cached_val = CachedFrontEnd(model, val_ds, None, cfg.seed, 0, device=device)
    if ctx.is_main:
        print(f"front end cached: {len(cached_train)} training and {len(cached_val)} validation "
              f"windows in {cached_train.build_seconds + cached_val.build_seconds:.1f} s, "
              f"{(cached_train.nbytes + cached_val.nbytes) / 2 ** 20:.0f} MiB")
    return cached_train, cached_val


def run(cfg) -> dict:
    """Train, evaluate and report; returns the metrics dict (also in metrics.json).

    Under torchrun (WORLD_SIZE > 1) this is distributed data parallel: see train/distributed.py
    for the semantics (global batch, sampler, synchronised batch norm, rank-0 outputs).
    """
    _check_training_config(cfg)
    ctx = distributed.setup(_device(cfg.trainer.device))
    try:
        return _run(cfg, ctx)
    finally:
        ctx.close()


def _run(cfg, ctx) -> dict:
    out_dir = Path(cfg.output_dir)
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    device = ctx.device
    if device.type == "cpu":
        torch.use_deterministic_algorithms(True)
    path = cfg.data.path
    info = check_dataset(path)
    split_train = split_indices(path, "train")
    tr_idx = _training_subset(cfg, split_train)
    mean, std = channel_statistics(path, tr_idx)
    augment = OmegaConf.to_container(cfg.data.augment) if cfg.data.augment else None
    # an encoder's angle (rad) reaches the model as it is: no normalisation, no noise or gain
    angles = [i for i, name in enumerate(info["channels"]) if name in ANGLE_CHANNELS]
    mean[angles], std[angles] = 0.0, 1.0
    snr = (augment or {}).get("snr_db")
    if snr is not None and (len(snr) != 2 or not float(snr[0]) <= float(snr[1])):
        raise ParameterError(f"data.augment.snr_db must be [low, high] in dB with low <= high, "
                             f"got {snr}")
    if angles and augment and augment.get("shift"):
        raise ParameterError("data.augment.shift must be 0 with a pinion_angle channel (a "
                             "circular shift breaks the angle): add data.augment.shift=0")
    unknown = set(cfg.trainer.loss_weights) - set(TASKS) - {"fault_size"}
    if unknown:
        raise ParameterError(f"trainer.loss_weights: unknown task(s) {sorted(unknown)}; the "
                             f"tasks are {', '.join(TASKS)} and fault_size")
    weights = {t: float(cfg.trainer.loss_weights.get(t, 0.0)) for t in TASKS}
    monitor = _monitored_tasks(cfg)  # (checked before the output directory was made)
    size_weight = float(cfg.trainer.loss_weights.get("fault_size", 0.0))
    if min(*weights.values(), size_weight) < 0:
        raise ParameterError(f"trainer.loss_weights must be >= 0, got "
                             f"{dict(cfg.trainer.loss_weights)}")
    va_idx = split_indices(path, "val")
    split_indices(path, "test")  # an empty test split fails here, not after the epochs
    sizes, size_scales = (None, None), None
    if size_weight > 0:
        (train_sizes, size_scales), (val_sizes, _) = (fault_size_targets(path, tr_idx),
                                                      fault_size_targets(path, va_idx))
        sizes = (train_sizes, val_sizes)
    train_ds = GearWindows(path, tr_idx, mean, std, augment=augment, seed=cfg.seed,
                           fixed_channels=angles, fault_sizes=sizes[0])
    val_ds = GearWindows(path, va_idx, mean, std, fixed_channels=angles, fault_sizes=sizes[1])
    classes = dict(CLASS_COUNTS)
    if size_weight > 0:  # a regression head beside the classes: the fault sizes
        classes["fault_size"] = len(SIZE_TARGETS)
    _resolve_teeth(cfg, path)
    _resolve_revolutions(cfg, info, path)
    try:
        model = instantiate(cfg.model, in_channels=len(info["channels"]), classes=classes)
    except Exception as exc:  # Hydra wraps the model's ValueError in an InstantiationException
        cause = exc.__cause__ if exc.__cause__ is not None else exc
        if isinstance(cause, ValueError):
            raise ParameterError(f"model: {cause}") from exc
        raise
    model = model.to(device)
    _check_order_tracking(model, info, _speed_range(path))
    _check_angle_channel(model, info)
    if ctx.is_main:  # after the checks of the config against the dataset and the model
        out_dir.mkdir(parents=True, exist_ok=True)
    model = ctx.wrap(model, find_unused_parameters=min(weights.values()) <= 0)
    optimizer = instantiate(cfg.optim)(params=model.parameters())
    scheduler = _scheduler(cfg, optimizer)
    loss_fn = torch.nn.CrossEntropyLoss()
    meta = {"format": CHECKPOINT_FORMAT, "schema_version": SCHEMA_VERSION,
            "config": OmegaConf.to_yaml(cfg), "classes": classes,
            "in_channels": len(info["channels"]), "channel_names": list(info["channels"]),
            "window_samples": info["samples"],
            "mean": [float(v) for v in mean], "std": [float(v) for v in std],
            "class_names": {t: list(CLASS_NAMES[t]) for t in TASKS},
            "sample_rate": info["sample_rate"], "speed_range_rpm": _speed_range(path, tr_idx),
            # which windows a data.train_windows subset holds (None: the whole split)
            "train_subset": (None if tr_idx.size == split_train.size else
                             hashlib.sha256(np.ascontiguousarray(tr_idx, dtype=np.int64)
                                            .tobytes()).hexdigest()[:16]),
            "data_fingerprint": _data_fingerprint(tr_idx, va_idx, mean, std),
            # what evaluate warns of: another dataset of this seed holds the same instances
            "data_seed": generation_seed(path),
            # what train.evaluate's split=auto knows the training file by
            "data_config_hash": info.get("config_hash")}
    if size_scales is not None:  # what the fault-size head's 0..1 outputs are fractions of
        meta["fault_size_scales"] = {k: float(v) for k, v in zip(SIZE_TARGETS, size_scales)}
    start_epoch, best, best_epoch, history, stale = 0, -math.inf, -1, [], 0
    last = out_dir / "last.pt"
    ck = None
    if cfg.trainer.resume and ctx.is_main and last.exists():
        try:
            ck = torch.load(last, map_location="cpu" if ctx.distributed else device,
                            weights_only=True)
        except Exception as exc:  # noqa: BLE001 - torch raises many types for foreign files
            raise ParameterError(
                f"{last} cannot be read ({str(exc).splitlines()[0]}): not a checkpoint of "
                "this program, or one whose writing was cut short before 2026-12-22 (since "
                "then a checkpoint is written whole or not at all); remove it or set "
                "trainer.resume=false to start anew") from None
    ck = ctx.broadcast(ck)  # rank 0's checkpoint on every rank
    if ck is not None:
        _check_resumable(ck, cfg, meta, last)
        ctx.unwrap(model).load_state_dict(ck["model_state"])
        # the optimiser's moments from last.pt, its hyperparameters (optim.lr, ...) from the
        # config: under scheduler=none the saved learning rate would otherwise win silently
        configured = [{k: v for k, v in g.items() if k != "params"}
                      for g in optimizer.param_groups]
        optimizer.load_state_dict(ck["optimizer_state"])
        for group, values in zip(optimizer.param_groups, configured):
            group.update(values)
        start_epoch, best, best_epoch = ck["epoch"] + 1, ck["best"], ck["best_epoch"]
        history, stale = list(ck["history"]), ck["stale"]
        if stale >= cfg.trainer.patience:  # it stopped early: launching it again adds nothing
            print(f"{last} stopped early at epoch {ck['epoch']} (no improvement for {stale} "
                  f"epochs, trainer.patience={cfg.trainer.patience}): nothing to train; raise "
                  "trainer.patience to go on")
            start_epoch = max(start_epoch, int(cfg.trainer.max_epochs))
        else:
            print(f"resuming from {last} at epoch {start_epoch}")
    if start_epoch < cfg.trainer.max_epochs:
        # after the resume check, so a wrong last.pt fails before minutes of caching
        train_ds, val_ds = _cached(cfg, ctx.unwrap(model), train_ds, val_ds, augment, angles,
                                   device, ctx)
    t_train, n_train = 0.0, 0
    for epoch in range(start_epoch, cfg.trainer.max_epochs):
        torch.manual_seed(_epoch_seed(cfg.seed, epoch, ctx.rank))
        train_ds.epoch = epoch
        if scheduler is not None:
            scheduler.set_epoch(epoch)
        lr = float(optimizer.param_groups[0]["lr"])
        model.train()
        t0 = time.perf_counter()
        total, seen = 0.0, 0
        for x, y in _loader(train_ds, ctx.per_rank_batch(cfg.data.batch_size), True,
                            cfg.data.num_workers, cfg.seed + epoch,
                            ctx.train_sampler(train_ds, cfg.seed, epoch)):
            x = _to(x, device)
            out = model(x)
            loss = sum(weights[t] * loss_fn(out[t], y[t].to(device)) for t in TASKS
                       if weights[t] > 0)
            if size_weight > 0:
                loss = loss + size_weight * torch.nn.functional.mse_loss(
                    out["fault_size"], y["fault_size"].to(device))
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * _batch_size(x)
            seen += _batch_size(x)
        total, seen = ctx.sum(total, seen)  # over ranks
        t_train += time.perf_counter() - t0
        n_train += len(train_ds)
        with _one_turn(ctx.unwrap(model)):
            pred, _, truth = ctx.predict_split(lambda m, ld: _predict(m, ld, device), model,
                                               val_ds, lambda d: _loader(d, 256, False, 0, 0))
        vm = _metrics(pred, truth)
        score = float(np.mean([vm[t]["macro_f1"] for t in monitor]))
        history.append({"epoch": epoch, "loss": total / seen, "lr": lr,
                        "val_fault_type_macro_f1": vm["fault_type"]["macro_f1"],
                        "val_fault_type_accuracy": vm["fault_type"]["accuracy"],
                        "val_severity_macro_f1": vm["severity"]["macro_f1"],
                        "val_monitored": score})
        if ctx.is_main:
            print(f"epoch {epoch}: loss {total / seen:.4f}, val fault-type macro-F1 "
                  f"{vm['fault_type']['macro_f1']:.3f}, severity macro-F1 "
                  f"{vm['severity']['macro_f1']:.3f}"
                  + (f", monitored {score:.3f}" if list(monitor) != ["fault_type"] else ""))
        state = ctx.unwrap(model).state_dict()
        if score > best:
            best, best_epoch, stale = score, epoch, 0
            if ctx.is_main:
                save_checkpoint({**meta, "model_state": state, "epoch": epoch},
                                out_dir / "best.pt")
        else:
            stale += 1
        if ctx.is_main:
            save_checkpoint({**meta, "model_state": state,
                             "optimizer_state": optimizer.state_dict(),
                             "epoch": epoch, "best": best,
                             "best_epoch": best_epoch, "history": history, "stale": stale},
                            last)
        if stale >= cfg.trainer.patience:
            print(f"early stop: no improvement for {stale} epochs")
            break
    metrics = {"best_epoch": best_epoch, "history": history,
               "train_windows": int(tr_idx.size), "train_split_windows": int(split_train.size),
               "train_windows_per_second": n_train / t_train if t_train else None}
    ctx.barrier()  # every rank done training and the last checkpoint written
    if ctx.is_main:  # the other ranks leave now rather than idle past the group's timeout
        _finish(cfg, path, out_dir, metrics, tr_idx)
    return metrics


@contextlib.contextmanager
def _one_turn(model):
    """The per-epoch validation without the evaluation's turns of a synchronous-average model
    (``SynchronousAverages.eval_turns``): k turns cost k passes of its branches, on cached
    averages k times the validation (about half an epoch's time at k = 8); the checkpoint is
    chosen on one, and the final evaluations of it (:func:`_finish`) use the configured k."""
    turns = getattr(model, "eval_turns", None)
    if turns is not None:
        model.eval_turns = 1
    try:
        yield
    finally:
        if turns is not None:
            model.eval_turns = turns


def _finish(cfg, path, out_dir: Path, metrics: dict, train_idx) -> None:
    """Final evaluations (of best.pt), the feature baseline, metrics.json and report.md."""
    evals = _evaluation_sets(cfg)
    for name, (p, split) in evals.items():
        metrics[name] = evaluate(out_dir / "best.pt", p, split, out_dir=out_dir)
    if cfg.baseline:
        from .baseline import run_baseline
        base = run_baseline(path, evals, cfg.seed, train_idx, workers=None)  # every core
        metrics["baseline_fault_type_accuracy"] = base["fault_type_accuracy"]
        metrics["baseline_severity_macro_f1"] = base["severity_macro_f1"]
        metrics["baseline_features"] = base["features"]
        metrics["baseline_windows_without_averages"] = base["windows_without_averages"]
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    _report(out_dir, metrics, evals, cfg)


def _report(out_dir: Path, metrics: dict, evals: dict, cfg):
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
    if "baseline_features" in metrics:
        averaged = any(".pinion.fm4" in n for n in metrics["baseline_features"])
        lines += ["", f"Feature baseline: a random forest per task on "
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
    lines += _target_lines(metrics, evals, cfg)
    lines += [""]
    for name, (p, split) in evals.items():
        lines.append(f"![confusion {name}](confusion_{Path(p).stem}_{split}.png)")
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
        lines += ["", f"![by SNR {name}](by_snr_{Path(p).stem}_{split}.png)"]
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
    (out_dir / "report.md").write_text("\n".join(lines) + "\n")
