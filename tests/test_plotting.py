"""The figures of gearsim.plotting: what they draw is the result's numbers, every axis has a
unit, the spectrum covers the whole band, and a path in gives the path back."""

import math
import re

import matplotlib
import numpy as np
import pytest

import gearsim
from gearsim.plotting import mesh_cycle_envelope

matplotlib.use("Agg")

UNIT = re.compile(r"\((?:[^()]*)\)$")


def _axes_have_units(fig):
    for ax in fig.axes:
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            assert UNIT.search(label), f"axis label without a unit: {label!r}"


@pytest.fixture(scope="module")
def cracked():
    pair = gearsim.preset("seed_validation")
    return gearsim.mesh_stiffness(pair, faults=[gearsim.Crack(member="pinion", tooth=3,
                                                              depth=1.5e-3)],
                                  points_per_mesh=40)


def test_envelope_is_the_stiffness_of_each_mesh_cycle(cracked):
    cycle, k_max, k_min, k_mean = mesh_cycle_envelope(cracked)
    z = cracked.pair.pinion.teeth
    assert cycle.tolist() == list(range(z))  # one repeat period of a 40/40 pair
    per = cracked.stiffness.reshape(z, -1)   # 40 points in each cycle, in order
    np.testing.assert_array_equal(k_max, per.max(axis=1))
    np.testing.assert_array_equal(k_min, per.min(axis=1))
    np.testing.assert_allclose(k_mean, per.mean(axis=1), rtol=1e-14)
    # the cracked tooth weakens the cycles in which it meshes (single contact in cycle 3,
    # double contact with it in cycles 2 and 3), not the others
    healthy = np.delete(k_min, [2, 3, 4])
    assert k_min[3] < healthy.min()
    np.testing.assert_allclose(healthy, healthy[0], rtol=1e-9)


def test_overview_and_plot_write_files_with_units(tmp_path, cracked):
    fig = cracked.plot_overview()
    assert len(fig.axes) == 3  # envelope, one mesh period, the faulty tooth's passage
    _axes_have_units(fig)
    one_period = fig.axes[1].get_lines()[0].get_xdata()
    assert np.ptp(one_period) == pytest.approx(1.0, abs=1.0 / 40)
    matplotlib.pyplot.close(fig)
    assert cracked.plot_overview(tmp_path / "o.png") == tmp_path / "o.png"
    assert cracked.plot(tmp_path / "k.svg", unit="deg") == tmp_path / "k.svg"
    assert (tmp_path / "o.png").stat().st_size > 1000
    assert "pinion angle (deg)" in (tmp_path / "k.svg").read_text()


def test_vibration_spectrum_covers_the_full_band_and_a_zoom(tmp_path):
    r = gearsim.simulate(gearsim.preset("seed_dynamics"), duration=0.1)
    fig = r.plot(zoom_frequency=2000.0)
    _axes_have_units(fig)
    full, zoom = fig.axes[2], fig.axes[3]
    nyquist_khz = r.sample_rate / 2 / 1e3
    assert full.get_lines()[0].get_xdata()[-1] == pytest.approx(nyquist_khz)
    assert zoom.get_lines()[0].get_xdata()[-1] <= 2.0
    fm = 1000 / 60 * 26
    marks = [ln.get_xdata()[0] for ln in full.get_lines()[1:]]
    assert marks == pytest.approx(fm * np.arange(1, math.floor(nyquist_khz * 1e3 / fm) + 1)
                                  / 1e3)
    matplotlib.pyplot.close(fig)
    assert r.plot(tmp_path / "v.png") == tmp_path / "v.png"
    with pytest.raises(ValueError, match="zoom_frequency"):
        r.plot(zoom_frequency=0.0)
