"""Per-configuration bearings and a grid fixed by the caller (what lets records of different
bearings and mesh damping share a batch without depending on it)."""

import dataclasses

import numpy as np
import pytest

import gearsim
from gearsim import Crack, DynamicParameters, Operating, ParameterError, simulate_batch

PAIR = gearsim.preset("seed_dynamics")
RUN = dict(duration=0.03, transient=0.01, outputs=["housing_acceleration", "dte"],
           grid_speed_range=(950.0, 1050.0))


def _scaled_pair(ks, cs):
    def member(g):
        return dataclasses.replace(g, bearing_stiffness_x=g.bearing_stiffness_x * ks,
                                   bearing_stiffness_y=g.bearing_stiffness_y * ks,
                                   bearing_damping_x=g.bearing_damping_x * cs,
                                   bearing_damping_y=g.bearing_damping_y * cs)
    return dataclasses.replace(PAIR, pinion=member(PAIR.pinion), gear=member(PAIR.gear))


def test_bearing_scales_are_the_pair_with_those_bearings():
    cfg = {"operating": Operating(1000.0, 30.0), "faults": [Crack("pinion", 1, 1e-3)]}
    scaled = simulate_batch(PAIR, [{**cfg, "parameters": DynamicParameters(
        bearing_stiffness_scale=1.7, bearing_damping_scale=0.6)}], **RUN)
    other = simulate_batch(_scaled_pair(1.7, 0.6), [cfg], **RUN)
    for name in ("housing_acceleration", "dte"):
        np.testing.assert_allclose(scaled[name], other[name], rtol=1e-9,
                                   atol=1e-9 * np.abs(other[name]).max())
    nominal = simulate_batch(PAIR, [cfg], **RUN)["dte"]
    assert np.abs(nominal - other["dte"]).max() > 1e-3 * np.abs(nominal).max()
    with pytest.raises(ParameterError, match="bearing_damping_scale"):
        DynamicParameters(bearing_damping_scale=0.0)


def test_a_fixed_grid_makes_a_record_independent_of_its_batch():
    from gearsim.dynamics.prepare import _without_bearings, design_steps_per_mesh
    from gearsim.dynamics.tables import _healthy_stiffness_summary
    soft = {"operating": Operating(1000.0, 30.0), "faults": [Crack("pinion", 1, 1e-3)],
            "parameters": DynamicParameters(mesh_damping_ratio=0.05,
                                            bearing_damping_scale=0.5)}
    stiff = {"operating": Operating(990.0, 25.0),
             "parameters": DynamicParameters(mesh_damping_ratio=0.15,
                                             bearing_damping_scale=1.8)}
    k_max, _ = _healthy_stiffness_summary(_without_bearings(PAIR), "improved")
    omega = 950.0 * 2 * np.pi / 60
    steps = design_steps_per_mesh(PAIR, k_max, omega, [soft["parameters"], stiff["parameters"]])
    assert steps > design_steps_per_mesh(PAIR, k_max, omega, [soft["parameters"]])
    rk4 = dict(RUN, method="rk4")
    both = simulate_batch(PAIR, [soft, stiff], steps_per_mesh=steps, **rk4)
    alone = simulate_batch(PAIR, [soft], steps_per_mesh=steps, **rk4)
    np.testing.assert_array_equal(both["housing_acceleration"][0],
                                  alone["housing_acceleration"][0])
    # without the fixed grid the batch's stiffest member sets it
    own = simulate_batch(PAIR, [soft], **rk4)
    assert own["steps_per_mesh"] < both["steps_per_mesh"]
    with pytest.raises(ParameterError, match="steps_per_mesh .* is below"):
        simulate_batch(PAIR, [soft, stiff], steps_per_mesh=steps - 5, **rk4)
    # the exponential integrator steps by the output sample: a record never depends on its
    # batch's bearings or damping, and a grid of the caller's is refused
    both = simulate_batch(PAIR, [soft, stiff], **RUN)
    alone = simulate_batch(PAIR, [soft], **RUN)
    np.testing.assert_array_equal(both["housing_acceleration"][0],
                                  alone["housing_acceleration"][0])
    with pytest.raises(ParameterError, match="steps_per_mesh sets method='rk4'"):
        simulate_batch(PAIR, [soft], steps_per_mesh=steps, **RUN)
