"""The exponential integrator (``method="exponential"``), its tooth separations (per-pair
contact) and the finite-width contact at spall edges: against DOP853 on the same model,
convergence, closed forms, and the smoothness of a spall edge's effect."""

import dataclasses
import math

import numpy as np
import pytest

import gearsim
from gearsim import Crack, DynamicParameters, Operating, ParameterError, Spall
from gearsim.dynamics import simulate_batch
from gearsim.dynamics.reference import reference_exponential


@pytest.fixture(scope="module")
def pair():
    return gearsim.preset("seed_dynamics")


def _rel_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2) / np.mean(b ** 2)))


@dataclasses.dataclass(frozen=True)
class ShortTooth:
    """A tooth separation: pinion tooth ``tooth`` short by ``depth`` (m) along the line of
    action over its whole flank (a pitch-like deviation), every other tooth exact."""

    pair: object
    tooth: int
    depth: float

    def separation(self, angle):
        geo = gearsim.mesh.mesh_positions(self.pair, np.asarray(angle, dtype=float))
        return np.where(np.mod(geo["cycle"], self.pair.pinion.teeth) == self.tooth,
                        self.depth, 0.0)

    def key(self):
        return f"short-pinion-tooth-{self.tooth}-{self.depth!r}"


@dataclasses.dataclass(frozen=True)
class Uniform:
    """The same separation on every pair: the model's mean transmission error e_0."""

    pair: object
    depth: float

    def separation(self, angle):
        angle = np.asarray(angle, dtype=float)
        return np.full(angle.shape + (self.pair.max_pairs,), self.depth)

    def key(self):
        return f"uniform-{self.depth!r}"


HOUSING = gearsim.HousingModel(anti_alias_cutoff=0.1)  # 8 kHz at the 80 kHz of these tests
CASES = {
    # the faulty teeth mesh inside the record (cycles 1 and 2 at 1000 rpm)
    "healthy": {},
    "cracked": {"faults": [Crack("pinion", 1, depth=1.5e-3)]},
    "spalled": {"faults": [Spall("pinion", 1, center=0.0392, length=2e-3, width=6e-3,
                                 depth=5e-4)]},
    "contact loss": {"operating": Operating(load_torque=2.0),
                     "parameters": DynamicParameters(transmission_error_amplitude=20e-6)},
}


@pytest.mark.parametrize("case", list(CASES))
def test_accuracy_against_dop853(pair, case):
    # the same model (stiffness rows, contact) by solve_ivp at rtol 1e-10, the housing path in
    # its ODE; at the default step (four 80 kHz samples) the measured errors are DTE 2.5e-6
    # (healthy, cracked, spalled) and 4.3e-5 (contact loss), housing 9e-4 (the floor of the
    # sensor chain's cubic input, as RK4's)
    cfg = dict(CASES[case])
    par = cfg.get("parameters", DynamicParameters())
    cfg["parameters"] = dataclasses.replace(par, housing=HOUSING)
    kw = dict(duration=0.005, transient=0.002, sample_rate=80_000.0)
    ref = reference_exponential(pair, cfg, rtol=1e-10, **kw)
    ours = simulate_batch(pair, [cfg], oversample=1, **kw)
    assert _rel_rms(ours["dte"][0], ref["dte"]) < 2e-4
    assert _rel_rms(ours["mesh_force"][0], ref["mesh_force"]) < 3e-3
    assert _rel_rms(ours["housing_acceleration"][0], ref["housing_acceleration"]) < 5e-3
    if case == "contact loss":
        assert np.any(ref["mesh_force"] == 0.0)  # the contact opens in this window


@pytest.mark.parametrize("case", ["cracked", "contact loss"])
def test_converges_at_fourth_order(pair, case):
    # halving the step divides the error by about 16 (measured 14 to 16)
    cfg = [CASES[case]]
    kw = dict(duration=0.01, transient=0.01, sample_rate=80_000.0, oversample=1)
    runs = {n: simulate_batch(pair, cfg, substeps=n, **kw)["dte"][0] for n in (1, 2, 4, 32)}
    err = [np.sqrt(np.mean((runs[n] - runs[32]) ** 2)) for n in (1, 2, 4)]
    orders = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    assert np.all(orders > 3.3), orders


def test_uniform_separation_is_the_mean_transmission_error(pair):
    # sum_i k_i (delta - e) over the pairs in contact is k (delta - e): the per-pair contact
    # with one separation on every pair is the model with that mean transmission error
    kw = dict(duration=0.01, transient=0.03, oversample=1, sample_rate=80_000.0)
    for contact_loss in (True, False):
        par = DynamicParameters(contact_loss=contact_loss)
        a = simulate_batch(pair, [{"tooth_separation": Uniform(pair, 1e-6),
                                   "parameters": par}], **kw)
        b = simulate_batch(pair, [{"parameters": dataclasses.replace(
            par, transmission_error_mean=1e-6)}], **kw)
        # the fast path of b steps four samples at once: its own truncation error, 2.5e-6
        assert _rel_rms(a["mesh_force"][0], b["mesh_force"][0]) < 1e-5
        assert _rel_rms(a["dte"][0] - 1e-6, b["dte"][0]) < 1e-5


def test_a_short_tooth_carries_no_load_below_its_separation(pair):
    # quasi-static (20 rpm): while another pair is in contact the short tooth's approach
    # delta - 5 um < 0, so the other pairs carry the whole load, delta = W / k_other (each
    # pair's stiffness share at equal approach); where only the short tooth's pair is in
    # contact it closes its 5 um first, delta = 5 um + W / k
    sep = ShortTooth(pair, 3, 5e-6)
    op = Operating(speed_rpm=20.0, load_torque=30.0)
    r = simulate_batch(pair, [{"tooth_separation": sep, "operating": op}], duration=0.6,
                       transient=0.05, sample_rate=2000.0)
    phi = r["pinion_angle"][0]
    ms = gearsim.mesh_stiffness(pair, angles=phi)
    geo = gearsim.mesh.mesh_positions(pair, phi)
    short = (np.mod(geo["cycle"], 26) == 3) & ms.in_contact
    W = 30.0 / pair.gear.base_radius
    k_other = np.where(short, 0.0, ms.pair_stiffness).sum(axis=1)
    alone = k_other == 0.0
    expected = np.where(alone, 5e-6 + W / ms.stiffness, W / np.where(alone, 1.0, k_other))
    # away from the changes of the stiffness (and the ringing after them, 40 samples here)
    change = np.abs(np.diff(ms.pair_stiffness.sum(axis=1) - k_other)) + np.abs(
        np.diff(k_other)) > 1e-2 * k_other.max()
    near = np.convolve(np.append(change, False), np.ones(11), mode="same") > 0
    assert (short.any(axis=1) & ~alone & ~near).sum() > 20 and (alone & ~near).sum() > 5
    np.testing.assert_allclose(r["dte"][0][~near], expected[~near], rtol=0.01)


def test_a_short_tooth_against_dop853(pair):
    sep = ShortTooth(pair, 3, 5e-6)
    cfg = {"tooth_separation": sep, "parameters": DynamicParameters(housing=HOUSING)}
    kw = dict(duration=0.004, transient=0.0085, sample_rate=80_000.0)  # tooth 3 in slot 1
    ref = reference_exponential(pair, cfg, rtol=1e-10, **kw)
    ours = simulate_batch(pair, [cfg], oversample=1, **kw)
    # steps of four samples, as without a separation: 1.2e-5 measured (2e-8 sample by
    # sample), and fourth order as the step is halved
    error = _rel_rms(ours["dte"][0], ref["dte"])
    assert error < 5e-5
    half = simulate_batch(pair, [cfg], oversample=1, substeps=2, **kw)
    assert _rel_rms(half["dte"][0], ref["dte"]) < error / 8
    assert _rel_rms(ours["housing_acceleration"][0], ref["housing_acceleration"]) < 3e-3


def test_tooth_separation_is_checked_and_rk4_refuses_it(pair):
    class Wrong:
        def separation(self, angle):
            return np.zeros(np.shape(angle))

        def key(self):
            return "wrong"

    with pytest.raises(ParameterError, match=r"tooth_separation.separation\(angle\) must have "
                                             r"shape angle.shape \+ \(max_pairs,\)"):
        simulate_batch(pair, [{"tooth_separation": Wrong()}], duration=0.01)
    with pytest.raises(ParameterError, match="must have methods separation"):
        simulate_batch(pair, [{"tooth_separation": object()}], duration=0.01)
    with pytest.raises(ParameterError, match="method='rk4' does not support tooth_separation"):
        simulate_batch(pair, [{"tooth_separation": Uniform(pair, 0.0)}], duration=0.01,
                       method="rk4")
    with pytest.raises(ParameterError, match="method"):
        simulate_batch(pair, [{}], duration=0.01, method="euler")


def _spall_with_edges(pair, spall, low, high):
    """The spall with its edges at centreline heights low, high (m)."""
    from gearsim.fault_placement import flank_height
    gear = pair.pinion
    radii = np.linspace(pair.start_of_active_profile("pinion"), gear.addendum_radius, 4001)
    heights = flank_height(gear, radii)
    return dataclasses.replace(spall, length=high - low,
                               center=float(np.interp(0.5 * (low + high), heights, radii)))


def test_a_spall_edge_moves_the_signal_smoothly(pair):
    # the contact band (2 x 47 um at the pitch point) takes the load off over its passage:
    # moving an edge by 1 um changes the housing signal by a tenth of 10 um (0.100 measured
    # for both edges; with a line contact the edge is a step whose effect the step grid sets)
    from gearsim.fault_placement import flank_height
    spall = Spall("pinion", 3, center=1.01 * pair.pinion.pitch_radius, length=1.6e-3,
                  width=5e-3, depth=0.5e-3)
    y = float(flank_height(pair.pinion, spall.center))
    lo, hi = y - 0.8e-3, y + 0.8e-3
    copies = [spall] + [_spall_with_edges(pair, spall, lo, hi + d) for d in (1e-6, 10e-6)] + [
        _spall_with_edges(pair, spall, lo - d, hi) for d in (1e-6, 10e-6)]
    cfgs = [{"faults": [s]} for s in copies] + [{}]
    x = simulate_batch(pair, cfgs, duration=0.12, transient=0.02)["housing_acceleration"]
    whole = np.linalg.norm(x[0] - x[-1])
    d = [np.linalg.norm(x[i] - x[0]) / whole for i in range(1, 5)]
    assert d[1] > 0.02 and d[3] > 0.02  # 10 um is seen
    assert 0.08 < d[0] / d[1] < 0.12 and 0.08 < d[2] / d[3] < 0.12, d


def test_a_spall_converges_as_the_step_is_halved(pair):
    # every stiffness breakpoint (contact start and end, the band's ends at the spall's
    # edges) is a step boundary: halving the step changes the housing signal by 7e-5 of its
    # RMS (measured; RK4 on its graded grid 1.3e-3)
    cfg = [{"faults": [Spall("pinion", 3, center=1.01 * pair.pinion.pitch_radius,
                             length=1.6e-3, width=5e-3, depth=0.5e-3)]}]
    kw = dict(duration=0.12, transient=0.02)
    a = simulate_batch(pair, cfg, **kw)["housing_acceleration"][0]
    b = simulate_batch(pair, cfg, substeps=2, **kw)["housing_acceleration"][0]
    assert _rel_rms(b, a) < 1e-3


@pytest.mark.parametrize("faults", [
    [Crack("pinion", 3, depth=1.5e-3)],
    [Crack("gear", 5, depth=1e-3, front="parabolic")],
    [Spall("pinion", 3, center=0.0392, length=2e-3, width=6e-3, depth=5e-4)],
    [Spall("pinion", 3, center=0.0395, length=2e-3, width=6e-3, depth=0.5e-3,
           shape="elliptical", angle=0.3)],
    [Crack("pinion", 3, depth=1e-3), Spall("pinion", 3, center=0.0395, length=1.5e-3,
                                           width=5e-3, depth=0.3e-3, offset=-5e-3),
     Crack("gear", 7, depth=1.2e-3)],
])
def test_stiffness_rows_match_the_slice_model(pair, faults):
    # the integrator's piecewise cubic rows against mesh_stiffness at random angles, with
    # the operating torque's contact band at spall edges (largest error 6e-6 of the peak)
    from gearsim.dynamics.prepare import spall_torque
    from gearsim.dynamics.stiffness import INTERPOLATION_TOLERANCE, fault_rows
    from gearsim.dynamics.tables import _normalised_faults
    normal, _ = _normalised_faults(tuple(faults))
    torque = spall_torque(pair, normal, Operating())
    row_of, rows = fault_rows(pair, normal, "improved", torque)
    theta_m = pair.mesh_angle
    psi = np.random.default_rng(0).uniform(0.0, theta_m, 400)
    k_max = gearsim.mesh_stiffness(pair).stiffness.max()
    worst = 0.0
    for c in np.flatnonzero(row_of >= 0)[:6]:
        exact = gearsim.mesh_stiffness(pair, faults=normal, angles=c * theta_m + psi,
                                       torque=torque).stiffness
        worst = max(worst, np.max(np.abs(rows.evaluate(row_of[c], psi) - exact)))
    assert worst < 2 * INTERPOLATION_TOLERANCE * k_max
