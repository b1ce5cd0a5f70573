"""Honest class probabilities: temperature scaling fitted on the validation split, and the
expected calibration error that says how far a set's probabilities are from its frequencies.

Temperature scaling (Guo, Pleiss, Sun and Weinberger 2017, "On calibration of modern neural
networks", ICML, sec. 4.2) divides a task's logits by one number T > 0 chosen to minimise the
negative log-likelihood of the validation windows; the most probable class, and so every
accuracy and F1, stays the same. The expected calibration error (ECE, the same paper's eq. 3;
Naeini, Cooper and Hauskrecht 2015) is the windows' share-weighted mean, over
:data:`ECE_BINS` equal bins of the top class probability, of |accuracy - mean confidence|.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["fit_temperature", "expected_calibration_error", "softmax", "ECE_BINS",
           "TEMPERATURE_RANGE"]

#: equal-width bins of the top class probability over [0, 1] (Guo et al. use 15)
ECE_BINS = 15
#: the temperatures searched (a bounded one-dimensional minimisation of the NLL in log T)
TEMPERATURE_RANGE = (0.05, 20.0)


def softmax(logits, temperature: float = 1.0) -> np.ndarray:
    """Class probabilities (windows, classes) of ``logits`` divided by ``temperature``."""
    z = np.asarray(logits, dtype=np.float64) / float(temperature)
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


def _nll(logits, labels, temperature) -> float:
    z = np.asarray(logits, dtype=np.float64) / temperature
    z = z - z.max(axis=1, keepdims=True)
    log_p = z - np.log(np.exp(z).sum(axis=1, keepdims=True))
    return float(-np.mean(log_p[np.arange(len(labels)), labels]))


def fit_temperature(logits, labels) -> float:
    """The temperature T in :data:`TEMPERATURE_RANGE` that minimises the mean negative
    log-likelihood of ``labels`` (windows,) under ``softmax(logits / T)``; 1.0 for no
    windows. The NLL is convex in 1 / T, so the bounded search in log T finds its minimum."""
    from scipy.optimize import minimize_scalar

    labels = np.asarray(labels, dtype=np.int64)
    if labels.size == 0:
        return 1.0
    lo, hi = (math.log(v) for v in TEMPERATURE_RANGE)
    res = minimize_scalar(lambda u: _nll(logits, labels, math.exp(u)), bounds=(lo, hi),
                          method="bounded", options={"xatol": 1e-4})
    return float(math.exp(res.x))


def expected_calibration_error(probs, labels, bins: int = ECE_BINS) -> float:
    """The ECE of class probabilities ``probs`` (windows, classes) against ``labels``: the
    mean over equal bins of the top probability of |accuracy - confidence|, weighted by the
    bins' shares of the windows (0 for no windows)."""
    probs = np.asarray(probs, dtype=np.float64)
    labels = np.asarray(labels)
    if labels.size == 0:
        return 0.0
    conf = probs.max(axis=1)
    right = probs.argmax(axis=1) == labels
    edges = np.linspace(0.0, 1.0, int(bins) + 1)
    which = np.clip(np.searchsorted(edges, conf, side="left") - 1, 0, int(bins) - 1)
    ece = 0.0
    for b in range(int(bins)):
        sel = which == b
        if sel.any():
            ece += sel.mean() * abs(right[sel].mean() - conf[sel].mean())
    return float(ece)
