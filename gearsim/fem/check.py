"""FEM against the analytical tooth + body compliance over a sweep of contact positions.

One gear of a pair is meshed (:func:`gearsim.fem.sector.mesh_gear`), clamped at the bore, and
loaded on the right flank of tooth 0 by a unit force (1 N on the whole face width) along the line of
action, at ``points`` contact positions spread evenly over the path of contact (from the start to
the end of active contact). The stiffness matrix is factorised once; every load case is a right-hand
side.

What is measured, and how the contact singularity is handled
------------------------------------------------------------
A force on the flank of a 2D body produces a logarithmically singular displacement under it: the
"deflection at the load point" of a continuum has no finite value. We follow the split of Weber
(1949, *Formänderung und Profilrücknahme bei gerad- und schrägverzahnten Rädern*), also used by
Cornell (1981, J. Mech. Des. 103, 447-459): the *tooth deflection* is the displacement along the
line of action of the point P_c where the line of action crosses the tooth centreline, and the
local contact flattening between the flank and P_c belongs to the contact (Hertz) term, which the
analytical model counts separately (:mod:`gearsim.hertz`) and which is not compared here.

* For a rigid motion of a tooth section every point of the line of action moves by the same amount
  along it, so the displacement of P_c along the line of action is the beam-model deflection of the
  contact point (to within the bending of the short stretch of centreline between the contact
  height and P_c, where the bending moment of the contact force is zero).
* The load is a Hertzian (semi-elliptic) pressure of half width b = sqrt(4 F' R / (pi E*))
  (Johnson 1985, *Contact Mechanics*, §4.2: line contact of two cylinders, F' the load per unit
  face width, R the relative radius of curvature of the two involutes at the contact, E* the contact
  modulus), for the whole operating load of :data:`gearsim.presets.OPERATING_POINTS` on one tooth.
  b is of the order of 10-30 µm, below the element size: the patch is sampled at Gauss-Chebyshev
  points. The same sweep with a point force is solved too (``fem_point_load``): the difference at
  P_c, 1-3 mm from the load, shows that the result does not depend on the patch.
* The neighbouring teeth carry no load: their deflection (the structural coupling) is read at
  their own contact points on the flank, along their line of action, where the line of action of
  the pair in double contact meets them: roll angles roll ± 2 pi / z (contact positions one base
  pitch apart on the same line).

The analytical counterparts, per tooth and without Hertz, are :func:`gearsim.tooth.tooth_compliance`
(bending + shear + axial) plus the body term: Sainsot's (``classic``,
:func:`gearsim.body.body_compliance`) or the ``improved`` self term
(:meth:`gearsim.body.BodyCouplingModel.self_compliance`); the coupling term is
:meth:`gearsim.body.BodyCouplingModel.coupling_compliance`; a cracked tooth uses
:class:`gearsim.faulty_tooth.FaultyTooth` with one slice and the body with its root factor.
Relative differences are (analytical - FEM) / FEM. No constant is adjusted to either side.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .._validation import ParameterError, check_choice, check_integer, check_nonnegative
from ..body import BodyCouplingModel, body_compliance
from ..faults import Crack
from ..faulty_tooth import FaultyTooth
from ..geometry import GearPair
from ..presets import OPERATING_POINTS
from ..tooth import contact_point, load_angle, tooth_compliance
from .sector import GearMesh, mesh_gear, tooth_to_global
from .solver import PLANE_STATES, PlaneElasticModel

__all__ = ["ToothSweep", "tooth_sweep", "hertz_half_width", "sweep_summary", "MEMBERS",
           "DEFAULT_POINTS", "DEFAULT_TORQUE"]

MEMBERS = ("pinion", "gear")
DEFAULT_POINTS = 20
DEFAULT_TORQUE = 30.0
"""Pinion torque (N·m) for the Hertzian patch when the pair has no operating point (Section 6)."""
PATCH_SAMPLES = 9


def hertz_half_width(pair: GearPair, position, force: float):
    """Hertzian half width b (m) of the line contact at line-of-action ``position`` (m from T1).

    b = sqrt(4 F' R / (pi E*)), F' = force / face width, 1/R = 1/rho_1 + 1/rho_2 with the involute
    radii of curvature rho_1 = position and rho_2 = T1T2 - position, and
    1/E* = (1 - nu_1^2)/E_1 + (1 - nu_2^2)/E_2 (Johnson 1985, §4.2).
    """
    p, g = pair.pinion, pair.gear
    position = np.asarray(position, dtype=float)
    rho1, rho2 = position, pair.line_of_action_length - position
    R = rho1 * rho2 / (rho1 + rho2)
    e_star = 1.0 / ((1 - p.poisson_ratio ** 2) / p.youngs_modulus
                    + (1 - g.poisson_ratio ** 2) / g.youngs_modulus)
    width = min(p.face_width, g.face_width)
    return np.sqrt(4.0 * (force / width) * R / (math.pi * e_star))


@dataclass
class ToothSweep:
    """FEM and analytical compliances of one gear's tooth over a sweep (m/N, SI throughout).

    Attributes
    ----------
    member : {"pinion", "gear"}
    position : ndarray, shape (n,)
        Contact position on the line of action, from T1 (m).
    roll, load_angle : ndarray
        Involute roll angle and load angle alpha_1 of the contact on this gear (rad).
    fem : ndarray
        FEM tooth + body compliance of the loaded tooth (Hertzian patch load), m/N.
    fem_point_load : ndarray
        The same with a point force (sensitivity to the load patch).
    half_width : ndarray
        Hertzian half width b of the patch (m).
    tooth : dict
        Analytical ``bending``, ``shear``, ``axial`` (and ``torsion`` with a crack) compliances.
    body : dict
        Analytical body self compliance, ``classic`` and ``improved``.
    neighbour_fem, coupling_improved : dict {+1: ndarray, -1: ndarray}
        Deflection of tooth +1 / -1 along its line of action per unit load on tooth 0: FEM and the
        ``improved`` model (NaN where the neighbour's point is below its involute).
    neighbour_active : dict {+1: ndarray of bool, -1: ...}
        Where the neighbour's contact point lies on its active profile (double contact).
    """

    pair: GearPair
    member: str
    position: np.ndarray
    roll: np.ndarray
    load_angle: np.ndarray
    fem: np.ndarray
    fem_point_load: np.ndarray
    half_width: np.ndarray
    tooth: dict
    body: dict
    neighbour_fem: dict
    coupling_improved: dict
    neighbour_active: dict
    mesh: dict
    plane: str
    crack: Crack | None = None
    timings: dict = field(default_factory=dict)

    @property
    def gear(self):
        """The loaded gear."""
        return getattr(self.pair, self.member)

    def analytical(self, body: str) -> np.ndarray:
        """Analytical tooth (bending + shear + axial [+ torsion]) + body compliance (m/N)."""
        check_choice("body", body, ("classic", "improved"))
        return sum(self.tooth.values()) + self.body[body]

    def rel_diff(self, body: str) -> np.ndarray:
        """(analytical - FEM) / FEM over the sweep."""
        return self.analytical(body) / self.fem - 1.0

    def coupling_rel_diff(self, side: int) -> np.ndarray:
        """(improved - FEM) / FEM of the coupling with neighbour ``side`` where it is in contact."""
        act = self.neighbour_active[side]
        return self.coupling_improved[side][act] / self.neighbour_fem[side][act] - 1.0


def _inward_offset(gear, mesh_size, roll):
    """Distance (m) to move flank points into the mesh, which has straight edges on the curved flank.

    Four times the chord sagitta h^2 / (8 rho), rho = r_b roll the involute's radius of curvature,
    and at least 2 % of the element size; at most a few µm, against 1-3 mm to the measuring points.
    """
    return np.maximum(mesh_size ** 2 / (2.0 * gear.base_radius * np.maximum(roll, 1e-3)),
                      0.02 * mesh_size)


def _flank_frame(gear, roll):
    """Contact point (X, Y), load direction d (into the tooth) and P_c, in tooth 0's frame."""
    a1 = load_angle(gear, roll)
    y_c, h_c = contact_point(gear, roll)
    d = np.stack([-np.cos(a1), -np.sin(a1)])  # force on the tooth, along the line of action
    contact = np.stack([h_c, y_c])
    p_c = np.stack([np.zeros_like(y_c), y_c - h_c * np.tan(a1)])
    return contact, d, p_c


def tooth_sweep(pair: GearPair, member: str = "pinion", *, points: int = DEFAULT_POINTS,
                mesh_size: float | None = None, teeth: int | None = None, sides: str = "fixed",
                plane: str = "stress", crack: Crack | None = None, torque: float | None = None,
                far_size: float | None = None, gear_mesh: GearMesh | None = None) -> ToothSweep:
    """Sweep the contact over the path of contact on ``member`` and compare FEM and analytical.

    Parameters
    ----------
    pair : GearPair
    member : {"pinion", "gear"}
        The gear that is meshed and loaded.
    points : int
        Contact positions, evenly spaced from the start to the end of active contact (>= 2).
    mesh_size, teeth, sides, far_size : see :func:`gearsim.fem.sector.mesh_gear`
        Defaults: module / 20, the whole gear.
    plane : {"stress", "strain"}
        Plane state of the FEM (the analytical tooth terms are plane stress).
    crack : Crack, optional
        A crack cut into the loaded tooth (uniform across the face).
    torque : float, optional
        Pinion torque (N·m) that sets the Hertzian patch; default the pair's operating point
        (30 N·m).
    gear_mesh : GearMesh, optional
        A mesh made beforehand (then ``mesh_size``, ``teeth``, ``sides``, ``crack`` are taken
        from it).
    """
    check_choice("member", member, MEMBERS)
    check_choice("plane", plane, PLANE_STATES)
    points = check_integer("points", points, minimum=2)
    if points > 200:
        raise ParameterError(f"points must be <= 200 (load cases of one sweep), got {points}")
    gear = getattr(pair, member)
    if torque is None:
        torque = OPERATING_POINTS.get(pair.name, {}).get("torque", DEFAULT_TORQUE)
    torque = check_nonnegative("torque", torque)
    timings = {}
    t0 = time.perf_counter()
    if gear_mesh is None:
        gear_mesh = mesh_gear(gear, teeth=teeth, mesh_size=mesh_size, far_size=far_size,
                              sides=sides, crack=crack)
    elif gear_mesh.gear != gear:
        raise ParameterError(f"gear_mesh was made for another gear than the {member}")
    crack = gear_mesh.crack
    timings["mesh_s"] = time.perf_counter() - t0
    fixed = gear_mesh.bore_nodes
    if sides == "fixed" and not gear_mesh.whole_gear:
        fixed = np.concatenate([fixed, gear_mesh.side_nodes])
    t0 = time.perf_counter()
    model = PlaneElasticModel(gear_mesh.points, gear_mesh.triangles,
                              youngs_modulus=gear.youngs_modulus, poisson_ratio=gear.poisson_ratio,
                              thickness=gear.face_width, plane=plane, fixed_nodes=fixed)
    timings["assemble_factor_s"] = time.perf_counter() - t0

    # the ends are moved inwards by two patch half widths so that the patch stays on the flank
    force = torque / pair.pinion.base_radius
    inset = 2.0 * float(np.max(hertz_half_width(
        pair, np.array([pair.start_of_contact, pair.end_of_contact]), force)))
    position = np.linspace(pair.start_of_contact + inset, pair.end_of_contact - inset, points)
    if member == "pinion":
        roll = position / gear.base_radius
    else:
        roll = (pair.line_of_action_length - position) / gear.base_radius
    a1 = load_angle(gear, roll)
    contact, d, p_c = _flank_frame(gear, roll)
    h = gear_mesh.mesh_size
    inward = _inward_offset(gear, h, roll)

    # loads: Hertzian patch sampled at Gauss-Chebyshev (2nd kind) points, then point forces
    b = hertz_half_width(pair, position, force)
    k = np.arange(1, PATCH_SAMPLES + 1)
    xi = np.cos(k * math.pi / (PATCH_SAMPLES + 1))
    wq = np.sin(k * math.pi / (PATCH_SAMPLES + 1)) ** 2
    wq = wq / wq.sum()
    tangent = np.stack([-d[1], d[0]])  # along the flank
    patch = (contact[:, :, None] + tangent[:, :, None] * (b[None, :, None] * xi)
             + d[:, :, None] * inward[None, :, None])  # (2, n, q)
    n = roll.size
    load_pts = np.concatenate([patch.reshape(2, -1), contact + d * inward], axis=1)
    load_dir = np.concatenate([np.repeat(d, PATCH_SAMPLES, axis=1), d], axis=1)
    weights = np.zeros((2 * n, load_pts.shape[1]))
    for i in range(n):
        weights[i, i * PATCH_SAMPLES:(i + 1) * PATCH_SAMPLES] = wq
        weights[n + i, n * PATCH_SAMPLES + i] = 1.0
    t0 = time.perf_counter()
    F = model.point_loads(load_pts, load_dir, weights)

    # probes: P_c of tooth 0; contact points of teeth +1 and -1 on the same line of action
    tau = gear.tooth_angle
    probe_pts, probe_dir = [p_c], [d]
    roll_min = gear.involute_start_roll
    roll_tip = math.sqrt((gear.addendum_radius / gear.base_radius) ** 2 - 1)
    nb_roll, nb_valid = {}, {}
    for side in (1, -1):
        r = roll + side * tau
        valid = (r >= roll_min) & (r <= roll_tip)
        r_eval = np.clip(r, roll_min + 1e-9, roll_tip)
        c_nb, d_nb, _ = _flank_frame(gear, r_eval)
        pts = c_nb + d_nb * _inward_offset(gear, h, r_eval)
        probe_pts.append(tooth_to_global(gear, side, pts[0], pts[1]))
        probe_dir.append(tooth_to_global(gear, side, d_nb[0], d_nb[1]))
        nb_roll[side], nb_valid[side] = r, valid
    probe_pts = np.concatenate(probe_pts, axis=1)
    probe_dir = np.concatenate(probe_dir, axis=1)
    try:
        probe = model.probe(probe_pts, probe_dir)
    except ValueError as exc:  # a point outside the mesh: a geometry/mesh inconsistency
        raise RuntimeError(f"FEM probe point outside the mesh: {exc}") from None
    u = model.solve(F)
    defl = probe @ u  # (3n probes, 2n cases)
    timings["solve_s"] = time.perf_counter() - t0
    fem = np.diag(defl[:n, :n]).copy()
    fem_point = np.diag(defl[:n, n:]).copy()
    neighbour = {1: np.where(nb_valid[1], np.diag(defl[n:2 * n, :n]), np.nan),
                 -1: np.where(nb_valid[-1], np.diag(defl[2 * n:, :n]), np.nan)}

    # analytical side
    sap = pair.start_of_active_profile(member)
    roll_sap = math.sqrt((sap / gear.base_radius) ** 2 - 1)
    bcm = BodyCouplingModel.for_gear(gear)
    coupling = {}
    active = {}
    for side in (1, -1):
        r = nb_roll[side]
        c = bcm.coupling_compliance(np.clip(r, roll_min, roll_tip), roll, -side)
        coupling[side] = np.where(nb_valid[side], c, np.nan)
        active[side] = nb_valid[side] & (r >= roll_sap - 1e-12) & (r <= roll_tip + 1e-12)
    if crack is None:
        tc = tooth_compliance(gear, roll)
        tooth = {"bending": tc.bending, "shear": tc.shear, "axial": tc.axial}
        body = {"classic": body_compliance(gear, roll), "improved": bcm.self_compliance(roll)}
    else:
        ft = FaultyTooth(gear, (crack,), 1)
        fc = ft.compliance(roll)
        tooth = {c: fc[c][:, 0] for c in ("bending", "shear", "axial", "torsion")}
        f = float(ft.body_root_factor()[0])
        body = {"classic": body_compliance(gear, roll, root_factor=f),
                "improved": bcm.self_compliance(roll, root_factor=f)}
    mesh_info = {"elements": model.elements, "dofs": model.dofs, "mesh_size_m": h,
                 "far_size_m": gear_mesh.far_size, "teeth": gear_mesh.teeth,
                 "sides": "none (whole gear)" if gear_mesh.whole_gear else sides}
    return ToothSweep(pair=pair, member=member, position=position, roll=roll, load_angle=a1,
                      fem=fem, fem_point_load=fem_point, half_width=b, tooth=tooth, body=body,
                      neighbour_fem=neighbour, coupling_improved=coupling,
                      neighbour_active=active, mesh=mesh_info, plane=plane, crack=crack,
                      timings=timings)


def _stats(rel):
    rel = np.asarray(rel, dtype=float)
    rel = rel[np.isfinite(rel)]
    if rel.size == 0:
        return {"max_rel_diff": None, "mean_rel_diff": None, "min_signed": None,
                "max_signed": None, "points": 0}
    return {"max_rel_diff": float(np.max(np.abs(rel))), "mean_rel_diff": float(np.mean(np.abs(rel))),
            "min_signed": float(np.min(rel)), "max_signed": float(np.max(rel)),
            "points": int(rel.size)}


def sweep_summary(sweeps) -> dict:
    """Summary over healthy sweeps (e.g. pinion and gear): rel. differences per body model.

    ``max_rel_diff`` and ``mean_rel_diff`` are the largest and mean |analytical - FEM| / FEM;
    ``min_signed``/``max_signed`` the signed range. ``coupling`` compares the ``improved`` model's
    coupling term with the FEM deflection of the neighbours in double contact.
    """
    sweeps = list(sweeps)
    out = {}
    for body in ("classic", "improved"):
        out[body] = _stats(np.concatenate([s.rel_diff(body) for s in sweeps]))
    rel = np.concatenate([s.coupling_rel_diff(side) for s in sweeps for side in (1, -1)])
    fem = np.concatenate([s.neighbour_fem[side][s.neighbour_active[side]]
                          for s in sweeps for side in (1, -1)])
    model = np.concatenate([s.coupling_improved[side][s.neighbour_active[side]]
                            for s in sweeps for side in (1, -1)])
    own = np.concatenate([s.fem for s in sweeps])
    out["coupling"] = {**_stats(rel),
                       "fem_mean_m_per_n": float(np.mean(fem)) if fem.size else None,
                       "improved_mean_m_per_n": float(np.mean(model)) if model.size else None,
                       "fem_ratio_to_own_mean": float(np.mean(fem) / np.mean(own))
                       if fem.size else None}
    out["point_load_vs_patch_max_rel"] = float(max(np.max(np.abs(s.fem_point_load / s.fem - 1))
                                                   for s in sweeps))
    return out
