"""The measurement chain after the sensor: broadband noise (white or pink), narrow-band hum,
and what a matched filter sees of them.

A record ``x`` (m/s^2) gets noise of variance ``sigma^2 = mean(x^2) / 10^(snr/10)`` (the
instance's SNR against the record's own mean square, as ``datagen.generate`` has always drawn
it), either white or pink (power spectral density proportional to 1/f above
``pink_low_hz``, flat below it: the flicker noise of charge amplifiers and cables), and, where
the instance draws it, a hum: sinusoids at the mains frequency (50 or 60 Hz) and its
harmonics, amplitudes falling as 1/h, and at the first shaft orders of both shafts (a ground
loop, a magnetic pick-up, an unbalance seen electrically), with random phases and total power
``10^(hum_to_noise_db/10)`` times the broadband noise's.

:func:`bin_variance` gives the noise's variance per DFT bin (the circulant approximation of a
stationary noise): the matched filter's detection index of a signature ``s`` is then
``d'^2 = (1/N) sum_k |S_k|^2 / v_k`` (``datagen.detectability``), which for white noise is
``||s||^2 / sigma^2`` exactly. The hum's lines enter as narrow bands of :data:`HUM_BINS` bins
each side (a sinusoid of unknown phase between bins leaks most of its power there).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["NOISE_COLOURS", "draw_noise", "broadband", "hum", "acquire", "bin_variance",
           "HUM_BINS", "noise_at_speed"]

HUM_SHAFT_LINES = 4
"""The hum's last lines: orders 1 and 2 of the pinion's and the gear's shaft."""

NOISE_COLOURS = ("white", "pink")

HUM_BINS = 2
"""Bins each side of a hum line counted as its band in :func:`bin_variance`."""


def draw_noise(rng, domain, speed_rpm: float, pinion_teeth: int, gear_teeth: int) -> dict:
    """The instance's noise model: colour, pink corner, and the hum's lines (Hz), amplitudes
    (relative, summing to a power of 1) and phases, and its level against the broadband noise
    (dB; None without hum). Drawn from ``rng`` (the instance's stream of the parts that the
    domain ``rig`` does not have) only where the domain asks for more than white noise."""
    from .sampling import _choice, _uniform

    probs = dict(domain.noise_colour_probabilities)
    colour = _choice(rng, probs) if len([p for p in probs.values() if float(p) > 0]) > 1 \
        else max(probs, key=lambda k: float(probs[k]))
    out = {"colour": colour, "pink_low_hz": float(domain.pink_low_hz), "hum_db": None,
           "hum_hz": (), "hum_amplitude": (), "hum_phase": ()}
    if float(domain.hum_probability) > 0 and rng.uniform() < float(domain.hum_probability):
        mains = float(rng.choice(np.asarray(domain.mains_hz, dtype=float)))
        harmonics = np.arange(1, int(domain.hum_harmonics) + 1)
        shaft_p, shaft_g = speed_rpm / 60.0, speed_rpm / 60.0 * pinion_teeth / gear_teeth
        freqs = np.concatenate([mains * harmonics, [shaft_p, 2 * shaft_p, shaft_g,
                                                    2 * shaft_g]])
        amps = np.concatenate([1.0 / harmonics, rng.uniform(0.2, 1.0, size=4)])
        amps = amps * np.sqrt(2.0 / np.sum(amps ** 2))  # sum of a^2 / 2 = 1: unit power
        out.update(hum_db=_uniform(rng, domain.hum_to_noise_db), hum_hz=tuple(freqs.tolist()),
                   hum_amplitude=tuple(amps.tolist()),
                   hum_phase=tuple(rng.uniform(0, 2 * math.pi, size=freqs.size).tolist()))
    return out


def noise_at_speed(noise: dict, ratio: float) -> dict:
    """The noise model of the same sensor at ``ratio`` times the speed: the hum's shaft lines
    move with the shafts, the mains lines stay."""
    if noise is None or noise["hum_db"] is None:
        return noise
    hz = list(noise["hum_hz"])
    hz[-HUM_SHAFT_LINES:] = [f * ratio for f in hz[-HUM_SHAFT_LINES:]]
    return {**noise, "hum_hz": tuple(hz)}


def _pink_shape(n: int, sample_rate: float, low_hz: float) -> np.ndarray:
    """Amplitude shape per rfft bin of pink noise (1/sqrt(f) above ``low_hz``), normalised so
    that the noise keeps its variance (the mean of the squared shape over the two-sided
    spectrum is 1)."""
    f = np.fft.rfftfreq(n, 1.0 / sample_rate)
    shape = 1.0 / np.sqrt(np.maximum(f, low_hz))
    two_sided = np.concatenate([shape, shape[1:(n + 1) // 2][::-1]])
    return shape / math.sqrt(np.mean(two_sided ** 2))


def broadband(n: int, sigma: float, noise: dict, sample_rate: float, rng) -> np.ndarray:
    """``n`` samples of the broadband noise of standard deviation ``sigma``: white Gaussian
    (``rng.standard_normal``, as the generator has always drawn it) or pink (the same white
    noise shaped in the frequency domain)."""
    white = rng.standard_normal(n)
    if noise is None or noise["colour"] == "white":
        return white * sigma
    shaped = np.fft.irfft(np.fft.rfft(white) * _pink_shape(n, sample_rate,
                                                           noise["pink_low_hz"]), n)
    return shaped * sigma


def hum(n: int, sigma: float, noise: dict, sample_rate: float) -> np.ndarray:
    """The hum's samples (m/s^2) at ``10^(hum_db/10) sigma^2`` of power; zeros without hum."""
    if noise is None or noise["hum_db"] is None:
        return np.zeros(n)
    t = np.arange(n) / sample_rate
    level = sigma * 10 ** (noise["hum_db"] / 20)
    out = np.zeros(n)
    for f, a, ph in zip(noise["hum_hz"], noise["hum_amplitude"], noise["hum_phase"]):
        if f < 0.5 * sample_rate:
            out += a * np.sin(2 * np.pi * f * t + ph)
    return level * out


def acquire(x, snr_db, noise, sample_rate, rng, sigma=None):
    """``x`` with the measurement noise added: ``(y, sigma)``.

    Parameters
    ----------
    x : ndarray
        Noise-free record (m/s^2).
    snr_db : float or None
        The instance's SNR (dB) against the record's mean square; None: no noise.
    noise : dict or None
        :func:`draw_noise`'s model; None: white.
    sample_rate : float
        Hz.
    rng : numpy.random.Generator
        The record's noise stream.
    sigma : float, optional
        The broadband noise's standard deviation (m/s^2) instead of the one the SNR gives: a
        reference record of the same sensor at another operating point keeps the instance's.
    """
    if snr_db is None and sigma is None:
        return x, 0.0
    if sigma is None:
        sigma = math.sqrt(np.mean(x ** 2) / 10 ** (snr_db / 10))
    y = x + broadband(x.shape[-1], sigma, noise, sample_rate, rng).reshape(x.shape)
    if noise is not None and noise["hum_db"] is not None:
        y = y + hum(x.shape[-1], sigma, noise, sample_rate)
    return y, sigma


def bin_variance(n: int, sigma: float, noise, sample_rate: float,
                 extra: float = 0.0) -> np.ndarray:
    """Noise variance per DFT bin of an ``n``-sample window, ``v_k = E|W_k|^2 / n`` (m^2/s^4),
    for the rfft bins 0 ... n/2: ``sigma^2`` times the colour's shape, plus the hum's power
    spread over its lines' bands, plus ``extra`` white variance (the ADC's quantisation
    noise)."""
    f = np.fft.rfftfreq(n, 1.0 / sample_rate)
    if noise is None or noise["colour"] == "white":
        v = np.full(f.size, sigma ** 2)
    else:
        v = sigma ** 2 * _pink_shape(n, sample_rate, noise["pink_low_hz"]) ** 2
    if noise is not None and noise["hum_db"] is not None:
        level = sigma ** 2 * 10 ** (noise["hum_db"] / 10)
        df = sample_rate / n
        for fl, a in zip(noise["hum_hz"], noise["hum_amplitude"]):
            if fl >= 0.5 * sample_rate:
                continue
            k = int(round(fl / df))
            band = np.arange(max(k - HUM_BINS, 0), min(k + HUM_BINS, f.size - 1) + 1)
            # a line of power a^2/2 carries n a^2 / 4 in |W_k|^2 / n on each side's bins
            v[band] += level * a * a * n / 4.0 / band.size
    return v + extra
