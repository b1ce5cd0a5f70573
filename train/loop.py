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
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf
from tqdm.auto import tqdm

from datagen.schema import CLASS_NAMES, SCHEMA_VERSION, check_dataset
from gearsim import ParameterError
from gearsim._io import atomic_write, check_replaceable
from gearsim._validation import excerpt

from . import distributed
from .checkpoint import CHECKPOINT_FORMAT, TrainingState, _resume, save_checkpoint
from .checks import (ANGLE_CHANNELS, _check_angle_channel, _check_augmentation,
                     _check_order_tracking, _check_training_config, _device, _loss_weights,
                     _monitored_tasks)
from .data import (CLASS_COUNTS, SIZE_TARGETS, TASKS, GearWindows, _batch_size, _loader, _to,
                   channel_statistics, fault_size_targets, split_indices)
from .datasets import (_data_fingerprint, _evaluation_sets, _resolve_revolutions,
                       _resolve_teeth, _speed_range, _training_subset, generation_seed)
from .metrics import _metrics, _predict, evaluate
from .integrity import check_training_step, check_weights, json_text, scale_range
from .report import _report, written_by_train

__all__ = ["run", "reference_name"]


def reference_name(name: str) -> str:
    """The name under which an evaluation set's metrics against its reference records are
    kept (``metrics.json``, the report): ``<name>+reference``."""
    return f"{name}+reference"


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


@dataclass
class _Data:
    """What a run trains and validates on: the training split's windows and the subset of them
    trained on (``data.train_windows``), the validation windows, their normalisation statistics
    (of the subset; an encoder's angle channels 0 and 1), the torch datasets, the model's heads
    and, with the fault-size head, what its 0..1 outputs are fractions of."""

    split_train: np.ndarray
    train_idx: np.ndarray
    val_idx: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    augment: dict | None
    angles: list
    train: GearWindows
    val: GearWindows
    classes: dict
    size_scales: np.ndarray | None
    scale_range: list | None = None
    mean_range: list | None = None


def _run(cfg, ctx) -> dict:
    out_dir = Path(cfg.output_dir)
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    device = ctx.device
    if device.type == "cpu":
        torch.use_deterministic_algorithms(True)
    path = cfg.data.path
    info = check_dataset(path)
    data, weights, size_weight = _training_data(cfg, path, info)
    model = _build_model(cfg, path, info, data.classes, device, _first_window(data.train))
    if ctx.is_main:  # after the checks of the config against the dataset and the model
        out_dir.mkdir(parents=True, exist_ok=True)
        _check_outputs_replaceable(cfg, out_dir)
    model = ctx.wrap(model, find_unused_parameters=min(weights.values()) <= 0)
    optimizer = instantiate(cfg.optim)(params=model.parameters())
    scheduler = _scheduler(cfg, optimizer)
    meta = _checkpoint_meta(cfg, path, info, data)
    state = _resume(cfg, ctx, ctx.unwrap(model), optimizer, meta, out_dir / "last.pt", device)
    if state.epoch < cfg.trainer.max_epochs:
        # after the resume check, so a wrong last.pt fails before minutes of caching
        data.train, data.val = _cached(cfg, ctx.unwrap(model), data.train, data.val,
                                       data.augment, data.angles, device, ctx)
    seconds, windows = _epochs(cfg, ctx, model, optimizer, scheduler, data, state, meta,
                               (weights, size_weight), out_dir)
    metrics = {"best_epoch": state.best_epoch, "history": state.history,
               "train_windows": int(data.train_idx.size),
               "train_split_windows": int(data.split_train.size),
               "train_windows_per_second": windows / seconds if seconds else None}
    ctx.barrier()  # every rank done training and the last checkpoint written
    if ctx.is_main:  # the other ranks leave now rather than idle past the group's timeout
        _calibrate(out_dir / "best.pt", data.val, device, bool(data.train.reference))
        _finish(cfg, path, out_dir, metrics, data.train_idx)
    return metrics


class _WithoutReference(torch.utils.data.Dataset):
    """A dataset whose items carry reference records, without them."""

    def __init__(self, ds):
        self.ds = ds

    def __len__(self):
        return len(self.ds)

    @staticmethod
    def _strip(item):
        x, y = item
        if isinstance(x, dict):
            x = {k: v for k, v in x.items()
                 if k not in ("reference", "ref_pinion", "ref_gear", "has_reference")}
        return x, y

    def __getitem__(self, i):
        return self._strip(self.ds[i])

    def __getitems__(self, indices):
        if hasattr(self.ds, "__getitems__"):
            return [self._strip(item) for item in self.ds.__getitems__(indices)]
        return [self[i] for i in indices]


def _calibrate(best: Path, val, device, reference: bool) -> None:
    """Fit each task's temperature on the validation split (``train.calibration``) for
    ``best`` and store it there: ``temperature`` without references and, for a model trained
    with them, ``temperature_reference`` with them. The checkpoint is rewritten whole (its
    predictions' classes do not change)."""
    from .calibration import fit_temperature
    from .checkpoint import load_checkpoint
    from .metrics import _logits
    model, ck = load_checkpoint(best)
    model = model.to(device)
    modes = [("temperature", _WithoutReference(val))]
    if reference:
        modes.append(("temperature_reference", val))
    for key, ds in modes:
        logits, truth, _ = _logits(model, _loader(ds, 256, False, 0, 0), device)
        ck[key] = {t: fit_temperature(logits[t], truth[t]) for t in TASKS}
        print(f"calibration ({key}): " + ", ".join(f"{t} T = {v:.3f}"
                                                   for t, v in ck[key].items()))
    save_checkpoint(ck, best)


def _check_outputs_replaceable(cfg, out_dir: Path) -> None:
    """Every file the run will write into ``out_dir`` that is already there must be one the
    project wrote (:func:`gearsim._io.check_replaceable`): checked before the first epoch, so
    that a user's file of the same name is neither replaced nor found after hours."""
    # (with trainer.resume, last.pt is read first: one that is not a checkpoint is refused)
    names = ["best.pt", "metrics.json", "report.md"]
    if not cfg.trainer.resume or not (out_dir / "last.pt").exists():
        names.append("last.pt")
    for p, split in _evaluation_sets(cfg).values():
        stem = Path(p).stem
        for tag in (split, f"{split}_reference"):
            names += [f"predictions_{stem}_{tag}.csv", f"confusion_{stem}_{tag}.png",
                      f"by_snr_{stem}_{tag}.png"]
    for name in names:
        check_replaceable(out_dir / name, "output_dir:", written_by_train)


def _training_data(cfg, path, info):
    """The :class:`_Data` of a run and its loss weights (per task, and the fault-size head's),
    the augmentation and the loss weights checked against the dataset first."""
    split_train = split_indices(path, "train")
    tr_idx = _training_subset(cfg, split_train)
    mean, std, scales = channel_statistics(path, tr_idx, window_scales=True)
    augment = OmegaConf.to_container(cfg.data.augment) if cfg.data.augment else None
    # an encoder's angle (rad) reaches the model as it is: no normalisation, no noise or gain
    angles = [i for i, name in enumerate(info["channels"]) if name in ANGLE_CHANNELS]
    mean[angles], std[angles] = 0.0, 1.0
    _check_augmentation(augment, angles)
    weights, size_weight = _loss_weights(cfg)
    va_idx = split_indices(path, "val")
    split_indices(path, "test")  # an empty test split fails here, not after the epochs
    sizes, size_scales = (None, None), None
    if size_weight > 0:
        (train_sizes, size_scales), (val_sizes, _) = (fault_size_targets(path, tr_idx),
                                                      fault_size_targets(path, va_idx))
        sizes = (train_sizes, val_sizes)
    reference = bool(OmegaConf.select(cfg, "data.reference", default=False))
    train_ds = GearWindows(path, tr_idx, mean, std, augment=augment, seed=cfg.seed,
                           fixed_channels=angles, fault_sizes=sizes[0], reference=reference)
    val_ds = GearWindows(path, va_idx, mean, std, fixed_channels=angles, fault_sizes=sizes[1],
                         reference=reference)
    classes = dict(CLASS_COUNTS)
    if size_weight > 0:  # a regression head beside the classes: the fault sizes
        classes["fault_size"] = len(SIZE_TARGETS)
    data = _Data(split_train, tr_idx, va_idx, mean, std, augment, angles, train_ds, val_ds,
                 classes, size_scales, scale_range(scales[0]), scale_range(scales[1]))
    return data, weights, size_weight


def _build_model(cfg, path, info, classes, device, sample=None):
    """The model of ``cfg.model`` with its ``auto`` values resolved from the dataset, on
    ``device``, checked against the dataset's windows and channels."""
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
    if OmegaConf.select(cfg, "data.reference", default=False) and not (
            getattr(model, "accepts_reference", False) and model.reference):
        raise ParameterError(f"data.reference=true: model {cfg.model._target_} cannot compare "
                             "with a reference record (model=tooth_cnn with "
                             "model.reference=true can)")
    _check_order_tracking(model, info, _speed_range(path))
    _check_angle_channel(model, info)
    if sample is not None:
        _check_takes_windows(cfg, model, sample, info, device)
    return model


def _first_window(ds: GearWindows) -> np.ndarray:
    """The first window of ``ds`` normalised as it trains, read through a file of its own
    (the dataset's handle is opened in the process that reads it, after any fork)."""
    import h5py

    from datagen.schema import read_window
    with h5py.File(ds.path, "r") as f:
        x = read_window(f["signals"], int(ds.indices[0]), ds.path)
    return ((x - ds.mean) / ds.std).astype(np.float32)


def _check_takes_windows(cfg, model, sample, info, device) -> None:
    """One training window through the model (evaluation mode, the random state kept): a
    model that cannot take the dataset's windows (too short for its pooling stages, say) is
    a ParameterError naming the model and the window, before anything is written."""
    x = torch.as_tensor(sample)[None].to(device)
    was_training = model.training
    try:
        with torch.random.fork_rng(devices=[device] if device.type == "cuda" else []):
            model.eval()
            with torch.no_grad():
                model(x)
    except (RuntimeError, ValueError, IndexError) as exc:
        reason = excerpt(" ".join(str(exc).split()), 300).strip("'\"")
        raise ParameterError(f"model {cfg.model._target_} cannot take the windows of "
                             f"{cfg.data.path} ({info['samples']} samples x "
                             f"{len(info['channels'])} channels): {reason}; longer windows "
                             "(datagen window_samples) or a model with fewer pooling stages "
                             "(model.blocks)") from None
    finally:
        model.train(was_training)


def _stored_config(cfg) -> str:
    """The run's config as a checkpoint stores it (YAML): the model section resolved, so that
    loading it reads plain values (train/checkpoint.py refuses resolver calls there)."""
    plain = OmegaConf.to_container(cfg, resolve=False)
    plain["model"] = OmegaConf.to_container(cfg.model, resolve=True)
    return OmegaConf.to_yaml(plain)


def _checkpoint_meta(cfg, path, info, data: _Data) -> dict:
    """What every checkpoint of the run holds besides its weights (train/checkpoint.py)."""
    tr_idx = data.train_idx
    meta = {"format": CHECKPOINT_FORMAT, "schema_version": SCHEMA_VERSION,
            "config": _stored_config(cfg), "classes": data.classes,
            "in_channels": len(info["channels"]), "channel_names": list(info["channels"]),
            "window_samples": info["samples"],
            "mean": [float(v) for v in data.mean], "std": [float(v) for v in data.std],
            "class_names": {t: list(CLASS_NAMES[t]) for t in TASKS},
            "sample_rate": info["sample_rate"], "speed_range_rpm": _speed_range(path, tr_idx),
            # which windows a data.train_windows subset holds (None: the whole split)
            "train_subset": (None if tr_idx.size == data.split_train.size else
                             hashlib.sha256(np.ascontiguousarray(tr_idx, dtype=np.int64)
                                            .tobytes()).hexdigest()[:16]),
            "data_fingerprint": _data_fingerprint(tr_idx, data.val_idx, data.mean, data.std),
            # what evaluate warns of: another dataset of this seed holds the same instances
            "data_seed": generation_seed(path),
            # what train.evaluate's split=auto knows the training file by
            "data_config_hash": info.get("config_hash"),
            # trained against reference records (train.evaluate's reference=auto uses them)
            "reference": bool(data.train.reference),
            # what a signal to classify is compared with (train.integrity.check_inputs)
            "window_scale_range": data.scale_range, "window_mean_range": data.mean_range,
            # the speeds and spectra train.ood flags a window outside of (predict prints it)
            "input_ranges": _input_ranges(data.train, info)}
    if data.size_scales is not None:  # what the fault-size head's 0..1 outputs are fractions of
        meta["fault_size_scales"] = {k: float(v) for k, v in zip(SIZE_TARGETS,
                                                                  data.size_scales)}
    return meta


#: the training windows :func:`_input_ranges` reads at most (evenly spaced over the split)
INPUT_RANGE_WINDOWS = 2000


def _input_ranges(windows: GearWindows, info) -> dict:
    """:func:`train.ood.input_ranges` of (up to :data:`INPUT_RANGE_WINDOWS` of) the training
    windows, normalised as the model reads them, and of their reference records."""
    from .ood import input_ranges
    n = len(windows)
    pick = np.unique(np.linspace(0, n - 1, min(n, INPUT_RANGE_WINDOWS)).round().astype(int))

    def read():
        for i in pick:
            yield windows.window(int(i))
            if windows.reference:
                yield windows.reference_window(int(i))
    return input_ranges(read(), info["channels"], info["sample_rate"])


def _epochs(cfg, ctx, model, optimizer, scheduler, data: _Data, state: TrainingState, meta,
            loss_weights, out_dir: Path):
    """The epochs from ``state.epoch`` on: train, validate, keep the best checkpoint and the
    last, stop early after ``trainer.patience`` epochs without improvement. Returns the
    seconds spent training and the windows trained on (for the throughput)."""
    device = ctx.device
    monitor = _monitored_tasks(cfg)
    t_train, n_train = 0.0, 0
    for epoch in range(state.epoch, cfg.trainer.max_epochs):
        torch.manual_seed(_epoch_seed(cfg.seed, epoch, ctx.rank))
        data.train.epoch = epoch
        if scheduler is not None:
            scheduler.set_epoch(epoch)
        lr = float(optimizer.param_groups[0]["lr"])
        model.train()
        t0 = time.perf_counter()
        loader = _loader(data.train, ctx.per_rank_batch(cfg.data.batch_size), True,
                         cfg.data.num_workers, cfg.seed + epoch,
                         ctx.train_sampler(data.train, cfg.seed, epoch))
        total, seen = ctx.sum(*_train_epoch(model, loader, optimizer, loss_weights, device,
                                            epoch, progress=ctx.is_main))
        check_weights(ctx.unwrap(model), epoch, lr)  # before they are validated or saved
        t_train += time.perf_counter() - t0
        n_train += len(data.train)
        with _one_turn(ctx.unwrap(model)):
            pred, _, truth = ctx.predict_split(lambda m, ld: _predict(m, ld, device), model,
                                               data.val, lambda d: _loader(d, 256, False, 0, 0))
        vm = _metrics(pred, truth)
        score = float(np.mean([vm[t]["macro_f1"] for t in monitor]))
        state.history.append({"epoch": epoch, "loss": total / seen, "lr": lr,
                              "val_fault_type_macro_f1": vm["fault_type"]["macro_f1"],
                              "val_fault_type_accuracy": vm["fault_type"]["accuracy"],
                              "val_severity_macro_f1": vm["severity"]["macro_f1"],
                              "val_monitored": score})
        if ctx.is_main:
            print(f"epoch {epoch}: loss {total / seen:.4f}, val fault-type macro-F1 "
                  f"{vm['fault_type']['macro_f1']:.3f}, severity macro-F1 "
                  f"{vm['severity']['macro_f1']:.3f}"
                  + (f", monitored {score:.3f}" if list(monitor) != ["fault_type"] else ""))
        _save_epoch(ctx, ctx.unwrap(model).state_dict(), optimizer, state, epoch, score, meta,
                    out_dir)
        if state.stale >= cfg.trainer.patience:
            print(f"early stop: no improvement for {state.stale} epochs")
            break
    return t_train, n_train


def _train_epoch(model, loader, optimizer, loss_weights, device, epoch=0,
                 progress=False):
    """One pass over ``loader``: the summed loss and the number of windows (this rank's).
    A non-finite loss or gradient stops it (:class:`train.integrity.TrainingDiverged`)
    before the optimiser steps. ``progress``: a tqdm bar over the batches on stderr."""
    weights, size_weight = loss_weights
    loss_fn = torch.nn.CrossEntropyLoss()
    total, seen = 0.0, 0
    batches = tqdm(loader, desc=f"epoch {epoch}", unit="batch", leave=False, mininterval=1.0,
                   disable=not progress)
    for batch, (x, y) in enumerate(batches):
        x = _to(x, device)
        out = model(x)
        loss = sum(weights[t] * loss_fn(out[t], y[t].to(device)) for t in TASKS
                   if weights[t] > 0)
        if size_weight > 0:
            loss = loss + size_weight * torch.nn.functional.mse_loss(
                out["fault_size"], y["fault_size"].to(device))
        optimizer.zero_grad()
        loss.backward()
        value = check_training_step(loss, model, epoch, batch,
                                    float(optimizer.param_groups[0]["lr"]))
        optimizer.step()
        total += value * _batch_size(x)
        seen += _batch_size(x)
    return total, seen


def _save_epoch(ctx, model_state, optimizer, state: TrainingState, epoch, score, meta,
                out_dir: Path) -> None:
    """``state`` after an epoch of validation score ``score``; ``best.pt`` where the score is
    the best so far, ``last.pt`` after every epoch (rank 0 writes them)."""
    if score > state.best:
        state.best, state.best_epoch, state.stale = score, epoch, 0
        if ctx.is_main:
            save_checkpoint({**meta, "model_state": model_state, "epoch": epoch},
                            out_dir / "best.pt")
    else:
        state.stale += 1
    if ctx.is_main:
        save_checkpoint({**meta, "model_state": model_state,
                         "optimizer_state": optimizer.state_dict(),
                         "epoch": epoch, "best": state.best,
                         "best_epoch": state.best_epoch, "history": state.history,
                         "stale": state.stale}, out_dir / "last.pt")


def _epoch_seed(seed: int, epoch: int, rank: int) -> int:
    """The torch seed of one epoch on one rank (dropout, the averages' random turns): drawn
    from (seed, epoch, rank) alone, so that a run resumed at an epoch draws what the
    uninterrupted run drew there."""
    return int(np.random.SeedSequence([int(seed), int(epoch), int(rank), EPOCH_SEED_STREAM])
               .generate_state(1, dtype=np.uint64)[0] >> 1)


#: fourth word of the per-epoch torch seed (its own stream beside the others of the seed)
EPOCH_SEED_STREAM = 0xE70C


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
    reference = bool(OmegaConf.select(cfg, "data.reference", default=False))
    with_reference = {}  # the sets also evaluated against their reference records
    for name, (p, split) in evals.items():
        metrics[name] = evaluate(out_dir / "best.pt", p, split, out_dir=out_dir,
                                 reference=False)
        if reference and check_dataset(p).get("reference"):
            with_reference[name] = (p, split)
            metrics[reference_name(name)] = evaluate(out_dir / "best.pt", p, split,
                                                     out_dir=out_dir, reference=True)
    if cfg.baseline:
        from .baseline import run_baseline
        base = run_baseline(path, evals, cfg.seed, train_idx, workers=None)  # every core
        metrics["baseline_fault_type_accuracy"] = base["fault_type_accuracy"]
        metrics["baseline_severity_macro_f1"] = base["severity_macro_f1"]
        metrics["baseline_features"] = base["features"]
        metrics["baseline_windows_without_averages"] = base["windows_without_averages"]
        if with_reference:  # the forests on the features of the window and of its reference
            base = run_baseline(path, with_reference, cfg.seed, train_idx, workers=None,
                                reference=True)
            for key in ("fault_type_accuracy", "severity_macro_f1"):
                metrics[f"baseline_{key}"].update(
                    {reference_name(k): v for k, v in base[key].items()})
    evals = {**evals, **{reference_name(k): v for k, v in with_reference.items()}}
    with atomic_write(out_dir / "metrics.json", "w", what="metrics.json",
                      own=written_by_train) as fh:
        fh.write(json_text(metrics, indent=2))
    _report(out_dir, metrics, evals, cfg)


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
                        fixed_channels=angles, fault_sizes=train_ds.labels.get("fault_size"),
                        reference=train_ds.reference)
    cached_train = CachedFrontEnd(model, plain, augment, cfg.seed,
                                  cfg.trainer.get("noise_realisations", 4), device=device,
                                  progress=ctx.is_main)
    cached_val = CachedFrontEnd(model, val_ds, None, cfg.seed, 0, device=device,
                                progress=ctx.is_main)
    if ctx.is_main:
        print(f"front end cached: {len(cached_train)} training and {len(cached_val)} validation "
              f"windows in {cached_train.build_seconds + cached_val.build_seconds:.1f} s, "
              f"{(cached_train.nbytes + cached_val.nbytes) / 2 ** 20:.0f} MiB")
    return cached_train, cached_val
