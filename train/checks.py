"""Checks of the training config that nothing downstream would name when wrong, and of the
model against the dataset it is to read (``python -m train``); each a ParameterError naming the
field and its limit, raised before the output directory is made."""

from __future__ import annotations

import warnings

import torch
from omegaconf import OmegaConf

from gearsim import ParameterError

from .data import TASKS
from .datasets import _averaged_revolutions, _evaluation_sets

#: the dataset channels that hold a shaft angle (rad) rather than a vibration
ANGLE_CHANNELS = ("pinion_angle",)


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
    """The ranges of the training config's numbers that nothing downstream would name when
    wrong (their types and the names of the keys are the schema's, train/config.py; the
    optimiser's, a ``_target_`` config of its own, are checked here), the extra evaluation
    sets, the targets and the monitored tasks."""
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


TARGET_KEYS = ("fault_type_accuracy", "severity_macro_f1", "reference_fault_type_accuracy",
               "reference_severity_macro_f1", "shifted_set", "shifted_fault_type_accuracy",
               "shifted_reference_fault_type_accuracy", "heldout_set",
               "heldout_fault_type_accuracy", "heldout_reference_fault_type_accuracy")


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
        if value is not None and not key.endswith("_set"):
            check_range(f"targets.{key}", value, 0.0, 1.0)


def _monitored_tasks(cfg) -> list:
    """The tasks whose validation macro-F1s, averaged, choose the checkpoint and drive the
    early stopping (``trainer.monitor``: a task name or a list of them)."""
    value = OmegaConf.select(cfg, "trainer.monitor", default="fault_type")
    tasks = [value] if isinstance(value, str) else list(value or [])
    if not tasks or any(t not in TASKS for t in tasks) or len(set(tasks)) != len(tasks):
        raise ParameterError(f"trainer.monitor must be one or more distinct tasks of "
                             f"{', '.join(TASKS)}, got {value}")
    return tasks


def _check_augmentation(augment, angles) -> None:
    """``data.augment``: an SNR range ``snr_db`` of [low, high] dB, and no circular shift where
    a channel is an encoder's angle (``angles``, its indices)."""
    snr = (augment or {}).get("snr_db")
    if snr is not None and (len(snr) != 2 or not float(snr[0]) <= float(snr[1])):
        raise ParameterError(f"data.augment.snr_db must be [low, high] in dB with low <= high, "
                             f"got {snr}")
    if angles and augment and augment.get("shift"):
        raise ParameterError("data.augment.shift must be 0 with a pinion_angle channel (a "
                             "circular shift breaks the angle): add data.augment.shift=0")


def _loss_weights(cfg):
    """``trainer.loss_weights``: the weight of each task of :data:`TASKS` (0 where not given)
    and of the fault-size head, all >= 0 and no other key."""
    unknown = set(cfg.trainer.loss_weights) - set(TASKS) - {"fault_size"}
    if unknown:
        raise ParameterError(f"trainer.loss_weights: unknown task(s) {sorted(unknown)}; the "
                             f"tasks are {', '.join(TASKS)} and fault_size")
    weights = {t: float(cfg.trainer.loss_weights.get(t, 0.0)) for t in TASKS}
    size_weight = float(cfg.trainer.loss_weights.get("fault_size", 0.0))
    if min(*weights.values(), size_weight) < 0:
        raise ParameterError(f"trainer.loss_weights must be >= 0, got "
                             f"{dict(cfg.trainer.loss_weights)}")
    return weights, size_weight


def _check_angle_channel(model, info) -> None:
    """An order-tracking model reads the shaft angle from its ``angle_channel``: that must be
    the dataset's encoder channel (``pinion_angle``), not a vibration channel."""
    from .models import OrderTracked
    averaged = hasattr(model, "shafts")  # the synchronous-average models (tsa_cnn, tooth_cnn)
    if not (averaged or isinstance(model, OrderTracked)):
        return
    names = list(info["channels"])
    angles = [i for i, name in enumerate(names) if name in ANGLE_CHANNELS]
    field = "model.averaging.angle_channel" if averaged else "model.angle_channel"
    if angles != [model.angle_channel]:
        raise ParameterError(
            f"{field} is channel {model.angle_channel} ({names[model.angle_channel]})"
            f" of {', '.join(names)}; the model needs the encoder there: "
            + (f"{field}={angles[0]}" if len(angles) == 1 else
               "generate the dataset with channels=[housing_acceleration,pinion_angle]"))


def _check_order_tracking(model, info, speed_range_rpm):
    """Warn when an order-tracking model asks for more revolutions than the slowest window
    has (the rest is padded); a synchronous average that would average padding is an error."""
    from .models import OrderTracked
    revs = info["samples"] / info["sample_rate"] * float(speed_range_rpm[0]) / 60.0
    if hasattr(model, "shafts"):  # the synchronous-average models (tsa_cnn, tooth_cnn)
        revs = _averaged_revolutions(info, speed_range_rpm)
        shafts = model.shafts
        if revs < shafts.pinion_revolutions_needed:
            raise ParameterError(
                f"model.averaging.pinion_revolutions={shafts.pinion_revolutions} and "
                f"model.averaging.gear_revolutions={shafts.gear_revolutions} need "
                f"{shafts.pinion_revolutions_needed:.2f} pinion revolutions per window, but a "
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
