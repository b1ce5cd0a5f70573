"""Compliance of a tooth with cracks and spalls: slice model and section properties.

The tooth is the same non-uniform cantilever as in :mod:`gearsim.tooth`, divided across the face
width into ``slices`` independent slices (the thesis's slice model, Section 3: each slice is a tooth
of its own, and slice stiffnesses add). Each slice is resolved across its width into strips; at each
height Y and strip the material extends from the unloaded flank (-h) to the loaded-side boundary

    e+ = min(h - d_spall, h_crack)

where ``d_spall`` is the depth removed by the spalls there and ``h_crack`` the boundary of the
material that a crack leaves effective. Taking the minimum is what makes several faults on one tooth
combine without removing material twice: completely overlapping failure regions act like the
deeper one alone, partly overlapping ones count the overlap once, and the order of crack and spall
along the profile decides which region shadows which.

The tooth is the generated one (:mod:`gearsim.profile`): trochoidal fillet from the root chord to
the form point, involute above; the section at height Y has the healthy half thickness h(Y) of
that profile.

Crack boundary (Chen & Shao 2011, extended to cracks on the fillet and the flank): the crack runs
straight from its mouth on the loaded flank at height Y_m (half thickness h_m) at the angle nu to
the centreline. The mouth's reference point is named by ``Crack.mouth``: the fillet's 30° tangent
point (ISO 6336-3's critical section, default), the root chord or the base circle, with
``Crack.start`` the height above it (docs/faults.md); for
Y_m <= Y <= Y_tip the boundary is the crack line h_m - (Y - Y_m) tan(nu), and above the tip the
material beyond h_q = h_m - q sin(nu) on the loaded side carries no load (the line from the tip
parallel to the centreline). A ``Crack.path="curved"`` crack has the same mouth and tip (the
straight crack is its chord) and between them the parabola

    h(Y) = h_m - q sin(nu) sqrt((Y - Y_m) / (q cos(nu))),

which leaves the mouth perpendicular to the centreline (normal to the tooth's bending stress,
the opening direction of a Mode I fatigue crack) and reaches the tip at the angle
atan(tan(nu) / 2) to the centreline, turning towards it as it grows; it lies inside the straight
path everywhere (it removes more of the section near the mouth). This is the project's
construction, not a published propagation law (docs/faults.md). Its boundary's sqrt(Y - Y_m)
at the mouth is integrated on panels graded towards the mouth (:data:`CURVED_GRADING`).
**Departure from the printed thesis**: its A_x = 2 y_R L and
I_x = (2 y_R)^3 L / 12 remove material on both flanks; the crack is on one flank only, so we use the
one-sided section of thickness h + h_R (Wu, Zuo & Parey 2008; Chen & Shao 2011) with the section's
centroid, which moves towards the uncracked flank, as the bending axis.

Section properties of a slice (strips k of width dz, thickness t_k = e+ + h, centre m_k = (e+ - h)/2
in the thickness direction, position z_k across the face):

    A = sum t_k dz,   t_c = sum t_k m_k dz / A,   I = sum dz (t_k^3/12 + t_k (m_k - t_c)^2),
    z_c = sum t_k z_k dz / A,   J = Saint-Venant torsion constant of the b x c rectangle of the
    slice's width and mean thickness, b c^3 (1/3 - 0.21 (c/b) (1 - c^4/(12 b^4))) (Roark).

Energies: bending with the arm cos(a1)(Y_c - Y) - sin(a1)(h_c - t_c); shear and axial as for the
healthy tooth; **torsion** (the thesis's k_tau, Section 4): the load's resultant across the face lies
at z_F (the middle of the width still in contact; a spall under the contact line removes that part
of the line), so the bending component cos(a1) F twists each section about its centroid with the
arm e = z_F - z_c:

    1/k_tau = ∫ (cos(a1) e)^2 / (G J) dY.

The thesis writes k_tau with the polar moment I_p; for a thin rectangular section I_p overstates the
torsional rigidity several times, so we use J (departure, documented in docs/faults.md).

A crack with its mouth on the fillet that passes the tooth centreline (h_q < 0) runs into the gear
body: the body's root thickness S_f and angle theta_f are reduced in proportion to the part of
the root beyond the centreline that the crack leaves, S_f (h_root + h_q) / h_root (our reading of
the thesis's "updating S_f, beta and u_f"; it is continuous where the crack reaches the centreline).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from .faults import Crack, Spall
from .fault_placement import (_crack_mouth, _involute_alpha_at_height, _y_base, _y_tip,
                              crack_depth_limit, crack_path_boundary, flank_half_thickness,
                              flank_height, mouth_height)
from .geometry import Gear
from .tooth import SHEAR_FACTOR, contact_point, load_angle

__all__ = ["FaultyTooth", "flank_height", "flank_half_thickness", "crack_depth_limit",
           "mouth_height", "crack_path_boundary"]

STRIPS_WITH_CRACK = 40
"""Strips across the face width, at least, when a crack's depth varies across it (the depth is
taken at each strip's centre: a crack's lateral end is resolved to L/40, the default slice
count's width; with fewer slices each slice holds several strips, so that a crack over part of
one slice still weakens its section)."""

CURVED_GRADING = 8
"""Quadrature panels between a curved crack's mouth and its tip (its deepest across the face),
geometrically graded towards the mouth (ratio 1/4): the boundary's sqrt(Y - Y_m) there is
integrated as accurately as a smooth one (the innermost panel holds (1/4)^8 of the span)."""

STRIPS_WITH_SPALL = 32
"""Strips across the face width when a spall is present (edges resolved to L/32; the
covered fraction of each strip is exact, so the stiffness differs from 256 strips by < 2e-5)."""


@lru_cache(maxsize=16)
def _gauss(n: int):
    return np.polynomial.legendre.leggauss(n)


FILLET_PANELS = 4
"""Quadrature panels on the fillet (equal spans of the tool's normal angle), before the cuts at
fault breakpoints."""


def _strip_overlap(lo, hi, edges):
    """Fraction of each strip [edges_k, edges_k+1] covered by the interval [lo, hi] (batched)."""
    a = np.maximum(lo[..., None], edges[:-1])
    b = np.minimum(hi[..., None], edges[1:])
    return np.clip(b - a, 0.0, None) / (edges[1:] - edges[:-1])


@dataclass
class FaultyTooth:
    """One tooth of ``gear`` with its ``faults``, resolved into ``slices`` across the face."""

    gear: Gear
    faults: tuple
    slices: int
    strips_per_slice: int = 1
    edges: np.ndarray = field(init=False)
    centres: np.ndarray = field(init=False)

    def __post_init__(self):
        L = self.gear.face_width
        M = self.slices * self.strips_per_slice
        self.edges = np.linspace(-0.5 * L, 0.5 * L, M + 1)
        self.centres = 0.5 * (self.edges[1:] + self.edges[:-1])
        self.cracks = [f for f in self.faults if isinstance(f, Crack) and not f.is_null]
        self.spalls = [f for f in self.faults if isinstance(f, Spall) and not f.is_null]
        self._crack_geo = []
        for c in self.cracks:
            y_m, h_m = _crack_mouth(self.gear, c)
            q = c.depth_across(self.centres, L)
            self._crack_geo.append((y_m, h_m, math.tan(c.angle), q * math.cos(c.angle),
                                    h_m - q * math.sin(c.angle), q > 0))
        self._crack_paths = [(c.path, c.angle, c.depth_across(self.centres, L))
                             for c in self.cracks]
        self._spall_geo = [(float(flank_height(self.gear, s.center)), s) for s in self.spalls]

    @staticmethod
    def strips_needed(faults, slices: int) -> int:
        """Strips per slice: enough to resolve spall edges when there are spalls, and a crack
        whose depth varies across the face in at least :data:`STRIPS_WITH_CRACK` strips."""
        strips = 1
        if any(isinstance(f, Spall) and not f.is_null for f in faults):
            strips = max(strips, -(-STRIPS_WITH_SPALL // slices))
        if any(isinstance(f, Crack) and not f.is_null and f.varies_across_face
               for f in faults):
            strips = max(strips, -(-STRIPS_WITH_CRACK // slices))
        return strips

    # ------------------------------------------------------------------ fault regions
    def breakpoints(self) -> list[float]:
        """Heights where the section changes abruptly (crack mouth and tip, spall edges)."""
        pts = []
        for (y_m, _, _, dy_tip, _, has) in self._crack_geo:
            pts.append(y_m)
            pts.append(y_m + float(np.max(dy_tip)))
        for y_c, s in self._spall_geo:
            dy, _ = s.half_extents
            pts += [y_c - dy, y_c + dy]
            if not isinstance(s.shape, str):
                n = s.shape.shape[0]
                pts += list(y_c - dy + 2 * dy * np.arange(1, n) / n)
        return sorted(pts)

    def _graded_cuts(self) -> list[float]:
        """Quadrature cuts graded towards the mouth of each curved crack
        (:data:`CURVED_GRADING`), not fault edges: the stiffness is smooth across them."""
        out = []
        for (y_m, _, _, dy_tip, _, has), (path, _, _) in zip(self._crack_geo,
                                                             self._crack_paths):
            rise = float(np.max(dy_tip))
            if path != "straight" and rise > 0:
                out += list(y_m + rise * 0.25 ** np.arange(1, CURVED_GRADING + 1))
        return out

    def spall_removal(self, y):
        """Depth removed (m) and fraction of each strip covered by spalls at heights ``y``."""
        y = np.asarray(y, dtype=float)
        M = self.centres.size
        depth = np.zeros(y.shape + (M,))
        cover = np.zeros(y.shape + (M,))
        if len(self._spall_geo) == 1 and not isinstance(self._spall_geo[0][1].shape, str):
            return self._depth_map_removal(y, *self._spall_geo[0])
        # (z_low, z_high, depth) at each height, extents on a last axis: one per analytic
        # spall, one per cell of a depth map's row (the union's cost grows with the square of
        # the extents: a lone depth map takes the direct way, _depth_map_removal)
        los, his, ds = [], [], []
        for y_c, s in self._spall_geo:
            if isinstance(s.shape, str):
                r = s.rows(y - y_c)
                los.append(np.broadcast_to(r[0], y.shape)[..., None])
                his.append(np.broadcast_to(r[1], y.shape)[..., None])
                ds.append(np.broadcast_to(r[2], y.shape)[..., None])
                continue
            m = s.shape
            n_rows, n_cols = m.shape
            row = np.floor((y - y_c + 0.5 * s.length) / s.length * n_rows).astype(int)
            in_rows = (row >= 0) & (row < n_rows)
            d = np.where(in_rows[..., None], m[np.clip(row, 0, n_rows - 1)] * s.depth, 0.0)
            z0 = s.offset - 0.5 * s.width + s.width * np.arange(n_cols) / n_cols
            z0 = np.broadcast_to(z0, d.shape)
            los.append(z0)
            his.append(np.where(d > 0, z0 + s.width / n_cols, z0))  # an empty cell: no extent
            ds.append(d)
        if los:  # the union of the spalls' extents across the face, the deeper one where
            # they overlap: cut at every edge into disjoint pieces, each counted once
            lo, hi, d = (np.concatenate(v, axis=-1) for v in (los, his, ds))
            cuts = np.sort(np.concatenate([lo, hi], axis=-1), axis=-1)    # (..., 2n)
            a, b = cuts[..., :-1], cuts[..., 1:]                            # pieces
            mid = 0.5 * (a + b)
            inside = (lo[..., None, :] <= mid[..., None]) & (mid[..., None] < hi[..., None, :])
            piece_depth = np.max(np.where(inside, d[..., None, :], 0.0), axis=-1)
            piece_covered = np.any(inside, axis=-1) & (b > a)
            share = _strip_overlap(a, b, self.edges)                       # (..., 2n-1, M)
            depth = np.sum(share * piece_depth[..., None], axis=-2)
            cover = np.sum(share * piece_covered[..., None], axis=-2)
        return depth, np.clip(cover, 0.0, 1.0)

    def _depth_map_removal(self, y, y_c, s):
        """:meth:`spall_removal` of one depth-map spall alone: each strip's mean depth and
        wetted share from the map's cumulative sums along its row (linear in the map's
        columns; its cells never overlap one another, so no union is needed)."""
        m = s.shape
        n_rows, n_cols = m.shape
        row = np.floor((y - y_c + 0.5 * s.length) / s.length * n_rows).astype(int)
        in_rows = (row >= 0) & (row < n_rows)
        row = np.clip(row, 0, n_rows - 1)
        col_edges = s.offset - 0.5 * s.width + s.width * np.arange(n_cols + 1) / n_cols
        cum_d = np.concatenate([np.zeros((n_rows, 1)),
                                np.cumsum(m, axis=1) * (s.width / n_cols)], axis=1)
        cum_w = np.concatenate([np.zeros((n_rows, 1)),
                                np.cumsum(m > 0, axis=1) * (s.width / n_cols)], axis=1)
        at_d = np.stack([np.interp(self.edges, col_edges, cum_d[r]) for r in range(n_rows)])
        at_w = np.stack([np.interp(self.edges, col_edges, cum_w[r]) for r in range(n_rows)])
        dz = np.diff(self.edges)
        strip_d = np.diff(at_d, axis=1) / dz * s.depth
        strip_w = np.diff(at_w, axis=1) / dz
        depth = np.where(in_rows[..., None], strip_d[row], 0.0)
        cover = np.where(in_rows[..., None], strip_w[row], 0.0)
        return depth, np.clip(cover, 0.0, 1.0)

    def crack_boundary(self, y):
        """Loaded-side boundary h_crack (m) of effective material at heights ``y``, per strip."""
        y = np.asarray(y, dtype=float)[..., None]
        out = np.full(y.shape[:-1] + (self.centres.size,), np.inf)
        for (y_m, h_m, tan_nu, dy_tip, h_q, has), (path, nu, q) in zip(self._crack_geo,
                                                                         self._crack_paths):
            if path == "straight":
                line = h_m - (y - y_m) * tan_nu
            else:
                line = crack_path_boundary(h_m, y - y_m, q, nu, path)
            b = np.where(y < y_m, np.inf, np.where(y < y_m + dy_tip, line, h_q))
            out = np.minimum(out, np.where(has, b, np.inf))
        return out

    def body_root_factor(self) -> np.ndarray:
        """Remaining fraction of the root thickness S_f per slice (cracks into the body)."""
        h_root = self.gear.root_half_thickness
        factor = np.ones(self.centres.size)
        for c, (y_m, h_m, tan_nu, dy_tip, h_q, has) in zip(self.cracks, self._crack_geo):
            if y_m < _y_base(self.gear):  # a root crack: its mouth on the fillet
                f = np.where(has & (h_q < 0), (h_root + h_q) / h_root, 1.0)
                factor = np.minimum(factor, f)
        return factor.reshape(self.slices, -1).mean(axis=1)

    # --------------------------------------------------------------------- compliance
    def _sections(self, Y, H):
        """Section properties per slice at heights ``Y`` with healthy half thickness ``H``.

        Returns A, t_c, I, z_c, J of shape ``Y.shape + (slices,)``.
        """
        g = self.gear
        S, m = self.slices, self.strips_per_slice
        d_sp, _ = self.spall_removal(Y)
        e_plus = np.minimum(H[..., None] - d_sp, self.crack_boundary(Y))
        e_minus = H[..., None]
        t = np.clip(e_plus + e_minus, 1e-9 * g.module, None)
        mk = 0.5 * (e_plus - e_minus)
        shape5 = Y.shape + (S, m)
        t5, m5 = t.reshape(shape5), mk.reshape(shape5)
        dz5 = np.diff(self.edges).reshape(S, m)
        z5 = self.centres.reshape(S, m)
        A = np.sum(t5 * dz5, axis=-1)
        t_c = np.sum(t5 * m5 * dz5, axis=-1) / A
        I = np.sum(dz5 * (t5 ** 3 / 12.0 + t5 * (m5 - t_c[..., None]) ** 2), axis=-1)
        z_c = np.sum(t5 * z5 * dz5, axis=-1) / A
        width = dz5.sum(axis=-1)
        t_mean = A / width
        b, c = np.maximum(width, t_mean), np.minimum(width, t_mean)
        J = b * c ** 3 * (1.0 / 3.0 - 0.21 * (c / b) * (1.0 - c ** 4 / (12.0 * b ** 4)))
        return A, t_c, I, z_c, J

    def _moments(self, Y, H, W):
        """Energy moments per slice, integrated over the node axis (-1 of Y): shape (..., S, 10).

        With y = Y - Y_root: 1/EI-weighted [1, y, y^2, t_c, y t_c, t_c^2], 1/A, and
        1/GJ-weighted [1, z_c, z_c^2]. The bending, shear, axial and torsion energies of any
        contact point are quadratic forms in these (see :meth:`compliance`).
        """
        g = self.gear
        E = g.youngs_modulus
        G = E / (2.0 * (1.0 + g.poisson_ratio))
        A, t_c, I, z_c, J = self._sections(Y, H)
        y = (Y - g.root_axial_position)[..., None]
        w = W[..., None]
        wi, wj = w / (E * I), w / (G * J)
        parts = [wi, wi * y, wi * y ** 2, wi * t_c, wi * y * t_c, wi * t_c ** 2, w / A,
                 wj, wj * z_c, wj * z_c ** 2]
        return np.stack([p.sum(axis=-2) for p in parts], axis=-1)

    def _panels(self, nodes):
        """Fixed quadrature panels from the root to the tip, split at the fault breakpoints.

        Returns the cumulative moments at the panel starts (P+1, S, 10) and the involute panels'
        alpha limits (upper height edge ``lo``, lower height edge ``hi``).
        """
        key = nodes
        cached = getattr(self, "_panel_cache", {})
        if key in cached:
            return cached[key]
        g = self.gear
        r_b, a2 = g.base_radius, g.base_half_angle
        y_root, y_base = g.root_axial_position, _y_base(g)
        bps = np.array(self.breakpoints() + self._graded_cuts())
        x, w = _gauss(nodes)
        # all panels' nodes in one array (P, nodes): one vectorised section evaluation
        Ys, Hs, Ws = [], [], []
        # the fillet, root chord (gamma = pi/2) to the form point, in the tool's normal angle
        prof = g.profile
        fil_bps = bps[(bps > y_root) & (bps < y_base)]
        g_cuts = np.concatenate([np.linspace(0.5 * math.pi, prof.form_gamma, FILLET_PANELS + 1),
                                 prof.fillet_gamma_at_height(fil_bps) if fil_bps.size else []])
        g_cuts = np.sort(np.unique(g_cuts))[::-1]  # decreasing gamma = increasing height
        g_hi, g_lo = g_cuts[:-1, None], g_cuts[1:, None]
        gam = 0.5 * (g_lo + g_hi) + 0.5 * (g_hi - g_lo) * x
        hf, yf, _, dyf, _, _ = prof.fillet_derivatives(gam)
        Ys.append(yf)
        Hs.append(hf)
        Ws.append(0.5 * (g_hi - g_lo) * w * -dyf)  # Y falls as gamma rises: dY = -Y' d gamma
        n_fillet = sum(a.shape[0] for a in Ys)
        alpha_start = a2 - g.involute_start_roll
        alpha_tip = a2 - math.sqrt((g.addendum_radius / r_b) ** 2 - 1)
        inv_bps = bps[(bps > y_base) & (bps < _y_tip(g))]
        cuts = np.concatenate([[alpha_start], np.linspace(alpha_start, alpha_tip, 9)[1:-1],
                               _involute_alpha_at_height(g, inv_bps) if inv_bps.size else [],
                               [alpha_tip - 1e-9]])
        cuts = np.sort(np.unique(cuts))[::-1]  # decreasing alpha = increasing height
        hi, lo = cuts[:-1, None], cuts[1:, None]
        alpha = 0.5 * (lo + hi) + 0.5 * (hi - lo) * x
        jac = r_b * (a2 - alpha) * np.cos(alpha)
        Hs.append(r_b * (np.sin(alpha) + (a2 - alpha) * np.cos(alpha)))
        Ys.append(r_b * (np.cos(alpha) - (a2 - alpha) * np.sin(alpha)))
        Ws.append(0.5 * (hi - lo) * w * jac)
        moments = self._moments(np.concatenate(Ys), np.concatenate(Hs), np.concatenate(Ws))
        cum = np.concatenate([np.zeros((1,) + moments.shape[1:]), np.cumsum(moments, axis=0)])
        out = (cum, n_fillet, cuts[:-1], cuts[1:])
        cached[key] = out
        self._panel_cache = cached
        return out

    def strip_contact(self, roll, contact_gap: float = 0.0, band=None) -> np.ndarray:
        """Share of each strip's width in contact (n, slices, strips_per_slice) for contacts
        at involute roll angles ``roll`` (1-D): 0 where a spall deeper than ``contact_gap``
        (m) covers the strip at the contact height.

        ``band`` (m, scalar or per contact): the Hertzian half-width b of the contact band
        along the profile. With it the contact is not a line but the band: a strip's share is
        the part of the band's Hertzian load, p ~ sqrt(1 - (x / b)^2) across it, that falls
        outside the spalls, so a spall's edge takes the load off over the band's passage (the
        share is C1 in the contact's height), not at a point. The integral over the band is cut
        at the fault's breakpoint heights and taken with 8 Gauss points per piece in
        x = b sin(t) (the weight cos(t)^2 smooth)."""
        roll = np.asarray(roll, dtype=float).ravel()
        y_c, _ = contact_point(self.gear, roll)
        band = np.zeros(roll.size) if band is None else np.broadcast_to(
            np.asarray(band, dtype=float), roll.shape)
        if not np.any(band > 0.0):
            depth_c, cover_c = self.spall_removal(y_c)
            # depth_c is the covered-fraction-weighted depth; the spall floor's own depth decides
            floor = np.divide(depth_c, cover_c, out=np.zeros_like(depth_c), where=cover_c > 0)
            cover_c = np.where(floor > contact_gap, cover_c, 0.0)
            return (1.0 - cover_c).reshape(roll.size, self.slices, self.strips_per_slice)
        # the band's half-width in centreline height: b dY/ds, s the arc length along the
        # involute (ds = r_b roll d(roll))
        eps = 1e-7
        dy = (contact_point(self.gear, roll + eps)[0] - contact_point(self.gear, roll - eps)[0]) / (
            2 * eps)
        half = band * np.abs(dy) / (self.gear.base_radius * np.maximum(roll, 1e-9))
        lone = self._lone_rectangle()
        if lone is not None and np.all(half > 0.0):
            # one axis-aligned rectangular spall: its cover is a step in height, and the band's
            # share over [y_lo, y_hi] is the semicircle law's F(u_hi) - F(u_lo),
            # F(u) = 1/2 + (u sqrt(1 - u^2) + asin u) / pi
            y_lo, y_hi, cover_z, deep = lone
            if not deep > contact_gap:
                return np.ones((roll.size, self.slices, self.strips_per_slice))

            def F(u):
                u = np.clip(u, -1.0, 1.0)
                return 0.5 + (u * np.sqrt(1.0 - u * u) + np.arcsin(u)) / math.pi
            share = F((y_hi - y_c) / half) - F((y_lo - y_c) / half)
            covered = share[:, None] * cover_z[None, :]
            return (1.0 - np.clip(covered, 0.0, 1.0)).reshape(roll.size, self.slices,
                                                               self.strips_per_slice)
        cuts = np.asarray(self.breakpoints(), dtype=float)
        lo, hi = y_c - half, y_c + half
        edges = np.sort(np.concatenate([lo[:, None], np.clip(cuts[None, :], lo[:, None],
                                                              hi[:, None]), hi[:, None]],
                                       axis=1), axis=1)                   # (n, pieces + 1)
        safe = np.where(half > 0, half, 1.0)[:, None]
        t = np.arcsin(np.clip((edges - y_c[:, None]) / safe, -1.0, 1.0))  # in x = sin(t)
        xg, wg = _gauss(8)
        ta, tb = t[:, :-1, None], t[:, 1:, None]
        theta = 0.5 * (ta + tb) + 0.5 * (tb - ta) * xg                    # (n, pieces, 8)
        weight = 0.5 * (tb - ta) * wg * np.cos(theta) ** 2 / (0.5 * math.pi)
        heights = y_c[:, None, None] + half[:, None, None] * np.sin(theta)
        depth, cover = self.spall_removal(heights)
        floor = np.divide(depth, cover, out=np.zeros_like(depth), where=cover > 0)
        cover = np.where(floor > contact_gap, cover, 0.0)
        covered = np.sum(weight[..., None] * cover, axis=(1, 2))
        point = half <= 0.0  # no band: the contact line
        if point.any():
            depth_c, cover_c = self.spall_removal(y_c[point])
            floor = np.divide(depth_c, cover_c, out=np.zeros_like(depth_c), where=cover_c > 0)
            covered[point] = np.where(floor > contact_gap, cover_c, 0.0)
        return (1.0 - np.clip(covered, 0.0, 1.0)).reshape(roll.size, self.slices,
                                                           self.strips_per_slice)

    def _lone_rectangle(self):
        """(y_low, y_high, cover per strip, depth) of the tooth's spall where it is a lone
        axis-aligned rectangle (no crack changes its contact), else None."""
        if len(self.spalls) != 1:
            return None
        sp = self.spalls[0]
        if not (isinstance(sp.shape, str) and sp.shape == "rectangular" and sp.angle == 0.0):
            return None
        y_c = self._spall_geo[0][0]
        dy, _ = sp.half_extents
        z_lo, z_hi, _ = sp.rows(np.zeros(1))
        cover = _strip_overlap(z_lo, z_hi, self.edges)[0]
        return y_c - dy, y_c + dy, cover, sp.depth

    def compliance(self, roll, nodes: int = 24, contact_gap: float = 0.0,
                   strip_contact=None) -> dict:
        """Per-slice compliances (m/N) for contacts at involute roll angles ``roll`` (1-D).

        The energy integrals from the root to each contact point are the cumulative moments of
        the fixed panels below it plus a Gauss integral over the part of its own panel below it.

        Returns a dict of arrays of shape (n, slices): ``bending``, ``shear``, ``axial``,
        ``torsion``; ``contact_fraction`` (share of the slice's width in contact) and
        ``contact_centre`` (m). Spalls shallower than ``contact_gap`` (m) keep their contact.
        ``strip_contact`` (n, slices, strips_per_slice), when given, is the contact along the
        line instead of this tooth's own (:meth:`strip_contact`): a mating tooth's spall
        takes the load off the strips it covers on this tooth too.
        """
        g = self.gear
        roll = np.asarray(roll, dtype=float).ravel()
        n = roll.size
        r_b, a2 = g.base_radius, g.base_half_angle
        a1 = load_angle(g, roll)
        c1, s1 = np.cos(a1), np.sin(a1)
        y_c, h_c = contact_point(g, roll)
        S, m = self.slices, self.strips_per_slice
        cum, n_fillet, alpha_hi, alpha_lo = self._panels(max(6, nodes // 2))
        q = max(4, nodes // 3)  # the partial panel is at most 1/8 of the involute height

        # panel of each contact point (its alpha -a1 lies in [alpha_lo, alpha_hi])
        load_alpha = -a1
        k = np.clip(np.searchsorted(-alpha_lo, -load_alpha, side="left"), 0, alpha_lo.size - 1)
        full = cum[n_fillet + k]  # (n, S, 10): every panel below the contact point's panel
        x, w = _gauss(q)
        lo, hi = load_alpha, alpha_hi[k]
        alpha = 0.5 * (lo + hi)[:, None] + 0.5 * (hi - lo)[:, None] * x
        jac = r_b * (a2 - alpha) * np.cos(alpha)
        h = r_b * (np.sin(alpha) + (a2 - alpha) * np.cos(alpha))
        yy = r_b * (np.cos(alpha) - (a2 - alpha) * np.sin(alpha))
        M = full + self._moments(yy, h, 0.5 * (hi - lo)[:, None] * w * jac)

        # bending arm c (Y_c - Y) - s (h_c - t_c) = a0 - c y + s t_c, y = Y - Y_root
        a0 = (c1 * (y_c - g.root_axial_position) - s1 * h_c)[:, None]
        c, s = c1[:, None], s1[:, None]
        bending = (a0 ** 2 * M[..., 0] - 2 * a0 * c * M[..., 1] + 2 * a0 * s * M[..., 3]
                   + c ** 2 * M[..., 2] - 2 * c * s * M[..., 4] + s ** 2 * M[..., 5])
        G = g.youngs_modulus / (2.0 * (1.0 + g.poisson_ratio))
        shear = SHEAR_FACTOR * c ** 2 * M[..., 6] / G
        axial = s ** 2 * M[..., 6] / g.youngs_modulus

        # contact width and load centre at the contact height
        dz5 = np.diff(self.edges).reshape(S, m)
        z5 = self.centres.reshape(S, m)
        if strip_contact is None:
            strip_contact = self.strip_contact(roll, contact_gap)
        elif np.shape(strip_contact) != (n, S, m):
            raise ValueError(f"strip_contact must have shape {(n, S, m)}, got "
                             f"{np.shape(strip_contact)}")
        contact = strip_contact * dz5
        contact_width = contact.sum(axis=-1)
        centre = np.where(contact_width > 0,
                          np.sum(contact * z5, axis=-1) / np.where(contact_width > 0,
                                                                   contact_width, 1.0),
                          z5.mean(axis=-1))
        torsion = c ** 2 * (centre ** 2 * M[..., 7] - 2 * centre * M[..., 8] + M[..., 9])
        return {"bending": bending, "shear": shear, "axial": np.broadcast_to(axial, shear.shape),
                "torsion": np.clip(torsion, 0.0, None),
                "contact_fraction": contact_width / dz5.sum(axis=-1),
                "contact_centre": centre}
