"""The housing path's signed modal gains and the anti-alias filter's order."""

import numpy as np
import pytest

import gearsim
from gearsim import DynamicParameters, HousingModel, Operating, ParameterError, simulate_batch
from gearsim.dynamics.sensor import _sensor_matrices

PAIR = gearsim.preset("seed_dynamics")


def _response(housing, f):
    """The chain's transfer function from the sensor force to the reading at ``f`` (Hz)."""
    A, b = _sensor_matrices(PAIR, DynamicParameters(housing=housing), 20_000.0)
    out = np.zeros(A.shape[0])
    out[-2] = 1.0
    return np.array([out @ np.linalg.solve(2j * np.pi * x * np.eye(A.shape[0]) - A, b)
                     for x in np.atleast_1d(f)])


@pytest.mark.parametrize("order", [2, 6, 8])
def test_the_anti_alias_filter_is_a_butterworth_of_its_order(order):
    # one housing mode: the reading is the mode's acceleration through the filter, so the
    # ratio of two orders' responses is the ratio of the Butterworth magnitudes
    # 1 / sqrt(1 + (f / f_c)^(2 N)) (Butterworth's maximally flat low-pass)
    f_c = 0.4 * 20_000.0
    f = np.array([500.0, 4000.0, f_c, 9000.0, 15000.0])
    one = dict(frequencies=(3000.0,), damping_ratios=(0.05,), modal_masses=(2.0,))
    ratio = np.abs(_response(HousingModel(**one, anti_alias_order=order), f)
                   / _response(HousingModel(**one), f))
    butterworth = lambda n: 1 / np.sqrt(1 + (f / f_c) ** (2 * n))  # noqa: E731
    np.testing.assert_allclose(ratio, butterworth(order) / butterworth(4), rtol=1e-9)
    # at the corner both are at -3 dB: the ratio is 1 whatever the order
    assert ratio[2] == pytest.approx(1.0, rel=1e-9)


def test_a_negative_gain_flips_its_mode_and_the_modes_add_up():
    cfg = {"operating": Operating(1000.0, 30.0), "faults": [gearsim.Crack("pinion", 0, 1e-3)]}
    two = dict(frequencies=(1500.0, 4200.0), damping_ratios=(0.03, 0.04),
               modal_masses=(2.0, 3.0))

    def run(housing):
        return simulate_batch(PAIR, [{**cfg, "parameters": DynamicParameters(housing=housing)}],
                              duration=0.05, transient=0.02,
                              outputs=["housing_acceleration"])["housing_acceleration"][0]

    plus = run(HousingModel(**two))
    minus = run(HousingModel(**two, mode_signs=(1, -1)))
    first = run(HousingModel(frequencies=(1500.0,), damping_ratios=(0.03,),
                             modal_masses=(2.0,)))
    both_negative = run(HousingModel(**two, mode_signs=(-1, -1)))
    scale = np.max(np.abs(plus))
    np.testing.assert_allclose(both_negative, -plus, atol=1e-12 * scale)
    np.testing.assert_allclose(plus + minus, 2 * first, atol=1e-9 * scale)  # linear in each
    assert np.max(np.abs(plus - minus)) > 0.1 * scale
    assert HousingModel(**two, mode_signs=(1, -1)).signed_modal_masses == (2.0, -3.0)
    for bad in ((1,), (1, 0), (1, 2)):
        with pytest.raises(ParameterError, match="mode_signs"):
            HousingModel(**two, mode_signs=bad)
    for bad in (3, 10, True):
        with pytest.raises(ParameterError, match="anti_alias_order"):
            HousingModel(**two, anti_alias_order=bad)
