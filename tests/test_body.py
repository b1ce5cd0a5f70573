import math
import warnings

import numpy as np
import pytest

from gearsim import ValidityWarning
from gearsim.body import (BodyCouplingModel, _halfplane_matrix, body_compliance,
                          sainsot_coefficients)
from conftest import make_gear


def test_sainsot_polynomials_by_hand(validation_pair):
    # h_f = 56.25/20 = 2.8125, theta_f = 0.054301 rad; evaluated by hand from Table 1
    c = sainsot_coefficients(validation_pair.pinion)
    assert c["L"] == pytest.approx(6.921933, rel=2e-6)
    assert c["M"] == pytest.approx(1.176574, rel=2e-6)
    assert c["P"] == pytest.approx(4.014196, rel=2e-6)
    assert c["Q"] == pytest.approx(0.450228, rel=2e-5)


def test_sainsot_warns_outside_its_fitted_range():
    g = make_gear(teeth=30, bore_radius=0.004)  # h_f = 41.25/4 > 7
    with pytest.warns(ValidityWarning, match="h_f .* taken at h_f = 7"):
        small = sainsot_coefficients(g)
    # a bore below r_f / 7 is taken as r_f / 7: the fit's quadratic in h_f, extrapolated to a
    # solid gear, gave P* = 1.9e5 (a body of 25 N/m)
    at_edge = sainsot_coefficients(make_gear(teeth=30, bore_radius=g.root_radius / 7.0))
    with pytest.warns(ValidityWarning, match="bore_radius = inf"):
        solid = sainsot_coefficients(make_gear(teeth=30, bore_radius=0.0))
    for key in "LMPQ":
        assert small[key] == pytest.approx(at_edge[key], rel=1e-12)
        assert solid[key] == pytest.approx(at_edge[key], rel=1e-12)
    assert 1.0 < at_edge["P"] < 20.0
    with pytest.warns(ValidityWarning, match="below the range"):
        sainsot_coefficients(make_gear(teeth=30, bore_radius=0.035))  # h_f = 1.18: a thin rim
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sainsot_coefficients(make_gear(teeth=30, bore_radius=0.015))


def test_body_compliance_is_independent_of_position_scale(validation_pair):
    g = validation_pair.pinion
    roll = np.linspace(0.2, 0.5, 5)
    c = body_compliance(g, roll)
    assert np.all(c > 0)
    assert np.allclose(body_compliance(g.replace(face_width=0.04), roll), c / 2, rtol=1e-12)


def test_halfplane_uniform_pressure_closed_form():
    # mean normal displacement of a segment of width S under its own uniform pressure:
    # -a <ln|x-s|> = -a (ln S - 3/2), a = 2 (1 - nu^2) / (pi E L)
    S, E, nu, L = 6e-3, 2e11, 0.3, 0.02
    G = _halfplane_matrix(0.0, S, E, nu, L, False)
    a = 2 * (1 - nu ** 2) / (math.pi * E * L)
    assert G[0, 0] == pytest.approx(-a * (math.log(S) - 1.5), rel=1e-6)
    assert G[1, 1] == pytest.approx(-a * (math.log(S) - 1.5), rel=1e-6)
    # far apart, segments act like point loads: -a ln D
    D = 0.5
    assert _halfplane_matrix(D, S, E, nu, L, False)[0, 0] == pytest.approx(-a * math.log(D),
                                                                          rel=1e-4)


def test_halfplane_reciprocity():
    # Betti: the displacement of segment i by load j equals that of j by i
    args = (6e-3, 2e11, 0.3, 0.02, True)
    for d in (0.0, 0.012, 0.03):
        g = _halfplane_matrix(d, *args)
        assert np.allclose(g, _halfplane_matrix(-d, *args).T, rtol=1e-9,
                           atol=1e-12 * np.abs(g).max())


def test_coupling_is_symmetric_and_decays(dynamics_pair):
    model = BodyCouplingModel.for_gear(dynamics_pair.pinion)
    r1, r2 = 0.3, 0.45
    c12 = model.coupling_compliance(r1, r2, 1)
    c21 = model.coupling_compliance(r2, r1, -1)
    assert c12 == pytest.approx(c21, rel=1e-9)
    assert 0 < c12 < model.self_compliance(r1)
    # coupling weakens with the tooth spacing (2.46e-10, 1.79e-10, 1.36e-10 m/N)
    c1, c2, c3 = (float(model.coupling_compliance(r1, r2, k)) for k in (1, 2, 3))
    assert c1 > c2 > c3 > 0
