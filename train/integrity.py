"""What a classifier proves before it answers: in condition monitoring a silent "healthy" is
the worst possible answer, so a model that is broken, or asked about a signal unlike its
training data, says so (docs/reliability.md).

* Training stops with :class:`TrainingDiverged` at the first non-finite loss or gradient,
  and at weights that are no longer finite, naming the epoch, the batch and what to do;
  no checkpoint with non-finite tensors is ever written (:func:`check_finite_tensors`).
* A checkpoint carries the SHA-256 of its tensors and statistics (:func:`tensors_digest`,
  key :data:`DIGEST_KEY`); loading recomputes it and refuses a mismatch (a damaged file) or a
  non-finite tensor (:func:`verify_checkpoint`).
* Evaluation and prediction refuse non-finite model outputs (:func:`check_finite_outputs`).
* A checkpoint stores the range of the training windows' scale per channel (the standard
  deviation of each window, :func:`window_scales`); a signal whose typical (median) window
  lies outside it gets a warning, and one with a window more than :data:`FAR_OUTSIDE` times
  beyond it (a wrong unit, a broken sensor) or a constant one an error
  (:func:`check_inputs`). Single windows in the tails are not warned of: a sample of the
  training distribution exceeds the training windows' extremes now and then.
* JSON output never holds NaN (:func:`json_text`).
"""

from __future__ import annotations

import hashlib
import math

import numpy as np

from gearsim import ParameterError
from gearsim._io import finite_or_none, json_text  # noqa: F401 - re-exported

__all__ = ["TrainingDiverged", "DIGEST_KEY", "FAR_OUTSIDE", "tensors_digest",
           "check_finite_tensors", "verify_checkpoint", "check_training_step",
           "check_finite_outputs", "check_weights", "window_scales", "scale_range", "check_inputs",
           "json_text", "finite_or_none"]

#: the checkpoint key of :func:`tensors_digest`
DIGEST_KEY = "tensors_sha256"
#: the checkpoint entries the digest covers (those present): what the predictions depend on
DIGESTED = ("model_state", "optimizer_state", "mean", "std", "window_scale_range",
            "window_mean_range")
#: how far beyond the training windows' range of scales a window may lie (a factor) before
#: it is refused rather than warned of: four decades, beyond any slip of units between g,
#: m/s^2 and mm/s^2 (at most 10^3) and of a sensor's gain, so that what is refused is not a
#: vibration signal of the kind the model was trained on
FAR_OUTSIDE = 1e4


class TrainingDiverged(ParameterError):
    """Training produced a non-finite loss, gradient or weight."""


def _tensors(value, prefix=""):
    """(name, tensor or array) pairs of a nested state (dicts, lists, tensors, numbers) in a
    fixed order."""
    import torch

    if isinstance(value, torch.Tensor):
        yield prefix, value
    elif isinstance(value, np.ndarray):
        yield prefix, value
    elif isinstance(value, dict):
        for key in sorted(value, key=str):
            yield from _tensors(value[key], f"{prefix}.{key}" if prefix else str(key))
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            yield from _tensors(v, f"{prefix}[{i}]")
    elif isinstance(value, (int, float, bool)) or value is None:
        yield prefix, value


def _bytes(value) -> bytes:
    import torch

    if isinstance(value, torch.Tensor):
        t = value.detach().cpu().contiguous().reshape(-1)
        return (f"{t.dtype}{tuple(value.shape)}".encode()
                + t.view(torch.uint8).numpy().tobytes())
    if isinstance(value, np.ndarray):
        a = np.ascontiguousarray(value)
        return f"{a.dtype}{a.shape}".encode() + a.tobytes()
    return repr(value).encode()


def tensors_digest(checkpoint: dict) -> str:
    """SHA-256 (hex) of the entries :data:`DIGESTED` of a checkpoint: every tensor's name,
    dtype, shape and bytes, and every number, in a fixed order."""
    h = hashlib.sha256()
    for key in DIGESTED:
        if key in checkpoint:
            for name, value in _tensors(checkpoint[key], key):
                h.update(name.encode() + b"\0" + _bytes(value) + b"\0")
    return h.hexdigest()


def _non_finite(value, prefix) -> list:
    import torch

    bad = []
    for name, v in _tensors(value, prefix):
        if isinstance(v, torch.Tensor):
            if v.is_floating_point() or v.is_complex():
                if not bool(torch.isfinite(v).all()):
                    bad.append(name)
        elif isinstance(v, np.ndarray):
            if np.issubdtype(v.dtype, np.inexact) and not np.all(np.isfinite(v)):
                bad.append(name)
        elif isinstance(v, float) and not math.isfinite(v):
            bad.append(name)
    return bad


def check_finite_tensors(state, what: str, prefix: str = "") -> None:
    """Refuse (:class:`ParameterError`) a state (tensors, arrays, numbers, nested) holding
    a value that is not finite; the message names the first few tensors."""
    bad = _non_finite(state, prefix)
    if bad:
        raise ParameterError(f"{what}: {len(bad)} tensor(s) hold values that are not finite "
                             f"({', '.join(bad[:3])}{', ...' if len(bad) > 3 else ''})")


def verify_checkpoint(checkpoint: dict, path) -> None:
    """A loaded checkpoint's tensors against its digest, and all of them finite; a
    :class:`ParameterError` naming the file otherwise. A checkpoint written before the digest
    has none and is checked for finite values only."""
    stored = checkpoint.get(DIGEST_KEY)
    if stored is not None and stored != tensors_digest(checkpoint):
        raise ParameterError(f"checkpoint {path} is damaged: its tensors do not match their "
                             "SHA-256 digest (a changed or corrupted file); train it again or "
                             "restore a copy")
    for key in DIGESTED:
        if key in checkpoint:
            try:
                check_finite_tensors(checkpoint[key], f"checkpoint {path}", key)
            except ParameterError as exc:
                raise ParameterError(f"{exc}: a model that diverged or a damaged file, refused "
                                     "(its outputs would be meaningless)") from None
    std = checkpoint.get("std")
    if std is not None and not np.all(np.asarray(std, dtype=float) > 0):
        raise ParameterError(f"checkpoint {path}: its normalisation std {std} must be > 0")


def check_training_step(loss, model, epoch: int, batch: int, lr: float) -> float:
    """After ``loss.backward()``: the loss and the gradients' norm must be finite (the norm is
    what every rank shares after the gradients' all-reduce, so every rank stops at once);
    :class:`TrainingDiverged` otherwise. Returns the loss as a float."""
    import torch

    value = float(loss.detach())
    params = [p for p in model.parameters() if p.grad is not None]
    norm = (float(torch.nn.utils.clip_grad_norm_(params, float("inf"))) if params else 0.0)
    if not (math.isfinite(value) and math.isfinite(norm)):
        what = (f"the loss is {value:g}" if not math.isfinite(value)
                else f"the gradients' norm is {norm:g} (loss {value:.3g})")
        raise TrainingDiverged(_diverged(what, epoch, batch, lr))
    return value


def check_weights(model, epoch: int, lr: float) -> None:
    """The weights after an epoch: all finite (checked before they are validated or saved);
    :class:`TrainingDiverged` otherwise."""
    bad = _non_finite(dict(model.state_dict()), "")
    if bad:
        raise TrainingDiverged(_diverged(f"the weights {', '.join(bad[:3])} are not finite",
                                         epoch, None, lr))


def _diverged(what: str, epoch: int, batch, lr: float) -> str:
    where = f"epoch {epoch}" + (f", batch {batch}" if batch is not None else "")
    return (f"training diverged at {where}: {what}; lower the learning rate (optim.lr={lr:g} "
            "now: a tenth of it or less) and start again with trainer.resume=false; no "
            "checkpoint with these weights was written (the last one written is kept)")


def check_finite_outputs(outputs: dict, where: str, first_window: int = 0) -> None:
    """Refuse a model's outputs (task -> tensor or array, windows first) that are not finite:
    a broken model says so instead of giving its argmax (class 0, healthy)."""
    for task, value in outputs.items():
        a = value.detach().float().cpu().numpy() if hasattr(value, "detach") else \
            np.asarray(value, dtype=float)
        if a.size and not np.all(np.isfinite(a)):
            rows = np.flatnonzero(~np.all(np.isfinite(a.reshape(a.shape[0], -1)), axis=1))
            raise ParameterError(f"{where}: the model's {task} outputs are not finite for "
                                 f"{rows.size} of {a.shape[0]} windows (e.g. window "
                                 f"{first_window + int(rows[0])}): a diverged or damaged model, "
                                 "or inputs it cannot handle; refusing to classify")


def window_scales(windows: np.ndarray) -> np.ndarray:
    """The scale of each window and channel, (windows, channels): the standard deviation
    over the window's samples (in the signal's unit)."""
    w = np.asarray(windows, dtype=np.float64)
    return w.std(axis=2)


def scale_range(scales: np.ndarray) -> list:
    """[[lowest, highest] per channel] of :func:`window_scales` (or of the windows' means)
    over the training windows."""
    s = np.asarray(scales, dtype=np.float64)
    return [[float(s[:, c].min()), float(s[:, c].max())] for c in range(s.shape[1])]


def check_inputs(scales: np.ndarray, checkpoint: dict, where: str, skip=(),
                 means: np.ndarray | None = None) -> list:
    """Windows' scales (windows, channels) against the training range stored in the
    checkpoint (``window_scale_range``; a checkpoint without one checks nothing): a constant
    channel, or one more than :data:`FAR_OUTSIDE` times beyond the range, is a
    :class:`ParameterError`; one outside the range is returned as a warning sentence.
    ``skip``: channels not checked (an encoder's angle). ``means`` (windows, channels), the
    windows' means, are checked against ``window_mean_range`` alike: an offset within the
    largest training window's standard deviation of the training windows' means is none, a
    typical window beyond it is warned of, one :data:`FAR_OUTSIDE` times that standard
    deviation away refused (a sensor's bias, or a signal in another unit)."""
    ranges = checkpoint.get("window_scale_range")
    offsets = checkpoint.get("window_mean_range")
    names = checkpoint.get("channel_names") or [f"channel {c}" for c in range(scales.shape[1])]
    warnings = []
    if ranges is None:
        return warnings
    for c, (lo, hi) in enumerate(ranges):
        if c in skip or c >= scales.shape[1]:
            continue
        s = scales[:, c]
        if np.any(s == 0):
            raise ParameterError(f"{where}: {names[c]} is constant over window "
                                 f"{int(np.flatnonzero(s == 0)[0])}: no vibration to classify "
                                 "(a dead or disconnected sensor?)")
        low, high, typical = float(s.min()), float(s.max()), float(np.median(s))
        if high > hi * FAR_OUTSIDE or low < lo / FAR_OUTSIDE:
            ratio = high / hi if high > hi * FAR_OUTSIDE else lo / low
            raise ParameterError(
                f"{where}: {names[c]} has windows of standard deviation {low:.3g} to "
                f"{high:.3g}, {ratio:.3g} times beyond what the model was trained on "
                f"({lo:.3g} to {hi:.3g}): not a signal of the kind it knows (check the units "
                "and the sensor); refusing to classify")
        if means is not None and offsets is not None and c < len(offsets):
            m_lo, m_hi = offsets[c]
            m = means[:, c]
            centre, spread = 0.5 * (m_lo + m_hi), 0.5 * (m_hi - m_lo) + hi
            far = float(np.max(np.abs(m - centre)))
            if far > FAR_OUTSIDE * hi:
                raise ParameterError(
                    f"{where}: {names[c]} has windows whose mean lies {far:.3g} from the "
                    f"training windows' ({m_lo:.3g} to {m_hi:.3g}), {far / hi:.3g} times their "
                    f"largest standard deviation {hi:.3g}: not a signal of the kind the model "
                    "knows (an offset, or another unit); refusing to classify")
            median = float(np.median(m))
            if abs(median - centre) > spread:
                warnings.append(f"{names[c]}: the windows' median mean {median:.3g} lies "
                                f"outside the training windows' means ({m_lo:.3g} to "
                                f"{m_hi:.3g}) widened by their largest standard deviation "
                                f"{hi:.3g}: an offset the model never saw; the classes are "
                                "an extrapolation")
        if not lo <= typical <= hi:  # the typical window, not a tail of the training's
            outside = int(np.sum((s > hi) | (s < lo)))
            warnings.append(f"{names[c]}: the windows' median standard deviation {typical:.3g} "
                            f"lies outside the training windows' range [{lo:.3g}, {hi:.3g}] "
                            f"({outside} of {s.size} windows outside it): the classes are an "
                            "extrapolation")
    return warnings
