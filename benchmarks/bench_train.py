"""Training and inference speed of the default classifier, on CPU and, when present,
on a GPU, and of the order-tracked models (``order_residual_cnn`` on 4096-sample windows,
``tsa_cnn`` on 16384-sample ones, both with an encoder channel at 1000 rpm) on CPU, and of
the report's feature baseline on the demo's 65536-sample windows. Prints figures in words and,
as the last line, one JSON object."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf

from datagen.schema import CLASS_NAMES
from train.data import TASKS
from train.models.wdcnn import WDCNN


CLASSES = {t: len(CLASS_NAMES[t]) for t in TASKS}
CONF = Path(__file__).resolve().parents[1] / "conf" / "model"


def encoder_model(name: str):
    """A model of ``conf/model/NAME.yaml`` with the teeth of seed_dynamics filled in, and the
    revolutions that ``auto`` gives on 16384-sample windows over 800-1200 rpm (at least 10 and
    8, at most 16 and 13)."""
    cfg = OmegaConf.load(CONF / f"{name}.yaml")
    geometry = cfg.get("averaging", cfg)   # the synchronous-average model's, or the model's
    for key, value in (("mesh_teeth", 26), ("pinion_teeth", 26), ("gear_teeth", 31),
                       ("pinion_revolutions", 10), ("gear_revolutions", 8),
                       ("max_pinion_revolutions", 16), ("max_gear_revolutions", 13)):
        if geometry.get(key) == "auto":
            geometry[key] = value
    return instantiate(cfg, in_channels=2, classes=CLASSES)


def encoder_windows(batch: int, samples: int, rpm: float = 1000.0, fs: float = 20_000.0):
    t = torch.arange(samples, dtype=torch.float64) / fs
    angle = torch.remainder(2 * math.pi * rpm / 60 * t, 2 * math.pi).to(torch.float32)
    return torch.cat([torch.randn(batch, 1, samples), angle.expand(batch, 1, -1)], dim=1)


def measure(device: str, batch: int = 64, samples: int = 4096, steps: int = 20, model=None,
            x=None) -> tuple:
    torch.manual_seed(0)
    model = (model or WDCNN(1, CLASSES)).to(device)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3)
    x = torch.randn(batch, 1, samples) if x is None else x
    x = {k: v.to(device) for k, v in x.items()} if isinstance(x, dict) else x.to(device)
    n = next(iter(x.values())).shape[0] if isinstance(x, dict) else x.shape[0]
    y = {t: torch.zeros(n, dtype=torch.long, device=device) for t in TASKS}
    loss_fn = torch.nn.CrossEntropyLoss()

    def step():
        loss = sum(loss_fn(v, y[t]) for t, v in model(x).items())
        opt.zero_grad()
        loss.backward()
        opt.step()
    for _ in range(3):  # warm-up
        step()
    if device == "cuda":
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    if device == "cuda":
        torch.cuda.synchronize()
    train = steps * n / (time.perf_counter() - t0)
    model.eval()
    with torch.no_grad():
        model(x)  # warm-up in evaluation mode (other code paths: no dropout, running statistics)
        if device == "cuda":
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        for _ in range(steps):
            model(x)
        if device == "cuda":
            torch.cuda.synchronize()
    infer = steps * n / (time.perf_counter() - t0)
    return train, infer


def main():
    figures = {}
    train, infer = measure("cpu")
    print(f"WDCNN, 4096-sample windows, batch 64, CPU ({torch.get_num_threads()} threads): "
          f"{train:.0f} training and {infer:.0f} inference windows/s")
    figures.update(train_windows_per_second=round(train, 1),
                   inference_windows_per_second=round(infer, 1))
    if torch.cuda.is_available():
        train, infer = measure("cuda")
        print(f"same on {torch.cuda.get_device_name()}: {train:.0f} training and {infer:.0f} "
              "inference windows/s")
        figures.update(gpu_train_windows_per_second=round(train, 1),
                       gpu_inference_windows_per_second=round(infer, 1))
    for name, samples, key in (("order_residual_cnn", 4096, "order_residual"),
                               ("tsa_cnn", 16384, "tsa")):
        model = encoder_model(name)
        turns = getattr(model, "eval_turns", 1)
        if turns > 1:  # one pass: the figure comparable with the earlier ones
            model.eval_turns = 1
        x = encoder_windows(64, samples)
        train, infer = measure("cpu", model=model, steps=5, x=x)
        print(f"{name}, {samples}-sample windows with an encoder channel, batch 64, CPU: "
              f"{train:.0f} training and {infer:.0f} inference windows/s")
        figures.update({f"{key}_train_windows_per_second": round(train, 1),
                        f"{key}_inference_windows_per_second": round(infer, 1)})
        if turns > 1:  # the default evaluation: logits over several turns of the averages
            model.eval_turns = turns
            with torch.no_grad():
                model(x)
                t0 = time.perf_counter()
                for _ in range(5):
                    model(x)
                infer = 5 * x.shape[0] / (time.perf_counter() - t0)
            print(f"  inference with the default {turns} turns of the averages: {infer:.0f} "
                  "windows/s")
            figures[f"{key}_inference_{turns}_turns_windows_per_second"] = round(infer, 1)
    # tsa_cnn trained on its cached front end (train/cache.py): the averages and moments of
    # each window and of 4 unit-noise records computed once, then per epoch only the exact
    # gain / noise combination and the CNN
    model = encoder_model("tsa_cnn")
    x = encoder_windows(64, 16384)
    noise = torch.randn(64, 4, 1, 16384)
    with torch.no_grad():   # in batches of 32, as train/cache.py builds it
        model.front_end(x[:32], noise[:32])   # warm-up
        t0 = time.perf_counter()
        halves = [model.front_end(x[i:i + 32], noise[i:i + 32]) for i in (0, 32)]
        build = 64 / (time.perf_counter() - t0)
    parts = {k: torch.cat([h[k] for h in halves]) for k in halves[0]}
    ones = torch.ones(64, dtype=torch.float64)
    args = (parts, 1.05 * ones, 0.3 * ones[:, None], torch.full((64,), 2), -ones)
    batch = model.from_front_end(*args)   # warm-up
    t0 = time.perf_counter()   # one batched call per batch, as the DataLoader fetches
    for _ in range(10):
        batch = model.from_front_end(*args)
    combine = 10 * 64 / (time.perf_counter() - t0)
    train, infer = measure("cpu", model=model, steps=10, x=batch)
    print(f"tsa_cnn on its cached front end: the cache built at {build:.0f} windows/s (window "
          f"+ 4 noise records, once), the augmentation combined at {combine:.0f} windows/s, "
          f"then {train:.0f} training windows/s (batch 64, CPU)")
    figures.update(tsa_cached_build_windows_per_second=round(build, 1),
                   tsa_cached_train_windows_per_second=round(train, 1))
    # the report's feature baseline (train/baseline.py) on the demo's 65536-sample windows
    # with the encoder: the raw indicators alone, and with both shafts' synchronous averages,
    # resampled as it does (filtered_cubic) and with the Lanczos kernel, in one process
    import numpy as np

    from gearsim import signals
    from train import baseline
    window = encoder_windows(1, 65536)[0].numpy().astype(np.float64)
    channels = ["housing_acceleration", "pinion_angle"]

    def per_second(teeth, repeats=5):
        baseline.indicator_features(window, channels, 20_000.0, teeth)   # warm-up
        t0 = time.perf_counter()
        for _ in range(repeats):
            baseline.indicator_features(window, channels, 20_000.0, teeth)
        return repeats / (time.perf_counter() - t0)

    raw, averaged = per_second(None), per_second((26, 31))
    angle = np.unwrap(window[1])
    times = {}
    for method in ("filtered_cubic", "lanczos"):
        t0 = time.perf_counter()
        for _ in range(3):
            signals.time_synchronous_average(window[0], 20_000.0, shaft_angle=angle,
                                             samples_per_rev=16 * 26, method=method)
        times[method] = (time.perf_counter() - t0) / 3
    print(f"feature baseline, 65536-sample windows with an encoder, one process: {raw:.0f} "
          f"windows/s (raw indicators), {averaged:.1f} with both synchronous averages; one "
          f"average {1e3 * times['filtered_cubic']:.1f} ms (filtered_cubic) against "
          f"{1e3 * times['lanczos']:.1f} ms (lanczos), ratio "
          f"{times['lanczos'] / times['filtered_cubic']:.1f}")
    figures.update(baseline_raw_windows_per_second=round(raw, 1),
                   baseline_averaged_windows_per_second=round(averaged, 1),
                   tsa_lanczos_over_filtered_cubic=round(times["lanczos"] / times["filtered_cubic"], 2))
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
