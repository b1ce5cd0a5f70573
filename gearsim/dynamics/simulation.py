"""The batched simulation (:func:`simulate_batch`, :func:`simulate`): the compiled kernel
over the batch in chunks, and the decimation to the output rate.
"""

from __future__ import annotations

import functools
from typing import Sequence

import numpy as np

from .._validation import (ParameterError, check_choice, check_integer, check_nonnegative,
                           check_positive)
from ..faults import faults_from_list
from ..geometry import GearPair
from .linear import _bearings
from .parameters import DynamicParameters, Operating
from .prepare import N_MECH, _prepare
from .result import SimulationResult

__all__ = ["simulate", "simulate_batch"]


def _build_kernel():
    from ._rk4_kernel import deriv, run
    return deriv, run


_KERNEL = None


def _kernel():
    global _KERNEL
    if _KERNEL is None:
        _KERNEL = _build_kernel()
    return _KERNEL


DECIMATION_MARGIN = 0.005
"""Extra simulated time (s) at both ends absorbing the decimation filter's edge effects."""


SIGNALS = ("dte", "mesh_force", "housing_acceleration", "pinion_angle",
           "encoder_transmission_error")
"""The signals :func:`simulate_batch` returns, in the order of the kernel's output channels;
the last is the angular transmission error q = r_bp theta_p - r_bg theta_g (m along the line
of action), the state's torsional coordinate: what two ideal shaft encoders read
(``docs/dynamics.md``), written by the kernel only when it is asked for."""


def _check_outputs(outputs):
    if outputs is None:  # the encoders' transmission error only when asked for
        return SIGNALS[:4]
    if isinstance(outputs, str):
        outputs = (outputs,)
    try:
        outputs = tuple(outputs)
        hash(outputs)
    except TypeError:
        raise ParameterError(f"outputs must be a sequence of names among {', '.join(SIGNALS)}; "
                             f"got {outputs!r}") from None
    unknown = [o for o in outputs if o not in SIGNALS]
    if unknown or not outputs or len(set(outputs)) != len(outputs):
        raise ParameterError(f"outputs must be distinct names among {', '.join(SIGNALS)}; "
                             f"got {list(outputs)}")
    return tuple(o for o in SIGNALS if o in outputs)


@functools.lru_cache(maxsize=8)
def _decimation_filter(factor: int) -> np.ndarray:
    """Linear-phase low-pass FIR for decimation by ``factor``: the design of
    ``scipy.signal.resample_poly`` (cut-off at the new Nyquist frequency, 20 factor + 1 taps,
    Kaiser window beta = 5, unit gain at DC). Cached (read-only): one design per factor, not
    one per chunk of a batch."""
    half = 10 * factor
    m = np.arange(2 * half + 1) - half
    h = np.sinc(m / factor) / factor * np.kaiser(2 * half + 1, 5.0)
    h[(m % factor == 0) & (m != 0)] = 0.0  # sinc's zeros (np.sinc leaves ~1e-17 there)
    h = h / h.sum()
    h.flags.writeable = False
    return h


def _decimate(x, factor: int, first: int, count: int, sampled=(), out=None,
              channels=None) -> np.ndarray:
    """Samples ``first`` to ``first + count`` of ``x`` (batch, channels, n) decimated along
    the last axis.

    The same zero-phase FIR as ``scipy.signal.resample_poly(x, 1, factor, axis=-1)`` (zero
    padding at the ends), evaluated only at the output samples wanted, in the compiled kernel
    module (which spares each dataset worker the import of scipy.signal, about 2 s, and is
    several times as fast as the same filter through numpy). The channels in ``sampled`` are
    not filtered but read at the output instants (the shaft angle: an encoder reads the angle at
    the sampling instant). ``channels`` (indices of x, default all) are the ones computed, into
    consecutive channels of the result; ``out`` (batch, len(channels), count), if given,
    receives it.
    """
    if (first + count - 1) * factor >= x.shape[2]:
        raise ValueError("decimation range beyond the signal")
    from ._rk4_kernel import decimate
    x = np.ascontiguousarray(x, dtype=float)
    channels = list(range(x.shape[1])) if channels is None else list(channels)
    if out is None:
        out = np.empty((x.shape[0], len(channels), count))
    filtered = np.ones(x.shape[1], dtype=np.bool_)
    filtered[list(sampled)] = False
    dest = np.full(x.shape[1], -1, dtype=np.int64)
    dest[channels] = np.arange(len(channels))
    decimate(x, _decimation_filter(factor), factor, first, filtered, dest, out)
    return out


KERNEL_CHUNK_BYTES = 4 << 20
"""Size of the kernel's internal-rate output per call of :func:`simulate_batch`'s chunked loop
(bytes): small enough to stay in the processor's last-level cache until it is decimated (one
256-configuration batch at 80 kHz internal rate would otherwise write and read 330 MB)."""


METHODS = ("exponential", "rk4")
"""The integrators of :func:`simulate_batch` (``docs/dynamics.md``): ``exponential``, steps of the
output sample with exact propagation of the frozen linear model (the default), and ``rk4``,
classical RK4 on an angle grid at the stability limit of the bearing modes."""


def _exponential():
    from . import exponential
    return exponential


def simulate_batch(pair: GearPair, configurations: Sequence[dict], duration: float = 1.0,
                   sample_rate: float = 20_000.0, transient: float = 0.05,
                   substeps: int = 1, body: str = "improved", store_state: bool = False,
                   oversample: int = 4, grid_speed_range: tuple | None = None,
                   outputs: Sequence[str] | None = None, steps_per_mesh: int | None = None,
                   method: str = "exponential"):
    """Simulate many configurations of one gear pair at once.

    Parameters
    ----------
    pair : GearPair
        Geometry shared by the batch (with bearing stiffness and damping set).
    configurations : sequence of dict
        Each with optional keys ``faults`` (sequence of faults), ``operating``
        (:class:`Operating`), ``parameters`` (:class:`DynamicParameters`), ``initial_angle``
        (pinion angle at t = 0, rad; the integration starts at the grid node nearest it, at
        most half a step away, about 1e-3 of a mesh angle: ``pinion_angle[0]`` of the result
        is the angle used), ``hertz`` (the Hertzian contact law of its mesh stiffness,
        :mod:`gearsim.hertz`: ``"constant"``, the default, or ``"load_dependent"``, evaluated
        at the pinion torque of the mean load, ``load_torque r_bp / r_bg``).
    duration : float
        Recorded duration after the transient (s).
    sample_rate : float
        Output sample rate (Hz).
    transient : float
        Start-up time simulated and discarded (s).
    substeps : int
        Refinement of the integration grid: every step divided into ``substeps``. The grid's
        steps follow from the linearised model's modes at the slowest speed (RK4 stability of the
        decaying ones, accuracy of the oscillatory ones, finer after every contact event), not
        from the sample rate.
    oversample : int
        Internal sampling rate as a multiple of ``sample_rate``; the outputs are decimated with a
        linear-phase FIR filter (the design of ``scipy.signal.resample_poly``).
    grid_speed_range : (float, float), optional
        Speed range (rpm) the integration grid is designed for. By default the batch's own
        range, so a configuration's result depends on the fastest and slowest speed in its
        batch; give a fixed range (containing every configuration's) to make each result
        independent of the batch composition, as the dataset generator does. The grid's step
        also follows the largest ``mesh_damping_ratio`` of the batch (RK4 stability of the
        mesh damping): configurations of different ratios batched together share the finer
        grid, and their results differ from those of each alone at about 1e-3 (the dataset
        generator uses one ratio for every instance).
    steps_per_mesh : int, optional
        ``method="rk4"`` only: integration steps per mesh cycle instead of the batch's own
        design (its stiffest
        configuration's at its slowest speed; more than that is refused: the grid would be
        unstable or inaccurate). With ``grid_speed_range`` the grid is then fixed by the
        caller, whatever the batch's bearings and mesh damping ratios: the dataset generator
        gives the design of a domain's stiffest parameters, so that records of different
        bearings and damping share batches without depending on them.
    body : str
        Gear-body model of the stiffness.
    store_state : bool
        Also return displacements, velocities, accelerations and bearing forces.
    outputs : sequence of str, optional
        The signals wanted, among ``SIGNALS`` (default the first four, all but
        ``encoder_transmission_error``); the others are not in the result. Those left out are
        not decimated, and without ``dte`` and ``mesh_force`` (and without ``store_state``)
        the kernel skips the mesh deflection and force at its
        internal-rate instants (the sensor chain and the angle always run): the dataset
        generator asks for the channels it stores (the housing acceleration and the angle:
        9 % less time on ``seed_dynamics`` batches).

    Returns
    -------
    dict of arrays with a leading batch axis: ``time`` (n,), the ``outputs`` among ``dte``,
    ``mesh_force``, ``housing_acceleration``, ``pinion_angle``, ``encoder_transmission_error``
    (B, n), and with ``store_state`` ``state`` (B, n, 15). ``pinion_angle`` is the pinion shaft
    angle phi (rad, increasing, from the initial angle at t = 0): what a shaft encoder reads,
    for order tracking and time-synchronous averaging (the vibratory rotation, micro-radians, is
    left out). ``encoder_transmission_error`` is the angular transmission error
    q = r_bp theta_p - r_bg theta_g (m along the line of action): what two ideal encoders, one
    on each shaft, read as the transmission error, so q = dte + e(t) minus the bearings' part
    (x_p - x_g) cos a + (y_p - y_g) sin a, the static and manufacturing transmission error e(t)
    in full; ``dte`` is the mesh deflection, which a slow e(t) (a run-out) hardly moves. It is
    the state's torsional coordinate, interpolated and decimated like the other channels.
    """
    # the values as given (the kernel's own are the internal rate and the margins around them)
    duration = check_positive("duration", duration)
    sample_rate = check_positive("sample_rate", sample_rate)
    transient = check_nonnegative("transient", transient)
    if int(round(duration * sample_rate)) < 2:
        raise ParameterError(f"duration {duration:g} s at sample_rate {sample_rate:g} Hz gives "
                             f"{int(round(duration * sample_rate))} samples; at least 2 are needed")
    oversample = check_integer("oversample", oversample, minimum=1)
    outputs = _check_outputs(outputs)
    wanted = [SIGNALS.index(name) for name in outputs]
    # the kernel's fifth channel (the torsional coordinate q) only where it is wanted
    n_sig = 5 if "encoder_transmission_error" in outputs else 4
    mesh_out = bool({"dte", "mesh_force"} & set(outputs))
    # the kernel samples at oversample x sample_rate (with the analogue anti-alias filter set for
    # the final rate); a linear-phase FIR then decimates, as a sigma-delta acquisition does. A
    # margin on both ends absorbs the filter's edge effects.
    margin = DECIMATION_MARGIN if oversample > 1 else 0.0
    method = check_choice("method", method, METHODS)
    if method != "rk4" and steps_per_mesh is not None:
        raise ParameterError("steps_per_mesh sets method='rk4''s grid; method='exponential' "
                             "steps by the output sample (substeps refines it)")
    prepare = _prepare if method == "rk4" else _exponential().prepare_exponential
    if method == "rk4" and not isinstance(configurations, (dict, str)) and any(
            isinstance(c, dict) and c.get("tooth_separation") is not None
            for c in configurations):
        raise ParameterError("method='rk4' does not support tooth_separation (per-pair contact"
                             "); use method='exponential'")
    prep = prepare(pair, configurations, duration + 2 * margin, sample_rate * oversample,
                   max(transient - margin, 0.0) if oversample > 1 else transient, substeps,
                   body, anti_alias_rate=sample_rate, grid_speed_range=grid_speed_range,
                   **({"steps_per_mesh": steps_per_mesh} if method == "rk4" else {}))
    B = prep["state0"].shape[0 if method == "rk4" else 1]
    n_out = prep["t_out"].size
    n_final = int(round(duration * sample_rate))
    t_final = np.arange(n_final) / sample_rate
    if method == "rk4":
        _, run = _kernel()
    n_state_out = N_MECH + 5
    # channel-major arrays (batch, channel, time): each channel's samples contiguous
    if oversample > 1:  # in chunks of the batch, each decimated while it is in the cache
        chunk = max(1, KERNEL_CHUNK_BYTES // (8 * n_out * (n_sig + store_state * n_state_out)))
        skip = int(round((transient - prep["transient"]) * sample_rate))
        sig = np.empty((B, len(wanted), n_final))
        state = np.empty((B, n_state_out, n_final) if store_state else (1, 1, 1))
        buf_sig = np.zeros((min(chunk, B), n_sig, n_out))
        buf_state = np.zeros((min(chunk, B), n_state_out, n_out) if store_state else (1, 1, 1))
    else:
        chunk = B
        sig = buf_sig = np.zeros((B, n_sig, n_out))
        state = buf_state = np.zeros((B, n_state_out, n_out) if store_state else (1, 1, 1))
    for first in range(0, B, chunk):
        m = min(chunk, B - first)
        if method == "rk4":
            run(prep["state0"], prep["n0"], prep["nodes"], prep["hs"], prep["continuous"],
                prep["n_steps"], prep["k_h"],
                prep["period"], prep["row_start"], prep["row_of_cycle"], prep["dk"],
                prep["params"], *prep["terms"], prep["n_sp"], prep["n_ld"], prep["n_te"],
                prep["chain"], prep["n_modes"], prep["n_pre"], prep["t_all"], buf_sig[:m],
                buf_state[:m] if store_state else buf_state, store_state, mesh_out, first)
        else:
            _exponential().run_chunk(prep, first, buf_sig[:m],
                                     buf_state[:m] if store_state else buf_state,
                                     store_state, mesh_out)
        if oversample > 1:
            _decimate(buf_sig[:m], oversample, skip, n_final, sampled=(3,),
                      out=sig[first:first + m], channels=wanted)
            if store_state:
                _decimate(buf_state[:m], oversample, skip, n_final, out=state[first:first + m])
    if oversample == 1:
        sig = sig[:, wanted]
    out = {"time": t_final, **{name: sig[:, i] for i, name in enumerate(outputs)},
           "operating": prep["ops"], "parameters": prep["pars"], "method": method}
    if method == "rk4":
        out.update(steps_per_mesh=prep["steps_per_mesh"], n_steps=prep["n_steps"])
    if store_state:
        out["state"] = state.transpose(0, 2, 1)  # (batch, time, quantity), as documented
    return out


def simulate(pair: GearPair, operating: Operating | None = None, faults=(),
             duration: float = 1.0, sample_rate: float = 20_000.0, transient: float = 0.05,
             parameters: DynamicParameters | None = None, substeps: int = 1,
             body: str = "improved", initial_angle: float = 0.0,
             oversample: int = 4, method: str = "exponential",
             tooth_separation=None) -> SimulationResult:
    """Simulate one configuration; see :func:`simulate_batch` for the parameters
    (``tooth_separation``: the configuration key of that name, ``method="exponential"`` only).

    Returns
    -------
    SimulationResult
    """
    faults = faults_from_list(faults)  # one fault, fault dicts: the fault objects, first
    cfg = {"faults": faults, "operating": operating, "parameters": parameters,
           "initial_angle": initial_angle}
    if tooth_separation is not None:
        cfg["tooth_separation"] = tooth_separation
    out = simulate_batch(pair, [cfg], duration=duration, sample_rate=sample_rate,
                         transient=transient, substeps=substeps, body=body, store_state=True,
                         oversample=oversample, method=method)
    op = out["operating"][0]
    st = out["state"][0]
    p, g = pair.pinion, pair.gear
    D = g.inertia * p.base_radius ** 2 + p.inertia * g.base_radius ** 2
    tp, tg = g.inertia * p.base_radius / D, -p.inertia * g.base_radius / D
    disp = np.column_stack([st[:, 0], st[:, 1], tp * st[:, 4], st[:, 2], st[:, 3], tg * st[:, 4]])
    vel = np.column_stack([st[:, 5], st[:, 6], tp * st[:, 9], st[:, 7], st[:, 8], tg * st[:, 9]])
    acc = np.column_stack([st[:, 10], st[:, 11], tp * st[:, 14], st[:, 12], st[:, 13],
                           tg * st[:, 14]])
    b = _bearings(pair, out["parameters"][0])
    bearing = np.column_stack([b[0, 0] * st[:, 0] + b[0, 2] * st[:, 5],
                               b[0, 1] * st[:, 1] + b[0, 3] * st[:, 6],
                               b[1, 0] * st[:, 2] + b[1, 2] * st[:, 7],
                               b[1, 1] * st[:, 3] + b[1, 3] * st[:, 8]])
    return SimulationResult(time=out["time"], housing_acceleration=out["housing_acceleration"][0],
                            mesh_force=out["mesh_force"][0], dte=out["dte"][0],
                            sample_rate=sample_rate, operating=op, pair=pair,
                            faults=faults, pinion_angle=out["pinion_angle"][0],
                            displacement=disp, velocity=vel,
                            acceleration=acc, bearing_force=bearing)
