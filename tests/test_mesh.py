
import numpy as np
import pytest

import gearsim
from gearsim import GearPair, ParameterError
from gearsim.mesh import COMPONENTS, mesh_positions

BODIES = ("classic", "improved", "halfplane")


@pytest.mark.parametrize("body", BODIES)
def test_tvms_alternates_between_double_and_single_contact(dynamics_pair, body):
    r = gearsim.mesh_stiffness(dynamics_pair, body=body, points_per_mesh=200)
    n_pairs = r.in_contact.sum(axis=1)
    eps = dynamics_pair.contact_ratio
    assert set(n_pairs) == {1, 2}
    assert np.mean(n_pairs == 2) == pytest.approx(eps - 1, abs=1 / 200)
    assert r.stiffness[n_pairs == 2].min() > r.stiffness[n_pairs == 1].max()
    assert np.allclose(r.load_sharing.sum(axis=1), 1.0, rtol=1e-12)
    assert np.allclose(r.pair_stiffness.sum(axis=1), r.stiffness, rtol=1e-12)


@pytest.mark.parametrize("body", BODIES)
def test_jumps_fall_on_the_geometric_contact_boundaries(dynamics_pair, body):
    theta_m = dynamics_pair.mesh_angle
    boundary = (dynamics_pair.contact_ratio - 1) * theta_m  # double -> single
    eps = 1e-9 * theta_m
    r = gearsim.mesh_stiffness(dynamics_pair, body=body, angles=[
        boundary - eps, boundary + eps, theta_m - eps, theta_m + eps])
    assert list(r.in_contact.sum(axis=1)) == [2, 1, 1, 2]
    assert r.stiffness[0] - r.stiffness[1] > 0.2 * r.stiffness[1]
    assert r.stiffness[3] - r.stiffness[2] > 0.2 * r.stiffness[2]
    # the pair that leaves is at the end of active contact, the one that enters at its start
    assert r.contact_position[0, 1] == pytest.approx(dynamics_pair.end_of_contact, abs=1e-9)
    assert r.contact_position[3, 0] == pytest.approx(dynamics_pair.start_of_contact, abs=1e-9)


def test_classic_double_contact_is_the_sum_of_the_pairs(validation_pair):
    r = gearsim.mesh_stiffness(validation_pair, body="classic")
    own = np.where(r.in_contact, 1.0 / r.pair_compliance(), 0.0)
    assert np.allclose(r.stiffness, own.sum(axis=1), rtol=1e-12)
    assert np.all(r.components["coupling"] == 0)


@pytest.mark.parametrize("body", ["improved", "halfplane"])
def test_structural_coupling_lowers_double_contact_only(validation_pair, body):
    r = gearsim.mesh_stiffness(validation_pair, body=body)
    own = np.where(r.in_contact, 1.0 / r.pair_compliance(), 0.0).sum(axis=1)
    double = r.in_contact.sum(axis=1) == 2
    assert np.all(r.stiffness[double] < own[double] * (1 - 1e-3))
    assert np.allclose(r.stiffness[~double], own[~double], rtol=1e-12)
    c = r.components["coupling"][double]
    assert np.allclose(c, np.swapaxes(c, 1, 2), rtol=1e-12)
    # k = 1^T C^-1 1 for the two pairs in contact, by hand
    i = int(np.flatnonzero(double)[0])
    C = np.diag(r.pair_compliance()[i]) + r.components["coupling"][i]
    assert r.stiffness[i] == pytest.approx(np.linalg.solve(C, np.ones(2)).sum(), rel=1e-12)


@pytest.mark.parametrize("body", BODIES)
def test_swapping_pinion_and_gear_mirrors_the_curve(dynamics_pair, body):
    # the same pair with the roles exchanged sees contact positions s' = T1T2 - s; at the
    # pinion-angle phase u' = (g_alpha - u) mod p_b it has the same set of contacts
    swapped = GearPair(dynamics_pair.gear, dynamics_pair.pinion)
    p_b, g_alpha = dynamics_pair.base_pitch, dynamics_pair.path_of_contact
    u = np.array([0.13, 0.37, 0.61, 0.88]) * p_b
    u_swapped = np.mod(g_alpha - u, p_b)
    a = gearsim.mesh_stiffness(dynamics_pair, body=body,
                               angles=u / dynamics_pair.pinion.base_radius)
    b = gearsim.mesh_stiffness(swapped, body=body, angles=u_swapped / swapped.pinion.base_radius)
    assert np.allclose(a.stiffness, b.stiffness, rtol=1e-10)


def test_equal_gears_give_a_symmetric_curve(validation_pair):
    # with identical gears the mesh cycle is symmetric about its mid-point of single contact
    p_b = validation_pair.base_pitch
    eps = validation_pair.contact_ratio
    centre = 0.5 * (eps - 1 + 1) * p_b  # middle of the single-contact zone, as travel
    t = np.array([0.05, 0.1, 0.2, 0.3, 0.45]) * p_b
    r = validation_pair.pinion.base_radius
    up = gearsim.mesh_stiffness(validation_pair, angles=(centre + t) / r).stiffness
    down = gearsim.mesh_stiffness(validation_pair, angles=(centre - t) / r).stiffness
    assert np.allclose(up, down, rtol=1e-10)


@pytest.mark.parametrize("body", BODIES)
def test_stiffness_is_proportional_to_face_width_and_modulus(validation_pair, body):
    base = gearsim.mesh_stiffness(validation_pair, body=body).stiffness
    for field in ("face_width", "youngs_modulus"):
        scaled = validation_pair.replace(
            pinion=validation_pair.pinion.replace(**{field: 1.5 * getattr(
                validation_pair.pinion, field)}),
            gear=validation_pair.gear.replace(**{field: 1.5 * getattr(
                validation_pair.gear, field)}))
        k = gearsim.mesh_stiffness(scaled, body=body).stiffness
        assert np.allclose(k, 1.5 * base, rtol=1e-10), field


def test_quadrature_convergence_of_the_mesh_stiffness(dynamics_pair):
    ref = gearsim.mesh_stiffness(dynamics_pair, quadrature_nodes=64).stiffness
    errs = [np.max(np.abs(gearsim.mesh_stiffness(dynamics_pair, quadrature_nodes=n).stiffness
                          / ref - 1)) for n in (4, 8, 16, 24)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[3] < 1e-9


def test_tooth_indexing_over_the_hunting_period(dynamics_pair):
    z1, z2 = dynamics_pair.pinion.teeth, dynamics_pair.gear.teeth
    r = gearsim.mesh_stiffness(dynamics_pair, points_per_mesh=4, revolutions=z2)
    entering = r.pinion_tooth[::4, 0], r.gear_tooth[::4, 0]
    assert len(entering[0]) == z1 * z2
    assert np.array_equal(entering[0], np.arange(z1 * z2) % z1)
    assert np.array_equal(entering[1], np.arange(z1 * z2) % z2)
    assert len(set(zip(*entering))) == z1 * z2  # every pinion tooth meets every gear tooth
    # the healthy curve repeats every mesh cycle
    k = r.stiffness.reshape(-1, 4)
    assert np.allclose(k, k[0], rtol=1e-12)


def test_mesh_positions_are_half_open(dynamics_pair):
    # a pair is in contact from the start of contact A (included) to the end E (excluded):
    # at the angle where slot 1 reaches E it has left, and slot 0 has just entered at A
    pair = dynamics_pair
    geo = mesh_positions(pair, [0.0])
    assert geo["position"][0, 0] == pytest.approx(pair.start_of_contact)
    assert geo["in_contact"][0, 0]
    ends = np.flatnonzero(np.abs(geo["position"][0] - pair.end_of_contact) < 1e-12)
    assert ends.size == 0 or not geo["in_contact"][0, ends].any()
    # the angle at which the pair that entered at angle 0 reaches E
    leave = pair.path_of_contact / pair.pinion.base_radius
    at, before = mesh_positions(pair, [leave]), mesh_positions(pair, [leave * (1 - 1e-9)])
    slot = at["cycle"][0] == 0
    assert not at["in_contact"][0, slot].any()
    assert before["in_contact"][0, before["cycle"][0] == 0].all()


def test_load_dependent_hertz(dynamics_pair):
    lin = gearsim.mesh_stiffness(dynamics_pair)
    ks = [gearsim.mesh_stiffness(dynamics_pair, hertz="load_dependent", torque=t)
          for t in (10.0, 30.0, 100.0)]
    for r in ks:
        assert np.allclose(r.load_sharing.sum(axis=1), 1.0, rtol=1e-10)
        double = r.in_contact.sum(axis=1) == 2
        # the common approach: every pair in contact has the same deflection
        d = r.load_sharing / np.where(r.in_contact, r.pair_stiffness, np.nan)
        assert np.allclose(np.nanmax(d[double], axis=1), np.nanmin(d[double], axis=1),
                           rtol=1e-9)
    means = [r.stiffness.mean() for r in ks]
    assert means[0] < means[1] < means[2]  # the Hertzian contact stiffens with load
    assert 0.5 < means[1] / lin.stiffness.mean() < 1.5
    with pytest.raises(ParameterError, match="torque"):
        gearsim.mesh_stiffness(dynamics_pair, hertz="load_dependent")


def test_bad_options_are_named(dynamics_pair):
    with pytest.raises(ParameterError, match="body must be one of"):
        gearsim.mesh_stiffness(dynamics_pair, body="improve")
    with pytest.raises(ParameterError, match="hertz must be one of"):
        gearsim.mesh_stiffness(dynamics_pair, hertz="nonlinear")
    with pytest.raises(ParameterError, match="points_per_mesh"):
        gearsim.mesh_stiffness(dynamics_pair, points_per_mesh=2)
    with pytest.raises(ParameterError, match="revolutions"):
        gearsim.mesh_stiffness(dynamics_pair, revolutions=-1)


def test_components_and_outputs(tmp_path, validation_pair):
    r = gearsim.mesh_stiffness(validation_pair)
    for name in COMPONENTS:
        v = r.components[name]
        assert np.all(np.isnan(v[~r.in_contact]))
        if name.endswith("torsion"):  # no torsion without an off-centre spall
            assert np.all(v[r.in_contact] == 0)
        else:
            assert np.all(v[r.in_contact] > 0)
    s = r.summary()
    assert s["k_min"] <= s["k_mean"] <= s["k_max"]
    r.to_csv(tmp_path / "k.csv")
    data = np.loadtxt(tmp_path / "k.csv", delimiter=",", skiprows=1)
    assert np.allclose(data[:, 1], r.stiffness, rtol=1e-9)
    import matplotlib
    matplotlib.use("Agg")
    assert r.plot(tmp_path / "k.png") == tmp_path / "k.png"
    assert (tmp_path / "k.png").stat().st_size > 1000


@pytest.mark.parametrize("preset", ["seed_dynamics", "seed_validation"])
def test_healthy_interpolant_equals_the_energy_integrals(preset):
    from gearsim.pair_compliance import _healthy_table, _pair_compliances, _pair_compliances_direct

    pair = gearsim.preset(preset)
    assert _healthy_table(pair, "improved", 24) is not None
    pos = np.random.default_rng(3).uniform(pair.start_of_contact, pair.end_of_contact, 300)
    for where in (pos, np.append(pos, pair.end_of_contact + 1e-4)):  # the second: integrals
        fast, roll_p, _ = _pair_compliances(pair, where, "improved", 24)
        exact, roll_p0, _ = _pair_compliances_direct(pair, where, "improved", 24)
        assert np.array_equal(roll_p, roll_p0)
        for k, v in exact.items():
            assert np.max(np.abs(fast[k] - v)) <= 1e-11 * np.max(np.abs(v)), k
