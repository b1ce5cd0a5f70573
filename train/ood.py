"""Is a recording like the training data? The ranges a checkpoint saw (:func:`input_ranges`,
and :mod:`train.integrity`'s ``window_scale_range``) and the flags of a window outside them
(:func:`ood_flags`): another sample rate, a level (the window's standard deviation, in the
signal's unit) outside the training windows' ``window_scale_range`` by more than
:data:`LEVEL_FACTOR`, a speed outside
the training speeds by more than :data:`SPEED_MARGIN`, or a spectrum whose shape lies further
from the training windows' than all but :data:`SPECTRUM_QUANTILE` of them.

The spectrum's shape is the log share of each of :data:`SPECTRUM_BANDS` equal bands in a
standardised window's power (the transfer path, the sensor and the noise's colour set it):
its distance to the training windows is the RMS over the bands of each band's z-score against
the training windows' mean and standard deviation, and the limit is the training windows' own
:data:`SPECTRUM_QUANTILE` quantile of that distance times :data:`SPECTRUM_MARGIN`. A flag says
the answer is an extrapolation, not that it is wrong; ``train.predict`` prints it. (A
constant channel, or one :data:`train.integrity.FAR_OUTSIDE` times beyond the range, is refused
before by :func:`train.integrity.check_inputs`; the flags say the same of single windows.)
"""

from __future__ import annotations

import math

import numpy as np

from .checks import ANGLE_CHANNELS

__all__ = ["window_features", "input_ranges", "ood_flags", "SPECTRUM_BANDS", "LEVEL_FACTOR",
           "SPEED_MARGIN", "SPECTRUM_QUANTILE", "SPECTRUM_MARGIN"]

#: equal bands of the spectrum up to the Nyquist frequency whose power shares describe its shape
SPECTRUM_BANDS = 16
#: a window's RMS may lie this factor beyond the training windows' range before it is flagged
#: (sensor gains and cable losses of a factor 2 are ordinary; a unit slip is 9.81 or 1000)
LEVEL_FACTOR = 2.0
#: a window's speed may lie this share beyond the training speeds' range (the encoder's mean
#: speed over the window; a speed fluctuation of a few per cent is ordinary)
SPEED_MARGIN = 0.05
#: the training windows' quantile of the spectrum distance that sets the limit
SPECTRUM_QUANTILE = 0.99
#: the limit is that quantile times this margin
SPECTRUM_MARGIN = 1.25


def window_features(x, channels, sample_rate: float) -> dict:
    """What :func:`ood_flags` compares, per window of ``x`` (windows, channels, samples; the
    vibration channels normalised as the model reads them, an encoder's angle in rad):
    ``log_rms`` (windows, vibration channels: log10 of the RMS), ``bands`` (windows,
    vibration channels, :data:`SPECTRUM_BANDS`: log10 of each band's share of the power of the
    window less its mean) and ``rpm`` (windows,: the encoder's mean speed, NaN without one)."""
    x = np.asarray(x, dtype=np.float64)
    names = list(channels)
    angle = [i for i, n in enumerate(names) if n in ANGLE_CHANNELS]
    vib = [i for i in range(len(names)) if i not in angle]
    v = x[:, vib]
    v = v - v.mean(axis=-1, keepdims=True)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        rms = np.sqrt(np.mean(v ** 2, axis=-1))
        power = np.abs(np.fft.rfft(v, axis=-1)) ** 2
        bands = np.stack([b.sum(axis=-1) for b in np.array_split(power, SPECTRUM_BANDS,
                                                                 axis=-1)], axis=-1)
        shares = bands / bands.sum(axis=-1, keepdims=True)
        out = {"log_rms": np.log10(rms), "bands": np.log10(np.maximum(shares, 1e-12))}
    if angle:
        phi = np.unwrap(x[:, angle[0]], axis=-1)
        out["rpm"] = (phi[:, -1] - phi[:, 0]) / (x.shape[-1] - 1) * sample_rate * 60 / (2 * math.pi)
    else:
        out["rpm"] = np.full(x.shape[0], np.nan)
    return out


def input_ranges(windows, channels, sample_rate: float) -> dict:
    """The ranges of the training windows ``windows`` (an iterable of normalised windows
    (channels, samples)) that :func:`ood_flags` checks against besides the level (the speeds
    and the spectrum's shape), as plain data for a checkpoint."""
    feats = [window_features(np.asarray(w)[None], channels, sample_rate) for w in windows]
    bands = np.concatenate([f["bands"] for f in feats])
    rpm = np.concatenate([f["rpm"] for f in feats])
    mean, std = bands.mean(axis=0), bands.std(axis=0) + 1e-3
    dist = _spectrum_distance(bands, mean, std)
    finite = rpm[np.isfinite(rpm)]
    return {"sample_rate": float(sample_rate), "channels": list(channels),
            "rpm": [float(finite.min()), float(finite.max())] if finite.size else None,
            "band_mean": mean.tolist(), "band_std": std.tolist(),
            "spectrum_limit": float(np.quantile(dist, SPECTRUM_QUANTILE) * SPECTRUM_MARGIN)}


def _spectrum_distance(bands, mean, std):
    """RMS over channels and bands of the bands' z-scores (windows,)."""
    z = (bands - np.asarray(mean)) / np.asarray(std)
    return np.sqrt(np.mean(z ** 2, axis=(-2, -1)))


def ood_flags(x, channels, sample_rate: float, ranges: dict, checkpoint=None) -> list:
    """For each window of ``x`` (normalised as the model reads it) the reasons it lies outside
    the training data's ``ranges`` (:func:`input_ranges`) and, where ``checkpoint`` (a dict)
    holds them, outside its training windows' scales (``window_scale_range``, in the
    signal's unit; ``std``, the normalisation): a list per window, empty where it lies inside.
    A window that is not finite, or constant, is outside by its level."""
    n = np.asarray(x).shape[0]
    out = [[] for _ in range(n)]
    if abs(float(sample_rate) - ranges["sample_rate"]) > 1e-9 * ranges["sample_rate"]:
        for r in out:
            r.append(f"sample rate {float(sample_rate):g} Hz, trained at "
                     f"{ranges['sample_rate']:g} Hz")
    f = window_features(x, channels, sample_rate)
    vib = [i for i, c in enumerate(channels) if c not in ANGLE_CHANNELS]
    known = (checkpoint or {}).get("window_scale_range")
    if known is not None:
        std = np.asarray(checkpoint["std"], dtype=np.float64).reshape(-1)
        for i in range(n):
            for j, c in enumerate(vib):
                lo, hi = known[c]
                with np.errstate(over="ignore", invalid="ignore"):
                    s = 10.0 ** f["log_rms"][i, j] * std[c]
                if not np.isfinite(s) or not lo / LEVEL_FACTOR <= s <= hi * LEVEL_FACTOR:
                    level = "not finite" if not np.isfinite(s) else f"{s:.3g}"
                    out[i].append(f"{channels[c]}: level {level} outside the training "
                                  f"windows' {lo:.3g}-{hi:.3g} by more than a factor "
                                  f"{LEVEL_FACTOR:g}")
    for i in range(n):
        rpm, known = f["rpm"][i], ranges.get("rpm")
        if known and np.isfinite(rpm) and not (known[0] * (1 - SPEED_MARGIN) <= rpm
                                               <= known[1] * (1 + SPEED_MARGIN)):
            out[i].append(f"speed {rpm:.0f} rpm outside the training speeds "
                          f"{known[0]:.0f}-{known[1]:.0f} rpm")
    with np.errstate(invalid="ignore"):
        dist = _spectrum_distance(f["bands"], ranges["band_mean"], ranges["band_std"])
    for i in range(n):
        if not np.isfinite(dist[i]) or dist[i] > ranges["spectrum_limit"]:
            if not any("level" in r for r in out[i]):  # a constant window says so already
                out[i].append(f"spectrum shape {dist[i]:.2f} from the training windows' "
                              f"(limit {ranges['spectrum_limit']:.2f})")
    return out
