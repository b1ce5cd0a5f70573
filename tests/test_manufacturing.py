"""ISO 1328-1 manufacturing deviations: the tolerance formulas, the draws against them, and
the tooth pairs' separation along the line of action."""

import dataclasses
import math

import numpy as np
import pytest

import gearsim
from gearsim import ParameterError
from gearsim.mesh import mesh_positions
from gearsim.manufacturing import (GearDeviations, ToothSeparation, draw_deviations,
                                   tolerances, tooth_separation)

PAIR = gearsim.preset("seed_dynamics")  # m = 3 mm, 26 and 31 teeth


def test_tolerances_follow_the_iso_formulas_and_their_rounding():
    # the pinion: m = 3 mm, d = 78 mm; by hand from ISO 1328-1:2013, class 5 (step 1):
    # f_pT = 0.078 + 1.2 + 5 = 6.278 -> 6.3; F_pT = 0.156 + 0.55 sqrt(78) + 2.1 + 12 =
    # 19.11 -> 19; f_fa = 1.65 + 5 = 6.65 -> 6.7; f_Ha = 1.2 + 0.078 + 4 = 5.278 -> 5.3;
    # F_a = hypot(6.65, 5.278) = 8.49 -> 8.5; F_r = 0.9 x 19 = 17.1 -> 17
    t = tolerances(PAIR.pinion, 5)
    um = {k: v * 1e6 for k, v in dataclasses.asdict(t).items() if k != "grade"}
    assert um == pytest.approx({"single_pitch": 6.3, "cumulative_pitch": 19.0,
                                "profile_form": 6.7, "profile_slope": 5.3,
                                "profile_total": 8.5, "runout": 17.0})
    # one class coarser: sqrt(2) times, before the rounding
    t6 = tolerances(PAIR.pinion, 6)
    assert t6.single_pitch * 1e6 == pytest.approx(round(6.278 * math.sqrt(2), 1))
    assert t6.cumulative_pitch * 1e6 == round(19.108 * math.sqrt(2))
    # the gear's larger diameter (93 mm) widens the pitch tolerances
    assert tolerances(PAIR.gear, 6).cumulative_pitch > t6.cumulative_pitch
    for grade in (0, 12, 5.5, True):
        with pytest.raises(ParameterError, match="grade"):
            tolerances(PAIR.pinion, grade)
    tiny = dataclasses.replace(PAIR.pinion, module=0.2e-3, bore_radius=1e-3)
    with pytest.raises(ParameterError, match="0.5 to 70 mm"):
        tolerances(tiny, 6)


@pytest.mark.parametrize("grade", [4, 6, 8])
def test_draws_close_over_the_revolution_and_stay_within_the_tolerances(grade):
    rng = np.random.default_rng(grade)
    t = tolerances(PAIR.gear, grade)
    used = {k: [] for k in ("single_pitch", "cumulative_pitch", "runout", "profile_slope",
                            "profile_form")}
    for _ in range(40):
        d = draw_deviations(PAIR.gear, grade, rng)
        # the single pitch deviations close: their sum is zero, the cumulative deviation of
        # the last tooth returns to the first's
        assert abs(d.single_pitch.sum()) < 1e-18
        assert d.cumulative_pitch[-1] == pytest.approx(0.0, abs=1e-18)
        np.testing.assert_allclose(np.cumsum(d.single_pitch), d.cumulative_pitch, atol=1e-18)
        m = d.measured()
        for key in used:
            used[key].append(m[key] / getattr(t, key))
        # the form deviation is measured from the mean profile line: no mean, no slope
        u = np.linspace(0, 1, d.profile_form.shape[1])
        line = np.polyfit(u, d.profile_form.T, 1)
        assert np.max(np.abs(line)) < 1e-3 * np.max(np.ptp(d.profile_form, axis=1))
    for key, shares in used.items():
        shares = np.array(shares)
        assert shares.max() <= 1.0 + 1e-9, key          # within the class's tolerance
        assert np.median(shares) > 0.3, key             # and a real share of it
    # the random single pitch deviations vary tooth to tooth: neighbours barely correlate
    d = draw_deviations(PAIR.gear, grade, np.random.default_rng(99))
    fp = d.single_pitch
    assert abs(np.corrcoef(fp[1:], fp[:-1])[0, 1]) < 0.5


def test_a_coarser_class_draws_larger_deviations():
    fine = [draw_deviations(PAIR.pinion, 4, np.random.default_rng(i)).measured()
            for i in range(20)]
    coarse = [draw_deviations(PAIR.pinion, 8, np.random.default_rng(i)).measured()
              for i in range(20)]
    for key in ("single_pitch", "cumulative_pitch", "runout"):
        ratio = np.median([c[key] for c in coarse]) / np.median([f[key] for f in fine])
        assert 3.0 < ratio < 5.5, key  # (sqrt 2)^4 = 4 between classes 4 and 8


def _ideal(member, **kw):
    z = member.teeth
    base = dict(single_pitch=np.zeros(z), cumulative_pitch=np.zeros(z), eccentricity=0.0,
                eccentricity_phase=0.0, profile_slope=np.zeros(z),
                profile_form=np.zeros((z, 33)), tolerances=tolerances(member, 6))
    base.update(kw)
    return GearDeviations(**base)


def test_a_pure_eccentricity_separates_the_pairs_once_per_revolution_by_its_amplitude():
    e = 12e-6
    sep = ToothSeparation(PAIR, _ideal(PAIR.pinion, eccentricity=e, eccentricity_phase=0.4),
                          _ideal(PAIR.gear))
    angle = np.linspace(0, 4 * np.pi, 4001)  # two pinion revolutions
    s = sep.separation(angle)
    assert s.shape == (4001, PAIR.max_pairs)
    np.testing.assert_allclose(s[:, 0], s[:, 1], atol=1e-18)  # the gear body moves as one
    assert s[:, 0].max() == pytest.approx(e, rel=1e-5)
    assert s[:, 0].min() == pytest.approx(-e, rel=1e-5)
    spectrum = np.abs(np.fft.rfft(s[:-1, 0]))
    assert np.argmax(spectrum) == 2  # once per revolution: 2 cycles in 2 revolutions
    # the gear's eccentricity: once per gear revolution (z_g / z_p pinion revolutions)
    sep = ToothSeparation(PAIR, _ideal(PAIR.pinion), _ideal(PAIR.gear, eccentricity=e))
    rev = 2 * np.pi * PAIR.gear.teeth / PAIR.pinion.teeth
    angle = np.linspace(0, rev, 3101)
    s = sep.separation(angle)[:, 0]
    assert np.ptp(s) == pytest.approx(2 * e, rel=1e-5)
    assert s[0] == pytest.approx(s[-1], abs=1e-12 * e)


def test_a_pitch_deviation_moves_its_own_tooth_pairs_by_its_projection():
    # pinion tooth 3 a pitch of 10 um ahead of its place: every pair it forms touches
    # 10 um cos(alpha) earlier (r_b / r), the others not at all
    fp = np.zeros(PAIR.pinion.teeth)
    fp[3] = 10e-6
    sep = ToothSeparation(PAIR, _ideal(PAIR.pinion, cumulative_pitch=fp), _ideal(PAIR.gear))
    angle = np.linspace(0, 2 * np.pi, 5201, endpoint=False)
    s = sep.separation(angle)
    tooth = np.mod(mesh_positions(PAIR, angle)["cycle"], PAIR.pinion.teeth)
    ratio = PAIR.pinion.base_radius / PAIR.pinion.pitch_radius
    np.testing.assert_allclose(s[tooth == 3], -10e-6 * ratio, rtol=1e-12)
    assert np.all(s[tooth != 3] == 0.0)
    # a profile slope: its rise over the active profile, half of it each side of the middle
    slope = np.zeros(PAIR.gear.teeth)
    slope[5] = 4e-6
    sep = ToothSeparation(PAIR, _ideal(PAIR.pinion), _ideal(PAIR.gear, profile_slope=slope))
    geo = mesh_positions(PAIR, angle)
    on = (np.mod(geo["cycle"], PAIR.gear.teeth) == 5) & geo["in_contact"]
    s = sep.separation(angle)[on]
    assert s.max() - s.min() == pytest.approx(4e-6, rel=0.01)


def test_the_separation_is_reproducible_and_keyed():
    a = tooth_separation(PAIR, 6, np.random.default_rng(5))
    b = tooth_separation(PAIR, 6, np.random.default_rng(5))
    c = tooth_separation(PAIR, (6, 7), np.random.default_rng(5))
    angle = np.linspace(0, 1, 50)
    assert a.key() == b.key() != c.key()
    np.testing.assert_array_equal(a.separation(angle), b.separation(angle))
    with pytest.raises(ParameterError, match="pinion"):
        ToothSeparation(PAIR, a.gear, a.gear)
    with pytest.raises(ValueError):  # read-only: the key stays the object's
        a.pinion.single_pitch[0] = 1.0


def test_the_dynamics_follow_the_deviations_from_tooth_to_tooth():
    # simulated with the deviations (the per-pair contact of gearsim.dynamics): the mean
    # deflection over each mesh cycle follows the separation of the pair that touches first
    # (the quasi-static delta = e_first + F / k), so a class-9 gear shows tooth-to-tooth
    # variation of tens of micrometres where the ideal gear's cycles are alike to 0.2 %;
    # the tolerances scale by (sqrt 2)^(A - 5), and while the teeth stay in contact the
    # response is linear in them: class 3 is twice as far from the ideal gear as class 1
    # (1.99 measured), which approaches it as the class gets finer
    from gearsim import Operating, mesh_stiffness, simulate_batch
    op = Operating(1000.0, 30.0)
    seps = {g: tooth_separation(PAIR, g, np.random.default_rng(3)) for g in (1, 3, 9)}
    cfgs = [{"operating": op}] + [{"operating": op, "tooth_separation": s}
                                  for s in seps.values()]
    r = simulate_batch(PAIR, cfgs, duration=0.06, transient=0.03, oversample=1,
                       outputs=["dte", "mesh_force", "pinion_angle"])
    phi = r["pinion_angle"][0]
    cycle = np.floor(phi / PAIR.mesh_angle).astype(int)
    cycles = np.unique(cycle)[1:-1]

    def cycle_means(x):
        return np.array([x[cycle == c].mean() for c in cycles])

    ideal = cycle_means(r["dte"][0])
    assert ideal.std() < 5e-3 * ideal.mean()
    in_contact = mesh_stiffness(PAIR, angles=phi).pair_stiffness > 0
    for i, (grade, sep) in enumerate(seps.items(), start=1):
        first = np.where(in_contact, sep.separation(phi), np.inf).min(axis=-1)
        m, p = cycle_means(r["dte"][i]), cycle_means(first)
        assert np.corrcoef(m, p)[0, 1] > (0.99 if grade < 9 else 0.9), grade
        assert m.std() == pytest.approx(p.std(), rel=0.05 if grade < 9 else 0.2), grade
    assert cycle_means(r["dte"][3]).std() > 10e-6            # class 9: tens of micrometres
    assert r["mesh_force"][1:3].min() > 0                     # classes 1, 3 stay in contact
    dist = [np.sqrt(np.mean((r["dte"][i] - r["dte"][0]) ** 2)) for i in (1, 2, 3)]
    assert dist[1] / dist[0] == pytest.approx(2.0, rel=0.05)
    assert dist[0] < dist[1] < dist[2]
