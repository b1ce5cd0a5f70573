"""Reading recordings from a real rig: CSV, NPY, WAV or MATLAB .mat files."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from gearsim import ParameterError
from gearsim._validation import check_integer

__all__ = ["read_recording", "recording_windows", "recording_rate", "cut_windows",
           "check_live_channels", "check_shaft_angle", "FORMATS"]

FORMATS = (".csv", ".npy", ".wav", ".mat")


def read_recording(path, variable: str | None = None) -> tuple[np.ndarray, float | None]:
    """Return ``(signal (channels, n) float64, sample rate from the file or None)``.

    CSV: one column per channel (a header line is skipped). NPY: (n,), (channels, n) or
    (n, channels) (a 2-D array with more rows than columns is read as one column per channel,
    as MATLAB arrays are). WAV: the file's rate. MAT (also MATLAB's -v7.3 HDF5 format):
    ``variable``, or the only array of more than one element (a file with several, e.g. a
    time vector beside the signal, needs ``variable``). Anything unreadable, non-numeric,
    empty or not finite is a ParameterError naming the file.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise ParameterError(f"input {path}: format {suffix!r} not supported; use one of "
                             f"{', '.join(FORMATS)}")
    if not path.exists():
        raise ParameterError(f"input {path}: no such file")
    rate = None
    try:
        with warnings.catch_warnings():
            # a truncated WAV or a complex array is refused, not read with a warning (other
            # warnings, e.g. a WAV's metadata chunk that scipy skips, stay warnings)
            warnings.filterwarnings("error", category=np.exceptions.ComplexWarning)
            warnings.filterwarnings("error", message=".*(Reached EOF prematurely|[Ii]ncomplete "
                                    "chunk|truncated).*")
            x, rate = _read(path, suffix, variable)
            if not (np.issubdtype(x.dtype, np.integer) or np.issubdtype(x.dtype, np.floating)):
                raise ParameterError(f"input {path}: expected real numbers, found data of type "
                                     f"{x.dtype}")
            x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    except ParameterError:
        raise
    except Exception as exc:  # any reader's own failure: a truncated, foreign or v7.3 file
        raise ParameterError(f"input {path}: cannot read ({type(exc).__name__}: {exc})") from None
    if x.ndim != 2 or x.size == 0:
        raise ParameterError(f"input {path}: expected (channels, samples) data, got shape "
                             f"{x.shape}")
    if not np.all(np.isfinite(x)):
        raise ParameterError(f"input {path}: expected finite (channels, samples) data (NaN or "
                             "infinite values found)")
    return x, (float(rate) if rate is not None else None)


def _read(path: Path, suffix: str, variable: str | None):
    """The raw array of a file and its sample rate (WAV only), by format."""
    rate = None
    if suffix == ".csv":
        try:
            x = np.loadtxt(path, delimiter=",", ndmin=2)
        except ValueError:
            x = np.loadtxt(path, delimiter=",", ndmin=2, skiprows=1)
        x = x.T
    elif suffix == ".npy":
        x = np.load(path, allow_pickle=False)
        if x.ndim == 2 and x.shape[0] > x.shape[1]:  # (samples, channels)
            x = x.T
    elif suffix == ".wav":
        from scipy.io import wavfile
        rate, x = wavfile.read(path)
        x = x.T
    else:
        from scipy.io import loadmat
        try:
            data = {k: v for k, v in loadmat(path).items() if not k.startswith("__")}
        except NotImplementedError:  # MATLAB -v7.3: an HDF5 file
            data = _read_mat_v73(path)
        if variable is not None:
            if variable not in data:
                raise ParameterError(f"input {path}: no variable {variable!r}; has "
                                     f"{sorted(data)}")
            x = data[variable]
        else:
            arrays = {k: v for k, v in data.items() if isinstance(v, np.ndarray)
                      and np.issubdtype(v.dtype, np.number) and v.size > 1}
            if not arrays:
                raise ParameterError(f"input {path}: no numeric array")
            if len(arrays) > 1:  # which one is the signal is not for the reader to guess
                raise ParameterError(
                    f"input {path}: holds {len(arrays)} arrays ("
                    + ", ".join(f"{k} {v.shape}" for k, v in sorted(arrays.items()))
                    + "); name the signal's with variable=NAME (train.predict) or "
                    "--variable NAME (datagen.ingest)")
            x = next(iter(arrays.values()))
        x = np.squeeze(np.asarray(x))
        if x.ndim == 2 and x.shape[0] > x.shape[1]:
            x = x.T
    return np.asarray(x), rate


def _read_mat_v73(path: Path) -> dict:
    """The numeric top-level variables of a MATLAB -v7.3 file (HDF5; stored column-major, so
    each array is transposed back to MATLAB's shape)."""
    import h5py
    with h5py.File(path, "r") as f:
        return {k: np.asarray(v[()]).T for k, v in f.items()
                if isinstance(v, h5py.Dataset) and not k.startswith("#")
                and np.issubdtype(v.dtype, np.number)}


def cut_windows(x: np.ndarray, window: int, hop: int | None = None) -> np.ndarray:
    """Cut (channels, n) into (windows, channels, window) with hop ``hop`` (default: window)."""
    hop = window if hop is None else hop
    window, hop = check_integer("window", window, minimum=1), check_integer("hop", hop, minimum=1)
    n = x.shape[1]
    if n < window:
        raise ParameterError(f"recording of {n} samples is shorter than one window of "
                             f"{window} samples")
    starts = np.arange(0, n - window + 1, hop)
    return np.stack([x[:, s:s + window] for s in starts])


def check_live_channels(windows: np.ndarray, where, hop: int | None = None) -> None:
    """Refuse windows (windows, channels, n) cut with ``hop`` (samples; default n, as
    :func:`cut_windows`) with a channel that is constant over a whole window: a dead or
    disconnected sensor, nothing to classify. ``where`` names the input in the message."""
    flat = np.argwhere(np.ptp(windows, axis=2) == 0.0)
    if flat.size:
        window, channel = (int(v) for v in flat[0])
        n = windows.shape[2]
        first = window * (n if hop is None else hop)
        raise ParameterError(f"{where}: channel {channel} is constant over window {window} "
                             f"(samples {first} to {first + n}; a dead or disconnected "
                             "sensor?)")


#: how far the speed an encoder channel implies may lie from a stated rpm (a fraction)
RPM_TOLERANCE = 0.05


def check_shaft_angle(x: np.ndarray, channel: int, sample_rate: float, rpm=None,
                      where="input") -> float:
    """Check that channel ``channel`` of a recording (channels, n) is a shaft encoder's angle
    as the datasets store it (``pinion_angle``: rad, wrapped to [0, 2 pi), turning forward),
    and return the mean speed it implies (rpm).

    A recording whose channels are in another order, an angle in degrees or an unwrapped
    angle is refused with a message that says so, and so is an ``rpm`` (if given) more than
    ``RPM_TOLERANCE`` away from the encoder's own speed; ``sample_rate`` in Hz.
    """
    a = np.asarray(x[channel], dtype=np.float64)
    lo, hi = float(a.min()), float(a.max())
    if lo < -1e-6 or hi > 2 * np.pi + 1e-6:
        raise ParameterError(
            f"{where}: channel {channel} must be the pinion's encoder angle in rad wrapped to "
            f"[0, 2 pi) (pinion_angle, as in the training data); its values span "
            f"[{lo:.4g}, {hi:.4g}] (an angle in degrees or unwrapped, or the channels in "
            "another order?)")
    d = np.diff(a)
    d -= 2 * np.pi * np.round(d / (2 * np.pi))
    turned = float(d.sum())
    if not turned > 0:
        raise ParameterError(f"{where}: the encoder angle in channel {channel} does not turn "
                             f"forward (it moves {turned:.3g} rad over the recording)")
    speed = turned / (2 * np.pi) / ((a.size - 1) / sample_rate) * 60.0
    if rpm is not None and abs(speed - rpm) > RPM_TOLERANCE * rpm:
        raise ParameterError(f"{where}: rpm={rpm:g} disagrees with the {speed:.1f} rpm that "
                             f"the encoder angle in channel {channel} gives")
    return speed


def recording_rate(path, sample_rate, file_rate) -> float:
    """The sample rate of a recording (Hz): ``sample_rate`` as given, which must agree with
    the file's own (a WAV header's), or the file's where none is given; a clear error where
    neither is known."""
    if sample_rate is None:
        if file_rate is None:
            raise ParameterError(f"input {path}: give its sample rate (sample_rate=HZ); only a "
                                 "WAV file carries its own")
        return float(file_rate)
    from gearsim._validation import check_positive
    sample_rate = check_positive("sample_rate", sample_rate)
    if file_rate is not None and abs(file_rate - sample_rate) > 1e-9 * sample_rate:
        raise ParameterError(f"input {path} is sampled at {file_rate:g} Hz, not the "
                             f"sample rate given, {sample_rate:g} Hz")
    return sample_rate


def recording_windows(path, sample_rate: float | None, window: int, channel_names, hop=None,
                      variable=None, rpm=None, expected_by="expected", with_rate=False):
    """A recording read, checked and cut: ``(windows (windows, channels, window) float64,
    speed in rpm or None)``, for ``python -m train.predict`` and ``python -m datagen.ingest``.

    ``sample_rate`` (Hz) must agree with a WAV file's own; the recording must hold the
    channels ``channel_names`` names (a list; for a checkpoint without names, a number of
    channels), none constant over a window, and a ``pinion_angle`` channel among them must be
    an encoder's angle (:func:`check_shaft_angle`, against ``rpm`` if given). The speed is
    ``rpm``, else the encoder's, else None. ``expected_by`` says in the channel-count message
    who expects them ("the checkpoint expects", "--channels names"). ``sample_rate`` None
    takes a WAV file's own rate (:func:`recording_rate`); ``with_rate`` returns the rate used
    as a third value.
    """
    x, file_rate = read_recording(path, variable)
    sample_rate = recording_rate(path, sample_rate, file_rate)
    names = None if isinstance(channel_names, int) else list(channel_names)
    n = channel_names if names is None else len(names)
    if x.shape[0] != n:
        raise ParameterError(f"input {path} has {x.shape[0]} channel(s), {expected_by} {n}"
                             + (f" ({', '.join(names)}, in this order)" if names else ""))
    w = cut_windows(x, window, hop)
    check_live_channels(w, f"input {path}", hop)
    speed = rpm
    if names and "pinion_angle" in names:  # the encoder's own speed where none is given
        encoder = check_shaft_angle(x, names.index("pinion_angle"), sample_rate, rpm,
                                    where=f"input {path}")
        speed = encoder if rpm is None else rpm
    return (w, speed, sample_rate) if with_rate else (w, speed)
