"""Checkpoints: written whole or not at all, loaded safely (``torch.load(weights_only=True)``
and a model config that may build only the trusted models), and checked before a resume.

A checkpoint is a dict of plain data: the model's ``state_dict``, its config as YAML and
the metadata of :data:`CHECKPOINT_KEYS` (a ``last.pt`` also the optimiser's state and the
training history)."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from datagen.schema import MAX_CONFIG_BYTES, SCHEMA_VERSION
from gearsim import ParameterError
from gearsim._io import atomic_write
from gearsim._validation import excerpt
from gearsim._yaml import check_yaml

from .checks import _monitored_tasks
from .integrity import (DIGEST_KEY, DIGESTED, TrainingDiverged, check_finite_tensors,
                        tensors_digest, verify_checkpoint)
from .data import CLASS_COUNTS, SIZE_TARGETS, TASKS
from .models import RENAMED_MODEL_TARGETS, TRUSTED_MODEL_TARGETS
from .models.synchronous import grouped_config


CHECKPOINT_FORMAT = "gearsim-checkpoint-1"


CHECKPOINT_KEYS = ("config", "model_state", "classes", "in_channels", "window_samples",
                   "sample_rate", "mean", "std", "class_names")
"""What every checkpoint holds (besides its format and schema version)."""


def save_checkpoint(checkpoint: dict, path: Path) -> None:
    """``torch.save`` to a temporary file beside ``path``, flushed to disk, then renamed
    (:func:`gearsim._io.atomic_write`): a run killed while it saves (a walltime limit, SIGKILL,
    a requeue's signal) or a full disk leaves the previous checkpoint, never half of one (a
    full or read-only disk is a :class:`gearsim._io.WriteError`). The SHA-256 of its tensors
    is stored with them (:func:`train.integrity.tensors_digest`), and a checkpoint holding a
    value that is not finite is never written (:class:`train.integrity.TrainingDiverged`)."""
    path = Path(path)
    bad = [key for key in DIGESTED if key in checkpoint
           and _not_finite(checkpoint[key])]
    if bad:
        raise TrainingDiverged(f"{path} not written: its {', '.join(bad)} hold values that are "
                               "not finite (a diverged training; lower optim.lr)")
    checkpoint = {**checkpoint, DIGEST_KEY: tensors_digest(checkpoint)}
    # an existing file there is replaced only if it is the project's (a checkpoint)
    with atomic_write(path, "wb", what="the checkpoint", own=is_checkpoint) as fh:
        torch.save(checkpoint, fh)


def is_checkpoint(path) -> bool:
    """Whether the file at ``path`` is a checkpoint of this package (by its format key)."""
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:  # noqa: BLE001 - torch raises many types for foreign files
        return False
    return isinstance(ck, dict) and ck.get("format") == CHECKPOINT_FORMAT


def _not_finite(value) -> bool:
    try:
        check_finite_tensors(value, "")
    except ParameterError:
        return True
    return False


def _stored_config(ck, path):
    """A checkpoint's config (YAML text, within the bounds of :func:`gearsim._yaml.check_yaml`)
    as an OmegaConf node; ParameterError naming the file otherwise."""
    text = ck.get("config")
    if not isinstance(text, str):
        raise ParameterError(f"checkpoint {path}: its config must be YAML text, got "
                             f"{type(text).__name__}")
    check_yaml(text, what=f"checkpoint {path}: its config", max_bytes=MAX_CONFIG_BYTES)
    return OmegaConf.create(text)


def _one_line(exc) -> str:
    """An exception's message on one line, whole (OmegaConf's span several: the reason and
    then where), cut to a bounded length."""
    return excerpt(" ".join(str(exc).split()), 400).strip("'\"")


#: an OmegaConf resolver call, ``${name:...}`` (``oc.env``, ``oc.decode``, ...): what reaches
#: outside the stored config (the environment, new nodes); a plain ``${key}`` refers inside it
_RESOLVER = re.compile(r"(?<!\\)\$\{\s*[A-Za-z_][\w.]*\s*:")


def _interpolations(node, where="model") -> list:
    """(where, text) of the strings of a stored config (unresolved, plain data) that call a
    resolver: a model parameter is plain data, not this machine's environment."""
    if isinstance(node, str):
        return [(where, node)] if _RESOLVER.search(node) else []
    if isinstance(node, dict):
        return [x for k, v in node.items() for x in _interpolations(v, f"{where}.{k}")]
    if isinstance(node, list):
        return [x for i, v in enumerate(node) for x in _interpolations(v, f"{where}[{i}]")]
    return []


def load_checkpoint(path, map_location="cpu"):
    """Load a checkpoint safely (``weights_only=True``) and rebuild its model.

    Raises ParameterError for a file that is not a gearsim checkpoint of this version.
    """
    try:
        ck = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # noqa: BLE001 - torch raises many types for foreign files
        raise ParameterError(f"checkpoint {path} cannot be loaded safely: {_one_line(exc)}") \
            from None
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        raise ParameterError(f"checkpoint {path} is not a {CHECKPOINT_FORMAT} checkpoint")
    if ck.get("schema_version") != SCHEMA_VERSION:
        raise ParameterError(f"checkpoint {path} was trained on dataset schema "
                             f"{ck.get('schema_version')}, this code reads {SCHEMA_VERSION}")
    missing = [k for k in CHECKPOINT_KEYS if k not in ck]
    if missing:
        raise ParameterError(f"checkpoint {path} is incomplete: no {', '.join(missing)}")
    verify_checkpoint(ck, path)
    try:
        cfg = _stored_config(ck, path)
        if not isinstance(cfg.get("model"), DictConfig):
            raise ValueError("no model section")
        raw = OmegaConf.to_container(cfg.model, resolve=False)
    except ParameterError:
        raise
    except Exception as exc:  # noqa: BLE001 - a malformed stored config
        raise ParameterError(f"checkpoint {path} holds no readable model config: "
                             f"{_one_line(exc)}") from None
    found = _interpolations(raw)
    if found:  # ${oc.env:...} would read this machine's environment into the model
        where, text = found[0]
        raise ParameterError(f"checkpoint {path}: {where} is {excerpt(text, 80)}, a resolver "
                             "call, not a value; a checkpoint's model parameters are plain "
                             "data (the training writes them resolved)")
    try:  # plain references (${key}) within the config resolved; what is left is checked
        model_cfg = OmegaConf.to_container(cfg.model, resolve=True)
    except Exception as exc:  # noqa: BLE001 - a reference to a key that is not there
        raise ParameterError(f"checkpoint {path} holds no readable model config: "
                             f"{_one_line(exc)}") from None
    model_cfg = _current_model_config(model_cfg, path)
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
        raise ParameterError(f"checkpoint {path} does not match model "
                             f"{excerpt(model_cfg.get('_target_'), 80)}: {_one_line(exc)}") \
            from None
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


#: model keys added after checkpoints were written, with the value that reproduces what those
#: checkpoints did: a saved config without one reads as having it (resume, evaluation)
LATER_MODEL_KEYS = {"padding": "zeros", "max_pinion_revolutions": None,
                    "max_gear_revolutions": None, "noise_scaled": False}


#: model keys that only the evaluation reads: they may change on resume
EVALUATION_ONLY_MODEL_KEYS = ("eval_turns",)


#: model options that were tried and dropped, each with the value at which it changed
#: nothing: a stored config holding one at that value reads as without it, one that used the
#: option is refused (its model is gone)
DROPPED_MODEL_OPTIONS = {"displacement_residual": False, "centred_view_meshes": None,
                         "interpolation": "lanczos"}
#: the settings of a dropped option, which did nothing while it was off
DROPPED_MODEL_SETTINGS = ("centred_view_width", "centred_view_features")


def _current_model_config(model, path) -> dict:
    """A stored model config (resolved, plain data) as this code builds it: the keys of the
    :data:`DROPPED_MODEL_OPTIONS` left out where they changed nothing (a ParameterError naming
    the option where the checkpoint at ``path`` used one), and the targets of
    :data:`~train.models.RENAMED_MODEL_TARGETS` by their names now (the synchronous-average
    model's flat parameters grouped as it takes them)."""
    if not isinstance(model, dict):
        return model
    out = {}
    for key, value in model.items():
        if key in DROPPED_MODEL_OPTIONS:
            if value != DROPPED_MODEL_OPTIONS[key]:
                raise ParameterError(f"checkpoint {path}: model.{key}={value!r}, an option this "
                                     f"code no longer has (only {DROPPED_MODEL_OPTIONS[key]!r} "
                                     "reads); train the model anew")
        elif key not in DROPPED_MODEL_SETTINGS:
            out[key] = _current_model_config(value, path)
    target = out.get("_target_")
    if target == "train.models.OrderTracked" and "interpolation" not in model:
        # written before the order tracking was band-limited: it learnt on linear interpolation
        raise ParameterError(f"checkpoint {path}: its order tracking interpolates linearly (no "
                             "model.interpolation), which this code no longer has; train the "
                             "model anew")
    if isinstance(target, str) and target in RENAMED_MODEL_TARGETS:
        out["_target_"] = RENAMED_MODEL_TARGETS[target]
        if target == "train.models.SynchronousAverages":
            out = grouped_config(out)
    return out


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


def _check_resumable(ck, cfg, meta, last) -> None:
    """A ``last.pt`` of another model, dataset layout or schema is a clear error, not a
    state-dict mismatch; what may change on resume: epochs, patience, augmentation, schedule."""
    if (not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT
            or ck.get("schema_version") != SCHEMA_VERSION):
        raise ParameterError(f"{last} is not a {CHECKPOINT_FORMAT} checkpoint of schema "
                             f"{SCHEMA_VERSION}: choose another output_dir or trainer.resume=false")
    verify_checkpoint(ck, last)
    try:
        saved = _stored_config(ck, last)
    except ParameterError:
        raise
    except Exception as exc:  # noqa: BLE001 - a malformed stored config
        raise ParameterError(f"{last}: its config cannot be read ({_one_line(exc)}); choose "
                             "another output_dir or trainer.resume=false") from None
    for key, now, before in (
            ("model", _comparable_model(OmegaConf.to_container(cfg.model, resolve=True)),
             _comparable_model(_current_model_config(
                 OmegaConf.to_container(saved.get("model", {}), resolve=True), last))),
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


@dataclass
class TrainingState:
    """Where a training run stands: the next epoch, the best monitored validation score so far
    and its epoch, the per-epoch history and the epochs since the best."""

    epoch: int = 0
    best: float = -math.inf
    best_epoch: int = -1
    history: list = field(default_factory=list)
    stale: int = 0


def _resume(cfg, ctx, model, optimizer, meta, last: Path, device) -> TrainingState:
    """The state a run goes on from: with ``trainer.resume`` and a ``last`` checkpoint (rank
    0's, broadcast to every rank), its epoch, history, weights (into ``model``) and optimiser
    moments (into ``optimizer``, whose hyperparameters stay the config's); else a fresh start.
    A run that stopped early stays stopped (its epoch past ``trainer.max_epochs``)."""
    ck = None
    if cfg.trainer.resume and ctx.is_main and last.exists():
        try:
            ck = torch.load(last, map_location="cpu" if ctx.distributed else device,
                            weights_only=True)
        except Exception as exc:  # noqa: BLE001 - torch raises many types for foreign files
            raise ParameterError(
                f"{last} cannot be read ({_one_line(exc)}): not a checkpoint of this "
                "program (one is written whole or not at all); it is left as it is: remove "
                "it, or choose another output_dir, to start anew (trainer.resume=false does "
                "not replace it either)") from None
    ck = ctx.broadcast(ck)  # rank 0's checkpoint on every rank
    if ck is None:
        return TrainingState()
    _check_resumable(ck, cfg, meta, last)
    model.load_state_dict(ck["model_state"])
    # the optimiser's moments from last.pt, its hyperparameters (optim.lr, ...) from the
    # config: under scheduler=none the saved learning rate would otherwise win silently
    configured = [{k: v for k, v in g.items() if k != "params"}
                  for g in optimizer.param_groups]
    optimizer.load_state_dict(ck["optimizer_state"])
    for group, values in zip(optimizer.param_groups, configured):
        group.update(values)
    state = TrainingState(ck["epoch"] + 1, ck["best"], ck["best_epoch"], list(ck["history"]),
                          ck["stale"])
    if state.stale >= cfg.trainer.patience:  # it stopped early: launching it again adds nothing
        print(f"{last} stopped early at epoch {ck['epoch']} (no improvement for {state.stale} "
              f"epochs, trainer.patience={cfg.trainer.patience}): nothing to train; raise "
              "trainer.patience to go on")
        state.epoch = max(state.epoch, int(cfg.trainer.max_epochs))
    else:
        print(f"resuming from {last} at epoch {state.epoch}")
    return state
