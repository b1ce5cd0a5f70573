"""Triangle mesh of a spur gear (a sector of teeth or the whole gear), with an optional crack.

The outline is the generated tooth of :mod:`gearsim.profile` (``Gear.profile``), taken through
:mod:`gearsim.fem.outline` and from nothing of the analytical stiffness model: on each flank the
trochoidal root fillet from the root circle to the form point and the involute from there to the
tip circle (one gmsh spline per piece, through points of their closed forms), the tip land, the
root land (root-circle arcs between the fillets of neighbouring teeth), and the bore circle of
radius ``bore_radius``. An undercut tooth keeps the corner where its fillet cuts the involute.

Coordinates: the gear centre is the origin, tooth 0's centreline is the +y axis, and tooth k's
centreline is turned by k 2 pi / z clockwise (towards +x). Every tooth is loaded on its right
(+x) flank, the flank that faces tooth +1.

Meshing is done by gmsh (``[fem]`` extra), Frontal-Delaunay triangles with a size field: the given
``mesh_size`` over the loaded tooth and its two neighbours and a band of the body below them,
``fillet_size`` (a quarter of it by default) along their root fillets, where the bending stress
concentrates, and ``mesh_size / 8`` at a crack tip, growing to ``far_size`` elsewhere. A crack is a
straight cut: a line embedded in the mesh along the path of :class:`gearsim.Crack` (mouth on the
loaded flank at the height that :mod:`gearsim.faulty_tooth` gives it, on the fillet for a root
crack; angle ``angle`` to the centreline; length ``depth``), whose nodes (all but the tip node) are
then duplicated so that the two faces separate. The faces are free (a root crack on the loaded
side opens under load; contact of the faces is not modelled).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validation import ParameterError, check_choice, check_integer, check_positive
from ..faults import Crack
from ..fault_placement import _crack_mouth, validate_fault
from ..geometry import Gear
from ._deps import require
from .outline import flank_pieces, gear_profile, project_to_flank

__all__ = ["SIDES", "GearMesh", "mesh_gear", "tooth_to_global", "FILLET_REFINEMENT",
           "CRACK_TIP_REFINEMENT"]

SIDES = ("fixed", "free")

FILLET_REFINEMENT = 4
"""Default ratio of ``mesh_size`` to the element size along the fillets of the fine teeth."""

CRACK_TIP_REFINEMENT = 8
"""Ratio of ``mesh_size`` to the element size at a crack tip (the square-root singularity)."""


def tooth_to_global(gear: Gear, k, X, Y):
    """Global coordinates (m) of tooth-frame points (X across, Y along the centreline) of tooth k."""
    phi = np.asarray(k) * gear.tooth_angle
    c, s = np.cos(phi), np.sin(phi)
    X, Y = np.asarray(X, dtype=float), np.asarray(Y, dtype=float)
    return np.stack([X * c + Y * s, -X * s + Y * c])


@dataclass
class GearMesh:
    """A triangle mesh of a gear or gear sector (SI units).

    Attributes
    ----------
    gear : Gear
    points : ndarray, shape (2, n_nodes)
        Node coordinates (m); tooth 0 on the +y axis.
    triangles : ndarray of int, shape (3, n_elements)
    bore_nodes, side_nodes : ndarray of int
        Nodes on the bore (on the root chord for the tooth alone) and on the two radial cuts of a
        sector (empty for the whole gear).
    fillet_nodes : ndarray of int
        Nodes on the root fillets of the fine teeth (-1, 0, +1).
    boundary_nodes : ndarray of int
        Nodes on the outline (flanks, lands, bore, cuts; a crack's faces excluded).
    teeth : int
        Teeth in the model (``gear.teeth`` for the whole gear, 1 for the tooth alone).
    mesh_size, far_size, fillet_size : float
        Element sizes (m) over the loaded tooth and its neighbours, far away, along their fillets.
    crack : Crack or None
        The crack cut into tooth 0, if any.
    crack_nodes : ndarray of int
        Nodes of the crack's second face (the duplicates), empty without a crack.
    crack_mouth, crack_tip : tuple of float or None
        Tooth-frame (X, Y) of the crack's mouth on the flank and of its tip (m).
    sides : {"fixed", "free"}
        Support of a sector's radial cuts that :func:`gearsim.fem.tooth_sweep` applies to this
        mesh (meaningless for the whole gear and the tooth alone).
    """

    gear: Gear
    points: np.ndarray
    triangles: np.ndarray
    bore_nodes: np.ndarray
    side_nodes: np.ndarray
    teeth: int
    mesh_size: float
    far_size: float
    fillet_size: float = 0.0
    fillet_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    boundary_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    crack: Crack | None = None
    crack_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    crack_mouth: tuple | None = None
    crack_tip: tuple | None = None
    sides: str = "fixed"

    @property
    def whole_gear(self) -> bool:
        """True when all the gear's teeth are modelled (no sector cuts)."""
        return self.teeth == self.gear.teeth

    @property
    def tooth_only(self) -> bool:
        """True for the tooth alone, clamped on its root chord (the energy method's support)."""
        return self.teeth == 1

    @property
    def elements(self) -> int:
        """Number of triangles."""
        return int(self.triangles.shape[1])

    def element_sizes(self, nodes) -> np.ndarray:
        """Longest edge (m) of each triangle that has a vertex among ``nodes``."""
        on = np.zeros(self.points.shape[1], dtype=bool)
        on[np.asarray(nodes, dtype=np.int64)] = True
        t = self.triangles[:, on[self.triangles].any(axis=0)]
        p = self.points[:, t]
        edges = [np.hypot(*(p[:, i] - p[:, (i + 1) % 3])) for i in range(3)]
        return np.max(edges, axis=0)


def _check_mesh_args(gear, teeth, mesh_size, far_size, fillet_size, sides):
    if not isinstance(gear, Gear):
        raise ParameterError("gear must be a gearsim.Gear")
    teeth = check_integer("teeth", teeth, minimum=1)
    if teeth == 2:
        raise ParameterError("teeth must be 1 (the tooth alone) or an odd number >= 3, got 2")
    if teeth > gear.teeth:
        raise ParameterError(f"teeth must be <= {gear.teeth} (the gear's teeth), got {teeth}")
    if teeth % 2 == 0 and teeth != gear.teeth:
        raise ParameterError(f"teeth must be odd for a sector (the loaded tooth in the middle), "
                             f"got {teeth}")
    m = gear.module
    mesh_size = check_positive("mesh_size", mesh_size)
    if not m / 200.0 <= mesh_size <= m / 2.0:
        raise ParameterError(f"mesh_size must lie in [{m / 200:.3g}, {m / 2:.3g}] m (module/200 to "
                             f"module/2, to resolve the tooth and bound the model size), got "
                             f"{mesh_size!r}")
    far_size = check_positive("far_size", far_size)
    if far_size < mesh_size:
        raise ParameterError(f"far_size must be >= mesh_size {mesh_size:g} m, got {far_size!r}")
    fillet_size = check_positive("fillet_size", fillet_size)
    if not mesh_size / 20.0 <= fillet_size <= mesh_size:
        raise ParameterError(f"fillet_size must lie in [{mesh_size / 20:.3g}, {mesh_size:.3g}] m "
                             f"(mesh_size/20 to mesh_size), got {fillet_size!r}")
    check_choice("sides", sides, SIDES)
    return teeth, mesh_size, far_size, fillet_size


#: gmsh options that :func:`mesh_gear` sets (and restores in a session it did not start)
GMSH_OPTIONS = ("General.Terminal", "General.NumThreads", "Mesh.Algorithm",
                "Mesh.MeshSizeExtendFromBoundary", "Mesh.MeshSizeFromPoints",
                "Mesh.MeshSizeFromCurvature")


def mesh_gear(gear: Gear, *, teeth: int | None = None, mesh_size: float | None = None,
              far_size: float | None = None, fillet_size: float | None = None,
              sides: str = "fixed", crack: Crack | None = None) -> GearMesh:
    """Mesh ``gear`` (whole, or a sector of ``teeth`` teeth around tooth 0) with gmsh.

    Parameters
    ----------
    gear : Gear
    teeth : int, optional
        Teeth in the model: an odd number >= 3 for a sector centred on tooth 0,
        ``gear.teeth`` (default) for the whole gear, or 1 for tooth 0 alone clamped on its root
        chord, the chord between the two points where its fillets meet the root circle (the
        support of the energy method's cantilever, no body).
    mesh_size : float, optional
        Element size (m) over teeth -1, 0, +1 and the body below them; default module / 20.
        Allowed: module/200 ... module/2.
    far_size : float, optional
        Largest element size elsewhere (m); default module / 2.
    fillet_size : float, optional
        Element size (m) along the root fillets of teeth -1, 0, +1; default
        ``mesh_size / FILLET_REFINEMENT``. Allowed: mesh_size/20 ... mesh_size.
    sides : {"fixed", "free"}
        Support of a sector's radial cuts (mid-gap, from the bore to the root circle): clamped or
        traction-free. Ignored for the whole gear.
    crack : Crack, optional
        A crack cut into the right flank of tooth 0 (its ``member`` and ``tooth`` are not used;
        it must be uniform across the face). Checked against the tooth with
        :func:`gearsim.fault_placement.validate_fault` (a crack too deep raises ParameterError).
    """
    gmsh = require("gmsh")
    teeth = gear.teeth if teeth is None else teeth
    mesh_size = gear.module / 20.0 if mesh_size is None else mesh_size
    far_size = gear.module / 2.0 if far_size is None else far_size
    fillet_size = mesh_size / FILLET_REFINEMENT if fillet_size is None else fillet_size
    teeth, mesh_size, far_size, fillet_size = _check_mesh_args(gear, teeth, mesh_size, far_size,
                                                               fillet_size, sides)
    mouth = tip = None
    if crack is not None:
        crack = _check_crack(gear, crack)
        mouth, tip = crack_mouth_xy(gear, crack), crack_tip_xy(gear, crack)
    whole = teeth == gear.teeth
    alone = teeth == 1
    half = (teeth - 1) // 2
    ks = list(range(gear.teeth)) if whole else list(range(-half, half + 1))
    prof = gear_profile(gear)

    init_here = not gmsh.isInitialized()
    if init_here:
        gmsh.initialize(readConfigFiles=False, interruptible=False)
    # a session the caller started keeps its own options: the ones set here are put back
    saved = {} if init_here else {name: gmsh.option.getNumber(name) for name in GMSH_OPTIONS}
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.model.add("gearsim_gear")
        geo = gmsh.model.geo
        O = geo.addPoint(0.0, 0.0, 0.0)
        tau = gear.tooth_angle
        rf, rint = prof.root_radius, gear.bore_radius
        # the root land: the arc between the fillets of neighbouring teeth, none when they meet
        land = math.pi / gear.teeth - prof.root_fillet_angle > 1e-9
        healthy = flank_pieces(gear)
        cracked = flank_pieces(gear, mouth[1]) if crack is not None else healthy
        loop, fine_curves, fillet_curves, flank_curves = [], [], [], []
        tags = {}

        def pt(xy):
            key = (round(float(xy[0]) * 1e10), round(float(xy[1]) * 1e10))  # shared ends
            if key not in tags:
                tags[key] = geo.addPoint(float(xy[0]), float(xy[1]), 0.0)
            return tags[key]

        def arc(a, b):
            if a != b:
                loop.append(geo.addCircleArc(a, O, b))

        def polar(r, angle):  # at clockwise angle from +y
            return pt((r * math.sin(angle), r * math.cos(angle)))

        first_point = prev = None
        if not whole and not alone:
            a_left = -teeth * tau / 2.0
            b0 = polar(rint, a_left)
            r0 = polar(rf, a_left) if land else None
            side_left = geo.addLine(b0, r0) if land else None
            prev = r0
        for k in ks:
            pieces = cracked if (k == 0 and crack is not None) else healthy
            # left flank (mirror of the healthy right one), root to tip; right flank tip to root
            left = [(part, [pt(p) for p in zip(*tooth_to_global(gear, k, -X, Y))])
                    for part, X, Y in healthy]
            right = [(part, [pt(p) for p in zip(*tooth_to_global(gear, k, X, Y))])
                     for part, X, Y in pieces]
            if prev is None:
                first_point = left[0][1][0]
                if not whole and not alone:  # no land: the cut ends at the fillets' junction
                    side_left = geo.addLine(b0, first_point)
            else:
                arc(prev, left[0][1][0])
            curves_left = [(part, geo.addSpline(tags_)) for part, tags_ in left]
            tip_arc = geo.addCircleArc(left[-1][1][-1], O, right[-1][1][-1])
            curves_right = [(part, geo.addSpline(tags_)) for part, tags_ in right]
            flank_curves += [c for _, c in curves_left + curves_right]
            loop += [c for _, c in curves_left] + [tip_arc] + [-c for _, c in
                                                                reversed(curves_right)]
            if abs(k) <= 1 or (whole and k == gear.teeth - 1):
                fine_curves += [c for _, c in curves_left + curves_right] + [tip_arc]
                fillet_curves += [c for part, c in curves_left + curves_right if part == "fillet"]
            prev = right[0][1][0]
        side_curves = []
        if alone:
            loop.append(geo.addLine(prev, first_point))
            bore = [loop[-1]]
            surface = geo.addPlaneSurface([geo.addCurveLoop(loop)])
        elif whole:
            arc(prev, first_point)
            outer = geo.addCurveLoop(loop)
            q = [pt((rint * math.cos(a), rint * math.sin(a)))
                 for a in (0, 0.5 * math.pi, math.pi, 1.5 * math.pi)]
            bore = [geo.addCircleArc(q[i], O, q[(i + 1) % 4]) for i in range(4)]
            surface = geo.addPlaneSurface([outer, geo.addCurveLoop(bore)])
        else:
            a_right = teeth * tau / 2.0
            r1 = polar(rf, a_right) if land else prev
            arc(prev, r1)
            b1 = polar(rint, a_right)
            side_right = geo.addLine(r1, b1)
            loop.append(side_right)
            # bore arc(s) back to the start, each less than pi
            n_arcs = max(1, int(math.ceil(teeth * tau / (0.75 * math.pi))))
            angles = np.linspace(a_right, a_left, n_arcs + 1)
            bpts = [b1] + [polar(rint, a) for a in angles[1:-1]] + [b0]
            bore = [geo.addCircleArc(bpts[i], O, bpts[i + 1]) for i in range(n_arcs)]
            loop += bore + [side_left]
            surface = geo.addPlaneSurface([geo.addCurveLoop(loop)])
            side_curves = [side_left, side_right]
        crack_line, corner_points = None, []
        if crack is not None:
            tip_point = pt(tip)
            crack_line = geo.addLine(pt(mouth), tip_point)
            corner_points.append(tip_point)
        geo.synchronize()
        if crack_line is not None:
            gmsh.model.mesh.embed(1, [crack_line], 2, surface)
        _size_field(gmsh, prof, fine_curves, fillet_curves, corner_points, mesh_size, far_size,
                    fillet_size)
        gmsh.option.setNumber("Mesh.Algorithm", 6)
        gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
        gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
        gmsh.model.mesh.generate(2)
        node_tags, coords, _ = gmsh.model.mesh.getNodes()
        index = np.full(int(node_tags.max()) + 1, -1, dtype=np.int64)
        etypes, _, enodes = gmsh.model.mesh.getElements(2, surface)
        tri = np.asarray(enodes[list(etypes).index(2)], dtype=np.int64).reshape(-1, 3).T
        used = np.unique(tri)
        index[used] = np.arange(used.size)
        xyz = np.zeros((int(node_tags.max()) + 1, 3))
        xyz[node_tags.astype(np.int64)] = coords.reshape(-1, 3)
        points = xyz[used, :2].T.copy()
        triangles = index[tri]

        def curve_nodes(curves):
            out = [np.asarray(gmsh.model.mesh.getNodes(1, abs(c), includeBoundary=True)[0],
                              dtype=np.int64) for c in curves]
            out = np.unique(np.concatenate(out)) if out else np.zeros(0, dtype=np.int64)
            out = out[index[out] >= 0]
            return index[out]

        bore_nodes = curve_nodes(bore)
        side_nodes = curve_nodes(side_curves)
        fillet_nodes = curve_nodes(fillet_curves)
        # the splines lie within ~1e-7 m of the closed forms: their nodes are put onto them
        on_flanks = curve_nodes(flank_curves)
        points[:, on_flanks] = project_to_flank(gear, points[:, on_flanks])
        boundary_nodes = curve_nodes([abs(c) for c in loop] + list(bore))
        crack_nodes_all = curve_nodes([crack_line]) if crack_line is not None else None
    finally:
        gmsh.model.remove()
        for name, value in saved.items():
            gmsh.option.setNumber(name, value)
        if init_here:
            gmsh.finalize()
    gm = GearMesh(gear=gear, points=points, triangles=_orient(points, triangles),
                  bore_nodes=bore_nodes, side_nodes=side_nodes, teeth=teeth, mesh_size=mesh_size,
                  far_size=far_size, fillet_size=fillet_size, fillet_nodes=fillet_nodes,
                  boundary_nodes=boundary_nodes, crack=crack, crack_mouth=mouth, crack_tip=tip,
                  sides=sides)
    if crack is not None:
        _cut_crack(gm, crack_nodes_all)
    return gm


def _check_crack(gear: Gear, crack) -> Crack:
    if not isinstance(crack, Crack):
        raise ParameterError(f"crack must be a gearsim.Crack, got {type(crack).__name__}")
    if crack.varies_across_face:
        raise ParameterError("crack must be uniform across the face width for the 2D FEM "
                             "(length=None, front='uniform', no depths)")
    if crack.is_null:
        raise ParameterError("crack depth must be > 0 for the FEM cut, got 0")
    validate_fault(gear, crack, crack.member, (gear.root_radius, gear.addendum_radius))
    return crack


def crack_mouth_xy(gear: Gear, crack: Crack):
    """Tooth-frame (X, Y) of the crack mouth (m): at the centreline height that
    :mod:`gearsim.faulty_tooth` gives it, on the generated flank."""
    y_m, _ = _crack_mouth(gear, crack)
    return float(gear_profile(gear).half_thickness(y_m)), float(y_m)


def crack_tip_xy(gear: Gear, crack: Crack):
    """Tooth-frame (X, Y) of the crack tip (m): ``depth`` from the mouth at ``angle`` to the
    centreline, inwards and away from the root."""
    h_m, y_m = crack_mouth_xy(gear, crack)
    return (h_m - crack.depth * math.sin(crack.angle), y_m + crack.depth * math.cos(crack.angle))


def _size_field(gmsh, prof, fine_curves, fillet_curves, corner_points, h, h_far, h_fillet):
    """Fine size over the loaded teeth and the body band below them, finer along their fillets
    and at a crack tip; each zone grows to ``h_far`` by about 0.2 per unit distance."""
    f = gmsh.model.mesh.field
    fields = []

    def threshold(curves, points, size, dist_min, dist_max):
        d = f.add("Distance")
        if curves:
            f.setNumbers(d, "CurvesList", [abs(c) for c in curves])
            f.setNumber(d, "Sampling", 400)
        if points:
            f.setNumbers(d, "PointsList", points)
        t = f.add("Threshold")
        f.setNumber(t, "InField", d)
        f.setNumber(t, "SizeMin", size)
        f.setNumber(t, "SizeMax", h_far)
        f.setNumber(t, "DistMin", dist_min)
        f.setNumber(t, "DistMax", dist_max)
        fields.append(t)

    # the whole tooth lies within a root half thickness of its flanks; the body band below it too
    band = 1.2 * prof.root_half_thickness
    threshold(fine_curves, None, h, band, band + 10.0 * h_far)
    threshold(fillet_curves, None, h_fillet, 0.5 * h_fillet, 0.5 * h_fillet + 5.0 * (h - h_fillet))
    if corner_points:
        h_tip = h / CRACK_TIP_REFINEMENT
        threshold(None, corner_points, h_tip, 0.5 * h_tip, 0.5 * h_tip + 5.0 * (h_far - h_tip))
    both = f.add("Min")
    f.setNumbers(both, "FieldsList", fields)
    f.setAsBackgroundMesh(both)


def _orient(points, triangles):
    """Triangles counter-clockwise (positive Jacobian)."""
    p = points[:, triangles]
    area = ((p[0, 1] - p[0, 0]) * (p[1, 2] - p[1, 0]) - (p[0, 2] - p[0, 0]) * (p[1, 1] - p[1, 0]))
    t = triangles.copy()
    neg = area < 0
    t[1, neg], t[2, neg] = triangles[2, neg], triangles[1, neg]
    return t


def _cut_crack(gm: GearMesh, crack_nodes):
    """Duplicate the crack's nodes (all but the tip) for the triangles on one side of it."""
    p = gm.points
    (h_m, y_m), tip_xy = gm.crack_mouth, gm.crack_tip
    tip = int(np.argmin(np.hypot(p[0, crack_nodes] - tip_xy[0], p[1, crack_nodes] - tip_xy[1])))
    tip_node = crack_nodes[tip]
    cut = crack_nodes[crack_nodes != tip_node]
    d = np.array([tip_xy[0] - h_m, tip_xy[1] - y_m])
    n = np.array([-d[1], d[0]]) / np.hypot(*d)
    on_cut = np.zeros(p.shape[1], dtype=bool)
    on_cut[cut] = True
    t = gm.triangles
    touches = on_cut[t].any(axis=0)
    centroid = p[:, t].mean(axis=1)
    side = (centroid[0] - h_m) * n[0] + (centroid[1] - y_m) * n[1] > 0
    new_index = np.full(p.shape[1], -1, dtype=np.int64)
    new_index[cut] = p.shape[1] + np.arange(cut.size)
    sel = touches & side
    sub = t[:, sel]
    t[:, sel] = np.where(on_cut[sub], new_index[sub], sub)
    gm.points = np.concatenate([p, p[:, cut]], axis=1)
    gm.triangles = t
    gm.crack_nodes = new_index[cut]
