import math

import numpy as np
import pytest

import gearsim
from gearsim import Crack, FaultWarning, ParameterError, Spall
from gearsim.faults import fault_from_dict
from gearsim.fault_placement import flank_height

PPM = 30  # points per mesh cycle: enough for the comparisons below, fast


@pytest.fixture(scope="module")
def pair():
    return gearsim.preset("seed_dynamics")


def tvms(pair, faults, **kw):
    kw.setdefault("points_per_mesh", PPM)
    return gearsim.mesh_stiffness(pair, faults=faults, **kw)


def healthy_like(pair, result, **kw):
    return gearsim.mesh_stiffness(pair, angles=result.angle, **kw).stiffness


def spall(pair, tooth=0, member="pinion", **kw):
    g = getattr(pair, member)
    base = dict(center=g.pitch_radius, length=2e-3, width=6e-3, depth=0.5e-3, offset=0.0)
    base.update(kw)
    return Spall(member, tooth, **base)


def reduction(pair, faults, **kw):
    """Mean (over the angles where a faulty tooth meshes) and max relative stiffness loss."""
    r = tvms(pair, faults, **kw)
    h = healthy_like(pair, r, body=kw.get("body", "improved"))
    d = (h - r.stiffness) / h
    mask = np.zeros(d.size, dtype=bool)
    for f in r.faults:
        t = r.pinion_tooth if f.member == "pinion" else r.gear_tooth
        mask |= np.any(t == f.tooth, axis=1)
    return d[mask].mean(), d.max(), r


# ------------------------------------------------------------------------ limits
@pytest.mark.parametrize("fault", [
    Crack("pinion", 0, depth=0.0),
    Crack("pinion", 0, depth=1e-3, length=0.0),
    Spall("pinion", 0, center=0.039, length=0.0, width=5e-3, depth=1e-3),
    Spall("pinion", 0, center=0.039, length=2e-3, width=5e-3, depth=0.0),
])
def test_zero_size_faults_give_exactly_the_healthy_stiffness(pair, fault):
    r = tvms(pair, [fault])
    assert np.array_equal(r.stiffness, healthy_like(pair, r))


def test_vanishing_faults_approach_the_healthy_stiffness(pair):
    for fault in (Crack("pinion", 0, depth=1e-8), spall(pair, width=1e-7),
                  spall(pair, length=1e-7), Crack("pinion", 0, depth=1e-8, front="parabolic")):
        r = tvms(pair, [fault])
        assert np.max(np.abs(r.stiffness / healthy_like(pair, r) - 1)) < 2e-5


def test_shallow_spall_keeps_contact_under_load(pair):
    # A spall shallower than the Hertzian approach under the load still touches the mating
    # flank; without a load (torque=None) any depth opens the contact over the spall.
    shallow = spall(pair, depth=1e-8)
    loaded = tvms(pair, [shallow], torque=30.0)
    assert np.max(np.abs(loaded.stiffness / healthy_like(pair, loaded) - 1)) < 2e-5
    unloaded = tvms(pair, [shallow])
    assert unloaded.stiffness.min() < 0.99 * healthy_like(pair, unloaded).min()
    # a deep spall: the load only sets the contact band at its edges (away from them, as
    # without a load)
    deep = spall(pair, depth=0.5e-3)
    with_load, line = tvms(pair, [deep], torque=30.0), tvms(pair, [deep])
    edge = np.abs(line.stiffness - with_load.stiffness) > 1e-12 * line.stiffness
    assert 0 < edge.mean() < 0.05
    assert np.allclose(with_load.stiffness[~edge], line.stiffness[~edge], rtol=1e-12)


@pytest.mark.parametrize("make", [
    lambda p, s: Crack("pinion", 0, depth=s * 3e-3),
    lambda p, s: Crack("pinion", 0, depth=s * 3e-3, front="parabolic"),
    lambda p, s: spall(p, length=s * 4e-3),
    lambda p, s: spall(p, width=s * 12e-3),
    lambda p, s: spall(p, depth=s * 1.5e-3),
])
def test_stiffness_falls_monotonically_with_fault_size(pair, make):
    sizes = (0.1, 0.3, 0.6, 1.0)
    runs = [tvms(pair, [make(pair, s)]) for s in sizes]
    means = [r.stiffness.mean() for r in runs]
    assert all(b < a for a, b in zip(means, means[1:]))
    for a, b in zip(runs, runs[1:]):
        assert np.all(b.stiffness <= a.stiffness * (1 + 1e-12))


def test_uniform_crack_is_the_same_in_the_slice_model(pair):
    crack = Crack("pinion", 0, depth=1.5e-3)
    plain = tvms(pair, [crack])
    assert plain.slices == 1
    for faults in ([crack], [Crack("pinion", 0, depth=1.5e-3, depths=(1.5e-3,) * 8)]):
        sliced = tvms(pair, faults, slices=16)
        assert sliced.slices == 16
        assert np.allclose(sliced.stiffness, plain.stiffness, rtol=1e-10)


def test_a_fault_does_not_change_with_the_faults_of_teeth_it_does_not_mesh_with(pair):
    # a crack varying across the face slices its own tooth pairs only: an off-centre spall on
    # the pinion keeps its one-slice stiffness wherever its tooth meets a healthy gear tooth
    from gearsim.mesh import DEFAULT_SLICES
    spall = Spall("pinion", 0, center=pair.pinion.pitch_radius, length=2e-3, width=8e-3,
                  depth=4e-4, offset=6e-3)
    crack = Crack("gear", 10, depth=5e-4, length=5e-3)  # partial length: varies across
    alone, both = tvms(pair, [spall]), tvms(pair, [spall, crack])
    assert alone.slices == 1 and both.slices == DEFAULT_SLICES
    period = pair.pinion.teeth * pair.gear.teeth // np.gcd(pair.pinion.teeth, pair.gear.teeth)
    full = tvms(pair, [spall], revolutions=period / pair.pinion.teeth)
    meshes_crack = np.any(both.gear_tooth == 10, axis=1)
    assert meshes_crack.any() and (~meshes_crack).any()
    k_alone = full.stiffness[:both.stiffness.size]
    assert np.array_equal(both.stiffness[~meshes_crack], k_alone[~meshes_crack])
    assert not np.allclose(both.stiffness[meshes_crack], k_alone[meshes_crack])


def test_slice_count_converges(pair):
    crack = Crack("pinion", 0, depth=2e-3, length=15e-3, front="parabolic")
    ref = tvms(pair, [crack], slices=160).stiffness
    # every slice count resolves the crack's front in 40 strips or more (STRIPS_WITH_CRACK):
    # what is left is the slices' independence (3.3e-3 in one slice, 1.8e-4 in 5), then the
    # strips' resolution (below 1e-4 from 10 slices on: 4.3e-5, 3.9e-6, 1.3e-5)
    errors = [np.max(np.abs(tvms(pair, [crack], slices=n).stiffness / ref - 1))
              for n in (1, 2, 5, 10, 20, 40)]
    assert all(b < a for a, b in zip(errors[:4], errors[1:4]))
    assert errors[0] < 5e-3 and max(errors[3:]) < 1e-4


def test_a_crack_over_part_of_a_slice_still_weakens_it(pair):
    # a half-face crack: its depth is read at each strip's centre and each slice holds enough
    # strips, so one slice (the tooth as one plate) or a few give nearly what 40 do (one slice
    # read the depth at the face's centre, outside the crack: no effect at all)
    L = pair.pinion.face_width
    crack = Crack("pinion", 0, depth=1.5e-3, length=0.5 * L)
    ref = tvms(pair, [crack], slices=40).stiffness
    h = healthy_like(pair, tvms(pair, [crack], slices=40))
    assert ref.min() / h.max() < 0.7
    for n in (1, 2, 3):
        assert np.max(np.abs(tvms(pair, [crack], slices=n).stiffness / ref - 1)) < 5e-3


def test_crack_into_the_body_lowers_the_body_stiffness(pair):
    # a root crack (mouth on the fillet) whose tip passes the tooth centreline
    from gearsim.fault_placement import _crack_mouth
    g = pair.pinion
    _, h_m = _crack_mouth(g, Crack("pinion", 0, depth=1e-3))
    shallow = Crack("pinion", 0, depth=0.9 * h_m / math.sin(math.radians(45)))
    deep = Crack("pinion", 0, depth=1.25 * h_m / math.sin(math.radians(45)))
    r_s, r_d = tvms(pair, [shallow]), tvms(pair, [deep])
    healthy = healthy_like(pair, r_s)
    i = np.argmax(r_s.pinion_tooth[:, 0] == 0)
    h_body = gearsim.mesh_stiffness(pair, angles=r_s.angle[[i]]).components["pinion_body"][0, 0]
    assert r_s.components["pinion_body"][i, 0] == pytest.approx(h_body, rel=1e-12)
    # the root thickness S_f left: (h_root + h_q) / h_root, h_q = h_m - q sin(45°) = -h_m / 4
    from gearsim.body import body_model
    factor = 1.0 - 0.25 * h_m / g.root_half_thickness
    roll = r_s.contact_position[i, 0] / g.base_radius
    assert r_d.components["pinion_body"][i, 0] == pytest.approx(
        float(body_model(g, "improved").self_compliance(roll, root_factor=factor)), rel=1e-12)
    assert r_d.components["pinion_body"][i, 0] > 1.05 * h_body
    assert np.all(r_d.stiffness <= r_s.stiffness) and r_d.stiffness.min() < healthy.min()


# ------------------------------------------------------------- thesis findings
def test_faults_never_in_contact_together_act_independently(pair):
    # pinion teeth 0 and 10 never mesh at the same time: the losses add pointwise
    a, b = Crack("pinion", 0, depth=1.5e-3), spall(pair, tooth=10, offset=3e-3)
    for body in ("classic", "improved"):
        both = tvms(pair, [a, b], body=body)
        h = healthy_like(pair, both, body=body)
        da = h - tvms(pair, [a], body=body).stiffness
        db = h - tvms(pair, [b], body=body).stiffness
        assert np.allclose(h - both.stiffness, da + db, rtol=0, atol=1e-9 * h.max())


def test_adjacent_faulty_teeth_lower_double_contact_more(pair):
    a, b = Crack("pinion", 0, depth=1e-3), Crack("pinion", 1, depth=1e-3)
    both, ra, rb = tvms(pair, [a, b]), tvms(pair, [a]), tvms(pair, [b])
    together = np.all(np.sort(both.pinion_tooth, axis=1) == [0, 1], axis=1)
    assert together.any()
    assert np.all(both.stiffness[together] < ra.stiffness[together])
    assert np.all(both.stiffness[together] < rb.stiffness[together])


def test_crack_far_from_the_root_matters_less(pair):
    losses = [reduction(pair, [Crack("pinion", 0, depth=1e-3, start=s)])[0]
              for s in (0.0, 1e-3, 2e-3, 4e-3)]
    assert all(b < a for a, b in zip(losses, losses[1:]))


def test_completely_overlapping_cracks_act_like_the_deeper(pair):
    deep = Crack("pinion", 0, depth=2e-3)
    both = tvms(pair, [Crack("pinion", 0, depth=1e-3), deep])
    # equal up to quadrature (the shallower crack's tip splits a panel)
    assert np.allclose(both.stiffness, tvms(pair, [deep]).stiffness, rtol=1e-7)


def test_partly_overlapping_cracks_count_the_overlap_once(pair):
    a = Crack("pinion", 0, depth=1.5e-3)
    b = Crack("pinion", 0, depth=1.5e-3, start=0.8e-3)
    ka, kb, kab = (tvms(pair, f).stiffness for f in ([a], [b], [a, b]))
    h = healthy_like(pair, tvms(pair, [a]))
    assert np.all(kab <= np.minimum(ka, kb) * (1 + 1e-12))
    assert (h - kab).sum() < ((h - ka) + (h - kb)).sum()


def test_spalls_on_one_side_lower_stiffness_more_than_on_opposite_sides(pair):
    same = [spall(pair, offset=4e-3, width=3e-3), spall(pair, offset=8e-3, width=3e-3)]
    opposite = [spall(pair, offset=-4e-3, width=3e-3), spall(pair, offset=8e-3, width=3e-3)]
    assert reduction(pair, same)[0] > reduction(pair, opposite)[0]


def test_off_centre_spall_adds_torsion(pair):
    centred, off = tvms(pair, [spall(pair)]), tvms(pair, [spall(pair, offset=8e-3)])
    assert np.nanmax(centred.components["pinion_torsion"]) < 1e-20
    assert np.nanmax(off.components["pinion_torsion"]) > 0
    assert off.stiffness.min() < centred.stiffness.min()


def test_crack_and_spall_on_one_tooth_lower_more_than_on_adjacent_teeth(pair):
    crack = Crack("pinion", 0, depth=1.5e-3)
    same = reduction(pair, [crack, spall(pair, tooth=0)])
    adjacent = reduction(pair, [crack, spall(pair, tooth=1)])
    assert same[0] > adjacent[0] and same[1] > adjacent[1]


def test_order_of_crack_and_spall_along_the_profile(pair):
    # Two positions on the flank, low and high. The thesis says crack-before-spall (crack lower)
    # reduces more. In this model the crack shadows the material above it, which then includes
    # the spall's region: the losses overlap and the combined loss is *smaller*. See
    # docs/faults.md ("order of crack and spall").
    g = pair.pinion
    r_lo, r_hi = 38.0e-3, 40.5e-3
    y = lambda r: float(flank_height(g, r)) - g.root_axial_position  # noqa: E731
    crack_first = [Crack("pinion", 0, depth=1e-3, start=y(r_lo), mouth="root"),
                   spall(pair, center=r_hi, length=1.5e-3)]
    spall_first = [spall(pair, center=r_lo, length=1.5e-3),
                   Crack("pinion", 0, depth=1e-3, start=y(r_hi), mouth="root")]
    assert reduction(pair, spall_first)[0] > reduction(pair, crack_first)[0]


# ---------------------------------------------------------------- indexing
def test_repeat_period_follows_the_faulty_gears(pair):
    z1, z2 = pair.pinion.teeth, pair.gear.teeth
    assert tvms(pair, [Crack("pinion", 3, depth=1e-3)]).stiffness.size == z1 * PPM
    assert tvms(pair, [Crack("gear", 3, depth=1e-3)]).stiffness.size == z2 * PPM
    r = tvms(pair, [Crack("pinion", 3, depth=1e-3), Crack("gear", 7, depth=1e-3)],
             points_per_mesh=4)
    assert r.stiffness.size == z1 * z2 * 4


def test_cracks_on_pinion_and_gear_meet_once_per_hunting_period(pair):
    r = tvms(pair, [Crack("pinion", 3, depth=1.5e-3), Crack("gear", 7, depth=1.5e-3)],
             points_per_mesh=4)
    h = healthy_like(pair, r)
    meet = np.any((r.pinion_tooth == 3) & (r.gear_tooth == 7), axis=1)
    cycles_meeting = np.unique(np.floor(r.angle[meet] / pair.mesh_angle + 1e-9))
    # the pair (3, 7) is in contact during the single mesh cycle c with c = 3 mod 26, 7 mod 31
    c = next(c for c in range(26 * 31) if c % 26 == 3 and c % 31 == 7)
    assert c in cycles_meeting
    assert np.all(r.stiffness[meet] < h[meet])
    affected = np.any((r.pinion_tooth == 3) | (r.gear_tooth == 7), axis=1)
    assert np.allclose(r.stiffness[~affected], h[~affected], rtol=1e-12)


# --------------------------------------------------------------- bad input
@pytest.mark.parametrize("fault, words", [
    (Crack("pinion", 0, depth=6e-3), "crack depth must be <"),
    (Crack("pinion", 30, depth=1e-3), "tooth must be < 26"),
    (Crack("gear", 31, depth=1e-3), "tooth must be < 31"),
    (Crack("pinion", 0, depth=1e-3, length=30e-3), "crack length must be <= face_width"),
    (Crack("pinion", 0, depth=1e-3, start=20e-3), "crack start must be <"),
    (Spall("pinion", 0, center=0.039, length=2e-3, width=30e-3, depth=1e-3),
     "spall width must be <= face_width"),
    (Spall("pinion", 0, center=0.039, length=2e-3, width=6e-3, depth=1e-3, offset=11e-3),
     "spall offset must keep the spall on the face"),
    (Spall("pinion", 0, center=0.050, length=2e-3, width=6e-3, depth=1e-3),
     "spall center must lie on the flank"),
    (Spall("pinion", 0, center=0.0415, length=4e-3, width=6e-3, depth=1e-3),
     "spall length must keep it on the tooth"),
    (Spall("pinion", 0, center=0.039, length=2e-3, width=6e-3, depth=6e-3),
     "spall depth must be <"),
])
def test_bad_faults_are_clear_errors(pair, fault, words):
    with pytest.raises(ParameterError, match=words) as info:
        tvms(pair, [fault])
    assert "faults[0]" in str(info.value)


@pytest.mark.parametrize("kwargs, words", [
    (dict(type="crack", member="wheel", tooth=0, depth=1e-3), "member must be one of"),
    (dict(type="crack", member="pinion", tooth=-1, depth=1e-3), "tooth must be an integer >= 0"),
    (dict(type="crack", member="pinion", tooth=0, depth=-1e-3), "depth must be >= 0"),
    (dict(type="crack", member="pinion", tooth=0, depht=1e-3), "unknown crack field"),
    (dict(type="spall", member="pinion", tooth=0, center=0.039, length=-1e-3, width=1e-3,
          depth=1e-4), "length must be >= 0"),
    (dict(type="pit", member="pinion", tooth=0), "fault type must be"),
    (dict(type="crack", member="pinion", tooth=0, depth=1e-3, front="square"),
     "front must be one of"),
])
def test_bad_fault_fields_are_named(kwargs, words):
    with pytest.raises(ParameterError, match=words):
        fault_from_dict(kwargs)


def test_fault_from_dict_reads_degrees():
    c = fault_from_dict({"type": "crack", "member": "gear", "tooth": 2, "depth": 1e-3,
                         "angle_deg": 30})
    assert c.angle == pytest.approx(math.radians(30))


def test_spall_outside_the_active_profile_warns(pair):
    g = pair.pinion
    low = 0.5 * (g.base_radius + g.root_radius)  # below the start of active profile
    with pytest.warns(FaultWarning, match="outside the active profile"):
        r = tvms(pair, [Spall("pinion", 0, center=low, length=0.3e-3, width=4e-3,
                              depth=0.2e-3)])
    assert np.all(r.stiffness <= healthy_like(pair, r) * (1 + 1e-12))
    with pytest.warns(FaultWarning, match="outside the active profile"):  # every call warns
        tvms(pair, [Spall("pinion", 0, center=low, length=0.3e-3, width=4e-3, depth=0.2e-3)])


def test_shapes_elliptical_rotated_and_depth_map(pair):
    rect = tvms(pair, [spall(pair, length=3e-3, width=6e-3)]).stiffness
    ell = tvms(pair, [spall(pair, length=3e-3, width=6e-3, shape="elliptical")]).stiffness
    h = healthy_like(pair, tvms(pair, [spall(pair)]))
    # an ellipse removes pi/4 of its bounding rectangle: between healthy and rectangle
    assert np.all(ell >= rect * (1 - 1e-12)) and np.all(ell <= h * (1 + 1e-12))
    assert ell.mean() < h.mean()
    ones = np.ones((6, 12))
    mapped = tvms(pair, [spall(pair, length=3e-3, width=6e-3, shape=ones)]).stiffness
    assert np.allclose(mapped, rect, rtol=2e-3)
    rotated = tvms(pair, [spall(pair, length=3e-3, width=6e-3, angle=math.radians(30))])
    assert rotated.stiffness.mean() < h.mean()
    with pytest.raises(ParameterError, match="depth map values"):
        spall(pair, shape=2 * ones)


def test_more_bad_fault_fields_are_named():
    with pytest.raises(ParameterError, match="depth must be the largest of depths"):
        Crack("pinion", 0, depth=2e-3, depths=(0.5e-3, 1e-3))
    with pytest.raises(ParameterError, match="tooth must be an integer, got True"):
        Crack("pinion", True, depth=1e-3)
    with pytest.raises(ParameterError, match="depths must be a sequence"):
        Crack("pinion", 0, depth=1e-3, depths=1e-3)
    with pytest.raises(ParameterError, match="give angle \\(rad\\) or angle_deg"):
        fault_from_dict({"type": "crack", "member": "pinion", "tooth": 0, "depth": 1e-3,
                         "angle": 0.2, "angle_deg": 60})
    with pytest.raises(ParameterError, match="angle_deg must be a number of degrees"):
        fault_from_dict({"type": "crack", "member": "pinion", "tooth": 0, "depth": 1e-3,
                         "angle_deg": "abc"})
    # YAML 1.1 numeric text inside a list is read as numbers, as a scalar is
    c = fault_from_dict({"type": "crack", "member": "pinion", "tooth": 0,
                         "depths": ["5e-4", "1e-3"]})
    assert c.depths == (5e-4, 1e-3) and c.depth == 1e-3


def test_faults_and_angles_of_the_wrong_type_are_named():
    pair = gearsim.preset("seed_dynamics")
    for faults in (5, "crack", {"type": "crack"}):
        with pytest.raises(ParameterError, match="faults must be a list of faults"):
            gearsim.mesh_stiffness(pair, faults=faults)
    with pytest.raises(ParameterError, match="angles must be an array of pinion angles"):
        gearsim.mesh_stiffness(pair, angles="abc")
    with pytest.raises(ParameterError, match="preset must be one of"):
        gearsim.preset(["seed_dynamics"])
    with pytest.raises(ParameterError, match="Gear.replace: unknown field.*teth"):
        pair.pinion.replace(teth=3)
    with pytest.raises(ParameterError, match="GearPair.replace: unknown field"):
        pair.replace(pinon=pair.pinion)


def test_a_repeated_fault_warns_and_changes_nothing():
    pair = gearsim.preset("seed_dynamics")
    c = Crack("pinion", 0, depth=1e-3)
    once = gearsim.mesh_stiffness(pair, faults=[c], points_per_mesh=8)
    with pytest.warns(FaultWarning, match="repeats an earlier fault on the pinion tooth 0"):
        twice = gearsim.mesh_stiffness(pair, faults=[c, c], points_per_mesh=8)
    assert np.array_equal(once.stiffness, twice.stiffness)


@pytest.mark.parametrize("shift", [0.0, 0.1e-3, 0.37e-3])
def test_two_spalls_side_by_side_are_the_spall_they_make_together(pair, shift):
    # the halves of a spall, meeting at a strip edge or inside a strip, remove what the
    # whole does: their extents across the face are united, not the larger strip share taken
    r = pair.pinion.pitch_radius
    whole = Spall("pinion", 0, center=r, length=2e-3, width=6e-3, depth=3e-4, offset=shift)
    halves = [Spall("pinion", 0, center=r, length=2e-3, width=3e-3, depth=3e-4,
                    offset=shift + side * 1.5e-3) for side in (-1, 1)]
    a, b = tvms(pair, [whole]).stiffness, tvms(pair, halves).stiffness
    assert np.allclose(a, b, rtol=1e-12, atol=0)


def test_a_crack_running_out_through_the_flank_is_refused():
    # a crack must make a larger angle with the centreline than the flank where it starts:
    # at the fillet's 30° point a 10° crack runs through air at once; higher up, on the involute
    # (taper about 5°), a crack along the centreline leaves the tapering flank before its tip
    # (within crack_depth_limit, which only checks the far flank)
    p = gearsim.preset("seed_dynamics")
    with pytest.raises(ParameterError, match="which makes 30.0° with it at the mouth"):
        tvms(p, [Crack("pinion", 0, depth=1e-3, angle=math.radians(10.0))])
    tvms(p, [Crack("pinion", 0, depth=3e-3, angle=math.radians(35.0))])  # inside: accepted
    with pytest.raises(ParameterError, match="runs out through the loaded flank"):
        tvms(p, [Crack("pinion", 0, depth=3e-3, angle=0.0, start=2e-3, mouth="root")])
    tvms(p, [Crack("pinion", 0, depth=3e-3, angle=math.radians(20.0), start=2e-3,
                   mouth="root")])


def test_spalls_on_two_mating_teeth_take_the_contact_line_they_cover_together(pair):
    # pinion tooth 0 meets gear tooth 0; spalls over the front half of one and the back half
    # of the other leave no contact where both lie under the line (the stiffness falls to 0
    # in single contact), where the contact fractions' minimum kept half of the line (0.32 of
    # the healthy peak); over the same half they remove that half once
    L = pair.pinion.face_width
    rp, rg = pair.pinion.pitch_radius, pair.gear.pitch_radius

    def two(gear_offset):
        return [Spall("pinion", 0, center=rp, length=3e-3, width=0.5 * L, depth=5e-4,
                      offset=0.25 * L),
                Spall("gear", 0, center=rg, length=3e-3, width=0.5 * L, depth=5e-4,
                      offset=gear_offset)]

    opposite, same = tvms(pair, two(-0.25 * L)), tvms(pair, two(0.25 * L))
    peak = healthy_like(pair, same).max()
    assert opposite.stiffness.min() == 0.0
    assert 0.2 < same.stiffness.min() / peak < 0.5
    # it falls to 0 only in the single contact of those two teeth, mesh cycle 0 of the
    # hunting period's 806 (the pinion's tooth 0 enters contact at cycle 0)
    cycle = opposite.angle / pair.mesh_angle
    lost = opposite.stiffness == 0.0
    assert lost.any() and np.all((cycle[lost] > 0.0) & (cycle[lost] < 1.0))
    assert np.all(opposite.stiffness[cycle >= 1.7] > 0.2 * peak)


def test_the_load_dependent_hertz_law_loads_only_the_line_left_by_a_spall(pair):
    # a spall over half the face width under the contact line: the Palmgren approach of the
    # pair at its force is that of half the width, 2^0.8 times the whole width's (it was the
    # whole width's: the spall did not change the load-dependent Hertz term)
    from gearsim.hertz import PALMGREN_WIDTH_EXPONENT, hertz_deflection
    L = pair.pinion.face_width
    s = spall(pair, length=3e-3, width=0.5 * L, offset=0.25 * L)
    r = tvms(pair, [s], hertz="load_dependent", torque=30.0)
    single = (r.in_contact.sum(axis=1) == 1) & np.any(r.pinion_tooth == 0, axis=1)
    hertz = np.nanmax(np.where(r.in_contact, r.components["hertz"], np.nan), axis=1)
    i = np.flatnonzero(single)[np.argmax(hertz[single])]
    force = 30.0 / pair.pinion.base_radius       # one pair carries the whole load
    whole = hertz_deflection(pair, force)[0] / force
    assert hertz[i] / whole == pytest.approx(2.0 ** PALMGREN_WIDTH_EXPONENT, rel=2e-3)
    assert hertz_deflection(pair, force, 0.5)[0] / force == pytest.approx(
        whole * 2.0 ** PALMGREN_WIDTH_EXPONENT, rel=1e-12)
    # and the stiffness loss follows the constant law's (0.39 and 0.40 of the peak; without
    # the shortened line 0.43)
    constant = tvms(pair, [s])
    ratio_ld = r.stiffness.min() / healthy_like(pair, r, hertz="load_dependent",
                                                  torque=30.0).max()
    ratio_c = constant.stiffness.min() / healthy_like(pair, constant).max()
    assert abs(ratio_ld - ratio_c) < 0.02


def test_depth_maps_join_the_union_of_the_spalls_across_the_face(pair):
    # the two halves of a depth map, or half a map beside a rectangle, remove what the whole
    # map does (each strip took the larger of the two shares: 0.12 % off)
    r = pair.pinion.pitch_radius
    pattern = np.where(np.arange(12)[None, :] % 3 == 1, 0.5, 1.0) * np.ones((6, 1))
    whole = Spall("pinion", 0, center=r, length=2e-3, width=6e-3, depth=3e-4, shape=pattern,
                  offset=0.2e-3)
    halves = [Spall("pinion", 0, center=r, length=2e-3, width=3e-3, depth=3e-4,
                    shape=pattern[:, 6 * k:6 * k + 6], offset=0.2e-3 + (k - 0.5) * 3e-3)
              for k in (0, 1)]
    a, b = tvms(pair, [whole]).stiffness, tvms(pair, halves).stiffness
    assert np.allclose(a, b, rtol=1e-12, atol=0)
    full = Spall("pinion", 0, center=r, length=2e-3, width=6e-3, depth=3e-4,
                 shape=np.ones((6, 12)), offset=0.2e-3)
    mixed = [Spall("pinion", 0, center=r, length=2e-3, width=3e-3, depth=3e-4,
                   shape=np.ones((6, 6)), offset=0.2e-3 - 1.5e-3),
             Spall("pinion", 0, center=r, length=2e-3, width=3e-3, depth=3e-4,
                   offset=0.2e-3 + 1.5e-3)]
    assert np.allclose(tvms(pair, [full]).stiffness, tvms(pair, mixed).stiffness, rtol=1e-12,
                       atol=0)


def test_mating_spalls_meet_on_the_face_not_on_the_strip_index():
    # a 20 mm pinion against a 30 mm gear: strip k of one is not strip k of the other, so two
    # spalls at the same place across the face cover the line once (the share left is the
    # one spall's, 0.80; by strip index it was 0.783, off by more than the strips' resolution); a crack varying across the face on one
    # tooth (40 strips) and a spall on the other (32) no longer fail to broadcast; a cracked
    # tooth whose mate carries the spall measures its torsion arm to what is left of the line
    from gearsim.mesh import _faulty_pair_compliances, _faulty_tooth, _pair_teeth
    base = gearsim.preset("seed_validation")
    pair = base.replace(pinion=base.pinion.replace(face_width=0.02),
                        gear=base.gear.replace(face_width=0.03))
    rp, rg = pair.pinion.pitch_radius, pair.gear.pitch_radius
    pitch = np.array([pair.start_of_contact + 0.5 * pair.path_of_contact])

    def share(faults_p, faults_g, slices=1):
        teeth = {"pinion": _faulty_tooth(pair.pinion, tuple(faults_p), slices) if faults_p
                 else None,
                 "gear": _faulty_tooth(pair.gear, tuple(faults_g), slices) if faults_g
                 else None}
        which, s = _pair_teeth(teeth, slices)
        comps, k, contact = _faulty_pair_compliances(pair, which, pitch, "improved", 24, s)
        return comps, float(contact[0])

    sp_p = Spall("pinion", 0, center=rp, length=3e-3, width=4e-3, depth=5e-4, offset=2e-3)
    sp_g = Spall("gear", 0, center=rg, length=3e-3, width=4e-3, depth=5e-4, offset=2e-3)
    _, alone = share([sp_p], [])
    _, both = share([sp_p], [sp_g])
    # (within the strips' resolution: a spall edge inside a strip of one face is spread over
    # that strip when mapped onto the other's, here 0.796)
    assert alone == pytest.approx(0.80, abs=1e-9) and both == pytest.approx(alone, abs=0.006)
    crack = Crack("pinion", 0, depth=1e-3, front="linear")
    share([sp_p, crack], [sp_g], slices=16)            # 40 and 32 strips: no error
    cracked_gear = Crack("gear", 0, depth=1e-3)
    comps, _ = share([sp_p], [cracked_gear])
    assert comps["gear_torsion"][0] > 0                 # was 0: its arm to the full line


def test_crack_mouth_variants_on_the_true_fillet(pair):
    # "fillet" (default): the fillet point with a 30° tangent (ISO 6336-3); "root": the root
    # chord; "base": the flank point on the base circle. The mouth lies on the generated flank.
    from gearsim.fault_placement import _crack_mouth, mouth_height
    g = pair.pinion
    prof = g.profile
    y30 = mouth_height(g, "fillet")
    assert mouth_height(g, "root") == pytest.approx(prof.root_height, rel=1e-15)
    assert prof.root_height < y30 < prof.form_height
    assert mouth_height(g, "base") == pytest.approx(float(prof.height_at_radius(g.base_radius)))
    for mouth in ("fillet", "base"):
        y_m, h_m = _crack_mouth(g, Crack("pinion", 0, depth=1e-3, mouth=mouth))
        assert y_m < prof.form_height  # a root crack: on the fillet for this gear
        X, Y = prof.fillet_point(prof.fillet_gamma_at_height(y_m))
        assert (h_m, y_m) == pytest.approx((float(X), float(Y)), abs=1e-12)
    # the three are different cracks, each a loss
    losses = {m: reduction(pair, [Crack("pinion", 0, depth=1.5e-3, mouth=m,
                                        start=1e-3 if m == "root" else 0.0)])[1]
              for m in ("fillet", "root", "base")}
    assert all(v > 0 for v in losses.values()) and len(set(losses.values())) == 3
    # spelled out in a fault file
    from gearsim.faults import fault_from_dict
    assert fault_from_dict({"type": "crack", "member": "pinion", "tooth": 0, "depth": 1e-3,
                            "mouth": "base"}).mouth == "base"
    with pytest.raises(ParameterError, match="mouth must be one of"):
        Crack("pinion", 0, depth=1e-3, mouth="tip")
    # a gear whose base circle lies inside the body has no base-circle mouth
    big = gearsim.GearPair(pair.pinion.replace(teeth=60), pair.pinion.replace(teeth=60))
    with pytest.raises(ParameterError, match="crack mouth 'base' needs the base circle"):
        gearsim.mesh_stiffness(big, faults=[Crack("pinion", 0, depth=1e-3, mouth="base")],
                               points_per_mesh=8)
