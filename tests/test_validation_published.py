"""Published values, at the tolerance the source supports."""

import pytest

import gearsim
from gearsim.iso6336 import iso6336_stiffness
from gearsim.validation import THESIS_HEALTHY


def test_iso6336_single_stiffness_by_hand(validation_pair):
    # z1 = z2 = 40, x = 0: q' = 0.04723 + (0.15551 + 0.25791) / 40
    q = 0.04723 + (0.15551 + 0.25791) / 40
    iso = iso6336_stiffness(validation_pair)
    assert iso["theoretical_single_stiffness_per_width"] == pytest.approx(1 / q, rel=1e-12)
    assert iso["single_stiffness_per_width"] == pytest.approx(0.8 * 0.975 / q, rel=1e-12)
    assert iso["mesh_stiffness_per_width"] == pytest.approx(
        0.8 * 0.975 / q * (0.75 * validation_pair.contact_ratio + 0.25), rel=1e-12)


def test_iso6336_basic_rack_factor_is_the_mean_of_the_two_gears(validation_pair):
    # 9.3.2.5: C_B = 0.5 (C_B1 + C_B2); dedenda 1.25 m and 1.6 m give 0.975 and 0.8, so 0.8875
    # whichever gear is the pinion
    deep = validation_pair.gear.replace(dedendum_coefficient=1.6)
    for pair in (validation_pair.replace(gear=deep),
                 validation_pair.replace(pinion=deep, gear=validation_pair.pinion)):
        assert iso6336_stiffness(pair)["C_B"] == pytest.approx(0.8875, rel=1e-12)


def test_improved_model_against_the_thesis_fem(validation_pair):
    # The thesis's FEM gives 3.38e8 / 2.15e8 N/m (max / min). Our improved body model is built
    # from published closed forms only (see docs/stiffness.md); it lands within 6 %. A regression
    # beyond that means the model changed, not that the FEM did.
    r = gearsim.mesh_stiffness(validation_pair, body="improved")
    fem = THESIS_HEALTHY["fem"]
    assert r.stiffness.max() == pytest.approx(fem["k_max"], rel=0.06)
    assert r.stiffness.min() == pytest.approx(fem["k_min"], rel=0.06)


def test_classic_model_overestimates_double_contact(validation_pair):
    # Without structural coupling, double contact is the plain sum of two pairs: stiffer than
    # the thesis's FEM, which includes the coupling through the gear body.
    r = gearsim.mesh_stiffness(validation_pair, body="classic")
    assert r.stiffness.max() > 1.1 * THESIS_HEALTHY["fem"]["k_max"]
    assert r.stiffness.min() == pytest.approx(THESIS_HEALTHY["fem"]["k_min"], rel=0.10)
