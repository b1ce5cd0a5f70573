"""The result of :func:`gearsim.mesh_stiffness`: the curve, its parts, summary, CSV and plots."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .geometry import GearPair

__all__ = ["MeshStiffness"]


@dataclasses.dataclass(frozen=True)
class MeshStiffness:
    """Result of :func:`mesh_stiffness`.

    Attributes
    ----------
    pair : GearPair
    angle : ndarray, shape (n,)
        Pinion rotation angle (rad), 0 when pinion tooth 0 enters contact.
    stiffness : ndarray, shape (n,)
        Mesh stiffness along the line of action (N/m).
    pair_stiffness : ndarray, shape (n, max_pairs)
        Stiffness share of each pair, F_i / delta (N/m); sums to ``stiffness``; 0 out of contact.
    load_sharing : ndarray, shape (n, max_pairs)
        Load-sharing ratio F_i / F_total; 0 out of contact.
    in_contact : ndarray of bool, shape (n, max_pairs)
    contact_position : ndarray, shape (n, max_pairs)
        Position of the contact point from T1 along the line of action (m), NaN out of contact.
    pinion_tooth, gear_tooth : ndarray of int, shape (n, max_pairs)
        Index of the teeth of each pair, -1 out of contact.
    components : dict of ndarray, shape (n, max_pairs)
        Compliances of each pair (m/N): ``hertz``, ``pinion_bending``, ``pinion_shear``,
        ``pinion_axial``, ``pinion_body``, ``gear_*``; NaN out of contact. ``coupling`` has shape
        (n, max_pairs, max_pairs), the body coupling compliance between pairs (0 for ``classic``).
    body, hertz : str
        The models used. ``torque`` is the pinion torque (N·m) for the load-dependent Hertz law.
    faults : tuple
        The faults (:class:`~gearsim.Crack`, :class:`~gearsim.Spall`) of the pair.
    slices : int
        Slices across the face width of the faulty teeth: the number asked for, or by default
        that of the tooth pairs with a crack varying across the face (40; 1 if there is none).
        By default only those pairs are sliced; other faulty pairs keep one slice.
    """

    pair: GearPair
    angle: np.ndarray
    stiffness: np.ndarray
    pair_stiffness: np.ndarray
    load_sharing: np.ndarray
    in_contact: np.ndarray
    contact_position: np.ndarray
    pinion_tooth: np.ndarray
    gear_tooth: np.ndarray
    components: dict
    body: str
    hertz: str
    torque: float | None = None
    faults: tuple = ()
    slices: int = 1

    @property
    def mesh_period_angle(self) -> float:
        """Pinion rotation of one mesh cycle (rad)."""
        return self.pair.mesh_angle

    def pair_compliance(self) -> np.ndarray:
        """Own compliance C_ii of each pair (m/N), NaN out of contact."""
        from .mesh import COMPONENTS
        return sum(self.components[c] for c in COMPONENTS)

    def summary(self) -> dict:
        """Key figures as plain floats (SI): k_max, k_min, k_mean (N/m), contact_ratio, ..."""
        k = self.stiffness
        return {
            "k_max": float(np.max(k)),
            "k_min": float(np.min(k)),
            "k_mean": float(np.mean(k)),
            "contact_ratio": float(self.pair.contact_ratio),
            "body": self.body,
            "hertz": self.hertz,
            "points": int(k.size),
            "pinion_revolutions": float((self.angle[-1] - self.angle[0] + (
                self.angle[1] - self.angle[0] if k.size > 1 else 0.0)) / (2 * math.pi)),
        }

    def to_csv(self, path) -> None:
        """Write angle (rad), stiffness (N/m), and per-pair stiffness, share and teeth to CSV."""
        cols = [self.angle, self.stiffness]
        names = ["angle_rad", "stiffness_N_per_m"]
        for j in range(self.in_contact.shape[1]):
            cols += [self.pair_stiffness[:, j], self.load_sharing[:, j],
                     self.pinion_tooth[:, j], self.gear_tooth[:, j]]
            names += [f"pair{j}_stiffness_N_per_m", f"pair{j}_load_share",
                      f"pair{j}_pinion_tooth", f"pair{j}_gear_tooth"]
        np.savetxt(path, np.column_stack(cols), delimiter=",", header=",".join(names),
                   comments="", fmt="%.10g")

    def plot(self, path=None, *, ax=None, pairs: bool | None = None, unit: str = "mesh",
             window=None):
        """Plot the TVMS against pinion angle, shading where faulty teeth are in mesh
        (:func:`gearsim.plotting.plot_tvms`; stiffness in 1e8 N/m).

        Parameters
        ----------
        path : str or Path, optional
            Image file to write (format from the suffix).
        ax : matplotlib Axes, optional
            Axes to draw on (a new figure without it).
        pairs, unit, window
            As :func:`gearsim.plotting.plot_tvms`: the pair slots' shares, the x axis in mesh
            cycles (``"mesh"``) or pinion degrees (``"deg"``), and its range.

        Returns the path when given (the figure written and closed), else the Figure.
        """
        import matplotlib.pyplot as plt

        from .plotting import _finish, plot_tvms
        if ax is None:
            _, ax = plt.subplots(figsize=(9, 4))
        plot_tvms(self, ax, pairs=pairs, unit=unit, window=window)
        return _finish(ax.figure, path)

    def plot_overview(self, path=None):
        """The whole curve as an envelope per mesh cycle, one mesh period, and with faults a
        zoom on the first faulty tooth's passage (:func:`gearsim.plotting.plot_tvms_overview`).

        Returns the path when given (the figure written and closed), else the Figure.
        """
        from .plotting import plot_tvms_overview
        return plot_tvms_overview(self, path)
