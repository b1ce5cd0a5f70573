"""FEM against the analytical tooth + body compliance over a sweep of contact positions.

One gear of a pair is meshed on its generated tooth (:func:`gearsim.fem.sector.mesh_gear`),
clamped at the bore, and loaded on the right flank of tooth 0 by a unit force (1 N on the whole
face width) along the line of action, at ``points`` contact positions spread evenly over the path
of contact (from the start to the end of active contact). The stiffness matrix is factorised once;
every load case is a right-hand side. Contact points and load directions come from the generated
profile (:mod:`gearsim.profile`), not from the analytical model.

What is measured, and how the contact singularity is handled
------------------------------------------------------------
A force on the flank of a 2D body produces a logarithmically singular displacement under it: the
"deflection at the load point" of a continuum has no finite value. The energy method's deflection
is that of the contact point moving with the *plane section* through it (the beam kinematics of
:mod:`gearsim.tooth`). The FEM counterpart (``measure="section"``, the default) is read on the
section through the contact point, away from the load: the displacement along the line of action
of the centreline point P_y at the contact height, plus the section's rotation theta times the
lever of the contact point, -theta h_c sin(alpha_1), theta taken from the axial displacements at
X = +-h_c/2 on that section (half way to the flank). The local flattening under the load, between
the flank and the centreline, belongs to the contact term (Hertz), which the analytical model
counts apart and which is not compared here: this is the split of Weber (1949, *Formänderung und
Profilrücknahme bei gerad- und schrägverzahnten Rädern*), used by Cornell (1981, J. Mech. Des. 103,
447-459), who read the tooth deflection on the centreline.

``measure="pc"`` reads instead the point P_c where the line of action crosses the centreline
(Weber's point); it misses the shear deformation between P_c and the contact height, 2-4 % lower
than the section measure. Both are computed (``fem`` and ``fem_alt``).

Tooth and body, separately
--------------------------
A continuum has no unique split into "tooth" and "body"; two readings are made, each the FEM
counterpart of one convention of the analytical model:

* ``fem_body_root`` (the root-section reading): in the whole-gear model, the rigid motion of tooth
  0's root chord (where its fillets meet the root circle, the clamp of the energy method's
  cantilever), fitted by least squares to the displacements at 16 Gauss points along the chord
  (translations = mean displacements, rotation = the first moment of the normal displacement over
  the second moment of the chord: the motion that is work-conjugate to Sainsot's root stresses,
  uniform shear and linear normal stress), carried rigidly to the contact point and read along the
  line of action. This is the deflection that the body's deformation gives a rigid tooth, the
  definition of the body terms of Sainsot et al. (2004) and Xie et al. (2018). The tooth's own
  deflection is then ``fem - fem_body_root``.
* ``fem_tooth_alone``: the tooth alone, clamped on the same chord, meshed and solved by itself
  (the support of the energy method's cantilever exactly); the body is then
  ``fem - fem_tooth_alone``. The two readings differ by the constraint a rigid clamp puts on the
  root chord, which in the whole gear warps.

Loads and neighbours
--------------------
* The load is a Hertzian (semi-elliptic) pressure of half width b = sqrt(4 F' R / (pi E*))
  (Johnson 1985, *Contact Mechanics*, §4.2: line contact of two cylinders, F' the load per unit
  face width, R the relative radius of curvature of the two involutes at the contact, E* the contact
  modulus), for the whole operating load of :data:`gearsim.presets.OPERATING_POINTS` on one tooth.
  b is of the order of 10-30 µm, below the element size: the patch is sampled at Gauss-Chebyshev
  points. A point force at three of the positions is solved too (``fem_point_load``): the difference
  on the section, h_c/2 or more from the load, shows that the result does not depend on the patch.
* The neighbouring teeth carry no load: their deflection (the structural coupling) is read at
  their own contact points on the flank, along their line of action, where the line of action of
  the pair in double contact meets them: roll angles roll ± 2 pi / z (contact positions one base
  pitch apart on the same line).

The analytical counterparts, per tooth and without Hertz, are :func:`gearsim.tooth.tooth_compliance`
(bending + shear + axial) plus the self term of each body model of :mod:`gearsim.body`
(``classic``, ``improved``, ``halfplane``); the coupling terms of the coupled models; a cracked
tooth uses :class:`gearsim.faulty_tooth.FaultyTooth` with one slice and the body with its root
factor. Relative differences are (analytical - FEM) / FEM. No constant is adjusted to either side.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .._validation import ParameterError, check_choice, check_integer, check_nonnegative
from ..faults import Crack
from ..faulty_tooth import FaultyTooth
from ..geometry import GearPair
from ..presets import OPERATING_POINTS
from ..tooth import tooth_compliance
from .models import body_models
from .outline import gear_profile
from .sector import GearMesh, mesh_gear, tooth_to_global
from .solver import PLANE_STATES, PlaneElasticModel

__all__ = ["ToothSweep", "tooth_sweep", "hertz_half_width", "MEMBERS", "DEFAULT_POINTS",
           "DEFAULT_TORQUE", "ROOT_CHORD_POINTS"]

MEMBERS = ("pinion", "gear")
MEASURES = ("section", "pc")
DEFAULT_POINTS = 20
DEFAULT_TORQUE = 30.0
"""Pinion torque (N·m) for the Hertzian patch when the pair has no operating point (Section 6)."""
PATCH_SAMPLES = 9
ROOT_CHORD_POINTS = 16
"""Gauss-Legendre points on the root chord at which its rigid motion is fitted."""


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
        FEM tooth + body compliance of the loaded tooth (Hertzian patch load), m/N, by
        ``measure`` ("section" or "pc", see the module docstring); ``fem_alt`` by the other.
    fem_point_load : ndarray
        The same with a point force (sensitivity to the load patch), at the first, middle and
        last position (NaN elsewhere).
    fem_body_root : ndarray or None
        FEM body deflection read at the root chord (module docstring); None for the tooth alone.
    fem_tooth_alone : ndarray or None
        FEM compliance of the tooth alone clamped on its root chord (``tooth_alone=True``).
    gear_mesh : GearMesh
        The mesh solved (to solve it again, e.g. in another plane state).
    crack_crossing : ndarray of bool or None
        With a crack: where the crack cuts the line from the contact point to the measuring
        points (the section through the contact, or P_c). There the measure lies beyond the cut and
        does not follow the loaded flank; these points are left out of the crack statistics
        (:meth:`valid`).
    half_width : ndarray
        Hertzian half width b of the patch (m).
    tooth : dict
        Analytical ``bending``, ``shear``, ``axial`` (and ``torsion`` with a crack) compliances.
    body : dict
        Analytical body self compliance per body model (``BODY_NAMES``).
    neighbour_fem : dict {+1: ndarray, -1: ndarray}
        Deflection of tooth +1 / -1 along its line of action per unit load on tooth 0 (FEM; NaN
        where the neighbour's point is off its involute).
    coupling : dict {model: {+1: ndarray, -1: ndarray}}
        The same from each coupled body model.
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
    coupling: dict
    neighbour_active: dict
    mesh: dict
    plane: str
    crack: Crack | None = None
    timings: dict = field(default_factory=dict)
    fem_tooth_alone: np.ndarray | None = None
    fem_body_root: np.ndarray | None = None
    fem_alt: np.ndarray | None = None
    measure: str = "section"
    crack_crossing: np.ndarray | None = None
    gear_mesh: GearMesh | None = field(default=None, repr=False)

    @property
    def gear(self):
        """The loaded gear."""
        return getattr(self.pair, self.member)

    @property
    def analytical_tooth(self) -> np.ndarray:
        """Analytical tooth compliance: bending + shear + axial [+ torsion] (m/N)."""
        return sum(self.tooth.values())

    def analytical(self, body: str) -> np.ndarray:
        """Analytical tooth + body compliance with body model ``body`` (m/N)."""
        check_choice("body", body, tuple(self.body))
        return self.analytical_tooth + self.body[body]

    def fem_body(self, split: str = "root") -> np.ndarray:
        """FEM body part (m/N): ``"root"`` the root chord's rigid motion, ``"alone"`` the whole
        gear minus the tooth alone (module docstring)."""
        check_choice("split", split, ("root", "alone"))
        if split == "root":
            return self.fem_body_root
        if self.fem_tooth_alone is None:
            raise ParameterError("split='alone' needs a sweep made with tooth_alone=True")
        return self.fem - self.fem_tooth_alone

    def fem_tooth(self, split: str = "root") -> np.ndarray:
        """FEM tooth part (m/N): the total minus :meth:`fem_body`."""
        return self.fem - self.fem_body(split)

    @property
    def valid(self) -> np.ndarray:
        """Sweep points whose FEM measure is meaningful (all, unless a crack crosses the LOA)."""
        if self.crack_crossing is None:
            return np.ones(self.fem.shape, dtype=bool)
        return ~self.crack_crossing

    def rel_diff(self, body: str) -> np.ndarray:
        """(analytical - FEM) / FEM of the tooth + body compliance over the sweep."""
        return self.analytical(body) / self.fem - 1.0

    def coupling_rel_diff(self, body: str, side: int) -> np.ndarray:
        """(model - FEM) / FEM of the coupling with neighbour ``side`` where it is in contact."""
        act = self.neighbour_active[side]
        return self.coupling[body][side][act] / self.neighbour_fem[side][act] - 1.0


def _inward_offset(gear, mesh_size, roll):
    """Distance (m) to move flank points into the mesh, which has straight edges on the curved flank.

    Four times the chord sagitta h^2 / (8 rho), rho = r_b roll the involute's radius of curvature,
    and at least 2 % of the element size; at most a few µm, against 1-3 mm to the measuring points.
    """
    return np.maximum(mesh_size ** 2 / (2.0 * gear.base_radius * np.maximum(roll, 1e-3)),
                      0.02 * mesh_size)


def _flank_frame(gear, roll):
    """Contact point (X, Y), load direction d (into the tooth), P_c and the load angle, in tooth
    0's frame, from the generated involute (:meth:`gearsim.profile.ToothProfile.involute_point`)."""
    prof = gear_profile(gear)
    roll = np.asarray(roll, dtype=float)
    a1 = roll - prof.base_half_angle
    h_c, y_c = prof.involute_point(roll)
    d = np.stack([-np.cos(a1), -np.sin(a1)])  # force on the tooth, along the line of action
    contact = np.stack([h_c, y_c])
    p_c = np.stack([np.zeros_like(y_c), y_c - h_c * np.tan(a1)])
    return contact, d, p_c, a1


def _solve_cases(gear_mesh, plane, sides, loads, probes, timings):
    """Assemble, factorise, solve the load cases; return probe readings (probes, cases), model."""
    gear = gear_mesh.gear
    fixed = gear_mesh.bore_nodes
    if sides == "fixed" and not gear_mesh.whole_gear:
        fixed = np.concatenate([fixed, gear_mesh.side_nodes])
    t0 = time.perf_counter()
    model = PlaneElasticModel(gear_mesh.points, gear_mesh.triangles,
                              youngs_modulus=gear.youngs_modulus, poisson_ratio=gear.poisson_ratio,
                              thickness=gear.face_width, plane=plane, fixed_nodes=fixed)
    timings["assemble_factor_s"] = timings.get("assemble_factor_s", 0.0) + (
        time.perf_counter() - t0)
    t0 = time.perf_counter()
    try:
        F = model.point_loads(*loads)
        probe = model.probe(*probes)
    except ValueError as exc:  # a point outside the mesh: a geometry/mesh inconsistency
        raise RuntimeError(f"FEM load or probe point outside the mesh: {exc}") from None
    defl = probe @ model.solve(F)
    timings["solve_s"] = timings.get("solve_s", 0.0) + time.perf_counter() - t0
    return defl, model


def _root_chord_probes(gear):
    """Gauss points of tooth 0's root chord (2, m), their weights (m,) and the chord's X extent."""
    prof = gear_profile(gear)
    xg, wg = np.polynomial.legendre.leggauss(ROOT_CHORD_POINTS)
    half = prof.root_half_thickness
    return np.stack([half * xg, np.full(xg.size, prof.root_height)]), wg, half


def _root_motion_deflection(ux, uy, contact, d, gear):
    """Deflection along d (n,) of the contact points carried rigidly by the root chord's motion
    fitted to its displacements ux, uy (m, n) at the Gauss points."""
    pts, w, half = _root_chord_probes(gear)
    X, Y0 = pts[0], pts[1, 0]
    tx = w @ ux / w.sum()
    ty = w @ uy / w.sum()
    theta = (w * X) @ uy / np.sum(w * X ** 2)  # anticlockwise rotation
    # rigid displacement at (X_c, Y_c): (tx - theta (Y_c - Y0), ty + theta X_c)
    u_cx = tx - theta * (contact[1] - Y0)
    u_cy = ty + theta * contact[0]
    return u_cx * d[0] + u_cy * d[1]


def tooth_sweep(pair: GearPair, member: str = "pinion", *, points: int = DEFAULT_POINTS,
                mesh_size: float | None = None, teeth: int | None = None,
                sides: str | None = None, fillet_size: float | None = None,
                plane: str = "stress", crack: Crack | None = None, torque: float | None = None,
                far_size: float | None = None, gear_mesh: GearMesh | None = None,
                tooth_alone: bool = False, measure: str = "section") -> ToothSweep:
    """Sweep the contact over the path of contact on ``member`` and compare FEM and analytical.

    Parameters
    ----------
    pair : GearPair
    member : {"pinion", "gear"}
        The gear that is meshed and loaded.
    points : int
        Contact positions, evenly spaced from the start to the end of active contact (>= 2).
    mesh_size, teeth, sides, far_size, fillet_size : see :func:`gearsim.fem.sector.mesh_gear`
        Defaults: module / 20, the whole gear, ``"fixed"`` (or the ``gear_mesh``'s).
    plane : {"stress", "strain"}
        Plane state of the FEM (the analytical tooth terms are plane stress).
    crack : Crack, optional
        A crack cut into the loaded tooth (uniform across the face).
    torque : float, optional
        Pinion torque (N·m) that sets the Hertzian patch; default the pair's operating point
        (30 N·m).
    gear_mesh : GearMesh, optional
        A mesh made beforehand (then ``mesh_size``, ``teeth``, ``sides``, ``crack`` are taken
        from it; a ``sides`` given here must agree with the mesh's).
    tooth_alone : bool
        Also solve the tooth alone clamped on its root chord (``fem_tooth_alone``): the FEM
        counterpart of the energy method's cantilever.
    measure : {"section", "pc"}
        Where the deflection is read (module docstring).
    """
    check_choice("member", member, MEMBERS)
    check_choice("plane", plane, PLANE_STATES)
    check_choice("measure", measure, MEASURES)
    points = check_integer("points", points, minimum=2)
    if crack is not None and getattr(crack, "path", "straight") != "straight":
        raise ParameterError(f"crack.path must be 'straight' for the FEM (it cuts the crack "
                             f"as a straight line), got {crack.path!r}")
    if points > 200:
        raise ParameterError(f"points must be <= 200 (load cases of one sweep), got {points}")
    gear = getattr(pair, member)
    if torque is None:
        torque = OPERATING_POINTS.get(pair.name, {}).get("torque", DEFAULT_TORQUE)
    torque = check_nonnegative("torque", torque)
    timings = {}
    t0 = time.perf_counter()
    if gear_mesh is None:
        sides = "fixed" if sides is None else sides
        gear_mesh = mesh_gear(gear, teeth=teeth, mesh_size=mesh_size, far_size=far_size,
                              fillet_size=fillet_size, sides=sides, crack=crack)
    elif gear_mesh.gear != gear:
        raise ParameterError(f"gear_mesh was made for another gear than the {member}")
    elif sides is not None and sides != gear_mesh.sides:
        raise ParameterError(f"sides={sides!r} contradicts the gear_mesh, made with "
                             f"sides={gear_mesh.sides!r}; leave sides out to use the mesh's")
    else:
        sides = gear_mesh.sides
    crack = gear_mesh.crack
    timings["mesh_s"] = time.perf_counter() - t0
    prof = gear_profile(gear)

    # the ends are moved inwards by two patch half widths so that the patch stays on the flank
    force = torque / pair.pinion.base_radius
    inset = 2.0 * float(np.max(hertz_half_width(
        pair, np.array([pair.start_of_contact, pair.end_of_contact]), force)))
    position = np.linspace(pair.start_of_contact + inset, pair.end_of_contact - inset, points)
    if member == "pinion":
        roll = position / gear.base_radius
    else:
        roll = (pair.line_of_action_length - position) / gear.base_radius
    contact, d, p_c, a1 = _flank_frame(gear, roll)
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
    # point forces at three positions only (the check of the patch): each right-hand side costs
    # as much as the factorisation's share of the sweep
    pl = np.unique([0, n // 2, n - 1])
    loads = (np.concatenate([patch.reshape(2, -1), (contact + d * inward)[:, pl]], axis=1),
             np.concatenate([np.repeat(d, PATCH_SAMPLES, axis=1), d[:, pl]], axis=1),
             np.zeros((n + pl.size, n * PATCH_SAMPLES + pl.size)))
    for i in range(n):
        loads[2][i, i * PATCH_SAMPLES:(i + 1) * PATCH_SAMPLES] = wq
    for j in range(pl.size):
        loads[2][n + j, n * PATCH_SAMPLES + j] = 1.0

    # probes, in blocks of n: P_c of tooth 0; contact points of teeth +1 and -1 on the same line
    # of action; the section through the contact point (centreline and +-h_c/2)
    tau = gear.tooth_angle
    probe_pts, probe_dir = [p_c], [d]
    roll_min, roll_tip = prof.form_roll, prof.tip_roll
    nb_roll, nb_valid = {}, {}
    for side in (1, -1):
        r = roll + side * tau
        valid = (r >= roll_min) & (r <= roll_tip)
        r_eval = np.clip(r, roll_min + 1e-9, roll_tip)
        c_nb, d_nb, _, _ = _flank_frame(gear, r_eval)
        pts = c_nb + d_nb * _inward_offset(gear, h, r_eval)
        probe_pts.append(tooth_to_global(gear, side, pts[0], pts[1]))
        probe_dir.append(tooth_to_global(gear, side, d_nb[0], d_nb[1]))
        nb_roll[side], nb_valid[side] = r, valid
    if gear_mesh.tooth_only:
        probe_pts, probe_dir = probe_pts[:1], probe_dir[:1]
    h_c, y_c = contact[0], contact[1]
    up = np.stack([np.zeros(n), np.ones(n)])
    probe_pts += [np.stack([np.zeros(n), y_c]), np.stack([0.5 * h_c, y_c]),
                  np.stack([-0.5 * h_c, y_c])]
    probe_dir += [d, up, up]
    n_blocks = len(probe_pts)
    chord = None
    if not gear_mesh.tooth_only:  # the root chord's displacements, x then y components
        chord, _, _ = _root_chord_probes(gear)
        m = chord.shape[1]
        probe_pts += [chord, chord]
        probe_dir += [np.stack([np.ones(m), np.zeros(m)]), np.stack([np.zeros(m), np.ones(m)])]
    defl, model = _solve_cases(gear_mesh, plane, sides, loads,
                               (np.concatenate(probe_pts, axis=1),
                                np.concatenate(probe_dir, axis=1)), timings)

    def readings(positions, cases):
        """P_c and section measures at sweep ``positions`` for the load ``cases``."""
        diag = [defl[i * n + positions, cases] for i in range(n_blocks)]
        # rigid motion of the section at the contact height, carried to the contact point:
        # u_c = u(P_y) + theta z x (h_c, 0), theta (anticlockwise) from u_Y(X) = u_Y(0) + theta X
        # read at X = +-h_c/2
        theta = (diag[-2] - diag[-1]) / h_c[positions]
        return diag, {"pc": diag[0],
                      "section": diag[-3] - theta * h_c[positions] * np.sin(a1[positions])}

    diag, patch_reading = readings(np.arange(n), np.arange(n))
    _, point_reading = readings(pl, n + np.arange(pl.size))
    other = "pc" if measure == "section" else "section"
    fem, fem_alt = patch_reading[measure].copy(), patch_reading[other].copy()
    fem_point = np.full(n, np.nan)
    fem_point[pl] = point_reading[measure]
    body_root = None
    if chord is not None:
        m = chord.shape[1]
        base = n_blocks * n
        ux, uy = defl[base:base + m, :n], defl[base + m:base + 2 * m, :n]
        body_root = _root_motion_deflection(ux, uy, contact, d, gear)
    if gear_mesh.tooth_only:
        neighbour = {1: np.full(n, np.nan), -1: np.full(n, np.nan)}
    else:
        neighbour = {1: np.where(nb_valid[1], diag[1], np.nan),
                     -1: np.where(nb_valid[-1], diag[2], np.nan)}

    # analytical side
    sap = pair.start_of_active_profile(member)
    roll_sap = math.sqrt(max((sap / gear.base_radius) ** 2 - 1, 0.0))
    models = body_models(gear)
    active = {side: nb_valid[side] & (nb_roll[side] >= roll_sap - 1e-12)
              & (nb_roll[side] <= roll_tip + 1e-12) for side in (1, -1)}
    coupling = {}
    for name, bm in models.items():
        if not bm.coupled:
            continue
        coupling[name] = {}
        for side in (1, -1):
            c = bm.coupling_compliance(np.clip(nb_roll[side], roll_min, roll_tip), roll, -side)
            coupling[name][side] = np.where(nb_valid[side], c, np.nan)
    if crack is None:
        tc = tooth_compliance(gear, roll)
        tooth = {"bending": tc.bending, "shear": tc.shear, "axial": tc.axial}
        body = {name: bm.self_compliance(roll) for name, bm in models.items()}
    else:
        ft = FaultyTooth(gear, (crack,), 1)
        fc = ft.compliance(roll)
        tooth = {c: fc[c][:, 0] for c in ("bending", "shear", "axial", "torsion")}
        f = float(ft.body_root_factor()[0])
        body = {name: bm.self_compliance(roll, root_factor=f) for name, bm in models.items()}
    crossing = None
    if crack is not None:
        # the crack must not cut the line from the contact point to the measuring points
        far = p_c if measure == "pc" else np.stack([-0.5 * contact[0], contact[1]])
        crossing = _segments_cross(contact, far, np.array(gear_mesh.crack_mouth),
                                   np.array(gear_mesh.crack_tip))
    alone = None
    if tooth_alone and not gear_mesh.tooth_only:
        sub = tooth_sweep(pair, member, points=points, mesh_size=h, teeth=1, plane=plane,
                          crack=crack, torque=torque, far_size=gear_mesh.far_size,
                          fillet_size=gear_mesh.fillet_size, measure=measure)
        alone = sub.fem
        for key, value in sub.timings.items():
            timings[f"tooth_alone_{key}"] = value
    mesh_info = {"elements": model.elements, "dofs": model.dofs, "mesh_size_m": h,
                 "fillet_size_m": gear_mesh.fillet_size, "far_size_m": gear_mesh.far_size,
                 "teeth": gear_mesh.teeth,
                 "sides": "none (whole gear)" if gear_mesh.whole_gear else sides}
    return ToothSweep(pair=pair, member=member, position=position, roll=roll, load_angle=a1,
                      fem=fem, fem_point_load=fem_point, half_width=b, tooth=tooth, body=body,
                      neighbour_fem=neighbour, coupling=coupling, neighbour_active=active,
                      mesh=mesh_info, plane=plane, crack=crack, timings=timings,
                      fem_tooth_alone=alone, fem_body_root=body_root, crack_crossing=crossing,
                      fem_alt=fem_alt, measure=measure, gear_mesh=gear_mesh)


def _segments_cross(a, b, c, d):
    """Whether segments a_i-b_i (2, n) cross the segment c-d (2,)."""
    def orient(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
    c = c[:, None]
    d = d[:, None]
    o1, o2 = orient(a, b, c), orient(a, b, d)
    o3, o4 = orient(c, d, a), orient(c, d, b)
    return (o1 * o2 < 0) & (o3 * o4 < 0)
