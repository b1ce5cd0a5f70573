"""The feature baseline of the training report: the condition indicators of
:mod:`gearsim.signals` with a random forest (scikit-learn), on the same splits as the CNN.

Per vibration channel of a window (every channel but an encoder's ``pinion_angle``):

* RMS, kurtosis and crest factor of the raw window, and the log energies of 16 equal bands of
  its amplitude spectrum;
* where the window has a ``pinion_angle`` channel and the dataset its gear pair, the classic
  indicators of the time-synchronous averages (Stewart 1977, Zakrajsek 1993, Lebold 2000): FM0,
  FM4, NA4, M6A, M8A and the energy ratio of the pinion's average and of the gear's, over
  the whole revolutions of each in one band-limited resampling of the window onto 16 points
  per tooth mesh (:func:`gearsim.signals.angular_resample`, ``method="filtered_cubic"``), on
  which a pinion revolution is 16 z_pinion points and a gear revolution 16 z_gear (as in
  ``model=tsa_cnn``), over whole revolutions of the slower shaft.

Two forests, one for the fault type and one for the severity, are trained on the training
split's windows and scored on each evaluation set: the fault type's accuracy and the
severity's macro-F1, the two figures the report sets the CNN against.
"""

from __future__ import annotations

import os

import numpy as np

from datagen.schema import check_dataset, read_window
from gearsim import ParameterError, signals

from .data import pair_teeth, split_indices

__all__ = ["indicator_features", "feature_names", "run_baseline", "BANDS",
           "SAMPLES_PER_MESH"]

#: equal bands of the amplitude spectrum whose log energies are features
BANDS = 16
#: points per tooth mesh of the synchronous averages (8 mesh harmonics below their Nyquist
#: order; the indicators use the mesh harmonics, their first sidebands and the rest)
SAMPLES_PER_MESH = 16
#: the averages' angular resampling: anti-aliased like the default Lanczos kernel, about nine
#: times faster on 65536-sample windows (gearsim.signals.angular_resample)
RESAMPLING = "filtered_cubic"
#: windows per task of the feature extraction's process pool (fewer windows: no pool)
CHUNK_WINDOWS = 128
ANGLE_CHANNEL = "pinion_angle"
TSA_INDICATORS = ("fm0", "fm4", "na4", "m6a", "m8a", "energy_ratio")
RAW_INDICATORS = ("rms", "kurtosis", "crest_factor")


def feature_names(channels, teeth=None) -> list:
    """Names of :func:`indicator_features`' columns for a window of ``channels``; ``teeth``
    (pinion, gear) or None (no synchronous averages)."""
    vib = [c for c in channels if c != ANGLE_CHANNEL]
    tsa = teeth is not None and ANGLE_CHANNEL in channels
    names = []
    for c in vib:
        names += [f"{c}.{k}" for k in RAW_INDICATORS]
        names += [f"{c}.log_band_energy_{b}" for b in range(BANDS)]
        if tsa:
            names += [f"{c}.{shaft}.{k}" for shaft in ("pinion", "gear") for k in TSA_INDICATORS]
    return names


def indicator_features(window, channels, sample_rate: float, teeth=None) -> np.ndarray:
    """The baseline's features of one window (:func:`feature_names` says which).

    Parameters
    ----------
    window : array_like (channels, samples)
        A window as the dataset stores it: accelerations in m/s^2 (or the channel's unit), an
        encoder's ``pinion_angle`` in rad (wrapped to [0, 2 pi) or not, turning forward).
    channels : sequence of str
        The window's channel names.
    sample_rate : float
        Hz.
    teeth : (int, int) or None
        Teeth of pinion and gear, for the synchronous averages' indicators (with a
        ``pinion_angle`` channel); None: raw-window indicators only.

    Returns
    -------
    ndarray (features,), float64; an indicator that is not finite (a constant window) is 0,
    and so are a shaft's average's indicators where the window holds less than one revolution
    of it or its encoder angle does not increase at every sample (a recording's encoder that
    stalls or steps back).
    """
    x = np.asarray(window, dtype=np.float64)
    channels = list(channels)
    # the encoder's angle as the datasets store it, wrapped to [0, 2 pi): unwrapped here
    angle = np.unwrap(x[channels.index(ANGLE_CHANNEL)]) if ANGLE_CHANNEL in channels else None
    use_tsa = teeth is not None and angle is not None
    out = []
    for c, v in zip(channels, x):
        if c == ANGLE_CHANNEL:
            continue
        ind = signals.condition_indicators(v)
        out += [ind[k] for k in RAW_INDICATORS]
        _, a = signals.amplitude_spectrum(v, sample_rate)
        out += [float(np.log(b.mean() + 1e-30)) for b in np.array_split(a, BANDS)]
        if use_tsa:
            out += _average_indicators(v, angle, sample_rate, *(int(t) for t in teeth))
    return np.nan_to_num(np.array(out, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)


def _average_indicators(v, angle, sample_rate, pinion_teeth, gear_teeth) -> list:
    """The indicators of both shafts' synchronous averages of one channel ``v``: one
    resampling onto :data:`SAMPLES_PER_MESH` points per tooth mesh (a revolution of a shaft is
    then its teeth times that many points of the same grid, as in ``tsa_cnn``), over whole
    revolutions of the slower shaft (the one with more teeth, so that the grid holds as many
    of its revolutions as the window does), each shaft's whole revolutions of it averaged.
    Zeros for a shaft of which the window holds less than a revolution, and for both where
    the encoder stalls or steps back."""
    slower = max(pinion_teeth, gear_teeth)
    try:
        y, _ = signals.angular_resample(v, sample_rate, shaft_angle=angle * pinion_teeth / slower,
                                        samples_per_rev=SAMPLES_PER_MESH * slower,
                                        method=RESAMPLING)
    except ParameterError as exc:
        # less than a pinion revolution, or a recording's encoder that stalls or steps back
        # a count: no average (counted by run_baseline)
        if not any(w in str(exc) for w in ("at least one shaft revolution",
                                           "shaft_angle must be increasing")):
            raise
        return [0.0] * (2 * len(TSA_INDICATORS))
    out = []
    for z in (pinion_teeth, gear_teeth):
        per_rev = SAMPLES_PER_MESH * z
        revs = y.size // per_rev
        if revs < 1:
            out += [0.0] * len(TSA_INDICATORS)
            continue
        # the indicators do not depend on where the averaged revolution starts
        tsa = y[:revs * per_rev].reshape(revs, per_rev).mean(axis=0)
        ind = signals.condition_indicators(v, tsa, z)
        out += [ind[k] for k in TSA_INDICATORS]
    return out


def _features_of(path, idx, teeth, reference=False):
    import h5py

    info = check_dataset(path)
    with h5py.File(path, "r") as f:
        sig = f["signals"]
        x = np.array([indicator_features(read_window(sig, int(i), path), info["channels"],
                                         info["sample_rate"], teeth) for i in idx])
        if not reference:
            return x
        from .data import reference_rows
        ref = f["reference/signals"]
        rows = reference_rows(path, idx)
        r = np.array([indicator_features(read_window(ref, int(j), path), info["channels"],
                                         info["sample_rate"], teeth) for j in rows])
    return np.concatenate([x, r, x - r], axis=1)


def _features(path, idx, teeth, workers=None, reference=False):
    """:func:`indicator_features` of the windows ``idx`` of ``path`` (with ``reference``,
    those of the window, of its instance's reference record and their difference), in chunks
    over a pool of ``workers`` processes (default: the cores this process may use); in this
    process for one worker or one chunk. Spawned, not forked: the caller may hold torch's
    thread pools."""
    idx = np.asarray(idx)
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
            os.cpu_count() or 1)
    chunks = [idx[i:i + CHUNK_WINDOWS] for i in range(0, idx.size, CHUNK_WINDOWS)]
    if workers <= 1 or len(chunks) <= 1:
        return _features_of(path, idx, teeth, reference)
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(max_workers=min(workers, len(chunks)),
                               mp_context=multiprocessing.get_context("spawn"))
    try:
        parts = list(pool.map(_features_of, [path] * len(chunks), chunks,
                              [teeth] * len(chunks), [reference] * len(chunks)))
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)   # a failed chunk: the rest not run
        raise
    pool.shutdown(wait=True)
    return np.concatenate(parts)


def run_baseline(path_train, splits_eval, seed, train_idx=None, workers=1,
                 reference=False) -> dict:
    """Train the two forests on ``path_train``'s training split (or on ``train_idx``) and score
    them on ``splits_eval`` ({name: (path, split)}); with ``reference``, on the features of
    each window, of its instance's reference record (the same machine healthy at another
    operating point) and their difference (every dataset must hold reference records).

    Returns ``{"fault_type_accuracy": {name: float}, "severity_macro_f1": {name: float},
    "features": [names], "synchronous_averages": bool, "windows_without_averages": {"train"
    or name: int}}``. The synchronous averages' indicators
    are used where the training data has a ``pinion_angle`` channel and a gear pair; an
    evaluation set must then have them too (the same features). ``workers``: processes for the
    features (None: the cores this process may use, as ``python -m train`` does). More than
    one spawns processes, which re-import the caller's main module: in a script, call it
    under ``if __name__ == "__main__":``.
    """
    import h5py
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.metrics import f1_score

    info = check_dataset(path_train)
    teeth = pair_teeth(path_train) if ANGLE_CHANNEL in info["channels"] else None
    tr = split_indices(path_train, "train") if train_idx is None else train_idx
    features = _features(path_train, tr, teeth, workers, reference)
    with h5py.File(path_train, "r") as f:
        labels = {t: f[f"labels/{t}"][()][tr] for t in ("fault_type", "severity")}
    forests = {}
    for task, y in labels.items():
        forests[task] = RandomForestClassifier(n_estimators=200, random_state=seed, n_jobs=-1)
        forests[task].fit(features, y)
    names = feature_names(info["channels"], teeth)
    if reference:
        names = names + [f"reference.{n}" for n in names] + [f"difference.{n}" for n in names]
    averaged = np.array([".pinion." in n or ".gear." in n for n in names])

    def without_averages(x):  # windows whose averages all read 0 (too short, stalled encoder)
        return int(np.sum(np.all(x[:, averaged] == 0, axis=1))) if averaged.any() else 0

    out = {"fault_type_accuracy": {}, "severity_macro_f1": {}, "features": names,
           "synchronous_averages": teeth is not None,
           "windows_without_averages": {"train": without_averages(features)}}
    for name, (path, split) in splits_eval.items():
        idx = split_indices(path, split)
        x = _features(path, idx, teeth, workers, reference)
        out["windows_without_averages"][name] = without_averages(x)
        with h5py.File(path, "r") as f:
            truth = {t: f[f"labels/{t}"][()][idx] for t in labels}
        out["fault_type_accuracy"][name] = float(np.mean(
            forests["fault_type"].predict(x) == truth["fault_type"]))
        pred = forests["severity"].predict(x)
        present = np.union1d(truth["severity"], pred)
        out["severity_macro_f1"][name] = float(f1_score(truth["severity"], pred,
                                                        labels=present, average="macro",
                                                        zero_division=0))
    return out
