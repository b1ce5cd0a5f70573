"""Training on cached front ends: the synchronous averages computed once, augmented exactly.

A model's front end that is the same in every epoch (``SynchronousAverages``: order tracking,
averaging over revolutions) costs far more than its CNN: about 80 % of a ``tsa_cnn`` training
step on 16384-sample windows. Its augmentations do not need it recomputed. Order tracking and
averaging are linear in the vibration for a given angle and the standardisation is affine
with the window's mean and RMS, so the averages of ``gain x + sigma noise`` follow exactly from
the averages and moments of ``x`` and of a few unit noise realisations, computed once
(:meth:`train.models.SynchronousAverages.front_end` and ``from_front_end``).

Per window and epoch a gain, a noise level (the fixed ``noise`` std and the ``snr_db`` draw,
as in :class:`train.data.GearWindows`), one of ``realisations`` noise records and its sign are
drawn from ``numpy.random.default_rng([seed, epoch, index])``. What differs from augmenting the
raw windows: the noise is one of ``2 x realisations`` records per window instead of a fresh one
each epoch (the model's random turn still moves it against the network), and the random
streams are other ones, so a cached and an uncached run of the same seed differ. The circular
time shift is not available (it would break the encoder's angle, which these models need).
"""

from __future__ import annotations

import time

import numpy as np
import torch
from torch.utils.data import Dataset
from tqdm.auto import tqdm

from gearsim import ParameterError

from .data import GearWindows

__all__ = ["CachedFrontEnd", "supports_cache", "REFERENCE_NOISE"]

#: the stream word of a reference record's noise records and draws (beside the record's)
REFERENCE_NOISE = 0x4EF


def supports_cache(model) -> bool:
    """Whether a model has a cacheable front end (``front_end`` and ``from_front_end``)."""
    return hasattr(model, "front_end") and hasattr(model, "from_front_end")


class CachedFrontEnd(Dataset):
    """The windows of a :class:`GearWindows` (without its augmentation) through a model's front
    end, with the augmentation applied to the cached parts.

    Parameters
    ----------
    model : module with ``front_end`` and ``from_front_end`` (``SynchronousAverages``)
    windows : GearWindows
        Normalised windows and labels, without augmentation of their own.
    augment : dict or None
        ``gain``, ``noise`` and ``snr_db`` as for :class:`GearWindows`; ``shift`` must be 0.
    seed : int
        Seed of the noise records and of the per-epoch draws.
    realisations : int
        Unit-noise records per window (each costs one more channel of order tracking, once).
    batch_size : int
        Windows per front-end batch while building the cache.
    device : torch.device
        Where the front end runs; the cache is kept in host memory.
    progress : bool
        A tqdm bar on stderr over the batches while the cache is built.

    Where ``windows`` carries reference records (``GearWindows(reference=True)``), their
    front ends are cached too, with noise records and per-epoch draws of their own, and each
    item's averages hold ``ref_pinion``, ``ref_gear`` and ``has_reference`` beside the
    record's.
    """

    def __init__(self, model, windows: GearWindows, augment=None, seed=0, realisations=4,
                 batch_size=32, device="cpu", progress=False):
        if windows.augment:
            raise ValueError("CachedFrontEnd needs windows without augmentation of their own")
        self._combine = type(model).from_front_end
        self.augment = dict(augment or {})
        if self.augment.get("shift"):
            raise ParameterError("data.augment.shift must be 0 for a cached front end")
        noisy = bool(self.augment.get("noise")) or self.augment.get("snr_db") is not None
        self.realisations = int(realisations) if noisy else 0
        if noisy and self.realisations < 1:
            raise ParameterError(f"trainer.noise_realisations must be >= 1 with noise "
                                 f"augmentation, got {realisations}")
        self.seed = int(seed)
        self.labels = windows.labels
        self.epoch = 0
        free = np.flatnonzero(~windows.fixed)
        t0 = time.perf_counter()
        self.progress = bool(progress)
        self.parts, self.mean_square = self._build(model, windows.window, len(windows), free,
                                                   batch_size, device, 0)
        self.reference = bool(getattr(windows, "reference", False))
        self.ref_parts = self.ref_mean_square = None
        if self.reference:
            self.ref_parts, self.ref_mean_square = self._build(
                model, windows.reference_window, len(windows), free, batch_size, device,
                REFERENCE_NOISE)
        self.build_seconds = time.perf_counter() - t0
        self.nbytes = sum(v.nbytes for v in self.parts.values()) + sum(
            v.nbytes for v in (self.ref_parts or {}).values())

    def _build(self, model, window, n, free, batch_size, device, stream):
        """The front end's parts of the ``n`` windows ``window(i)`` (numpy, normalised) and
        their vibration channels' mean squares, with the noise records of ``stream``."""
        parts, mean_square = None, np.zeros((n, free.size))
        model_was_training = model.training
        model.eval()
        with torch.no_grad():
            starts = tqdm(range(0, n, batch_size), desc="caching the front end",
                          unit="batch", leave=False, mininterval=1.0,
                          disable=not self.progress)
            for start in starts:
                idx = range(start, min(start + batch_size, n))
                x = torch.from_numpy(np.stack([window(i) for i in idx]))
                mean_square[start:start + len(idx)] = x[:, free].double().pow(2).mean(-1).numpy()
                noise = (torch.from_numpy(np.stack([self.noise(i, x.shape[-1], free.size,
                                                               stream) for i in idx]))
                         if self.realisations else None)
                out = model.front_end(x.to(device),
                                      None if noise is None else noise.to(device))
                if parts is None:
                    parts = {k: np.empty((n, *v.shape[1:]), dtype=v.cpu().numpy().dtype)
                             for k, v in out.items()}
                for k, v in out.items():
                    parts[k][start:start + len(idx)] = v.cpu().numpy()
        model.train(model_was_training)
        return parts, mean_square

    def noise(self, i, samples, channels, stream=0):
        """The unit white-noise records (realisations, channels, samples) of window ``i`` (of
        its reference record for ``stream`` :data:`REFERENCE_NOISE`)."""
        rng = np.random.default_rng([self.seed, 104729, int(i)] + ([stream] if stream else []))
        return rng.standard_normal((self.realisations, channels, samples)).astype(np.float32)

    def draw(self, i, reference=False):
        """(gain, sigma per channel, realisation, sign) of window ``i`` (its reference record's
        with ``reference``) in this epoch."""
        mean_square = self.ref_mean_square if reference else self.mean_square
        if not self.augment:
            return 1.0, np.zeros(mean_square.shape[1]), 1, 1.0
        rng = np.random.default_rng([self.seed, self.epoch, int(i)]
                                    + ([REFERENCE_NOISE] if reference else []))
        gain = 1.0 + rng.uniform(-1, 1) * self.augment["gain"] if self.augment.get("gain") else 1.0
        fixed = float(self.augment.get("noise") or 0.0)
        var = np.full(mean_square.shape[1], fixed ** 2)
        if self.augment.get("snr_db") is not None:
            lo, hi = (float(v) for v in self.augment["snr_db"])
            # the level relative to the window as augmented so far (gain, fixed noise)
            var = var + (gain ** 2 * mean_square[i] + fixed ** 2) / 10 ** (
                rng.uniform(lo, hi) / 10)
        if not self.realisations:
            return gain, np.zeros_like(var), 1, 1.0
        k = int(rng.integers(1, self.realisations + 1))
        sign = 1.0 if rng.random() < 0.5 else -1.0
        return gain, np.sqrt(var), k, sign

    def __len__(self):
        return self.mean_square.shape[0]

    def __getitem__(self, i):
        return self.__getitems__([i])[0]

    def __getitems__(self, indices):
        """Items ``(averages, labels)`` of a batch at once (the DataLoader's batched fetch),
        the augmentation combined in one vectorised call."""
        idx = np.asarray(indices, dtype=np.int64)
        x = self._combined(idx, self.parts, False)
        if self.reference:
            ref = self._combined(idx, self.ref_parts, True)
            x = {**x, "ref_pinion": ref["pinion"], "ref_gear": ref["gear"],
                 "has_reference": torch.ones(idx.size, dtype=torch.bool)}
        return [({s: v[j] for s, v in x.items()}, {t: v[i] for t, v in self.labels.items()})
                for j, i in enumerate(idx)]

    def _combined(self, idx, parts, reference):
        draws = [self.draw(int(i), reference) for i in idx]
        gain, sigma, k, sign = (np.array([d[j] for d in draws]) for j in range(4))
        sel = {key: torch.from_numpy(v[idx]) for key, v in parts.items()}
        return self._combine(sel, gain, sigma, k, sign)
