"""Figures of the physics results: the mesh stiffness (:class:`~gearsim.MeshStiffness`) and the
simulated vibration (:class:`~gearsim.dynamics.SimulationResult`).

Every axis carries its unit; legends sit outside the curves; a figure is written with
:func:`save_figure`, which closes it and returns its path. The result classes call these
functions from their ``plot`` methods.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["save_figure", "plot_tvms", "plot_tvms_overview", "plot_vibration",
           "mesh_cycle_envelope", "SPECTRUM_ZOOM_HZ"]

#: upper edge (Hz) of the spectrum's zoom panel: the band of the mesh frequency's first
#: harmonics at the presets' speeds (433 Hz at 1000 rpm on seed_dynamics, so 3 kHz holds its
#: first six); the full band up to the Nyquist frequency is drawn beside it
SPECTRUM_ZOOM_HZ = 3000.0

_FAULT_COLOURS = ("tab:red", "tab:purple", "tab:brown", "tab:olive", "tab:cyan", "tab:pink")


def save_figure(fig, path, dpi: int = 120) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix), close it and return the path."""
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def _finish(fig, path):
    """The path when one is given (figure written and closed), else the open Figure."""
    return fig if path is None else save_figure(fig, path)


def mesh_cycle_envelope(result):
    """Largest, smallest and mean mesh stiffness of every mesh cycle of a curve.

    Parameters
    ----------
    result : MeshStiffness

    Returns
    -------
    cycle : ndarray (m,)
        Index of each mesh cycle (0 for the one that starts at the curve's first angle).
    k_max, k_min, k_mean : ndarray (m,)
        Stiffness over that cycle (N/m).

    Examples
    --------
    >>> import gearsim
    >>> r = gearsim.mesh_stiffness(gearsim.preset("seed_validation"), revolutions=1,
    ...                            points_per_mesh=20)
    >>> cycle, k_max, k_min, k_mean = mesh_cycle_envelope(r)
    >>> cycle.size, bool(np.all(k_min <= k_mean) and np.all(k_mean <= k_max))
    (40, True)
    """
    cycles = np.floor((result.angle - result.angle[0]) / result.mesh_period_angle
                      + 1e-9).astype(np.int64)
    starts = np.flatnonzero(np.r_[True, np.diff(cycles) != 0])
    k = result.stiffness
    counts = np.diff(np.r_[starts, k.size])
    return (cycles[starts], np.maximum.reduceat(k, starts), np.minimum.reduceat(k, starts),
            np.add.reduceat(k, starts) / counts)


def _fault_spans(result, ax, x, sel):
    """Shade where each faulty tooth is in mesh (those that mesh in the window shown)."""
    marked = sorted({(f.member, f.tooth) for f in result.faults})
    for n, (member, tooth) in enumerate(marked):
        teeth = result.pinion_tooth if member == "pinion" else result.gear_tooth
        meshing = np.any(teeth[sel] == tooth, axis=1)
        if not meshing.any():
            continue
        kinds = sorted({type(f).__name__.lower() for f in result.faults
                        if (f.member, f.tooth) == (member, tooth)})
        ax.fill_between(x, 0, 1, where=meshing, transform=ax.get_xaxis_transform(),
                        color=_FAULT_COLOURS[n % len(_FAULT_COLOURS)], alpha=0.2, lw=0,
                        label=f"{member} tooth {tooth} ({'+'.join(kinds)}) in mesh")


def _legend_outside(ax):
    """The legend to the right of the axes, where it covers no curve."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)


def plot_tvms(result, ax, *, pairs: bool | None = None, unit: str = "mesh", window=None):
    """Draw the mesh stiffness against pinion angle on ``ax`` (y in 1e8 N/m), shading where
    faulty teeth are in mesh.

    Parameters
    ----------
    result : MeshStiffness
    ax : matplotlib Axes
    pairs : bool, optional
        Also draw each pair slot's stiffness share; default when at most 40 mesh cycles are
        shown.
    unit : {"mesh", "deg"}
        x axis in mesh cycles or pinion degrees.
    window : (float, float), optional
        Range of the x axis to show, in ``unit``.

    Returns the Axes.
    """
    if unit not in ("mesh", "deg"):
        raise ValueError(f"unit must be 'mesh' or 'deg', got {unit!r}")
    x = np.degrees(result.angle) if unit == "deg" else result.angle / result.mesh_period_angle
    sel = np.ones(x.size, dtype=bool) if window is None else (x >= window[0]) & (x <= window[1])
    cycles = np.ptp(result.angle[sel]) / result.mesh_period_angle if sel.any() else 0
    if pairs is None:
        pairs = cycles <= 40
    xs = x[sel]
    ax.plot(xs, result.stiffness[sel] / 1e8, color="k", lw=1.2 if pairs else 0.6,
            label="mesh stiffness")
    if pairs:
        for j in range(result.in_contact.shape[1]):
            kj = np.where(result.in_contact[sel, j], result.pair_stiffness[sel, j], np.nan)
            ax.plot(xs, kj / 1e8, lw=0.8, ls="--", label=f"tooth pair slot {j}")
    _fault_spans(result, ax, xs, sel)
    ax.set_xlabel("pinion angle (deg)" if unit == "deg" else "pinion angle (mesh cycles)")
    ax.set_ylabel("mesh stiffness (1e8 N/m)")
    ax.set_title(f"{result.pair.name or 'gear pair'}: TVMS, body={result.body}, "
                 f"hertz={result.hertz}", fontsize=10)
    ax.grid(True, alpha=0.3)
    _legend_outside(ax)
    return ax


def plot_tvms_overview(result, path=None):
    """The whole curve as an envelope per mesh cycle (largest, smallest, mean), one mesh
    period of the healthy mesh, and with faults a zoom on the first faulty tooth's passage.

    Parameters
    ----------
    result : MeshStiffness
    path : str or Path, optional
        Image file to write (format from the suffix).

    Returns the path when given (the figure closed), else the Figure.
    """
    import matplotlib.pyplot as plt

    rows = 3 if result.faults else 2
    fig, axes = plt.subplots(rows, 1, figsize=(10, 3.2 * rows))
    ax0 = axes[0]
    cycle, k_max, k_min, k_mean = mesh_cycle_envelope(result)
    c = cycle + result.angle[0] / result.mesh_period_angle + 0.5
    ax0.fill_between(c, k_min / 1e8, k_max / 1e8, step="mid", color="0.75", lw=0,
                     label="range within each mesh cycle")
    ax0.plot(c, k_max / 1e8, color="k", lw=0.6, drawstyle="steps-mid", label="largest")
    ax0.plot(c, k_min / 1e8, color="tab:blue", lw=0.6, drawstyle="steps-mid", label="smallest")
    ax0.plot(c, k_mean / 1e8, color="tab:orange", lw=0.8, drawstyle="steps-mid", label="mean")
    x = result.angle / result.mesh_period_angle
    _fault_spans(result, ax0, x, np.ones(x.size, dtype=bool))
    ax0.set_xlabel("pinion angle (mesh cycles)")
    ax0.set_ylabel("mesh stiffness (1e8 N/m)")
    ax0.set_title(f"{result.pair.name or 'gear pair'}: TVMS over {cycle.size} mesh cycles "
                  f"(envelope per cycle), body={result.body}, hertz={result.hertz}", fontsize=10)
    ax0.grid(True, alpha=0.3)
    _legend_outside(ax0)
    # one typical mesh period: the cycle nearest the median cycle (a healthy one with faults)
    healthy = int(np.argmin(np.abs(k_min - np.median(k_min)) + np.abs(k_max - np.median(k_max))))
    start = x[0] + cycle[healthy]
    plot_tvms(result, axes[1], window=(start, start + 1.0), pairs=True)
    axes[1].set_title(f"one mesh period (cycle {cycle[healthy]})", fontsize=10)
    if result.faults:
        f = result.faults[0]
        teeth = result.pinion_tooth if f.member == "pinion" else result.gear_tooth
        idx = np.flatnonzero(np.any(teeth == f.tooth, axis=1))
        centre = x[idx[0]] if idx.size else x[0]
        plot_tvms(result, axes[2], window=(centre - 2.0, centre + 4.0), pairs=True)
        axes[2].set_title(f"zoom: {f.member} tooth {f.tooth} in mesh", fontsize=10)
    fig.tight_layout()
    return _finish(fig, path)


_SIGNAL_UNITS = {"housing_acceleration": "m/s²", "mesh_force": "N", "dte": "m"}


def plot_vibration(result, path=None, signal: str = "housing_acceleration",
                   zoom_frequency: float = SPECTRUM_ZOOM_HZ):
    """A simulated signal: the whole record, five mesh periods of it, and its amplitude
    spectrum over the full band (0 to the Nyquist frequency) and zoomed on
    0-``zoom_frequency``, the mesh harmonics marked.

    Parameters
    ----------
    result : SimulationResult
    path : str or Path, optional
        Image file to write (format from the suffix).
    signal : str
        ``housing_acceleration`` (m/s²), ``mesh_force`` (N) or ``dte`` (m).
    zoom_frequency : float
        Upper edge of the zoomed spectrum (Hz), > 0.

    Returns the path when given (the figure closed), else the Figure.
    """
    import matplotlib.pyplot as plt

    if not zoom_frequency > 0:
        raise ValueError(f"zoom_frequency must be > 0 Hz, got {zoom_frequency}")
    y = getattr(result, signal)
    unit = _SIGNAL_UNITS.get(signal, "SI")
    name = signal.replace("_", " ")
    f, amp = result.spectrum(signal)
    fm = result.operating.shaft_frequency * result.pair.pinion.teeth
    fig, axes = plt.subplots(2, 2, figsize=(12, 6.5))
    (a_rec, a_zoom), (s_full, s_zoom) = axes
    a_rec.plot(result.time, y, lw=0.4)
    a_rec.set_title(f"{result.pair.name or 'gear pair'}: {result.operating.speed_rpm:g} rpm, "
                    f"load {result.operating.load_torque:g} N·m on the gear, "
                    f"f_mesh = {fm:.1f} Hz", fontsize=10)
    t0 = result.time[0]
    sel = result.time <= t0 + 5.0 / fm
    a_zoom.plot(result.time[sel] * 1e3, y[sel], lw=0.8)
    a_zoom.set_title("five mesh periods", fontsize=10)
    a_rec.set_xlabel("time (s)")
    a_zoom.set_xlabel("time (ms)")
    for ax in (a_rec, a_zoom):
        ax.set_ylabel(f"{name} ({unit})")
    for ax, top, title in ((s_full, f[-1], f"full band, 0-{f[-1] / 1e3:.3g} kHz"),
                           (s_zoom, min(zoom_frequency, f[-1]),
                            f"0-{min(zoom_frequency, f[-1]) / 1e3:.3g} kHz")):
        band = f <= top
        ax.plot(f[band] / 1e3, amp[band], lw=0.6, label="amplitude spectrum")
        harmonics = fm * np.arange(1, int(top // fm) + 1)
        for n, h in enumerate(harmonics):
            ax.axvline(h / 1e3, color="tab:red", lw=0.6, ls=":", alpha=0.7,
                       label="mesh harmonics" if n == 0 else None)
        ax.set_yscale("log")
        ax.set_xlabel("frequency (kHz)")
        ax.set_ylabel(f"amplitude ({unit})")
        ax.set_title(title, fontsize=10)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    handles, labels = s_zoom.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return _finish(fig, path)
