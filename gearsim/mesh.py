"""Time-varying mesh stiffness (TVMS) of a spur gear pair.

:func:`mesh_stiffness` assembles, at each pinion angle, the compliances of every tooth pair in
contact (Hertz + bending + shear + axial + body of both gears), couples pairs in simultaneous
contact through the gear bodies (``body="improved"`` or ``"halfplane"``), and solves the load
sharing:

* every pair in contact has the same approach delta along the line of action (the gears are rigid
  bodies apart from the teeth and the body near the root), so with the compliance matrix C
  (C_ii the pair's own compliance, C_ij the body coupling) the pair forces are F = delta C^-1 1;
* the mesh stiffness is k = F_total / delta = 1^T C^-1 1, which reduces to the sum of the pair
  stiffnesses 1 / C_ii when there is no coupling (the thesis's Section 2 formula);
* with the load-dependent Hertz law the approach is not linear in the force and the equations
  ``sum_j C_ij F_j + delta_h(F_i) = delta``, ``sum_i F_i = T_p / r_bp`` are solved by Newton's
  method; the stiffness reported is the secant F_total / delta.

Tooth indexing: at pinion angle 0 pinion tooth 0 enters contact (at the start of active contact)
with gear tooth 0. The tooth pair entering in mesh cycle c is pinion tooth c mod z_p with gear tooth
c mod z_g, so pinion tooth i meets the gear teeth i, i + z_p, ... (mod z_g).
"""

from __future__ import annotations

import dataclasses
import functools
import warnings
from typing import Sequence

import numpy as np

from ._validation import (ParameterError, ValidityWarning, check_choice, check_integer,
                          check_positive)
from .body import BODY_MODELS, body_model, range_warnings
from .faults import Crack, FaultWarning, faults_from_list
from .fault_placement import validate_fault
from .faulty_tooth import FaultyTooth
from .geometry import GearPair
from .hertz import (HERTZ_LAWS, contact_half_width, hertz_deflection,
                    hertz_stiffness_constant)

__all__ = ["BODY_MODELS", "MeshStiffness", "mesh_stiffness", "mesh_positions"]

MEMBERS = ("pinion", "gear")
COMPONENTS = ("hertz", "pinion_bending", "pinion_shear", "pinion_axial", "pinion_torsion",
              "pinion_body", "gear_bending", "gear_shear", "gear_axial", "gear_torsion", "gear_body")
TOOTH_COMPONENTS = ("bending", "shear", "axial", "torsion")
DEFAULT_SLICES = 40


def mesh_positions(pair: GearPair, angle):
    """Contact geometry of every pair slot at pinion angles ``angle`` (rad).

    Returns
    -------
    dict with arrays of shape ``angle.shape + (max_pairs,)``:
        ``cycle`` (mesh cycle in which the pair entered, int), ``position`` (distance of the contact
        point from T1 along the line of action, m), ``in_contact`` (bool).
    """
    angle = np.asarray(angle, dtype=float)
    travel = pair.pinion.base_radius * angle
    p_b = pair.base_pitch
    cycle0 = np.floor(travel / p_b + 1e-12)
    phase = travel - cycle0 * p_b
    k = np.arange(pair.max_pairs)
    position = pair.start_of_contact + phase[..., None] + k * p_b
    in_contact = position < pair.end_of_contact - 1e-15 * p_b
    cycle = cycle0.astype(np.int64)[..., None] - k
    return {"cycle": cycle, "position": position, "in_contact": in_contact}


from .mesh_result import MeshStiffness  # noqa: E402 - the result, beside its function


# the healthy pairs' compliances, which the faulty pairs' build on
from .pair_compliance import _body_self, _pair_compliances  # noqa: E402


def _mapped_contact(source, contact, target) -> np.ndarray:
    """The contact ``contact`` (n, slices, strips) of tooth ``source`` along the face, on the
    strips of tooth ``target`` (n, its slices, its strips): the share of each target strip
    that the source's spalls cover, from the overlap of the two teeth's strips (each face
    centred on the mid-plane, z the same way on both; a face width or strip count of its own
    on each tooth)."""
    n = contact.shape[0]
    e_s, e_t = source.edges, target.edges
    overlap = np.clip(np.minimum(e_s[1:, None], e_t[None, 1:])
                      - np.maximum(e_s[:-1, None], e_t[None, :-1]), 0.0, None)  # (M_s, M_t)
    covered = (1.0 - contact.reshape(n, -1)) @ overlap / np.diff(e_t)
    return (1.0 - np.clip(covered, 0.0, 1.0)).reshape(n, target.slices,
                                                      target.strips_per_slice)


def _line_contact(teeth, roll, contact_gap, band=None) -> dict:
    """Per faulty tooth of a pair, the contact along the common contact line on its strips
    (n, slices, strips): where either tooth's spall covers the line, neither tooth carries
    load (its Hertz term, its torsion arm measured to the centre of what is left). A tooth
    is left out (its own contact, all of it) when neither tooth has spalls. ``band``: the
    contact band's Hertzian half-width per contact (m, :meth:`FaultyTooth.strip_contact`)."""
    own = {name: ft.strip_contact(roll[name], contact_gap, band) for name, ft in teeth.items()
           if ft is not None and ft.spalls}
    out = {}
    for name, ft in teeth.items():
        if ft is None:
            continue
        mate = "gear" if name == "pinion" else "pinion"
        line = own.get(name)
        if mate in own:
            mapped = _mapped_contact(teeth[mate], own[mate], ft)
            line = mapped if line is None else np.minimum(line, mapped)
        if line is not None:
            out[name] = line
    return out


def _faulty_pair_compliances(pair: GearPair, teeth, position, body: str, nodes: int,
                             slices: int, contact_gap: float = 0.0, band=None):
    """Own compliance components of pairs with faulty teeth (slice model), shape of position.

    ``teeth`` maps "pinion"/"gear" to a :class:`FaultyTooth` or None. Slices (width L/S) are
    independent tooth pairs in parallel; each is Hertz + both teeth + both bodies in series. The
    components returned are the energy-weighted sums over slices, sum_s (k_s/K)^2 C_c,s, which add
    up to the pair's compliance 1/K exactly. Returns the components, the pair stiffness K and
    the share of the face width in contact (the load-dependent Hertz law's loaded length).
    Where a spall lies under the contact line, that part of the line carries no load unless the
    spall is shallower than ``contact_gap`` (m), the Hertzian approach under the load; with
    ``band`` (the contact band's half-width per position, m) the band's load outside the
    spalls is what is left (:meth:`FaultyTooth.strip_contact`).
    """
    S = slices
    roll = {"pinion": position / pair.pinion.base_radius,
            "gear": (pair.line_of_action_length - position) / pair.gear.base_radius}
    per_slice = {}
    healthy = None
    contact = np.ones(position.shape + (S,))
    lines = _line_contact(teeth, roll, contact_gap, band)
    for name in MEMBERS:
        member = getattr(pair, name)
        ft = teeth.get(name)
        if ft is None:  # the healthy mate: its compliances, in parallel slices
            healthy = healthy if healthy is not None else _pair_compliances(
                pair, position, body, nodes)[0]
            for c in ("bending", "shear", "axial", "body"):
                per_slice[f"{name}_{c}"] = np.repeat(healthy[f"{name}_{c}"][..., None] * S, S,
                                                     axis=-1)
            per_slice[f"{name}_torsion"] = np.zeros(position.shape + (S,))
            continue
        fc = ft.compliance(roll[name], nodes=nodes, contact_gap=contact_gap,
                           strip_contact=lines.get(name))
        for c in TOOTH_COMPONENTS:
            per_slice[f"{name}_{c}"] = fc[c]
        contact = np.minimum(contact, fc["contact_fraction"])
        factors = ft.body_root_factor()
        body_s = np.empty(position.shape + (S,))
        for f in np.unique(factors):
            body_s[..., factors == f] = (_body_self(member, roll[name], body, float(f))
                                         * S)[..., None]
        per_slice[f"{name}_body"] = body_s
    carrying = contact > 0
    per_slice["hertz"] = S / (hertz_stiffness_constant(pair) * np.where(carrying, contact, 1.0))
    total = sum(per_slice[c] for c in COMPONENTS)
    k_slice = np.where(carrying, 1.0 / total, 0.0)
    K = k_slice.sum(axis=-1)
    weight = np.where(K[..., None] > 0, (k_slice / np.where(K > 0, K, 1.0)[..., None]) ** 2, 0.0)
    comps = {c: np.sum(weight * np.where(carrying, per_slice[c], 0.0), axis=-1)
             for c in COMPONENTS}
    return comps, K, contact.mean(axis=-1)


def contact_band(pair: GearPair, position, torque: float, body: str = "improved"):
    """Hertzian half-width (m) of the contact band of a healthy pair at contact ``position``
    along the line of action (m) under the pinion torque ``torque`` (N·m): the pair's share of
    the static load, T_p / r_bp times its load sharing in the healthy mesh there
    (:attr:`MeshStiffness.load_sharing`), in :func:`gearsim.hertz.contact_half_width`."""
    position = np.asarray(position, dtype=float)
    flat = position.ravel()
    travel = flat - pair.start_of_contact
    slot = np.clip(np.floor(travel / pair.base_pitch + 1e-12).astype(int), 0, pair.max_pairs - 1)
    angles = (travel - slot * pair.base_pitch) / pair.pinion.base_radius
    share = np.empty(flat.size)
    for lo, hi, grid, table in _load_share_table(pair, body):
        inside = (angles >= lo) & (angles < hi) if hi < pair.mesh_angle else angles >= lo
        for k in range(pair.max_pairs):
            sel = inside & (slot == k)
            share[sel] = np.interp(angles[sel], grid, table[:, k])
    force = torque / pair.pinion.base_radius * share
    return contact_half_width(pair, force, flat).reshape(position.shape)


@functools.lru_cache(maxsize=16)
def _load_share_table(pair: GearPair, body: str):
    """The healthy load sharing per pair slot over each interval of constant pairs in contact
    (local angle, rad): [(start, end, angles (257,), shares (257, max_pairs))], for the
    contact band (linear interpolation: its error, about 1e-6 of the share, moves b by half
    that)."""
    out = []
    for lo, hi, _ in pair.contact_intervals():
        grid = lo + (hi - lo) * (np.arange(257) / 256.0)
        grid[0] += 1e-9 * pair.mesh_angle
        grid[-1] -= 1e-9 * pair.mesh_angle
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            table = mesh_stiffness(pair, body=body, angles=grid).load_sharing
        out.append((lo, hi, grid, table))
    return out


def _prepare_faults(pair: GearPair, faults, slices):
    """Validate faults against the geometry and build a FaultyTooth per faulty tooth."""
    faults = faults_from_list(faults)
    by_tooth = {}
    for i, f in enumerate(faults):
        member = getattr(pair, f.member)
        active = (pair.start_of_active_profile(f.member), member.addendum_radius)
        try:
            key = (member, active, _fault_key(f))
            if key not in _VALIDATED:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    validate_fault(member, f, f.member, active)
                if len(_VALIDATED) > 4096:
                    _VALIDATED.clear()
                _VALIDATED[key] = [(w.message, w.category) for w in caught]
            for message, category in _VALIDATED[key]:  # on every call, not the first only
                warnings.warn(message, category, stacklevel=3)
        except ParameterError as exc:
            raise ParameterError(f"faults[{i}] ({type(f).__name__.lower()} on {f.member} tooth "
                                 f"{f.tooth}): {exc}") from None
        if any(_fault_key(g) == _fault_key(f) for g in by_tooth.get((f.member, f.tooth), ())):
            warnings.warn(f"faults[{i}] repeats an earlier fault on the {f.member} tooth "
                          f"{f.tooth}: it changes nothing (a fault removes its material once)",
                          FaultWarning, stacklevel=3)
        by_tooth.setdefault((f.member, f.tooth), []).append(f)
    by_tooth = {k: v for k, v in by_tooth.items() if not all(f.is_null for f in v)}
    if slices is not None:
        slices = check_integer("slices", slices, minimum=1)

    def own(v):  # a tooth's own slice count: the slice model only where a crack varies
        if slices is not None:
            return slices
        return DEFAULT_SLICES if any(isinstance(f, Crack) and not f.is_null
                                     and f.varies_across_face for f in v) else 1
    teeth = {k: _faulty_tooth(getattr(pair, k[0]), tuple(v), own(v)) for k, v in by_tooth.items()}
    used = max((ft.slices for ft in teeth.values()), default=slices or 1)
    return faults, teeth, used if slices is None else slices


def _pair_teeth(which: dict, slices):
    """The faulty teeth of one tooth pair on one slice count: the given ``slices``, or (None,
    automatic) the larger of the two teeth's own (a tooth pair is sliced as one). So a tooth
    whose mate is healthy or uniformly faulty keeps one slice, whatever other teeth carry: a
    crack varying across the face elsewhere on the gears does not change a spall's stiffness
    (a partial-width spall in independent slices loses more stiffness than in the one-slice
    model with its torsion term, docs/faults.md). Both teeth get the strips per slice that
    the pair's faults together need."""
    present = [ft for ft in which.values() if ft is not None]
    S = slices if slices is not None else max(ft.slices for ft in present)
    # both teeth resolve the face as finely as either's faults need: a spall on one tooth
    # moves the load (and the torsion arm) on its mate too
    m = FaultyTooth.strips_needed([f for ft in present for f in ft.faults], S)
    return {k: (ft if ft is None or (ft.slices, ft.strips_per_slice) == (S, m)
                else _faulty_tooth(ft.gear, ft.faults, S, m))
            for k, ft in which.items()}, S


_FAULTY_TOOTH_CACHE: "dict" = {}
_VALIDATED: "dict" = {}  # fault key -> the warnings its validation gave


def _fault_key(f):
    values = []
    for field in dataclasses.fields(f):
        v = getattr(f, field.name)
        values.append((v.shape, v.tobytes()) if isinstance(v, np.ndarray) else v)
    return (type(f).__name__, tuple(values))


def _faulty_tooth(gear, faults, slices, strips=None):
    """A FaultyTooth, reused across calls (its fixed quadrature panels are cached inside it);
    ``strips`` per slice, by default what its own faults need."""
    strips = FaultyTooth.strips_needed(faults, slices) if strips is None else int(strips)
    key = (gear, tuple(_fault_key(f) for f in faults), slices, strips)
    tooth = _FAULTY_TOOTH_CACHE.get(key)
    if tooth is None:
        if len(_FAULTY_TOOTH_CACHE) > 256:
            _FAULTY_TOOTH_CACHE.clear()
        tooth = FaultyTooth(gear, faults, slices, strips)
        _FAULTY_TOOTH_CACHE[key] = tooth
    return tooth


def _coupling(pair: GearPair, roll_p, roll_g, in_contact, body):
    """Body coupling compliance C_ij between pair slots (m/N), shape (..., K, K)."""
    K = in_contact.shape[-1]
    out = np.zeros(in_contact.shape + (K,))
    models = {"pinion": body_model(pair.pinion, body), "gear": body_model(pair.gear, body)}
    for i in range(K):
        for j in range(K):
            if i == j:
                continue
            both = in_contact[..., i] & in_contact[..., j]
            if not np.any(both):
                continue
            # Pinion: x along the tangential load = against pinion rotation; the tooth of slot k
            # entered k cycles earlier, so it has rotated k pitches further: x = -k pitches.
            # Driven gear: the tangential load is along gear rotation: x = +k pitches.
            c = (models["pinion"].coupling_compliance(roll_p[..., i], roll_p[..., j], j - i)
                 + models["gear"].coupling_compliance(roll_g[..., i], roll_g[..., j], i - j))
            out[..., i, j] = np.where(both, c, 0.0)
    return out


def _solve_linear(C, active):
    """Pair forces per unit approach x = C^-1 1 on the active pairs (batched)."""
    K = C.shape[-1]
    eye = np.eye(K, dtype=bool)
    mask2 = active[..., :, None] & active[..., None, :]
    A = np.where(mask2, C, np.where(eye, 1.0, 0.0))
    rhs = active.astype(float)
    return np.linalg.solve(A, rhs[..., None])[..., 0] * active


def _solve_load_dependent(pair, C, active, total_force, width_share=None, iterations=50):
    """Pair forces and approach for the Palmgren Hertz law, by Newton's method (batched).

    ``width_share`` (n, K): the share of the face width in contact on each pair (a spall
    under the contact line shortens it), 1 where None."""
    carrying = active.any(axis=-1)
    if not carrying.all():  # no pair carries load (spalls over the whole contact line):
        forces = np.zeros(active.shape)           # no approach resists it, the stiffness is 0
        delta = np.full(active.shape[0], np.inf)
        if carrying.any():
            forces[carrying], delta[carrying] = _solve_load_dependent(
                pair, C[carrying], active[carrying], total_force,
                None if width_share is None else width_share[carrying], iterations)
        return forces, delta
    K = C.shape[-1]
    n = active.shape[0]
    share = np.ones(active.shape) if width_share is None else np.where(active, width_share, 1.0)
    x = _solve_linear(C + np.eye(K) / hertz_stiffness_constant(pair)
                      / np.maximum(share, 1e-12)[..., None], active)
    forces = total_force * x / x.sum(axis=-1, keepdims=True)
    delta = total_force / x.sum(axis=-1)
    eye = np.eye(K)
    for _ in range(iterations):
        dh, slope = hertz_deflection(pair, np.where(active, forces, 1.0), share)
        resid = np.einsum("nij,nj->ni", C, forces) + dh - delta[:, None]
        resid = np.where(active, resid, forces)
        r_total = forces.sum(axis=-1) - total_force
        J = np.zeros((n, K + 1, K + 1))
        J[:, :K, :K] = np.where(active[:, :, None] & active[:, None, :],
                                C + eye * slope[:, :, None], eye)
        J[:, :K, K] = np.where(active, -1.0, 0.0)
        J[:, K, :K] = 1.0
        r = np.concatenate([resid, r_total[:, None]], axis=1)
        step = np.linalg.solve(J, r[..., None])[..., 0]
        forces = np.where(active, np.maximum(forces - step[:, :K], 1e-12 * total_force), 0.0)
        delta = delta - step[:, K]
        if np.max(np.abs(step[:, K]) / np.abs(delta)) < 1e-13:
            break
    return forces, delta


def fault_period_cycles(pair: GearPair, faulty_members) -> int:
    """Mesh cycles after which the TVMS repeats, given the members that carry faults."""
    members = set(faulty_members)
    if members == {"pinion"}:
        return pair.pinion.teeth
    if members == {"gear"}:
        return pair.gear.teeth
    if members:
        return pair.hunting_mesh_cycles
    return 1


def mesh_stiffness(pair: GearPair, faults: Sequence = (), body: str = "improved",
                   hertz: str = "constant", torque: float | None = None,
                   points_per_mesh: int = 100, revolutions: float | None = None,
                   angles=None, quadrature_nodes: int = 24, slices: int | None = None
                   ) -> MeshStiffness:
    """Time-varying mesh stiffness of ``pair`` along the line of action (N/m).

    Parameters
    ----------
    pair : GearPair
    faults : sequence
        :class:`~gearsim.Crack` and :class:`~gearsim.Spall` objects (or mappings with a ``type``
        key, as in a YAML fault file) on any teeth of either gear.
    body : {"improved", "classic", "halfplane"}
        Gear-body model, see :mod:`gearsim.body`: Xie et al. (2018) with the coupling between
        teeth in contact (the thesis's), Sainsot et al. (2004) without coupling, or the
        closed-form half-plane coupling. Outside a fit's range a ValidityWarning names it; a body
        compliance more than 100 times the tooth's is a ParameterError.
    hertz : {"constant", "load_dependent"}
        Hertzian contact law, see :mod:`gearsim.hertz`. ``"load_dependent"`` needs ``torque``.
    torque : float, optional
        Pinion torque (N·m), the load of the load-dependent Hertz law. With the constant law it
        decides whether a very shallow spall (shallower than the Hertzian approach under
        this load) still carries contact, and it sets the contact band at a spall's edges:
        the band of Hertzian half-width b (:func:`contact_band`, the pair's share of this
        load) takes the load off over its passage across an edge; without a torque the
        contact is a line and the edge a step.
    points_per_mesh : int
        Angles per mesh cycle on the default grid.
    revolutions : float, optional
        Pinion revolutions to cover. Default: the repeat period, one mesh cycle for a healthy
        pair, one revolution of the faulty gear, or the hunting period lcm(z_p, z_g) mesh cycles
        when both gears carry faults.
    angles : array_like, optional
        Pinion angles (rad) at which to evaluate, instead of the grid.
    quadrature_nodes : int
        Gauss nodes (per segment) of the tooth energy integrals.
    slices : int, optional
        Slices across the face width of faulty tooth pairs. Default: 40 for a pair where a
        tooth has a crack that varies across the width, 1 for the other faulty pairs (so a
        fault's stiffness does not depend on the faults of teeth it does not mesh with).

    Returns
    -------
    MeshStiffness

    Examples
    --------
    >>> import gearsim
    >>> pair = gearsim.preset("seed_dynamics")
    >>> healthy = gearsim.mesh_stiffness(pair, revolutions=1)
    >>> cracked = gearsim.mesh_stiffness(pair, faults=[gearsim.Crack("pinion", 0, depth=1e-3)])
    >>> bool(cracked.stiffness.min() < healthy.stiffness.min())
    True
    """
    check_choice("body", body, BODY_MODELS)
    check_choice("hertz", hertz, HERTZ_LAWS)
    for member in {pair.pinion, pair.gear}:
        for message in range_warnings(member, body):
            warnings.warn(message, ValidityWarning, stacklevel=2)
    requested = slices
    faults, teeth, slices = _prepare_faults(pair, faults, slices)
    if hertz == "load_dependent" and torque is None:
        raise ParameterError("torque (pinion torque, N·m) is required for "
                             "hertz='load_dependent'")
    # a spall shallower than the Hertzian approach of one pair under the whole load still
    # touches the mating flank (Palmgren approach); without a load any depth opens the contact
    contact_gap = 0.0
    if torque is not None:
        torque = check_positive("torque", torque)
        contact_gap = float(hertz_deflection(pair, torque / pair.pinion.base_radius)[0])
    points_per_mesh = check_integer("points_per_mesh", points_per_mesh, minimum=4)
    quadrature_nodes = check_integer("quadrature_nodes", quadrature_nodes, minimum=2)
    if angles is None:
        if revolutions is None:
            n = points_per_mesh * fault_period_cycles(pair, {f.member for f in faults})
        else:
            revolutions = check_positive("revolutions", revolutions)
            n = max(1, int(round(revolutions * pair.pinion.teeth * points_per_mesh)))
        angles = np.arange(n) * (pair.mesh_angle / points_per_mesh)
    else:
        try:
            angles = np.asarray(angles, dtype=float).ravel()
        except (TypeError, ValueError):
            raise ParameterError(f"angles must be an array of pinion angles (rad), got "
                                 f"{angles!r}") from None
        if angles.size == 0 or not np.all(np.isfinite(angles)):
            raise ParameterError("angles must be a non-empty array of finite pinion angles (rad)")

    geo = mesh_positions(pair, angles)
    active = geo["in_contact"].copy()
    position = np.where(active, geo["position"], pair.start_of_contact)
    cycle = geo["cycle"]
    pinion_tooth = np.mod(cycle, pair.pinion.teeth)
    gear_tooth = np.mod(cycle, pair.gear.teeth)

    # a healthy pair's compliance depends only on the contact position: evaluate each distinct
    # position once (a grid of n angles has only points_per_mesh distinct positions)
    comps, roll_p, roll_g = _evaluate_unique(
        position, pair.base_pitch,
        lambda pos: _pair_compliances(pair, pos, body, quadrature_nodes))

    # pairs with a faulty tooth: only those contacts are computed anew, once per distinct
    # (faulty teeth, position)
    width_share = np.ones(active.shape)  # of the face width in contact, per pair
    if teeth:
        key_p = np.full(active.shape, -1)
        key_g = np.full(active.shape, -1)
        for (member, tooth) in teeth:
            if member == "pinion":
                key_p[pinion_tooth == tooth] = tooth
            else:
                key_g[gear_tooth == tooth] = tooth
        faulty = active & ((key_p >= 0) | (key_g >= 0))
        for kp, kg in sorted(set(zip(key_p[faulty].tolist(), key_g[faulty].tolist()))):
            sel = faulty & (key_p == kp) & (key_g == kg)
            which, pair_slices = _pair_teeth(
                {"pinion": teeth.get(("pinion", kp)), "gear": teeth.get(("gear", kg))},
                requested)
            spalled = any(ft is not None and ft.spalls for ft in which.values())
            (fc, stiff, in_contact), _, _ = _evaluate_unique(
                position[sel], pair.base_pitch,
                lambda pos: (_faulty_pair_compliances(
                    pair, which, pos, body, quadrature_nodes, pair_slices, contact_gap,
                    contact_band(pair, pos, torque, body)
                    if torque is not None and spalled else None),
                    None, None))
            for c in COMPONENTS:
                comps[c][sel] = fc[c]
            width_share[sel] = in_contact
            lost = np.zeros(active.shape, dtype=bool)
            lost[sel] = stiff <= 0  # a spall over the whole contact line: no load carried
            active &= ~lost

    for c in COMPONENTS:
        comps[c] = np.where(active, comps[c], np.nan)
    own = sum(np.where(active, comps[c], 0.0) for c in COMPONENTS)
    K = pair.max_pairs
    if body_model(pair.pinion, body).coupled and K > 1:
        coupling = _coupling(pair, roll_p, roll_g, active, body)
    else:
        coupling = np.zeros(active.shape + (K,))
    C = coupling + own[..., None] * np.eye(K)

    if hertz == "constant":
        x = _solve_linear(C, active)
        stiffness = x.sum(axis=-1)
        share = np.divide(x, stiffness[:, None], out=np.zeros_like(x),
                          where=stiffness[:, None] > 0)
    else:
        C_structure = C - np.eye(K) * np.where(active, comps["hertz"], 0.0)[..., None]
        total_force = torque / pair.pinion.base_radius
        forces, delta = _solve_load_dependent(pair, C_structure, active, total_force,
                                              width_share)
        stiffness = total_force / delta
        share = forces / total_force
        comps["hertz"] = np.where(active, hertz_deflection(
            pair, np.where(active, forces, 1.0), np.where(active, width_share, 1.0))[0]
            / np.where(active, forces, 1.0), np.nan)
    return MeshStiffness(
        pair=pair, angle=angles, stiffness=stiffness, pair_stiffness=share * stiffness[:, None],
        load_sharing=share, in_contact=active,
        contact_position=np.where(active, geo["position"], np.nan),
        pinion_tooth=np.where(active, pinion_tooth, -1),
        gear_tooth=np.where(active, gear_tooth, -1),
        components={**comps, "coupling": coupling}, body=body, hertz=hertz, torque=torque,
        faults=faults, slices=slices)


def _evaluate_unique(position, base_pitch, fn):
    """Call ``fn`` on the distinct values of ``position`` and scatter the results back.

    Keys at 1e-12 of a base pitch absorb the rounding of the angle-to-position conversion.
    ``fn`` returns (dict or tuple of arrays, roll_p, roll_g); None entries pass through.
    """
    keys = np.round(position / base_pitch * 1e12).astype(np.int64)
    _, first, inverse = np.unique(keys.ravel(), return_index=True, return_inverse=True)
    inverse = inverse.reshape(position.shape)
    values, roll_p, roll_g = fn(position.ravel()[first])

    def scatter(v):
        if v is None:
            return None
        if isinstance(v, dict):
            return {k: a[inverse] for k, a in v.items()}
        if isinstance(v, tuple):
            return tuple(scatter(a) for a in v)
        return v[inverse]
    return scatter(values), scatter(roll_p), scatter(roll_g)
