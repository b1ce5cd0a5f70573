import math

import numpy as np
import pytest

import gearsim
from gearsim import Crack, DynamicParameters, Operating, ParameterError, Spall
from gearsim import signals
from gearsim.dynamics import (_kernel, _param_vector, equivalent_mass, linear_matrices,
                              natural_frequencies, reference_simulation, simulate_batch)

FS = 20_000.0


@pytest.fixture(scope="module")
def pair():
    return gearsim.preset("seed_dynamics")


@pytest.fixture(scope="module")
def healthy(pair):
    return gearsim.simulate(pair, duration=1.2)


@pytest.fixture(scope="module")
def pinion_fault(pair):
    return gearsim.simulate(pair, faults=[Crack("pinion", 0, depth=2e-3)], duration=1.2)


@pytest.fixture(scope="module")
def gear_fault(pair):
    return gearsim.simulate(pair, faults=[Crack("gear", 0, depth=2e-3)], duration=1.5)


def test_static_equilibrium(pair, healthy):
    # the mean mesh force carries the load: T_g = F r_bg and T_p = F r_bp = T_g r_bp / r_bg
    F = healthy.mesh_force.mean()
    assert F * pair.gear.base_radius == pytest.approx(30.0, rel=1e-3)
    k = gearsim.mesh_stiffness(pair, points_per_mesh=400).stiffness
    W = 30.0 / pair.gear.base_radius
    # mean deflection: quasi-statically W <1/k>, which is T_p / (r_bp k_mean) for constant k
    assert healthy.dte.mean() == pytest.approx(W * np.mean(1 / k), rel=0.01)


def test_quasi_static_deflection_follows_the_stiffness(pair):
    slow = gearsim.simulate(pair, operating=Operating(speed_rpm=20.0), duration=0.1,
                            transient=0.05)
    angle = 2 * math.pi * 20.0 / 60 * (slow.time + 0.05)
    k = gearsim.mesh_stiffness(pair, angles=angle).stiffness
    W = 30.0 / pair.gear.base_radius
    # away from the stiffness jumps (and the mesh mode's ringing after them, < 1 ms) the
    # deflection is W / k(phi)
    jump = np.abs(np.diff(k)) > 1e-2 * k.max()
    near = np.convolve(np.append(jump, False), np.ones(41), mode="same") > 0
    assert near.mean() < 0.2
    assert np.allclose(slow.dte[~near], W / k[~near], rtol=0.01)


def test_reduced_model_keeps_the_six_dof_frequencies(pair):
    # the kernel integrates x_p, y_p, x_g, y_g and q = r_bp th_p - r_bg th_g; its linear
    # operator (finite differences of the kernel's own derivative) has the eigenfrequencies of
    # the six-DOF mass and stiffness matrices minus the rigid-body mode
    k = 4.0e8
    undamped = pair.replace(
        pinion=pair.pinion.replace(bearing_damping_x=0.0, bearing_damping_y=0.0),
        gear=pair.gear.replace(bearing_damping_x=0.0, bearing_damping_y=0.0))
    par = DynamicParameters(mesh_damping_ratio=0.0, contact_loss=False)
    op = Operating()
    c = _param_vector(undamped, op, par, FS)
    deriv, _ = _kernel()
    nh = 3
    hk, hc, hinv = np.ones(nh), np.zeros(nh), np.zeros(nh)  # omega_i^2, 2 zeta_i omega_i, 1/m_i
    n = 11 + 2 * nh + 4
    s0 = np.zeros(n)
    s0[4] = 1e-6
    omega = op.speed_rpm * 2 * math.pi / 60
    f0 = np.empty(n)
    damping = c[36] * math.sqrt(k)  # zero: no mesh damping
    deriv(s0, k, damping, omega, 1.0 / omega, 0.0, 30.0, 0.0, 0.0, c, f0, nh, hk, hc, hinv)
    J = np.empty((10, 10))
    for i in range(10):
        s1 = s0.copy()
        s1[i] += 1e-9
        f1 = np.empty(n)
        deriv(s1, k, damping, omega, 1.0 / omega, 0.0, 30.0, 0.0, 0.0, c, f1, nh, hk, hc, hinv)
        J[:, i] = (f1[:10] - f0[:10]) / 1e-9 * omega  # d/dt = omega d/dphi
    freq = np.sort(np.abs(np.linalg.eigvals(J).imag))[::2] / (2 * math.pi)
    full = natural_frequencies(undamped, k)
    assert full[0] == pytest.approx(0.0, abs=1e-3)
    assert np.allclose(np.sort(freq), np.sort(full[1:]), rtol=1e-5)
    assert equivalent_mass(pair) == pytest.approx(
        1 / (pair.pinion.base_radius ** 2 / pair.pinion.inertia
             + pair.gear.base_radius ** 2 / pair.gear.inertia))
    M, K = linear_matrices(pair, k)
    assert np.allclose(K, K.T) and np.all(np.diag(M) > 0)


def test_torsional_damping_decays_the_modes_as_the_six_dof_model_does(pair):
    # shaft dampers only (no bearing or mesh damping): the kernel's linear operator has the
    # damped oscillating modes of M x'' + C x' + K x = 0 with C = diag(0, 0, c_p, 0, 0, c_g)
    # (the fastest decay 242 1/s here; with c_q taken as the coefficient of q' in q'' instead of
    # m_e times it, 1 / m_e = 1.76 times too much damping, the decays were off by up to 76 %)
    k = 4.0e8
    undamped = pair.replace(
        pinion=pair.pinion.replace(bearing_damping_x=0.0, bearing_damping_y=0.0),
        gear=pair.gear.replace(bearing_damping_x=0.0, bearing_damping_y=0.0))
    c_p, c_g = 2.0, 1.0
    par = DynamicParameters(mesh_damping_ratio=0.0, contact_loss=False,
                            torsional_damping_pinion=c_p, torsional_damping_gear=c_g)
    op = Operating()
    c = _param_vector(undamped, op, par, FS)
    deriv, _ = _kernel()
    nh = 3
    hk, hc, hinv = np.ones(nh), np.zeros(nh), np.zeros(nh)
    n = 11 + 2 * nh + 4
    s0 = np.zeros(n)
    s0[4] = 1e-6
    omega = op.speed_rpm * 2 * math.pi / 60
    f0 = np.empty(n)
    deriv(s0, k, 0.0, omega, 1.0 / omega, 0.0, 30.0, 0.0, 0.0, c, f0, nh, hk, hc, hinv)
    J = np.empty((10, 10))
    for i in range(10):
        s1 = s0.copy()
        s1[i] += 1e-9
        f1 = np.empty(n)
        deriv(s1, k, 0.0, omega, 1.0 / omega, 0.0, 30.0, 0.0, 0.0, c, f1, nh, hk, hc, hinv)
        J[:, i] = (f1[:10] - f0[:10]) / 1e-9 * omega
    M, K = linear_matrices(undamped, k)
    C = np.diag([0.0, 0.0, c_p, 0.0, 0.0, c_g])
    A = np.block([[np.zeros((6, 6)), np.eye(6)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])

    def oscillating(lam):
        lam = lam[lam.imag > 1.0]
        return lam[np.argsort(lam.imag)]

    kernel, full = oscillating(np.linalg.eigvals(J)), oscillating(np.linalg.eigvals(A))
    assert kernel.size == full.size == 5
    decays = -full.real
    assert decays.max() > 100.0          # the torsional mode is damped
    np.testing.assert_allclose(-kernel.real, decays, rtol=2e-3, atol=0.5)
    np.testing.assert_allclose(kernel.imag, full.imag, rtol=1e-3)


def test_table7_frequencies_for_a_pinion_fault(pinion_fault):
    f, a = pinion_fault.spectrum(zero_pad=4)
    fm = 1000 / 60 * 26
    peaks, _ = signals.find_peaks(f, a, [fm, 2 * fm, 3 * fm], tolerance=5.0)
    assert np.allclose(peaks, [433.3, 866.7, 1300.0], atol=0.1)
    sb = signals.sidebands(f, a, fm, 1000 / 60, count=3)
    assert sb["spacing_estimate"] == pytest.approx(16.67, abs=0.1)


def test_gear_fault_gives_gear_rate_sidebands(gear_fault):
    fm, fg = 1000 / 60 * 26, 1000 / 60 * 26 / 31
    f, a = gear_fault.spectrum("dte", zero_pad=4)
    sb = signals.sidebands(f, a, fm, fg, count=3, tolerance=2.0)
    assert sb["spacing_estimate"] == pytest.approx(13.98, abs=0.1)


def _impulse_times(faulty, healthy):
    """Start of each burst where the fault changes the DTE (bursts 10 ms apart at least)."""
    d = np.abs(faulty.dte - healthy.dte)
    t = faulty.time[d > 0.5 * d.max()]
    return t[np.concatenate([[True], np.diff(t) > 0.01])]


def test_impulses_repeat_once_per_revolution_of_the_faulty_gear(pair, healthy, pinion_fault,
                                                                 gear_fault):
    tp = _impulse_times(pinion_fault, healthy)
    assert np.allclose(np.diff(tp), 0.06, atol=2e-4)
    h2 = gearsim.simulate(pair, duration=1.5)
    tg = _impulse_times(gear_fault, h2)
    assert np.allclose(np.diff(tg), 31 / 26 * 0.06, atol=2e-4)  # 1 / 13.98 Hz


def test_healthy_pair_has_no_shaft_order_sidebands(healthy, pinion_fault):
    fm, fp = 1000 / 60 * 26, 1000 / 60
    for signal in ("dte", "housing_acceleration"):
        f, a = healthy.spectrum(signal, zero_pad=4)
        _, carrier = signals.find_peaks(f, a, [fm], 5.0)
        _, side = signals.find_peaks(f, a, [fm - fp, fm + fp], 2.0)
        assert np.all(side < 1e-3 * carrier[0]), signal
        f2, a2 = pinion_fault.spectrum(signal, zero_pad=4)
        _, side2 = signals.find_peaks(f2, a2, [fm - fp, fm + fp], 2.0)
        assert np.all(side2 > 10 * side)


def _rel_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2) / np.mean(b ** 2)))


def test_rk4_accuracy_against_solve_ivp(pair):
    # the default acquisition's internal rate: 80 kHz with the anti-alias filter at 8 kHz;
    # solve_ivp integrates the housing path and the filter inside the ODE, the kernel applies
    # them as an exact discrete filter of the interpolated bearing motion
    cfg = {"faults": [Crack("pinion", 0, depth=1.5e-3)],
           "parameters": DynamicParameters(housing=gearsim.HousingModel(anti_alias_cutoff=0.1))}
    kw = dict(duration=0.008, transient=0.006, sample_rate=80_000.0)
    ref = reference_simulation(pair, cfg, rtol=1e-10, substeps=1, **kw)
    ours = simulate_batch(pair, [cfg], substeps=1, oversample=1, method="rk4", **kw)
    assert _rel_rms(ours["dte"][0], ref["dte"]) < 2e-4  # 7e-5 measured
    assert _rel_rms(ours["housing_acceleration"][0], ref["housing_acceleration"]) < 3e-3  # 1.4e-3


def test_sensor_chain_is_exact_for_a_sinusoidal_bearing_motion(pair):
    """The discrete housing path and anti-alias filter reproduce their frequency response:
    y = Im[G(j w) (k_y + j w c_y) w_p X e^(j w t)] for y_p = X sin(w t), with
    G(s) = c (sI - A)^-1 b of the continuous model."""
    from gearsim.dynamics._rk4_kernel import _sensor_chain as step
    from gearsim.dynamics import _sensor_chain, _sensor_force_weights, _sensor_matrices

    par = DynamicParameters()
    rate = 80_000.0
    nm, ch = _sensor_chain(pair, par, rate, 20_000.0)
    A, b = _sensor_matrices(pair, par, 20_000.0)
    WP, WQ = _sensor_force_weights(pair, par)
    t = np.arange(int(0.2 * rate)) / rate
    for f, tol in ((1000.0, 1e-6), (3200.0, 2e-5), (7000.0, 2e-4)):
        w = 2 * math.pi * f
        G = np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, b)[-2]
        expected = np.imag(G * (WP[1] + 1j * w * WQ[1]) * 1e-6 * np.exp(1j * w * t))
        xi = np.zeros(2 * nm)
        si = np.zeros(11)
        y = np.empty(t.size)
        for n, tn in enumerate(t):
            si[1], si[6] = 1e-6 * math.sin(w * tn), 1e-6 * w * math.cos(w * tn)
            y[n] = step(si, ch, xi, nm, n == 0)
        tail = slice(t.size // 2, None)  # the start-up transient has decayed (e^-28)
        assert _rel_rms(y[tail], expected[tail]) < tol, f


def test_a_housing_path_that_cannot_be_diagonalised_is_a_clear_error(pair):
    # a critically damped housing mode is a double pole: no modal form of the exact filter
    par = DynamicParameters(housing=gearsim.HousingModel(damping_ratios=(1.0, 0.03, 0.03)))
    with pytest.raises(ParameterError, match="housing.*damping_ratios"):
        simulate_batch(pair, [{"parameters": par}], duration=0.01)
    with pytest.raises(ParameterError, match="substeps"):
        simulate_batch(pair, [{}], duration=0.01, substeps=1.5)


def test_grid_is_graded_after_every_contact_event(pair):
    from gearsim.dynamics import EVENT_SPLIT, EVENT_STEPS, _angle_grid, _event_nodes

    nodes, theta_m = _angle_grid(pair, 120)
    hs = np.diff(np.append(nodes, theta_m))
    for j in _event_nodes(pair, nodes, theta_m):
        fine = hs[j:j + EVENT_STEPS * EVENT_SPLIT]
        assert np.allclose(fine, fine[0]) and hs[j + EVENT_STEPS * EVENT_SPLIT] == pytest.approx(
            EVENT_SPLIT * fine[0], rel=1e-6)
    # the coarse steps: 120 per mesh cycle in proportion to the zones
    assert nodes.size == 120 + 2 * EVENT_STEPS * (EVENT_SPLIT - 1)


def test_rk4_fourth_order_convergence(pair):
    cfg = [{"faults": [Crack("pinion", 0, depth=1.5e-3)]}]
    kw = dict(duration=0.02, transient=0.01, sample_rate=FS, oversample=1, method="rk4")
    runs = {n: simulate_batch(pair, cfg, substeps=n, **kw) for n in (4, 8, 16, 128)}
    ref = runs[128]["dte"][0]
    err = [np.sqrt(np.mean((runs[n]["dte"][0] - ref) ** 2)) for n in (4, 8, 16)]
    orders = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    assert np.all(orders > 3.3), orders


def test_contact_loss(pair):
    par = DynamicParameters(transmission_error_amplitude=20e-6)
    r = gearsim.simulate(pair, operating=Operating(load_torque=2.0), parameters=par,
                         duration=0.05, oversample=1)
    assert np.all(r.mesh_force >= 0)
    assert np.any(r.dte < 0) and np.all(r.mesh_force[r.dte < -1e-9] < 1e-6 * r.mesh_force.max())


def test_a_sample_does_not_depend_on_its_batch(pair):
    cfgs = [{}, {"faults": [Crack("pinion", 3, depth=1e-3)]},
            {"operating": Operating(speed_rpm=1300.0, load_torque=20.0)},
            {"initial_angle": 0.7}]
    # the integration grid follows the batch's fastest speed, so compare batches of equal
    # fastest speed in a different order and composition
    together = simulate_batch(pair, cfgs, duration=0.05)
    shuffled = simulate_batch(pair, cfgs[::-1], duration=0.05)
    for i in range(len(cfgs)):
        assert np.array_equal(together["dte"][i], shuffled["dte"][len(cfgs) - 1 - i])
    a = simulate_batch(pair, cfgs[:2], duration=0.05)
    b = simulate_batch(pair, cfgs[1:2] + cfgs[:1], duration=0.05)
    assert np.array_equal(a["housing_acceleration"][0], b["housing_acceleration"][1])
    assert np.array_equal(a["dte"][1], b["dte"][0])


@pytest.mark.parametrize("outputs", [["housing_acceleration", "pinion_angle"], ["dte"],
                                     ["pinion_angle", "mesh_force"]])
def test_signals_left_out_change_none_of_the_others(pair, outputs):
    cfgs = [{"faults": [Crack("pinion", 3, depth=1e-3)]},
            {"operating": Operating(speed_fluctuation=((1.0, 0.01, 0.0),))}]
    full = simulate_batch(pair, cfgs, duration=0.03)
    some = simulate_batch(pair, cfgs, duration=0.03, outputs=outputs)
    assert {k for k in gearsim.dynamics.SIGNALS if k in some} == set(outputs)
    for name in outputs:
        assert np.array_equal(some[name], full[name]), name
    # without decimation (oversample 1) too
    full = simulate_batch(pair, cfgs, duration=0.01, oversample=1)
    some = simulate_batch(pair, cfgs, duration=0.01, oversample=1, outputs=outputs)
    for name in outputs:
        assert np.array_equal(some[name], full[name]), name


def test_speed_fluctuation_smears_the_spectrum(pair, healthy):
    op = Operating(speed_fluctuation=((1.0, 0.01, 0.0), (0.13, 0.02, 1.0)))
    r = gearsim.simulate(pair, operating=op, duration=1.2)
    fm, fp = 1000 / 60 * 26, 1000 / 60
    f, a = r.spectrum("dte", zero_pad=4)
    _, side = signals.find_peaks(f, a, [fm + fp], 2.0)
    f0, a0 = healthy.spectrum("dte", zero_pad=4)
    _, side0 = signals.find_peaks(f0, a0, [fm + fp], 2.0)
    assert side[0] > 100 * side0[0]
    assert r.mesh_force.mean() * pair.gear.base_radius == pytest.approx(30.0, rel=0.01)


@pytest.mark.parametrize("make, words", [
    (lambda: Operating(speed_rpm=-10.0), "speed_rpm must be > 0"),
    (lambda: Operating(load_torque=0.0), "load_torque must be > 0"),
    (lambda: Operating(speed_fluctuation=((1.0, 0.5, 0.0), (2.0, 0.45, 0.0))), "sum to < 0.9"),
    (lambda: Operating(load_fluctuation=((1.0, 0.5, 0.0), (2.0, 0.5, 0.0))),
     "load_fluctuation amplitudes must sum to < 1"),
    (lambda: DynamicParameters(mesh_damping_ratio=2.0), "mesh_damping_ratio"),
    (lambda: gearsim.simulate(gearsim.preset("seed_validation"), duration=0.01),
     "bearing_stiffness_x must be set"),
    (lambda: gearsim.simulate(gearsim.preset("seed_dynamics"), duration=-1.0),
     "duration must be > 0"),
    (lambda: simulate_batch(gearsim.preset("seed_dynamics"), [{"fault": []}], duration=0.01),
     "unknown key"),
    (lambda: simulate_batch(gearsim.preset("seed_dynamics"), [{}], duration=0.01,
                            outputs=["housing_acceleration", "housing"]),
     r"outputs must be distinct names among dte, mesh_force.*'housing'"),
    (lambda: simulate_batch(gearsim.preset("seed_dynamics"), [{}], duration=0.01, outputs=[]),
     "outputs must be"),
    # a tooth that does not exist is refused as given, not wrapped round the gear
    (lambda: gearsim.simulate(gearsim.preset("seed_dynamics"), duration=0.01,
                              faults=[Crack("pinion", 99, depth=1e-3)]),
     r"faults\[0\]: tooth must be in 0..25 \(the pinion has 26 teeth\), got 99"),
    (lambda: gearsim.simulate(gearsim.preset("seed_dynamics"), duration=0.01, transient=-1.0),
     "transient must be >= 0, got -1.0"),
    (lambda: gearsim.simulate(gearsim.preset("seed_dynamics"), duration=1e-5),
     "gives 0 samples; at least 2"),
    (lambda: gearsim.simulate(gearsim.preset("seed_dynamics"), duration=-1.0),
     "duration must be > 0, got -1.0"),
    (lambda: gearsim.simulate(gearsim.preset("seed_dynamics"), duration=0.05, sample_rate=100.0),
     "must exceed twice the mesh frequency"),
    (lambda: gearsim.simulate(gearsim.preset("seed_dynamics").replace(
        pinion=gearsim.preset("seed_dynamics").pinion.replace(bearing_stiffness_x=0.0)),
        duration=0.01), "pinion.bearing_stiffness_x must be > 0"),
    (lambda: DynamicParameters(transmission_error_mean=float("nan")), "transmission_error_mean"),
    (lambda: DynamicParameters(contact_loss="no"), "contact_loss must be True or False"),
    (lambda: DynamicParameters(transmission_error_terms=((1.0, 1e-6, float("nan")),)),
     r"transmission_error_terms\[0\].phase must be finite"),
    (lambda: Operating(speed_fluctuation=(1.0, 0.01, 0.0)),
     r"speed_fluctuation\[0\] must be \(order"),
    (lambda: gearsim.HousingModel(sensor_angle=float("nan")), "housing.sensor_angle"),
    (lambda: gearsim.HousingModel(frequencies=1500.0), "housing.frequencies must be a sequence"),
    (lambda: simulate_batch(gearsim.preset("seed_dynamics"), [None], duration=0.01),
     r"configurations\[0\] must be a dict"),
    (lambda: simulate_batch(gearsim.preset("seed_dynamics"), [{"initial_angle": float("inf")}],
                            duration=0.01), "initial_angle must be finite"),
    (lambda: simulate_batch(gearsim.preset("seed_dynamics"), [{}], duration=0.01,
                            grid_speed_range=(0.0, 2000.0)), "grid_speed_range must be"),
])
def test_bad_input(make, words):
    with pytest.raises(ParameterError, match=words):
        make()


def test_result_outputs_and_plot(tmp_path, healthy):
    assert healthy.displacement.shape == (healthy.time.size, 6)
    assert healthy.bearing_force.shape == (healthy.time.size, 4)
    # bearing forces balance the mesh force on average (pinion x: -F cos a)
    a = gearsim.preset("seed_dynamics").working_pressure_angle
    assert healthy.bearing_force[:, 0].mean() == pytest.approx(
        -healthy.mesh_force.mean() * math.cos(a), rel=1e-3)
    assert healthy.plot(tmp_path / "s.png") == tmp_path / "s.png"
    assert (tmp_path / "s.png").stat().st_size > 1000


def test_run_out_gives_shaft_order_content_on_a_healthy_pair(pair, healthy):
    # a pinion run-out (5 um along the line of action, once per revolution) is followed by the
    # torsional mode: the mesh deflection changes by m_e (2 pi f_p)^2 e / k
    e = 5e-6
    par = DynamicParameters(transmission_error_terms=((1.0, e, 0.0),))
    r = gearsim.simulate(pair, parameters=par, duration=1.2)
    fp = 1000 / 60
    f, a = r.spectrum("dte", zero_pad=4)
    _, line = signals.find_peaks(f, a, [fp], 2.0)
    f0, a0 = healthy.spectrum("dte", zero_pad=4)
    _, line0 = signals.find_peaks(f0, a0, [fp], 2.0)
    k = gearsim.mesh_stiffness(pair).stiffness.mean()
    expected = equivalent_mass(pair) * (2 * math.pi * fp) ** 2 * e / k
    assert line[0] == pytest.approx(expected, rel=0.1)
    assert line[0] > 1000 * line0[0]


def test_fixed_grid_makes_results_independent_of_the_batch(pair):
    slow = {"operating": Operating(speed_rpm=800.0)}
    fast = {"operating": Operating(speed_rpm=1400.0)}
    kw = dict(duration=0.03, grid_speed_range=(500.0, 1500.0))
    alone = simulate_batch(pair, [slow], **kw)
    mixed = simulate_batch(pair, [slow, fast], **kw)
    assert np.array_equal(alone["housing_acceleration"][0], mixed["housing_acceleration"][0])
    with pytest.raises(ParameterError, match="grid_speed_range"):
        simulate_batch(pair, [fast], duration=0.01, grid_speed_range=(500.0, 1000.0))


@pytest.mark.parametrize("faults", [
    [Crack("pinion", 3, depth=1.5e-3)],
    [Crack("gear", 5, depth=1e-3, front="parabolic")],
    [Spall("pinion", 3, center=0.0395, length=2e-3, width=6e-3, depth=0.5e-3,
           shape="elliptical", angle=0.3)],
    [Crack("pinion", 3, depth=1e-3), Spall("pinion", 3, center=0.0395, length=1.5e-3,
                                           width=5e-3, depth=0.3e-3, offset=-5e-3),
     Crack("gear", 7, depth=1.2e-3)],  # crack + spall on one tooth, and a gear fault
])
def test_interpolated_fault_tables_match_the_exact_ones(pair, faults):
    # the stiffness tables of faulty cycles come from Chebyshev interpolation where the
    # stiffness is smooth and from exact evaluation elsewhere; both agree to the tolerance
    from gearsim.dynamics import (INTERPOLATION_TOLERANCE, _angle_grid, _fault_cycles,
                                  _stage_stiffness, _stage_stiffness_interpolated)
    from gearsim.mesh import fault_period_cycles
    nodes, theta_m = _angle_grid(pair, 200)
    k_h = _stage_stiffness(pair, (), "improved", nodes, theta_m, 1)[0]
    cyc = _fault_cycles(pair, faults, fault_period_cycles(pair, {f.member for f in faults}))
    exact = _stage_stiffness(pair, faults, "improved", nodes, theta_m, cyc)
    interp = _stage_stiffness_interpolated(pair, faults, "improved", nodes, theta_m, cyc,
                                           k_h.max())
    assert np.max(np.abs(interp - exact)) <= 2 * INTERPOLATION_TOLERANCE * k_h.max()
    assert np.max(np.abs(exact - k_h[None])) > 1e-3 * k_h.max()  # the fault is in the tables


def test_decimation_matches_scipy_resample_poly():
    from scipy.signal import resample_poly

    from gearsim.dynamics import _decimate
    rng = np.random.default_rng(0)
    x = rng.standard_normal((3, 5, 400))  # (batch, channel, time)
    ref = resample_poly(x, 1, 4, axis=-1)
    ours = _decimate(x, 4, 5, 80)
    assert np.allclose(ours, ref[:, :, 5:85], rtol=0, atol=1e-12)
    # a sampled channel is read at the output instants, the others still filtered
    part = _decimate(x, 4, 5, 80, sampled=(1,))
    assert np.array_equal(part[:, 1], x[:, 1, 20:340:4])
    assert np.array_equal(part[:, [0, 2, 3, 4]], ours[:, [0, 2, 3, 4]])
    with pytest.raises(ValueError, match="beyond"):
        _decimate(x, 4, 50, 80)


def test_pinion_angle_output_follows_the_speed(pair):
    # constant speed: phi = phi_0 + Omega t exactly (the decimation filter keeps ramps);
    # fluctuating speed: dphi/dt = Omega (1 + a sin(phi + psi))
    r = gearsim.simulate(pair, operating=Operating(speed_rpm=1200.0), duration=0.05,
                         initial_angle=0.3)
    omega = 1200.0 * 2 * math.pi / 60
    t = r.time + 0.05  # the transient
    inner = slice(50, -50)
    phi0 = r.pinion_angle[inner] - omega * t[inner]
    assert np.ptp(phi0) < 1e-9 and abs(phi0.mean() - 0.3) < pair.mesh_angle / 100
    op = Operating(speed_rpm=1000.0, speed_fluctuation=((1.0, 0.02, 0.5),))
    f = gearsim.simulate(pair, operating=op, duration=0.2)
    rate = np.gradient(f.pinion_angle, f.time)[inner]
    want = 1000 * 2 * math.pi / 60 * (1 + 0.02 * np.sin(f.pinion_angle[inner] + 0.5))
    assert np.max(np.abs(rate - want)) < 1e-3 * want.mean()


@pytest.mark.parametrize("member, tooth, method", [("pinion", 5, "exponential"),
                                                   ("gear", 7, "exponential"),
                                                   ("pinion", 5, "rk4")])
def test_a_fault_on_another_tooth_is_the_same_fault_later(pair, member, tooth, method):
    # healthy teeth are alike: a crack on tooth t seen from t mesh cycles on equals the crack on
    # tooth 0 seen from the start (the kernel reads the tooth-0 table t cycles later)
    from gearsim.dynamics import _fault_table
    from gearsim.dynamics.stiffness import _fault_rows
    cache = _fault_table if method == "rk4" else _fault_rows
    cache.cache_clear()
    theta_m = pair.mesh_angle
    cfg = [{"faults": [Crack(member, tooth, depth=1.2e-3)], "initial_angle": tooth * theta_m},
           {"faults": [Crack(member, 0, depth=1.2e-3)]},
           {"faults": [Crack(member, 0, depth=1.2e-3)], "initial_angle": tooth * theta_m}]
    r = gearsim.simulate_batch(pair, cfg, duration=0.12, transient=0.01, method=method)
    assert cache.cache_info().misses == 1  # one table for the three
    scale = np.abs(r["dte"][1]).max()
    # RK4's grid is the same in every mesh cycle (1e-9: rounding); the exponential integrator
    # steps in time, and rounding of the angles can move a stiffness breakpoint across a
    # step's end, which changes the result by the method's truncation error (2e-6, measured
    # 5e-6 of the peak here)
    tol = 1e-9 if method == "rk4" else 5e-5
    assert np.max(np.abs(r["dte"][0] - r["dte"][1])) < tol * scale
    # and the shift is not a no-op: the fault on tooth 0 seen from cycle t is elsewhere
    assert np.max(np.abs(r["dte"][2] - r["dte"][1])) > 1e-3 * scale


def test_chunks_of_the_batch_do_not_change_the_results(pair, monkeypatch):
    import gearsim.dynamics.simulation as dyn
    cfg = [{"faults": [Crack("pinion", 2, depth=1e-3)]},
           {"operating": Operating(speed_rpm=900.0)},
           {"faults": [Spall("gear", 4, center=pair.gear.pitch_radius, length=1e-3,
                             width=4e-3, depth=3e-4)]}]
    whole = gearsim.simulate_batch(pair, cfg, duration=0.02, store_state=True)
    monkeypatch.setattr(dyn, "KERNEL_CHUNK_BYTES", 1)  # one configuration per chunk
    split = gearsim.simulate_batch(pair, cfg, duration=0.02, store_state=True)
    for key in ("dte", "mesh_force", "housing_acceleration", "pinion_angle", "state"):
        assert np.array_equal(whole[key], split[key]), key
    assert whole["state"].shape == (3, whole["time"].size, 15)


def test_simulate_takes_one_fault_or_fault_mappings(pair):
    crack = Crack("pinion", 3, depth=1e-3)
    one = gearsim.simulate(pair, Operating(1000.0, 30.0), faults=crack, duration=0.02,
                           transient=0.01)
    assert one.faults == (crack,)
    mapped = gearsim.simulate(pair, Operating(1000.0, 30.0), duration=0.02, transient=0.01,
                              faults=[{"type": "crack", "member": "pinion", "tooth": 3,
                                       "depth": 1e-3}])
    assert mapped.faults == (crack,)
    assert np.array_equal(one.housing_acceleration, mapped.housing_acceleration)


def test_two_encoders_read_the_deflection_plus_the_static_error_minus_the_bearings(pair):
    # q = r_bp theta_p - r_bg theta_g = delta + e(t) - ((x_p - x_g) cos a + (y_p - y_g) sin a):
    # with a run-out at shaft order 1 the shafts turn to follow e(t), so the encoders read
    # it in full while the mesh deflection (dte) hardly moves at that order
    runout = 5e-6
    cfg = {"faults": [Crack("pinion", 3, depth=1e-3)],
           "parameters": DynamicParameters(transmission_error_terms=((1.0, runout, 0.3),))}
    wanted = ["dte", "pinion_angle", "encoder_transmission_error"]
    # the identity at the kernel's own instants (oversample 1: no decimation filter)
    raw = simulate_batch(pair, [cfg], duration=0.12, store_state=True, oversample=1,
                         outputs=wanted)
    q, st = raw["encoder_transmission_error"][0], raw["state"][0]
    np.testing.assert_array_equal(q, st[:, 4])
    a = pair.working_pressure_angle
    bearings = (st[:, 0] - st[:, 2]) * math.cos(a) + (st[:, 1] - st[:, 3]) * math.sin(a)
    e = runout * np.sin(raw["pinion_angle"][0] + 0.3)
    assert np.abs(bearings).max() > 0.5e-6  # the bearings' part is there, micrometres
    np.testing.assert_allclose(q, raw["dte"][0] + e - bearings, rtol=0, atol=1e-6 * runout)
    # decimated (the default oversample), at shaft order 1: the run-out in full in q
    out = simulate_batch(pair, [cfg], duration=0.12, store_state=True, outputs=wanted)
    q = out["encoder_transmission_error"][0]
    np.testing.assert_array_equal(q, out["state"][0][:, 4])
    phi = out["pinion_angle"][0]
    basis = np.column_stack([np.sin(phi), np.cos(phi), np.ones_like(phi)])
    order1 = lambda x: np.hypot(*np.linalg.lstsq(basis, x, rcond=None)[0][:2])
    assert order1(q) == pytest.approx(runout, rel=0.01)
    assert order1(out["dte"][0]) < 0.01 * runout
    # on request only: the default outputs are the first four, which it changes none of
    plain = simulate_batch(pair, [cfg], duration=0.12)
    assert "encoder_transmission_error" not in plain and "state" not in plain
    np.testing.assert_array_equal(plain["dte"], out["dte"])
    alone = simulate_batch(pair, [cfg], duration=0.12, outputs=["encoder_transmission_error"])
    assert set(alone) & set(gearsim.dynamics.SIGNALS) == {"encoder_transmission_error"}
    assert "state" not in alone
    np.testing.assert_array_equal(alone["encoder_transmission_error"][0], q)
