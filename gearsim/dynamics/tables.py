"""Mesh stiffness tables at the integrator's stage angles: the healthy table of one mesh cycle
and, per faulty configuration, the cycles its faulty teeth touch.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from .._chebyshev import barycentric, lobatto
from .._validation import ParameterError
from ..faults import faults_from_list
from ..geometry import GearPair
from ..mesh import mesh_stiffness
from .grid import _angle_grid, _contact_events, _continuous_nodes, _join_continuous, _stage_offsets


def _law(hertz, torque) -> dict:
    """The keyword arguments of :func:`gearsim.mesh_stiffness` for the Hertz law ``hertz`` at
    the pinion torque ``torque`` (N·m): none for the constant law without a torque (the tables
    as they have always been computed)."""
    if hertz == "constant" and torque is None:
        return {}
    return {"hertz": hertz, "torque": torque}


LOAD_NODE_RATIO = math.sqrt(2.0)
"""Ratio of the successive pinion torques (N·m, the powers of it) at which the healthy tables
of a load-dependent Hertz law are evaluated: a configuration's healthy table is the cubic
Lagrange interpolant in log torque through the four nodes around its torque, so that the
tables of a dataset's many loads come from a few evaluations (Palmgren's secant stiffness goes
as F^0.1, smooth in log F: the interpolant is within 1e-8 of the exact table,
``tests/test_contact_law.py``)."""


def _load_nodes(torque: float):
    """The four node exponents j (torques ``LOAD_NODE_RATIO ** j``) around ``torque`` (N·m)
    and their Lagrange weights in log torque (the node itself, weight 1, where ``torque`` is
    one)."""
    x = math.log(torque) / math.log(LOAD_NODE_RATIO)
    if abs(x - round(x)) < 1e-12:  # a node, to the rounding of the logarithms
        return [(int(round(x)), 1.0)]
    j0 = int(math.floor(x))
    if x == j0:
        return [(j0, 1.0)]
    js = [j0 - 1, j0, j0 + 1, j0 + 2]
    out = []
    for j in js:
        w = 1.0
        for m in js:
            if m != j:
                w *= (x - m) / (j - m)
        out.append((j, w))
    return out


@functools.lru_cache(maxsize=128)
def _healthy_summary_exact(pair, body, hertz="constant", torque=None):
    law = _law(hertz, torque)
    k_max = float(mesh_stiffness(pair, body=body, **law).stiffness.max())
    k_mean = float(mesh_stiffness(pair, body=body, points_per_mesh=512, **law).stiffness.mean())
    return k_max, k_mean


def _healthy_stiffness_summary(pair, body, hertz="constant", torque=None):
    """Peak of the healthy mesh stiffness (100 points per mesh cycle) and its mean on a fixed
    512-point grid (N/m), cached per pair, body model and contact law (every batch of a
    dataset needs them); a load-dependent law's through its torque nodes
    (:data:`LOAD_NODE_RATIO`)."""
    if hertz == "constant":
        return _healthy_summary_exact(pair, body, hertz, torque)
    parts = [(w, _healthy_summary_exact(pair, body, hertz, LOAD_NODE_RATIO ** j))
             for j, w in _load_nodes(torque)]
    return (sum(w * v[0] for w, v in parts), sum(w * v[1] for w, v in parts))


@functools.lru_cache(maxsize=512)  # per body, grid and torque node: a dataset's speed bands
def _healthy_table_exact(pair, body, steps_per_mesh, hertz="constant", torque=None):
    nodes, theta_m = _angle_grid(pair, steps_per_mesh)
    k_h = _join_continuous(_stage_stiffness(pair, (), body, nodes, theta_m, 1, hertz, torque)[0],
                           _continuous_nodes(pair, nodes))
    k_h.flags.writeable = False
    return k_h


def _healthy_stage_table(pair, body, steps_per_mesh, hertz="constant", torque=None):
    """Healthy :func:`_stage_stiffness` of one mesh cycle on ``_angle_grid(pair, steps_per_mesh)``,
    start values joined at the continuous nodes, cached (read-only); a load-dependent law's
    interpolated in log torque between its torque nodes (:data:`LOAD_NODE_RATIO`)."""
    if hertz == "constant":
        return _healthy_table_exact(pair, body, steps_per_mesh, hertz, torque)
    k_h = sum(w * _healthy_table_exact(pair, body, steps_per_mesh, hertz, LOAD_NODE_RATIO ** j)
              for j, w in _load_nodes(torque))
    k_h.flags.writeable = False
    return k_h


def _stage_stiffness(pair, faults, body, nodes, theta_m, cycles, hertz="constant", torque=None):
    """k at the start (right limit), middle and end (left limit) of every step (N/m).

    Shape (len(cycles), steps, 3) for the mesh cycles ``cycles`` (an int n means 0..n-1).
    Evaluated with :func:`gearsim.mesh_stiffness` at the exact angles, with the Hertz law
    ``hertz`` at the pinion torque ``torque`` (N·m).
    """
    n = nodes.size
    cycles = np.arange(cycles) if np.isscalar(cycles) else np.asarray(cycles)
    angles = cycles[:, None, None] * theta_m + _stage_offsets(nodes, theta_m)[None]
    k = mesh_stiffness(pair, faults=faults, body=body, angles=angles.ravel(),
                       **_law(hertz, torque)).stiffness
    return k.reshape(cycles.size, n, 3)


INTERPOLATION_TOLERANCE = 1e-5
"""Largest difference (relative to the healthy peak stiffness) between the Chebyshev interpolant
of a piece of a faulty mesh cycle and the one on every other of its points for it to be used.
The slice model's own quadrature changes by about 1e-6 of the stiffness where a contact point
crosses one of its panel edges (the pieces are not cut there), so a tighter tolerance would send
smooth pieces to exact evaluation for differences within the model's own discretisation."""


@functools.lru_cache(maxsize=64)
def _roll_height_table(gear):
    """Involute roll angles (0 to the tip) and the centreline heights of their contact points."""
    from ..tooth import contact_point
    roll = np.linspace(0.0, math.sqrt((gear.addendum_radius / gear.base_radius) ** 2 - 1), 4001)
    return roll, contact_point(gear, roll)[0]


def _fault_edge_positions(pair, faults, torque=None, body="improved"):
    """Per faulty tooth, the contact positions along the line of action (m) where its contact
    point passes one of its fault breakpoints (crack mouth and tip, spall edges and rows, the
    corners of a rotated spall; the stiffness has a jump or a kink there).

    With ``torque`` (the pinion torque, N·m) a spall's contact is the Hertzian band
    (:func:`gearsim.mesh.contact_band`): its stiffness is smooth across an edge and has its
    kinks where the band's ends reach the edge, at the heights y_edge -+ b dY/ds, which
    replace the edge itself.

    The edges of the slice model's quadrature panels are not cut at: its rule changes there by
    a step of the order of its quadrature error, about 1e-6 of the stiffness, below the
    interpolation tolerance (cutting there too took twice the slice-model evaluations and 1.6
    times as long, for a largest error against exact tables of 4.5e-6 instead of 8.1e-6)."""
    from ..mesh import _prepare_faults, contact_band
    from ..tooth import contact_point

    _, teeth, _ = _prepare_faults(pair, faults, None)
    out = {}
    for (member, tooth), ft in teeth.items():
        gear = getattr(pair, member)
        spall_heights = []
        for sp, (y_c, _) in zip(ft.spalls, ft._spall_geo):
            dy, _ = sp.half_extents
            spall_heights += [y_c - dy, y_c + dy]
            if not isinstance(sp.shape, str):  # a depth map's rows
                n = sp.shape.shape[0]
                spall_heights += list(y_c - dy + 2 * dy * np.arange(1, n) / n)
            if isinstance(sp.shape, str) and sp.shape == "rectangular" and sp.angle != 0.0:
                d = 0.5 * sp.length * math.cos(sp.angle) - 0.5 * sp.width * abs(math.sin(sp.angle))
                spall_heights += [y_c - d, y_c + d]  # corners of a rotated rectangle
        spall_set = set(spall_heights)
        heights = [y for y in ft.breakpoints() if torque is None or y not in spall_set]
        heights += [y for y in spall_heights if torque is None and y not in heights]
        roll_t, y_t = _roll_height_table(gear)

        def positions(targets):
            targets = np.asarray(targets, dtype=float)
            r = np.interp(targets, y_t, roll_t, left=np.nan, right=np.nan)
            keep = np.isfinite(r)
            target, r = targets[keep], r[keep]
            for _ in range(3):  # Newton on the contact height, to rounding
                yr = contact_point(gear, r)[0]
                slope = (contact_point(gear, r + 1e-7)[0] - yr) / 1e-7
                r = r - (yr - target) / np.where(slope != 0, slope, 1.0)
            return r, (r * gear.base_radius if member == "pinion"
                       else pair.line_of_action_length - r * gear.base_radius)

        r, pos = positions(heights)
        if torque is not None and spall_heights:
            # the band's ends at the edges: y_edge -+ half(y), half = b |dY/ds| at the
            # contact, by fixed-point iteration from the edge
            edges = np.asarray(spall_heights)
            ends = []
            for sign in (-1.0, 1.0):
                target = edges.copy()
                for _ in range(3):
                    re, pe = positions(target)
                    if re.size != edges.size:
                        break
                    b = contact_band(pair, pe, torque, body)
                    dy = (contact_point(gear, re + 1e-7)[0] - contact_point(gear, re - 1e-7)[0]) / 2e-7
                    half = b * np.abs(dy) / (gear.base_radius * np.maximum(re, 1e-9))
                    target = edges + sign * half
                ends.append(target)
            r2, pos2 = positions(np.concatenate(ends))
            pos = np.concatenate([pos, pos2])
        out[(member, tooth)] = np.sort(pos)
    return out


def _fault_edge_angles(pair, edge_positions, cycle, theta_m):
    """Local angles (rad, in (0, theta_m)) of mesh cycle ``cycle`` at which a faulty tooth's
    contact point is at one of its ``edge_positions`` (:func:`_fault_edge_positions`).

    Pair k of the cycle holds pinion tooth (cycle - k) mod z_p and gear tooth
    (cycle - k) mod z_g at the position s_0 + r_bp psi + k p_b (``mesh_positions``).
    """
    out = []
    for (member, tooth), pos in edge_positions.items():
        z = getattr(pair, member).teeth
        for k in range(pair.max_pairs):
            if (cycle - k) % z == tooth:
                psi = (pos - pair.start_of_contact - k * pair.base_pitch) / pair.pinion.base_radius
                out += [x for x in psi if 0.0 < x < theta_m]
    return sorted(out)


def _stage_stiffness_interpolated(pair, faults, body, nodes, theta_m, cycles, k_scale,
                                  torque=None, hertz="constant"):
    """:func:`_stage_stiffness` of a faulty pair through Chebyshev interpolation (N/m).

    Between two contact events the mesh stiffness of a mesh cycle is a smooth function of the
    angle, except where a fault's edge passes the contact (a spall's edge, a crack's mouth or
    tip give jumps or kinks): the cycle is cut at both (:func:`_fault_edge_angles`). Each piece
    is evaluated exactly at 9 Chebyshev-Lobatto points; where that interpolant and the one on
    every other point agree at the stage angles within ``INTERPOLATION_TOLERANCE * k_scale`` it
    is used. The pieces that fail get the points in between for the 33-point rule (nested;
    against the 17-point rule on every other point) and the same test: one call instead of two
    for the 17- and the 33-point rounds, since a call of the slice model costs more than its
    points (crack tables 11.9 -> 9.3 ms, the same to 6e-6 of the peak stiffness). The stage
    angles of the pieces that fail at 33 points (a non-smooth piece, e.g. an elliptical spall's
    edge), and of pieces with no more stage angles than 9, are evaluated exactly. At most three
    calls of :func:`gearsim.mesh_stiffness` per configuration.
    """
    n = nodes.size
    eps = 1e-9 * theta_m
    cycles = np.asarray(cycles)
    local = _stage_offsets(nodes, theta_m).ravel()
    events = _contact_events(pair)
    edge_positions = _fault_edge_positions(pair, faults, torque, body)
    law = _law(hertz, torque)
    out = np.empty((cycles.size, local.size))
    pending, exact = [], []  # pieces: [cycle index, lo, hi, stage selection, rule m, values]
    for ci, c in enumerate(cycles):
        cuts = np.unique(np.concatenate([events, _fault_edge_angles(pair, edge_positions, int(c),
                                                                    theta_m), [theta_m]]))
        cuts = cuts[np.concatenate([[True], np.diff(cuts) > 4 * eps])]
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            sel = (local >= lo) & (local < hi)
            m = 8  # 9 points; refined to 33 where needed
            if sel.sum() <= m + 1:
                if sel.any():
                    exact.append((ci, sel))
                continue
            pending.append([ci, lo, hi, sel, m, None])

    def angles(piece, points):
        ci, lo, hi = piece[:3]
        return cycles[ci] * theta_m + (lo + eps) + (hi - lo - 2 * eps) * points

    short, exact = exact, []  # evaluated exactly, in the first round's call
    for refine in (1, 4):  # 9, then 33 points (a call costs more than its points)
        if not pending:
            break
        # new points: the whole rule, or (refining) the ones between the old rule's points
        new = [np.delete(lobatto(refine * p[4])[0], np.s_[::refine]) if refine > 1
               else lobatto(p[4])[0] for p in pending]
        k_new = mesh_stiffness(pair, faults=faults, body=body,
                               angles=np.concatenate(
            [angles(p, x) for p, x in zip(pending, new)]
            + [cycles[ci] * theta_m + local[sel] for ci, sel in short]), **law).stiffness
        starts = np.cumsum([0] + [x.size for x in new])
        i0 = starts[-1]
        for ci, sel in short:
            out[ci, sel] = k_new[i0:i0 + int(sel.sum())]
            i0 += int(sel.sum())
        short = []
        for i, p in enumerate(pending):
            kv = k_new[starts[i]:starts[i + 1]]
            if refine > 1:
                values = np.empty(refine * p[4] + 1)
                old = np.zeros(values.size, dtype=bool)
                old[::refine] = True
                values[old], values[~old] = p[5], kv
                p[4], p[5] = refine * p[4], values
            else:
                p[5] = kv
        # every pending piece has the same rule here: test them all at once
        m = pending[0][4]
        x_n, w_n = lobatto(m)
        counts = np.array([int(p[3].sum()) for p in pending])
        u = np.concatenate([(local[p[3]] - (p[1] + eps)) / (p[2] - p[1] - 2 * eps)
                            for p in pending])
        rows = np.stack([p[5] for p in pending])[np.repeat(np.arange(len(pending)), counts)]
        p_n = barycentric(x_n, w_n, rows, u)
        p_half = barycentric(x_n[::2], lobatto(m // 2)[1], rows[:, ::2], u)
        first = np.concatenate([[0], np.cumsum(counts)[:-1]])
        worst = np.maximum.reduceat(np.abs(p_n - p_half), first)
        failed = []
        for i, p in enumerate(pending):
            if worst[i] <= INTERPOLATION_TOLERANCE * k_scale:
                out[p[0], p[3]] = p_n[first[i]:first[i] + counts[i]]
            else:
                failed.append(p)
        pending = failed
    exact = short + [(p[0], p[3]) for p in pending]
    if exact:
        ang = np.concatenate([cycles[ci] * theta_m + local[sel] for ci, sel in exact])
        kx = mesh_stiffness(pair, faults=faults, body=body, angles=ang, **law).stiffness
        i0 = 0
        for ci, sel in exact:
            m = int(sel.sum())
            out[ci, sel] = kx[i0:i0 + m]
            i0 += m
    return out.reshape(cycles.size, n, 3)


def _checked_faults(pair: GearPair, faults, where: str) -> tuple:
    """A configuration's faults as fault objects, each on a tooth its member has (before any
    tooth shift of :func:`_normalised_faults`, so errors name the teeth as given)."""
    try:
        faults = faults_from_list(faults)
    except ParameterError as exc:
        raise ParameterError(f"{where}.{exc}") from None
    for j, f in enumerate(faults):
        teeth = getattr(pair, f.member).teeth
        if not 0 <= f.tooth < teeth:
            raise ParameterError(f"{where}.faults[{j}]: tooth must be in 0..{teeth - 1} (the "
                                 f"{f.member} has {teeth} teeth), got {f.tooth}")
    return faults


def _normalised_faults(faults):
    """Faults on one member moved to start at tooth 0, and the tooth shift d undone by reading
    their table d cycles later (``_fault_table``).

    Healthy teeth are all alike, so the stiffness of mesh cycle c with faults on teeth
    t_i equals that of cycle c - d with the faults on t_i - d. Faults on both members keep
    their teeth (a common shift would have to be one of both tooth counts at once)."""
    if len({f.member for f in faults}) != 1:
        return tuple(faults), 0
    shift = min(f.tooth for f in faults)
    return tuple(dataclasses.replace(f, tooth=f.tooth - shift) for f in faults), shift


@functools.lru_cache(maxsize=64)  # a table is 20 kB (one member) to 0.5 MB (both members)
def _fault_table(pair, faults, body, steps_per_mesh, torque=None, hertz="constant"):
    """Stiffness differences of a faulty configuration over one fault period (N/m), with the
    Hertz law ``hertz`` at the pinion torque ``torque`` (N·m) in both, faulty and healthy.

    ``torque`` is the mean load's pinion torque: it sets a spall's contact band at its edges
    (None: line contact) and, for the load-dependent law, the law's load (then required).

    Returns ``row_of`` (period,): per mesh cycle its row of ``diff`` or -1 (healthy), and
    ``diff`` (rows, steps, 3): faulty minus healthy stage stiffness of those cycles. Cached:
    configurations with the same faults (several speeds or loads of one fault, or the same
    fault on another tooth, see :func:`_normalised_faults`) share one evaluation.
    """
    from ..mesh import fault_period_cycles
    nodes, theta_m = _angle_grid(pair, steps_per_mesh)
    continuous = _continuous_nodes(pair, nodes)
    if hertz != "constant" and torque is None:
        raise ParameterError(f"the {hertz!r} Hertz law needs a torque")
    # the constant law's healthy table does not depend on the torque: one shared table
    k_h = _healthy_stage_table(pair, body, steps_per_mesh, hertz,
                               None if hertz == "constant" else torque)
    P = fault_period_cycles(pair, {f.member for f in faults})
    cyc = _fault_cycles(pair, faults, P)
    # a cycle's stiffness depends only on which faulty teeth are in contact in which pair:
    # one table per distinct combination (a pinion and a gear fault touch ~100 cycles of
    # their hunting period, in a handful of combinations)
    signature = _cycle_signatures(pair, faults, cyc)
    _, first, which = np.unique(signature, axis=0, return_index=True, return_inverse=True)
    diff = _join_continuous(_stage_stiffness_interpolated(
        pair, faults, body, nodes, theta_m, cyc[first], float(k_h.max()), torque, hertz),
        continuous) - k_h[None]
    affected = np.any(np.abs(diff) > 1e-12 * k_h.max(), axis=(1, 2))
    rows = np.where(affected, np.cumsum(affected) - 1, -1)
    row_of = np.full(P, -1, dtype=np.int64)
    row_of[cyc] = rows[np.ravel(which)]
    diff = np.ascontiguousarray(diff[affected])
    row_of.flags.writeable = False
    diff.flags.writeable = False
    return row_of, diff


def _cycle_signatures(pair, faults, cycles):
    """Per mesh cycle, the faulty pinion and gear tooth (or -1) of each pair in contact.

    Pair k of cycle c meshes pinion tooth (c - k) mod z_p with gear tooth (c - k) mod z_g;
    healthy teeth are all alike, so cycles with equal signatures have equal stiffness.
    """
    cycles = np.asarray(cycles)
    faulty = {(f.member, f.tooth) for f in faults}
    cols = []
    for k in range(pair.max_pairs):
        for member, z in (("pinion", pair.pinion.teeth), ("gear", pair.gear.teeth)):
            tooth = np.mod(cycles - k, z)
            hit = np.array([(member, int(t)) in faulty for t in tooth], dtype=bool)
            cols.append(np.where(hit, tooth, -1))
    return np.stack(cols, axis=1)


def _fault_cycles(pair, faults, period):
    """Mesh cycles of one repeat period in which a faulty tooth is in contact."""
    c = np.arange(period)
    hit = np.zeros(period, dtype=bool)
    for f in faults:
        z = pair.pinion.teeth if f.member == "pinion" else pair.gear.teeth
        for k in range(pair.max_pairs):
            hit |= np.mod(c - k, z) == f.tooth
    return np.flatnonzero(hit)
