"""Severity levels by the faulty tooth's stiffness loss (datagen/severity.py, datagen/refit.py)."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

import gearsim
from gearsim import Crack, ParameterError, Spall, mesh_stiffness
from datagen.severity import (LOSS_TOLERANCE, crack_for_loss, spall_for_loss, spall_max_length,
                              stiffness_loss)

from _datasets import compose_datagen

ROOT = Path(__file__).resolve().parents[1]
PAIR = gearsim.preset("seed_dynamics")
SCENARIO = OmegaConf.load(ROOT / "conf" / "scenario" / "default.yaml")


def test_the_loss_is_the_share_of_the_stiffness_over_the_tooths_passage():
    # the same crack on any tooth loses the same share; a deeper one more; nothing at all
    # loses nothing; and the Gauss rule on the passage's pieces (cut at the contact changes
    # and the spall's edges) agrees with a fine midpoint sum over the passage
    crack = Crack("pinion", 0, depth=1.0e-3, angle=math.radians(45))
    s = stiffness_loss(PAIR, [crack])
    assert stiffness_loss(PAIR, [dataclasses.replace(crack, tooth=11)]) == pytest.approx(
        s, rel=1e-12)
    assert stiffness_loss(PAIR, [dataclasses.replace(crack, depth=1.5e-3)]) > s > 0
    assert stiffness_loss(PAIR, [dataclasses.replace(crack, depth=0.0)]) == pytest.approx(
        0.0, abs=1e-12)
    spall = Spall("gear", 4, center=PAIR.gear.pitch_radius, length=1.5e-3, width=6e-3,
                  depth=0.4e-3, offset=2e-3)
    n = 8000
    start = 4 * PAIR.mesh_angle  # gear tooth 4 enters contact in mesh cycle 4
    angles = start + (np.arange(n) + 0.5) / n * PAIR.contact_ratio * PAIR.mesh_angle
    k_f = mesh_stiffness(PAIR, [spall], body="classic", angles=angles).stiffness
    k_h = mesh_stiffness(PAIR, [], body="classic", angles=angles).stiffness
    assert stiffness_loss(PAIR, [spall]) == pytest.approx(1 - k_f.sum() / k_h.sum(), rel=1e-3)
    with pytest.raises(ParameterError, match="one tooth"):
        stiffness_loss(PAIR, [crack, dataclasses.replace(crack, tooth=3)])


@pytest.mark.parametrize("member", ["pinion", "gear"])
def test_sizes_are_solved_for_a_loss(member):
    gear = getattr(PAIR, member)
    depths = []
    for target in (0.004, 0.012, 0.03):
        crack, loss = crack_for_loss(PAIR, Crack(member, 2, depth=1e-3,
                                                 angle=math.radians(40)), target)
        assert loss == pytest.approx(target, rel=LOSS_TOLERANCE)
        assert stiffness_loss(PAIR, [crack]) == loss  # the loss reported is its own
        depths.append(crack.depth)
    assert depths == sorted(depths)
    # a spall: its aspect, centre, depth and offset share kept, its plan form scaled
    guess = Spall(member, 2, center=gear.pitch_radius, length=0.6e-3, width=2.4e-3,
                  depth=0.3e-3)
    spall, loss = spall_for_loss(PAIR, guess, 0.004, offset_share=-0.5)
    assert loss == pytest.approx(0.004, rel=LOSS_TOLERANCE)
    assert spall.length / spall.width == pytest.approx(0.25)
    assert (spall.center, spall.depth) == (guess.center, guess.depth)
    assert spall.offset == pytest.approx(-0.5 * 0.5 * (gear.face_width - spall.width))
    assert spall.length <= spall_max_length(PAIR, spall)
    # out of reach: the crack that leaves the tooth in one piece is not enough
    with pytest.raises(ParameterError, match="the largest allowed .a depth of"):
        crack_for_loss(PAIR, Crack(member, 2, depth=1e-3, angle=math.radians(40)), 0.45)


def test_every_drawn_fault_loses_its_levels_share_and_the_levels_keep_their_gap(tmp_path):
    from datagen.generate import prepare_config
    from datagen.sampling import sample_instance
    cfg = prepare_config(compose_datagen(tmp_path / "d.h5", "n_instances=40", "domain=rig"))
    pair = cfg.__dict__["_pair"]
    seen = set()
    for i in range(40):
        it = sample_instance(cfg, i, pair)
        level = it["labels"]["severity"]
        for f in it["faults"]:
            kind = "crack" if isinstance(f, Crack) else "spall"
            lo, hi = getattr(cfg.scenario, f"{kind}_stiffness_loss")[level - 1]
            s = stiffness_loss(pair, [f])
            assert lo <= s <= hi, (i, f)
            seen.add((kind, level))
        # the table keeps the sizes and the losses for regression
        t = it["table"]
        cracks = [f for f in it["faults"] if isinstance(f, Crack)]
        assert t["crack_depth"] == max((f.depth for f in cracks), default=0.0)
        if cracks:
            assert t["crack_stiffness_loss"] == max(stiffness_loss(pair, [f]) for f in cracks)
        # the same instance drawn again is the same (no state carried between draws)
        assert sample_instance(cfg, i, pair)["faults"] == it["faults"]
    assert len(seen) == 6  # both types at every level
    for kind in ("crack", "spall"):
        levels = getattr(SCENARIO, f"{kind}_stiffness_loss")
        assert all(levels[k + 1][0] >= 2 * levels[k][1] for k in range(2))  # a factor 2 gap


def test_the_nearest_crack_of_another_level_is_far_in_stiffness():
    # size-range levels let a 1 mm crack at 35 deg (level 2) come within 0.6 % of a level-1
    # crack's stiffness signature (test_datagen's trade of depth against angle); levels of
    # loss with a gap keep every crack of the other level far: the refit, angle free, leaves
    # most of the signature
    from datagen.detectability import nearest_at_severity
    top1, _ = crack_for_loss(PAIR, Crack("pinion", 2, depth=1e-3, angle=math.radians(35)),
                             0.0045)
    (fit,), residual = nearest_at_severity(PAIR, [top1], 2, SCENARIO)
    assert 0.009 * (1 - LOSS_TOLERANCE) <= stiffness_loss(PAIR, [fit]) <= 0.0135
    assert residual > 0.8  # the level-2 crack's extra loss is about the level-1 one's own
    bottom2, _ = crack_for_loss(PAIR, Crack("pinion", 2, depth=1e-3, angle=math.radians(35)),
                                0.009)
    (fit,), residual = nearest_at_severity(PAIR, [bottom2], 1, SCENARIO)
    assert stiffness_loss(PAIR, [fit]) <= 0.0045 * (1 + LOSS_TOLERANCE)
    assert residual > 0.4
