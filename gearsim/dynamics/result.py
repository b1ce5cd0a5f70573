"""The result of :func:`gearsim.simulate` and its plot.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..geometry import GearPair
from .parameters import Operating

__all__ = ["SimulationResult"]


@dataclasses.dataclass
class SimulationResult:
    """Result of :func:`simulate` (one configuration; arrays over time, SI).

    Attributes
    ----------
    time : ndarray (n,)
        Time from the end of the discarded transient (s).
    housing_acceleration : ndarray (n,)
        Accelerometer signal (m/s^2).
    mesh_force : ndarray (n,)
        Dynamic mesh force along the line of action (N).
    dte : ndarray (n,)
        Dynamic transmission error delta (m), the mesh deflection along the line of action.
    pinion_angle : ndarray (n,)
        Pinion shaft angle (rad, increasing), e.g. for
        :func:`gearsim.signals.time_synchronous_average` under a fluctuating speed.
    displacement, velocity, acceleration : ndarray (n, 6) or None
        DOF x_p, y_p, theta_p, x_g, y_g, theta_g (m, rad and their derivatives).
    bearing_force : ndarray (n, 4) or None
        Forces that the pinion's and the gear's shafts put on their supports, x and y (N):
        k x + c x' of each bearing (the support's force on the shaft is its negative).
    sample_rate : float
    operating : Operating
    pair : GearPair
    """

    time: np.ndarray
    housing_acceleration: np.ndarray
    mesh_force: np.ndarray
    dte: np.ndarray
    sample_rate: float
    operating: Operating
    pair: GearPair
    faults: tuple = ()
    pinion_angle: np.ndarray | None = None
    displacement: np.ndarray | None = None
    velocity: np.ndarray | None = None
    acceleration: np.ndarray | None = None
    bearing_force: np.ndarray | None = None

    def spectrum(self, signal: str = "housing_acceleration", **kw):
        """Amplitude spectrum of a signal, see :func:`gearsim.signals.amplitude_spectrum`."""
        from ..signals import amplitude_spectrum
        return amplitude_spectrum(getattr(self, signal), self.sample_rate, **kw)

    def plot(self, path=None, signal: str = "housing_acceleration",
             zoom_frequency: float = 3000.0):
        """The signal (whole record and five mesh periods) and its amplitude spectrum over the
        full band and zoomed on 0-``zoom_frequency`` Hz
        (:func:`gearsim.plotting.plot_vibration`).

        Returns the path when given (the figure written and closed), else the Figure.
        """
        from ..plotting import plot_vibration
        return plot_vibration(self, path, signal=signal, zoom_frequency=zoom_frequency)
