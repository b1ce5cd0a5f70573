"""The crack's path (gearsim.Crack.path): the straight crack of Chen & Shao (the thesis's) and
the curved one through the same mouth and tip (gearsim/faulty_tooth.py)."""

import dataclasses
import math

import numpy as np
import pytest

import gearsim
from gearsim import Crack, ParameterError
from gearsim.faults import fault_from_dict
from gearsim.fault_placement import crack_path_boundary

PAIR = gearsim.preset("seed_dynamics")
ANGLES = np.linspace(0.0, 2 * PAIR.mesh_angle, 61)


def _k(faults, **kw):
    return gearsim.mesh_stiffness(PAIR, faults, angles=ANGLES, **kw).stiffness


def test_the_curved_path_has_the_straight_ones_mouth_and_tip_and_leaves_the_mouth_across():
    h_m, q, nu = 2.0e-3, 1.5e-3, math.radians(50.0)
    rise = q * math.cos(nu)
    u = np.linspace(0.0, rise, 2001)
    curved = crack_path_boundary(h_m, u, q, nu, "curved")
    straight = crack_path_boundary(h_m, u, q, nu, "straight")
    assert curved[0] == h_m and straight[0] == h_m
    assert curved[-1] == pytest.approx(h_m - q * math.sin(nu), rel=1e-15)
    assert straight[-1] == pytest.approx(h_m - q * math.sin(nu), rel=1e-15)
    # inside the straight path everywhere (further from the loaded flank), its chord
    assert np.all(curved <= straight + 1e-18)
    # perpendicular to the centreline at the mouth: the depth grows as sqrt(u), its slope
    # dh/du unbounded; at the tip the angle to the centreline is atan(tan(nu) / 2)
    e = 1e-12 * rise
    assert (h_m - crack_path_boundary(h_m, e, q, nu, "curved")) / e > 1e5
    du = 1e-9 * rise
    slope = (crack_path_boundary(h_m, rise, q, nu, "curved")
             - crack_path_boundary(h_m, rise - du, q, nu, "curved")) / du
    assert math.degrees(math.atan(-slope)) == pytest.approx(
        math.degrees(math.atan(math.tan(nu) / 2)), abs=1e-4)


def test_a_zero_length_curved_crack_is_the_healthy_tooth():
    healthy = _k(())
    for crack in (Crack("pinion", 3, depth=0.0, path="curved"),
                  Crack("pinion", 3, depth=1e-3, length=0.0, path="curved")):
        assert np.array_equal(_k([crack]), healthy)
    # and the loss vanishes with the depth
    losses = [np.max(healthy - _k([Crack("pinion", 0, depth=d, path="curved")])) / healthy.max()
              for d in (1e-6, 1e-5, 1e-4)]
    assert losses[0] < 1e-8 and losses[0] < losses[1] < losses[2] < 1e-4


# mesh_stiffness of these cracks before Crack.path existed (float.hex, the same platform's
# numpy): the straight path is the old model to the bit
OLD = {
    "pinion": ['0x1.06005e107ef5dp+29', '0x1.0e70dfa5190ecp+29', '0x1.6dcd40ec2d3e1p+28',
               '0x1.053e1230a4504p+29', '0x1.0da321de79abbp+29', '0x1.6f4a2b1e9eddfp+28',
               '0x1.0618c43aef3cap+29'],
    "gear": ['0x1.049e7c79084fcp+29', '0x1.0d67826d3a86cp+29', '0x1.6cb2c79a70b25p+28',
             '0x1.055f925930d69p+29', '0x1.0e5ff1d31569cp+29', '0x1.6f4a2b1e9eddfp+28',
             '0x1.0618c43aef3cap+29'],
}


def test_the_straight_path_reproduces_the_old_numbers_to_the_bit():
    angles = np.linspace(0.0, 2 * PAIR.mesh_angle, 7)
    cracks = {"pinion": Crack("pinion", 0, depth=1.5e-3, angle=math.radians(50),
                              front="linear", length=0.015, path="straight"),
              "gear": Crack("gear", 0, depth=1.0e-3, angle=math.radians(35), mouth="base")}
    for member, crack in cracks.items():
        k = gearsim.mesh_stiffness(PAIR, [crack], angles=angles).stiffness
        assert [float(x).hex() for x in k] == OLD[member], member


@pytest.mark.parametrize("mouth,angle_deg", [("fillet", 45.0), ("fillet", 70.0),
                                             ("base", 20.0), ("base", 60.0)])
def test_the_curved_crack_weakens_the_tooth_more_than_its_chord(mouth, angle_deg):
    straight = Crack("pinion", 0, depth=1.5e-3, angle=math.radians(angle_deg), mouth=mouth)
    curved = dataclasses.replace(straight, path="curved")
    healthy, k_s, k_c = _k(()), _k([straight]), _k([curved])
    # it removes the straight crack's material and more near the mouth: stiffer nowhere
    assert np.all(k_c <= k_s * (1 + 1e-12))
    assert np.max(k_s - k_c) > 1e-4 * healthy.max()
    # converged on its graded panels (the mouth's sqrt): 24 against 96 Gauss nodes
    fine = _k([curved], quadrature_nodes=96)
    assert np.max(np.abs(k_c - fine)) < 1e-5 * healthy.max()


def test_the_path_is_a_checked_field_that_a_fault_file_names():
    assert Crack("pinion", 0, depth=1e-3).path == "straight"
    crack = fault_from_dict({"type": "crack", "member": "pinion", "tooth": 0, "depth": 1e-3,
                             "path": "curved"})
    assert crack.path == "curved"
    with pytest.raises(ParameterError, match="path"):
        Crack("pinion", 0, depth=1e-3, path="zigzag")


def test_the_fem_refuses_a_curved_crack_it_cannot_cut():
    pytest.importorskip("gmsh")
    from gearsim.fem.check import tooth_sweep
    with pytest.raises(ParameterError, match="crack.path"):
        tooth_sweep(PAIR, crack=Crack("pinion", 0, depth=1e-3, path="curved"))
