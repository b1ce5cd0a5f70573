"""The mesh stiffness as the exponential integrator reads it: per mesh cycle, piecewise cubic
functions of the local pinion angle, cut at every jump and kink.

A *row* is one mesh cycle's stiffness over its local pinion angle psi in [0, theta_m): the
healthy row, or a cycle in which a faulty tooth is in contact. A row is cut at its
*breakpoints* (the contact events, where a pair enters or leaves contact, and the angles where
a faulty tooth's contact passes a fault edge: a crack's mouth or tip, a spall's edge or the
ends of the finite-width contact band's passage over it); between two breakpoints the
stiffness is a smooth function of psi. Each smooth piece is sampled by
:func:`gearsim.mesh_stiffness` at Chebyshev-Lobatto points (17 of them, 33 where the
interpolant and the one on every other point differ by more than ``INTERPOLATION_TOLERANCE``
of the healthy peak at the midpoints of its points: a call of the slice model costs more than
its points, so the first rule is the one most pieces need), and the interpolant is cut into *cells* of at most theta_m /
``CELLS_PER_MESH``, each a cubic Hermite polynomial through the interpolant's values and
slopes at its ends. A piece whose 33-point rule still fails (a jump or kink inside it that no
breakpoint names) is sampled exactly at four points per cell instead.

Channels: the mesh stiffness k (one channel), or with ``pairs=True`` the pair slots' shares
``MeshStiffness.pair_stiffness`` (max_pairs channels; pair slots as in
:func:`gearsim.mesh.mesh_positions`), for the per-pair contact of a tooth separation.

The tables do not depend on the integration step or the speed, so every speed band and sample
rate of a dataset shares them.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from .._chebyshev import barycentric_matrix, lobatto
from .._validation import ParameterError
from ..geometry import GearPair
from ..mesh import fault_period_cycles, mesh_stiffness
from .grid import _contact_events
from .tables import (INTERPOLATION_TOLERANCE, _cycle_signatures, _fault_cycles,
                     _fault_edge_angles, _fault_edge_positions)

CELLS_PER_MESH = 128
"""Cubic cells per mesh cycle (at most theta_m / 128 long). The cubic Hermite error is about
(theta_m / 128)^4 / 384 times the stiffness's fourth angle derivative: 1e-7 of the healthy
stiffness of ``seed_dynamics``, below the Chebyshev pieces' tolerance. Also the size of the
bins that find a cell."""

CELLS_PER_PIECE = 16
"""Cubic cells per smooth piece at least: across a band's passage over a spall's edge the
stiffness follows the Hertzian load's semicircle law, whose second derivative is singular at
the passage's ends (1e-4 of the stiffness with 4 equal cells there, below 1e-5 with 16
cells closer towards the ends)."""

FIRST_RULE = 16
"""Lobatto rule (points - 1) every smooth piece is sampled with first; doubled (the points in
between added, one more call of the slice model) where it fails, up to ``LAST_RULE``."""

LAST_RULE = 32


@dataclasses.dataclass(frozen=True)
class StiffnessRows:
    """Piecewise cubic stiffness rows (read-only arrays; SI: rad, N/m).

    ``start`` (P,) local angle where each cell starts; ``inv_len`` (P,) 1 / its length;
    ``coef`` (P, C, 4) the cubic in u = (psi - start) inv_len, k = c0 + u (c1 + u (c2 + u c3)),
    per channel; ``brk`` (P,) True where the cell starts at a breakpoint (the integrator splits
    its steps there); ``first`` (R + 1,) each row's first cell (rows are contiguous);
    ``bins`` (R, CELLS_PER_MESH) the cell in which each uniform bin of width theta_m / 128
    starts (absolute index).
    """

    start: np.ndarray
    inv_len: np.ndarray
    coef: np.ndarray
    brk: np.ndarray
    first: np.ndarray
    bins: np.ndarray
    theta_m: float

    @property
    def rows(self) -> int:
        return self.first.size - 1

    def evaluate(self, row: int, psi, side: str = "right", channel: int = 0) -> np.ndarray:
        """Stiffness of channel ``channel`` of row ``row`` at local angles ``psi`` (rad, in
        [0, theta_m]), the right limit at a cell start (``side="left"``: the left limit)."""
        psi = np.asarray(psi, dtype=float)
        lo, hi = self.first[row], self.first[row + 1]
        starts = self.start[lo:hi]
        cell = lo + np.clip(np.searchsorted(starts, psi, side="right" if side == "right"
                                            else "left") - 1, 0, hi - lo - 1)
        u = (psi - self.start[cell]) * self.inv_len[cell]
        c = self.coef[cell, channel]
        return c[..., 0] + u * (c[..., 1] + u * (c[..., 2] + u * c[..., 3]))

    def breakpoints(self, row: int) -> np.ndarray:
        """Local angles (rad) of the row's breakpoints, 0 included."""
        lo, hi = self.first[row], self.first[row + 1]
        return self.start[lo:hi][self.brk[lo:hi]]


def concatenate_rows(parts) -> StiffnessRows:
    """One :class:`StiffnessRows` of the rows of ``parts`` in order (same theta_m, channels)."""
    parts = list(parts)
    offsets = np.cumsum([0] + [p.start.size for p in parts])
    first = np.concatenate([p.first[:-1] + o for p, o in zip(parts, offsets[:-1])]
                           + [[offsets[-1]]])
    out = StiffnessRows(start=np.concatenate([p.start for p in parts]),
                        inv_len=np.concatenate([p.inv_len for p in parts]),
                        coef=np.concatenate([p.coef for p in parts]),
                        brk=np.concatenate([p.brk for p in parts]),
                        first=first.astype(np.int64),
                        bins=np.concatenate([p.bins + o for p, o in zip(parts, offsets[:-1])]),
                        theta_m=parts[0].theta_m)
    return out


def _readonly(*arrays):
    for a in arrays:
        a.flags.writeable = False


def _cells_of(lo, hi, theta_m):
    """Cell edges of the smooth piece [lo, hi]: at least CELLS_PER_PIECE cells, none longer
    than theta_m / CELLS_PER_MESH, closer towards the piece's ends as the Chebyshev points
    are (a piece's end is a kink of the stiffness, and at the ends of a contact band's passage
    over a spall's edge its second derivative is singular)."""
    n = max(CELLS_PER_PIECE,
            int(math.ceil(0.5 * math.pi * (hi - lo) / (theta_m / CELLS_PER_MESH) - 1e-9)))
    return lo + (hi - lo) * 0.5 * (1.0 - np.cos(math.pi * np.arange(n + 1) / n))


def _differentiation(m):
    """Derivative matrix on the (m + 1) Lobatto points of [0, 1] (barycentric form)."""
    x, w = lobatto(m)
    d = x[:, None] - x[None, :]
    np.fill_diagonal(d, 1.0)
    D = (w[None, :] / w[:, None]) / d
    np.fill_diagonal(D, 0.0)
    np.fill_diagonal(D, -D.sum(axis=1))
    return D


def _sample(pair, faults, body, torque, angles, pairs, hertz="constant"):
    """Channels (n, C) of :func:`gearsim.mesh_stiffness` at pinion angles ``angles``: the mesh
    stiffness, or (``pairs``) each pair slot's share, with the Hertz law ``hertz`` at the
    pinion torque ``torque`` (N·m; with the constant law it sets a spall's contact band)."""
    law = {} if hertz == "constant" else {"hertz": hertz}
    ms = mesh_stiffness(pair, faults=faults, body=body, angles=angles, torque=torque, **law)
    if not pairs:
        return ms.stiffness[:, None]
    return np.ascontiguousarray(ms.pair_stiffness)


def _build_rows(pair, faults, body, torque, row_cycles, row_breaks, pairs, k_scale,
                hertz="constant"):
    """Rows for the mesh cycles ``row_cycles`` (int), each cut at ``row_breaks[i]`` (sorted
    local angles in (0, theta_m)) and at the contact events. At most three calls of
    :func:`gearsim.mesh_stiffness` for all the rows together."""
    theta_m = pair.mesh_angle
    eps = 1e-9 * theta_m
    events = _contact_events(pair)
    pieces = []  # (row, lo, hi)
    for r, (c, extra) in enumerate(zip(row_cycles, row_breaks)):
        cuts = np.unique(np.concatenate([events, extra, [theta_m]]))
        cuts = cuts[np.concatenate([[True], np.diff(cuts) > 4 * eps])]
        if cuts[-1] < theta_m:
            cuts[-1] = theta_m
        pieces += [(r, lo, hi) for lo, hi in zip(cuts[:-1], cuts[1:])]
    P = len(pieces)
    lo = np.array([p[1] for p in pieces])
    hi = np.array([p[2] for p in pieces])
    cyc = np.array([row_cycles[p[0]] for p in pieces], dtype=float)

    def angles(points, which):
        a = lo[which, None] + eps + (hi - lo - 2 * eps)[which, None] * points[None]
        return cyc[which, None] * theta_m + a

    m = FIRST_RULE
    x_m, _ = lobatto(m)
    all_p = np.arange(P)
    vals = _sample(pair, faults, body, torque, angles(x_m, all_p).ravel(), pairs,
                   hertz).reshape(
        P, m + 1, -1)
    rules = {p: (m, vals[p]) for p in range(P)}
    tol = INTERPOLATION_TOLERANCE * k_scale

    def failing(candidates, m):
        """Pieces whose m-point interpolant and the (m/2)-point one differ by more than tol
        at the midpoints of the m-point nodes."""
        x, w = lobatto(m)
        xh, wh = lobatto(m // 2)
        mid = 0.5 * (x[1:] + x[:-1])
        L, Lh = barycentric_matrix(x, w, mid), barycentric_matrix(xh, wh, mid)
        out = []
        for p in candidates:
            v = rules[p][1]
            if np.max(np.abs(L @ v - Lh @ v[::2])) > tol:
                out.append(p)
        return out

    bad = failing(range(P), m)
    while bad and m < LAST_RULE:  # the next rule: the points between the present ones
        x2, _ = lobatto(2 * m)
        new = x2[1::2]
        v_new = _sample(pair, faults, body, torque, angles(new, np.array(bad)).ravel(),
                        pairs, hertz).reshape(len(bad), m, -1)
        for i, p in enumerate(bad):
            v = np.empty((2 * m + 1, v_new.shape[-1]))
            v[::2], v[1::2] = rules[p][1], v_new[i]
            rules[p] = (2 * m, v)
        m *= 2
        bad = failing(bad, m)
    # cells: cubic Hermite from the interpolant's values and slopes at the cell edges
    starts, inv_len, coef, brk, row_of = [], [], [], [], []
    exact = {}  # piece -> cell edges, for the pieces still failing: four exact points a cell
    for p, (r, a, b) in enumerate(pieces):
        edges = _cells_of(a, b, theta_m)
        if p in bad:
            exact[p] = edges
            continue
        rule, v = rules[p]
        x, w = lobatto(rule)
        u = (edges - (a + eps)) / (b - a - 2 * eps)
        L = barycentric_matrix(x, w, np.clip(u, 0.0, 1.0))
        val = L @ v
        der = (L @ (_differentiation(rule) @ v)) / (b - a - 2 * eps)  # d/dpsi
        # outside [a + eps, b - eps] (the cell ends at the piece ends): linear extension
        val = val + (u - np.clip(u, 0.0, 1.0))[:, None] * (b - a - 2 * eps) * der
        length = np.diff(edges)
        k0, k1 = val[:-1], val[1:]
        d0, d1 = der[:-1] * length[:, None], der[1:] * length[:, None]
        c = np.stack([k0, d0, 3 * (k1 - k0) - 2 * d0 - d1, 2 * (k0 - k1) + d0 + d1], axis=-1)
        starts.append(edges[:-1])
        inv_len.append(1.0 / length)
        coef.append(c)
        brk.append(np.arange(length.size) == 0)
        row_of.append(np.full(length.size, r))
    if exact:
        pts = np.array([0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0])
        ang, owners = [], []
        for p, edges in exact.items():
            a, b = pieces[p][1], pieces[p][2]
            e = np.clip(edges, a + eps, b - eps)
            cells = e[:-1, None] + np.diff(e)[:, None] * pts[None]
            ang.append(row_cycles[pieces[p][0]] * theta_m + cells.ravel())
        v = _sample(pair, faults, body, torque, np.concatenate(ang), pairs, hertz)
        i0 = 0
        # cubic through four equally spaced points, in u (the cell, [0, 1])
        V = np.linalg.inv(np.vander(pts, 4, increasing=True))
        for p, edges in exact.items():
            n = edges.size - 1
            vals = v[i0:i0 + 4 * n].reshape(n, 4, -1)
            i0 += 4 * n
            c = np.einsum("ij,njc->nci", V, vals)
            starts.append(edges[:-1])
            inv_len.append(1.0 / np.diff(edges))
            coef.append(c)
            brk.append(np.arange(n) == 0)
            row_of.append(np.full(n, pieces[p][0]))
    # order the cells by row, then angle
    starts, inv_len = np.concatenate(starts), np.concatenate(inv_len)
    coef, brk, row_of = np.concatenate(coef), np.concatenate(brk), np.concatenate(row_of)
    order = np.lexsort((starts, row_of))
    starts, inv_len, coef, brk, row_of = (a[order] for a in (starts, inv_len, coef, brk, row_of))
    R = len(row_cycles)
    first = np.searchsorted(row_of, np.arange(R + 1)).astype(np.int64)
    bin_edges = np.arange(CELLS_PER_MESH) * (theta_m / CELLS_PER_MESH)
    bins = np.empty((R, CELLS_PER_MESH), dtype=np.int64)
    for r in range(R):
        s = starts[first[r]:first[r + 1]]
        bins[r] = first[r] + np.clip(np.searchsorted(s, bin_edges, side="right") - 1, 0,
                                     s.size - 1)
    coef = np.ascontiguousarray(coef)
    _readonly(starts, inv_len, coef, brk, first, bins)
    return StiffnessRows(start=starts, inv_len=inv_len, coef=coef, brk=brk, first=first,
                         bins=bins, theta_m=theta_m)


def healthy_rows(pair: GearPair, body: str, pairs: bool = False, hertz: str = "constant",
                 torque: float | None = None) -> StiffnessRows:
    """The healthy mesh cycle as one row, with the Hertz law ``hertz`` at the pinion torque
    ``torque`` (N·m). The constant law's row is exact (cached per pair, body model and
    channels); a load-dependent law's is the cubic Lagrange interpolant in log torque through
    the rows at the four torque nodes around ``torque`` (:data:`.tables.LOAD_NODE_RATIO`, as
    the rk4 tables), so that a dataset's many loads share a few evaluations: the rows of the
    nodes have the same cells (the healthy row is cut at the contact events alone), and their
    cubics' coefficients are combined with the Lagrange weights."""
    if hertz == "constant":
        return _healthy_rows_exact(pair, body, pairs)
    from .tables import LOAD_NODE_RATIO, _load_nodes
    if torque is None:
        raise ParameterError(f"the {hertz!r} Hertz law needs a torque (N·m)")
    parts = [(w, _healthy_rows_exact(pair, body, pairs, hertz, LOAD_NODE_RATIO ** j))
             for j, w in _load_nodes(torque)]
    ref = parts[0][1]
    for _, r in parts[1:]:
        if not (np.array_equal(r.start, ref.start) and np.array_equal(r.brk, ref.brk)):
            raise AssertionError("healthy rows at the torque nodes differ in their cells")
    coef = np.ascontiguousarray(sum(w * r.coef for w, r in parts))
    _readonly(coef)
    return dataclasses.replace(ref, coef=coef)


@functools.lru_cache(maxsize=128)  # per pair, body, channels and torque node
def _healthy_rows_exact(pair, body, pairs=False, hertz="constant", torque=None):
    from .tables import _healthy_stiffness_summary
    k_max, _ = _healthy_stiffness_summary(pair, body, hertz, torque)
    return _build_rows(pair, (), body, torque, [0], [np.zeros(0)], pairs, k_max, hertz)


def fault_rows(pair: GearPair, faults: tuple, body: str, torque, pairs: bool = False,
               hertz: str = "constant"):
    """Rows of a faulty configuration over its fault period.

    ``faults`` are fault objects; ``torque`` the pinion torque (N·m) that sets the contact
    band of a spall's edges (None: a line contact) and the load of the Hertz law ``hertz``
    (required for ``"load_dependent"``; its rows are exact at this torque, and a cycle the
    fault does not touch is compared with the law's healthy row). Returns ``row_of``
    (period,): per mesh cycle its row or -1 (healthy), and the :class:`StiffnessRows` of those
    rows (None where no cycle differs from the healthy one). Cached for hashable faults (see
    :func:`_fault_rows_cached`).
    """
    try:
        hash(faults)
    except TypeError:
        return _fault_rows.__wrapped__(pair, faults, body, torque, pairs, hertz)
    return _fault_rows(pair, faults, body, torque, pairs, hertz)


@functools.lru_cache(maxsize=64)
def _fault_rows(pair, faults, body, torque, pairs, hertz="constant"):
    from .tables import _healthy_stiffness_summary
    if hertz != "constant" and torque is None:
        raise ParameterError(f"the {hertz!r} Hertz law needs a torque (N·m)")
    law_torque = None if hertz == "constant" else torque
    k_max, _ = _healthy_stiffness_summary(pair, body, hertz, law_torque)
    theta_m = pair.mesh_angle
    P = fault_period_cycles(pair, {f.member for f in faults})
    cyc = _fault_cycles(pair, faults, P)
    signature = _cycle_signatures(pair, faults, cyc)
    _, first, which = np.unique(signature, axis=0, return_index=True, return_inverse=True)
    edges = _fault_edge_positions(pair, faults, torque, body)
    rows_c = [int(c) for c in cyc[first]]
    breaks = [np.array(_fault_edge_angles(pair, edges, c, theta_m)) for c in rows_c]
    rows = _build_rows(pair, faults, body, torque, rows_c, breaks, pairs, k_max, hertz)
    healthy = healthy_rows(pair, body, pairs, hertz, law_torque)
    # a row equal to the healthy one (a fault outside the contact) is dropped
    probe = np.linspace(0.0, theta_m, 257)[:-1] + 0.37 * theta_m / 256
    k_h = healthy.evaluate(0, probe)
    affected = np.array([np.max(np.abs(rows.evaluate(r, probe) - k_h)) > 1e-12 * k_max
                         or not np.array_equal(rows.breakpoints(r), healthy.breakpoints(0))
                         for r in range(rows.rows)])
    row_of = np.full(P, -1, dtype=np.int64)
    index = np.where(affected, np.cumsum(affected) - 1, -1)
    row_of[cyc] = index[np.ravel(which)]
    row_of.flags.writeable = False
    if not affected.any():
        return row_of, None
    keep = np.flatnonzero(affected)
    return row_of, concatenate_rows([_select_row(rows, r) for r in keep])


def _select_row(rows: StiffnessRows, r: int) -> StiffnessRows:
    lo, hi = rows.first[r], rows.first[r + 1]
    return StiffnessRows(start=rows.start[lo:hi], inv_len=rows.inv_len[lo:hi],
                         coef=rows.coef[lo:hi], brk=rows.brk[lo:hi],
                         first=np.array([0, hi - lo]), bins=rows.bins[r:r + 1] - lo,
                         theta_m=rows.theta_m)
