"""``python -m train.predict checkpoint=PATH input=FILE [sample_rate=HZ] [rpm=RPM]
[reference=HEALTHY_FILE] [out=FILE.csv]``.

A recording from a rig (CSV, NPY, WAV or MATLAB .mat) is cut into windows of the checkpoint's
length; each window is classified and the probabilities are averaged over the recording. The
command prints one line per window (each task's class and its probability), whether the
recording lies outside the training data's ranges (``train.ood``: sample rate, level, speed,
spectrum) and, last, the aggregate as one JSON object; ``out`` also writes every window's
predictions and probabilities to a CSV file (written whole or not at all).

``reference=HEALTHY_FILE`` diagnoses against a recording of the same machine healthy (the
same sensor, its gears when new; at any operating point in the training range): a model that
compares with references (``model=tooth_cnn``) reads window ``i`` against the reference's
window ``i`` modulo its number of windows. The probabilities are calibrated (the checkpoint's
temperatures, fitted on its validation split with or without references).
"""

from __future__ import annotations

import csv
from pathlib import Path

import hydra
import numpy as np
import torch
from omegaconf import DictConfig

from datagen.recordings import recording_windows
from gearsim import ParameterError
from gearsim._io import atomic_write
from gearsim._validation import check_output_file, check_positive
from gearsim.overrides import exit_on_parameter_error

from .checkpoint import load_checkpoint, set_eval_turns
from .checks import ANGLE_CHANNELS
from .integrity import check_finite_outputs, check_inputs, json_text, window_scales
from .metrics import fault_sizes_in_si

__all__ = ["predict_recording"]


#: windows per forward pass of :func:`predict_recording` (the evaluation's batch size); the
#: predictions do not depend on it (each window is order-tracked on its own grid)
PREDICT_BATCH = 64


def predict_recording(checkpoint, path, sample_rate: float | None = None,
                      rpm: float | None = None, variable: str | None = None,
                      eval_turns: int | None = None, reference=None,
                      reference_variable: str | None = None) -> dict:
    """Per-window and aggregated predictions (class names and calibrated probabilities) of a
    recording.

    ``sample_rate`` (Hz) must be the checkpoint's training rate; None takes a WAV file's own
    (a clear error for a file without one). A checkpoint trained with
    ``trainer.loss_weights.fault_size`` also gives its fault-size
    estimates (``fault_size``: crack depth, spall length and depth in m, spall width as a share
    of the face width; the aggregate is their mean over the windows). ``eval_turns``
    overrides a synchronous-average model's turns (``SynchronousAverages.eval_turns``).
    ``reference``: a recording of the same machine healthy (same format and channels), for a
    model that compares with references; its speed is its own encoder's.

    A recording unlike the training data is said to be: ``warnings`` lists a speed outside
    the training range and windows whose scale lies outside the training windows' range
    (``warning`` joins them, None without any); a constant channel, a scale far beyond that
    range (:data:`train.integrity.FAR_OUTSIDE`) and outputs that are not finite are errors
    (:func:`train.integrity.check_inputs`). ``ood`` gives each window's out-of-distribution
    reasons (:func:`train.ood.ood_flags`: level, speed, spectrum shape; a list per window,
    empty where it lies inside the training data's ranges), ``ood_windows`` how many are
    flagged."""
    sample_rate = None if sample_rate is None else check_positive("sample_rate", sample_rate)
    rpm = None if rpm is None else check_positive("rpm", rpm)
    model, ck = load_checkpoint(checkpoint)
    set_eval_turns([model], eval_turns, [checkpoint])
    if reference is not None and not (getattr(model, "accepts_reference", False)
                                      and model.reference):
        raise ParameterError(f"reference: checkpoint {checkpoint} cannot compare with a "
                             "reference recording (only model=tooth_cnn with "
                             "model.reference=true can)")
    if sample_rate is not None:
        _check_rate(sample_rate, ck, "")
    # older checkpoints record only the number of their channels, not their names
    names = ck.get("channel_names") or int(ck["in_channels"])
    w, rpm, rate = recording_windows(path, sample_rate, ck["window_samples"], names,
                                     variable=variable, rpm=rpm,
                                     expected_by="the checkpoint expects", with_rate=True)
    if sample_rate is None:
        _check_rate(rate, ck, f" (the rate in the header of {path})")
    notes = []
    lo, hi = ck["speed_range_rpm"]
    if rpm is not None and not lo <= rpm <= hi:
        notes.append(f"rpm {rpm:g} lies outside the training speed range [{lo:g}, {hi:g}]")
    z = _normalised(w, ck, path)
    angles = [i for i, n in enumerate(ck.get("channel_names") or []) if n in ANGLE_CHANNELS]
    notes += check_inputs(window_scales(w), ck, f"input {path}", skip=angles,
                          means=w.mean(axis=2))
    ref = None
    if reference is not None:
        r, _ = recording_windows(reference, rate, ck["window_samples"], names,
                                 variable=reference_variable,
                                 expected_by="the checkpoint expects")
        ref = _normalised(r, ck, reference)
        notes += [f"reference: {n}" for n in
                  check_inputs(window_scales(r), ck, f"reference {reference}", skip=angles,
                               means=r.mean(axis=2))]
        ref = ref[np.arange(z.shape[0]) % ref.shape[0]]
    ranges = ck.get("input_ranges")
    ood = [[] for _ in range(z.shape[0])]
    checked = bool(ranges and isinstance(names, list))
    if checked:
        from .ood import ood_flags
        ood = ood_flags(z, names, rate, ranges, ck)
        if ref is not None:
            ood = [a + [f"reference: {b}" for b in rb]
                   for a, rb in zip(ood, ood_flags(ref, names, rate, ranges, ck))]
    model.eval()
    with torch.no_grad():  # in batches: memory bounded whatever the recording's length
        parts = []
        for i in range(0, z.shape[0], PREDICT_BATCH):
            x = torch.from_numpy(z[i:i + PREDICT_BATCH])
            if ref is not None:
                x = {"signal": x, "reference": torch.from_numpy(ref[i:i + PREDICT_BATCH])}
            parts.append(model(x))
    out = {key: torch.cat([o[key] for o in parts]) for key in parts[0]}
    check_finite_outputs(out, f"checkpoint {checkpoint} on {path}")
    temperature = ck.get("temperature_reference" if ref is not None else "temperature") or {}
    result = {"windows": int(w.shape[0]), "sample_rate": rate, "warnings": notes,
              "warning": "; ".join(notes) if notes else None, "per_window": {},
              "aggregate": {}, "probabilities": {}, "reference": ref is not None,
              "ood": ood, "ood_windows": int(sum(bool(o) for o in ood)),
              "ood_checked": checked}
    sizes = out.pop("fault_size", None)
    if sizes is not None:  # the fault-size head: fractions of the training scenario's largest
        names = list(ck["fault_size_scales"])
        est = fault_sizes_in_si(sizes.numpy(), ck)
        result["per_window"]["fault_size"] = [dict(zip(names, map(float, e))) for e in est]
        result["aggregate"]["fault_size"] = dict(zip(names, map(float, est.mean(axis=0))))
    for task, logits in out.items():
        p = torch.softmax(logits / float(temperature.get(task, 1.0)), dim=1).numpy()
        names = ck["class_names"][task]
        result["per_window"][task] = [names[i] for i in p.argmax(1)]
        result["probabilities"][task] = {n: p[:, i].astype(float) for i, n in enumerate(names)}
        mean_p = p.mean(axis=0)
        result["aggregate"][task] = {"prediction": names[int(mean_p.argmax())],
                                     "probabilities": {n: float(v) for n, v in
                                                       zip(names, mean_p)}}
    return result


def _normalised(w, ck, path):
    """Windows (windows, channels, samples) normalised with the checkpoint's statistics, as
    float32; a ParameterError where a value overflows the model's input."""
    mean = np.asarray(ck["mean"])[None, :, None]
    std = np.asarray(ck["std"])[None, :, None]
    with np.errstate(over="ignore"):
        z = ((w - mean) / std).astype(np.float32)
    if not np.all(np.isfinite(z)):
        raise ParameterError(f"input {path}: values up to {np.abs(w).max():.3g} overflow the "
                             "model's float32 input after normalisation (check the units)")
    return z


def _check_rate(rate: float, ck: dict, source: str) -> None:
    if abs(rate - ck["sample_rate"]) > 1e-9 * ck["sample_rate"]:
        raise ParameterError(f"sample_rate must be {ck['sample_rate']:g} Hz (the training "
                             f"data's); got {rate:g} Hz{source}: resample the recording first")


def write_predictions(result: dict, path) -> Path:
    """Every window's predictions and class probabilities of :func:`predict_recording` as a
    CSV file (one row per window; written under a temporary name and renamed)."""
    path = check_output_file("out", path)
    tasks = list(result["probabilities"])
    header = ["window"] + [f"predicted_{t}" for t in tasks] + [
        f"p_{t}_{n}" for t in tasks for n in result["probabilities"][t]]
    sizes = result["per_window"].get("fault_size")
    if sizes:
        header += [f"estimated_{k}" for k in sizes[0]]
    with atomic_write(path, "w", what="out") as fh:
        out = csv.writer(fh)
        out.writerow(header)
        for i in range(result["windows"]):
            row = [i] + [result["per_window"][t][i] for t in tasks] + [
                f"{v[i]:.6g}" for t in tasks for v in result["probabilities"][t].values()]
            if sizes:
                row += [f"{v:.6g}" for v in sizes[i].values()]
            out.writerow(row)
    return path


@hydra.main(config_path="../conf", config_name="predict", version_base="1.3")
@exit_on_parameter_error
def main(cfg: DictConfig) -> None:
    for key in ("checkpoint", "input"):
        if cfg.get(key) is None:
            raise ParameterError(f"{key}=PATH is required (python -m train.predict "
                                 "checkpoint=PATH input=FILE [sample_rate=HZ] [rpm=RPM])")
    if cfg.get("out"):  # before the model runs: a typo costs no time
        check_output_file("out", cfg.out)
    r = predict_recording(cfg.checkpoint, cfg.input, cfg.sample_rate, cfg.rpm, cfg.variable,
                          cfg.get("eval_turns"), cfg.get("reference"))
    tasks = [t for t in r["per_window"] if t != "fault_size"]
    for i in range(r["windows"]):  # each task's class and its probability
        print(f"window {i}: " + ", ".join(
            f"{t} {r['per_window'][t][i]} ({r['probabilities'][t][r['per_window'][t][i]][i]:.2f})"
            for t in tasks))
    if cfg.get("out"):
        print(f"per-window predictions written to {write_predictions(r, cfg.out)}")
    for note in r["warnings"]:
        print(f"warning: {note}")
    flagged = [i for i, o in enumerate(r["ood"]) if o]
    if flagged:  # the answer is an extrapolation: say why, once per reason
        reasons = sorted({reason for i in flagged for reason in r["ood"][i]})
        print(f"out of distribution: {len(flagged)} of {r['windows']} windows unlike the "
              "training data (" + "; ".join(reasons) + ")")
    elif r["ood_checked"]:
        print(f"out of distribution: no (all {r['windows']} windows within the training "
              "data's ranges)")
    print(json_text(r["aggregate"]))


if __name__ == "__main__":
    main()
