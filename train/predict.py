"""``python -m train.predict checkpoint=PATH input=FILE sample_rate=HZ rpm=RPM [out=FILE.csv]``.

A recording from a rig (CSV, NPY, WAV or MATLAB .mat) is cut into windows of the checkpoint's
length; each window is classified and the probabilities are averaged over the recording.
"""

from __future__ import annotations

import json

import hydra
import numpy as np
import torch
from omegaconf import DictConfig

from datagen.recordings import cut_windows, read_recording
from gearsim import ParameterError
from gearsim.cli import exit_on_parameter_error

from .engine import fault_sizes_in_si, load_checkpoint

__all__ = ["predict_recording"]


def predict_recording(checkpoint, path, sample_rate: float, rpm: float | None = None,
                      variable: str | None = None) -> dict:
    """Per-window and aggregated predictions (class names and probabilities) of a recording.

    A checkpoint trained with ``trainer.loss_weights.fault_size`` also gives its fault-size
    estimates (``fault_size``: crack depth, spall length and depth in m, spall width as a share
    of the face width; the aggregate is their mean over the windows)."""
    model, ck = load_checkpoint(checkpoint)
    x, file_rate = read_recording(path, variable)
    if file_rate is not None and abs(file_rate - sample_rate) > 1e-9 * sample_rate:
        raise ParameterError(f"sample_rate={sample_rate:g} Hz disagrees with the file's "
                             f"{file_rate:g} Hz")
    if abs(sample_rate - ck["sample_rate"]) > 1e-9 * ck["sample_rate"]:
        raise ParameterError(f"sample_rate must be {ck['sample_rate']:g} Hz (the training data's);"
                             f" got {sample_rate:g} Hz: resample the recording first")
    if x.shape[0] != ck["in_channels"]:
        raise ParameterError(f"input has {x.shape[0]} channel(s), the checkpoint expects "
                             f"{ck['in_channels']}")
    lo, hi = ck["speed_range_rpm"]
    warning = None
    if rpm is not None and not lo <= rpm <= hi:
        warning = f"rpm {rpm:g} lies outside the training speed range [{lo:g}, {hi:g}]"
    w = cut_windows(x, ck["window_samples"])
    mean = np.asarray(ck["mean"])[None, :, None]
    std = np.asarray(ck["std"])[None, :, None]
    with torch.no_grad():
        out = model.eval()(torch.from_numpy(((w - mean) / std).astype(np.float32)))
    result = {"windows": int(w.shape[0]), "warning": warning, "per_window": {},
              "aggregate": {}}
    sizes = out.pop("fault_size", None)
    if sizes is not None:  # the fault-size head: fractions of the training scenario's largest
        names = list(ck["fault_size_scales"])
        est = fault_sizes_in_si(sizes.numpy(), ck)
        result["per_window"]["fault_size"] = [dict(zip(names, map(float, e))) for e in est]
        result["aggregate"]["fault_size"] = dict(zip(names, map(float, est.mean(axis=0))))
    for task, logits in out.items():
        p = torch.softmax(logits, dim=1).numpy()
        names = ck["class_names"][task]
        result["per_window"][task] = [names[i] for i in p.argmax(1)]
        mean_p = p.mean(axis=0)
        result["aggregate"][task] = {"prediction": names[int(mean_p.argmax())],
                                     "probabilities": {n: float(v) for n, v in
                                                       zip(names, mean_p)}}
    return result


@hydra.main(config_path="../conf", config_name="predict", version_base="1.3")
@exit_on_parameter_error
def main(cfg: DictConfig) -> None:
    r = predict_recording(cfg.checkpoint, cfg.input, cfg.sample_rate, cfg.rpm, cfg.variable)
    print(json.dumps(r["aggregate"]))
    if r["warning"]:
        print(f"warning: {r['warning']}")


if __name__ == "__main__":
    main()
