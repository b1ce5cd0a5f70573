"""How close does a spall alone come to a crack + spall on one tooth, in the vibration itself?

``python examples/nearest_spall_in_vibration.py [N_PER_LEVEL] [--free-gain] [--check]
[OVERRIDE ...]``

``python -m datagen.detectability --nearest`` refits a crack + spall's spall to the composite's
*mesh stiffness* (least squares, cheap), then measures the matched filter's ``d'`` between the
composite's housing acceleration and that spall's. A classifier has to tell the composite from
every spall, and the one nearest in the vibration need not be the one nearest in stiffness. This
script searches the spall's five parameters (centre radius, length, width, depth on the
scenario's ranges over every severity, and the offset across the face) for the smallest ``d'``
in the vibration itself: rounds of 24 candidates drawn around the best so far (Gaussian steps in
the parameters scaled to their ranges, shrinking when a round finds nothing better), each round
one ``simulate_batch`` call with the instance's own operating point, manufacturing errors,
housing and initial angle, its noise variance as the dataset's (``datagen.detectability``).
It starts from the nearer (in d') of the spall twin and the stiffness refit.

With ``--free-gain`` each spall's vibration is also scaled by the gain that brings it nearest
the composite's (least squares): the synchronous-average models see their input in units of the
window's RMS, so to them the level of a window is no evidence, and a spall whose vibration is
the composite's up to a factor is as near as one that matches it.

``--check`` measures the search on a known answer: the target is the spall twin alone and the
search starts from it with its centre moved by 0.2 mm (the first column is then that start's
d', the second the same); a search that finds the twin ends at d' = 0.

Instances: the first ``N_PER_LEVEL`` (default 8) of each severity whose crack + spall is one
crack and one spall on the same tooth (the arrangement that the classifiers confuse with a spall
most, docs/training.md), drawn from the dataset config given by the overrides (default: the
``rig`` domain with 3.5 s records and 65536-sample windows, as ``make demo``).

What is printed, per instance and as medians per severity: ``d'`` against the spall twin, the
stiffness refit and the vibration search's best. A search finds an upper bound on the distance
to the nearest spall, so its ``d'`` and the error ``Phi(-d'/2)`` of an oracle choosing between
the composite and that spall say how near the two classes come on these windows (a
classifier that must tell the composite from that spall does no better on the pair), more
so than the twin's wherever the search comes closer.
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
from scipy.special import ndtr

from datagen.detectability import (_compose, _noise_variance, _refit_bounds,
                                   nearest_single_type)
from datagen.generate import prepare_config
from datagen.sampling import grid_speed_range, sample_instance, speed_bands
from gearsim import Crack, Spall, simulate_batch
from gearsim.fault_placement import _y_tip, flank_height

DEFAULTS = ["domain=rig", "record_duration=3.5", "window_samples=65536",
            "windows_per_instance=1"]
ROUNDS, CANDIDATES, FIRST_STEP, SHRINK = 10, 24, 0.15, 0.7
CYCLES, EDGE_SCAN, EDGE_STEP, FINE_ROUNDS, FINE_STEP = 2, 60, 2.5e-6, 5, 0.02


def same_tooth_composites(cfg, pair, per_level, limit=5000):
    """Indices and draws of the first ``per_level`` instances of each severity whose faults are
    one crack and one spall on the same tooth."""
    found = {1: [], 2: [], 3: []}
    for i in range(limit):
        it = sample_instance(cfg, i, pair)
        if it["labels"]["fault_type"] != 3:
            continue
        cracks = [f for f in it["faults"] if isinstance(f, Crack)]
        spalls = [f for f in it["faults"] if isinstance(f, Spall)]
        if (len(cracks) == 1 and len(spalls) == 1 and cracks[0].tooth == spalls[0].tooth
                and cracks[0].member == spalls[0].member):
            level = it["labels"]["severity"]
            if len(found[level]) < per_level:
                found[level].append((i, it))
        if all(len(v) >= per_level for v in found.values()):
            break
    return found


def spall_ranges(cfg, pair, spall):
    """(low, high) of centre radius, length, width, depth (m), as the stiffness refit's
    (``datagen.detectability._refit_bounds``), and the offset fraction (-1 to 1)."""
    r = _refit_bounds(cfg.scenario, spall, getattr(pair, spall.member),
                      pair.start_of_active_profile(spall.member))
    return np.array([r[k] for k in ("center", "length", "width", "depth")] + [(-1.0, 1.0)])


def to_spall(u, template, ranges, gear):
    """The spall at scaled parameters ``u`` (5,) in [0, 1]."""
    v = ranges[:, 0] + np.clip(u, 0, 1) * (ranges[:, 1] - ranges[:, 0])
    free = 0.5 * (gear.face_width - v[2])
    return dataclasses.replace(template, center=float(v[0]), length=float(v[1]),
                               width=float(v[2]), depth=float(v[3]), offset=float(v[4] * free))


def to_unit(spall, ranges, gear):
    free = 0.5 * (gear.face_width - spall.width)
    v = np.array([spall.center, spall.length, spall.width, spall.depth,
                  spall.offset / free if free > 0 else 0.0])
    return np.clip((v - ranges[:, 0]) / (ranges[:, 1] - ranges[:, 0]), 0, 1)


def on_the_tooth(spall, gear):
    """Whether the whole spall lies on the flank (as ``datagen.sampling`` draws them)."""
    y = float(flank_height(gear, spall.center))
    return (y + 0.5 * spall.length < _y_tip(gear)
            and y - 0.5 * spall.length > gear.root_axial_position)


def radius_at_height(gear, y):
    """Flank radius (m) at centreline height ``y`` (m): :func:`flank_height` inverted."""
    radii = np.linspace(gear.root_radius, gear.addendum_radius, 4001)
    return float(np.interp(y, flank_height(gear, radii), radii))


def with_edges(spall, lower, upper, gear):
    """The spall between flank heights ``lower`` and ``upper`` (m), the rest kept."""
    return dataclasses.replace(spall, center=radius_at_height(gear, 0.5 * (lower + upper)),
                               length=float(upper - lower))


def edges_of(spall, gear):
    y = float(flank_height(gear, spall.center))
    return y - 0.5 * spall.length, y + 0.5 * spall.length


def search(first, first_d, distance, template, ranges, gear, rng):
    """The spall of the smallest ``distance`` found from ``first``: ``ROUNDS`` random rounds,
    then ``CYCLES`` cycles of a scan of each edge (``EDGE_SCAN`` steps either way, the other
    edge kept) and ``FINE_ROUNDS`` random rounds with small steps.

    The vibration distance has a minimum every few tens of micrometres of an edge (the contact
    crosses 50 um in less than a sample, docs/studies/detectability.md), which random steps in the scaled
    parameters rarely hit; the scans step the edges at ``EDGE_STEP``."""
    best_u, best_d, trace = to_unit(first, ranges, gear), first_d, []

    def admissible(spalls):
        # within the ranges (the centre too: an edge scan moves it), so that the spall kept
        # is the one measured, not one clipped by to_unit
        return [sp for sp in spalls if ranges[0, 0] <= sp.center <= ranges[0, 1]
                and ranges[1, 0] <= sp.length <= ranges[1, 1] and on_the_tooth(sp, gear)]

    def rounds(n, step, best_u, best_d):
        for _ in range(n):
            us = np.clip(best_u + step * rng.standard_normal((CANDIDATES, 5)), 0, 1)
            us = us[[on_the_tooth(to_spall(u, template, ranges, gear), gear) for u in us]]
            dists = distance([to_spall(u, template, ranges, gear) for u in us])
            if dists.size and dists.min() < best_d:
                best_d, best_u = float(dists.min()), us[int(dists.argmin())]
            else:
                step *= SHRINK
        return best_u, best_d

    best_u, best_d = rounds(ROUNDS, FIRST_STEP, best_u, best_d)
    trace.append(best_d)
    for _ in range(CYCLES):
        for which in (0, 1):
            best = to_spall(best_u, template, ranges, gear)
            lower, upper = edges_of(best, gear)
            shifts = EDGE_STEP * np.arange(-EDGE_SCAN, EDGE_SCAN + 1)
            cands = admissible([with_edges(best, lower + d, upper, gear) if which == 0
                                else with_edges(best, lower, upper + d, gear)
                                for d in shifts])
            dists = distance(cands)
            if dists.size and dists.min() < best_d:
                best_d = float(dists.min())
                best_u = to_unit(cands[int(dists.argmin())], ranges, gear)
        best_u, best_d = rounds(FINE_ROUNDS, FINE_STEP, best_u, best_d)
        trace.append(best_d)
    return to_spall(best_u, template, ranges, gear), best_d, trace


def main(argv):
    free_gain, check = "--free-gain" in argv, "--check" in argv
    argv = [a for a in argv if a not in ("--free-gain", "--check")]
    per_level = int(argv[0]) if argv and argv[0].isdigit() else 8
    overrides = DEFAULTS + [a for a in argv if not a.isdigit()]
    cfg = prepare_config(_compose(overrides))
    pair = cfg.__dict__["_pair"]
    edges = speed_bands(cfg)
    S = int(cfg.window_samples)
    rng = np.random.default_rng(0)
    print("severity instance | d' vs spall twin, stiffness refit, vibration search | "
          "the search's spall against the twin's (centre, length, width, depth mm)")
    summary = {}
    for level, insts in same_tooth_composites(cfg, pair, per_level).items():
        for index, it in insts:
            crack = next(f for f in it["faults"] if isinstance(f, Crack))
            twin = next(f for f in it["faults"] if isinstance(f, Spall))
            gear = getattr(pair, twin.member)
            ranges = spall_ranges(cfg, pair, twin)
            target, start_spall = it["faults"], twin
            if check:  # a known answer: the twin alone, searched for from 0.2 mm away
                target = (twin,)
                start_spall = dataclasses.replace(twin, center=twin.center + 0.2e-3)
                if not on_the_tooth(start_spall, gear):
                    start_spall = dataclasses.replace(twin, center=twin.center - 0.2e-3)
                refit = start_spall
            else:
                refit = nearest_single_type(pair, target, (twin,), cfg.scenario,
                                            body=cfg.body)[0][0]
            base = {"operating": it["operating"], "parameters": it["parameters"],
                    "initial_angle": it["initial_angle"]}
            band = grid_speed_range(edges, it["operating"])
            start = int(it["window_starts"][0])
            window = slice(start, start + S)

            def simulate(fault_sets):
                res = simulate_batch(pair, [{**base, "faults": f} for f in fault_sets],
                                     duration=cfg.record_duration, sample_rate=cfg.sample_rate,
                                     transient=cfg.transient, body=cfg.body,
                                     grid_speed_range=band, outputs=["housing_acceleration"])
                return res["housing_acceleration"]

            x = simulate([target, (start_spall,), (refit,)])
            # the noise of the composite's record, as datagen.detectability
            var = _noise_variance(x[0], it, cfg.domain.adc_bits,
                                  np.random.default_rng(it["noise_seed"]))
            composite = x[0, window]

            def d_prime(y):
                y = y[..., window]
                if free_gain:  # the spall's vibration times the gain that brings it nearest
                    y = y * (np.sum(composite * y, axis=-1, keepdims=True)
                             / np.sum(y * y, axis=-1, keepdims=True))
                return np.sqrt(np.sum((composite - y) ** 2, axis=-1) / var)

            d_twin, d_refit = float(d_prime(x[1])), float(d_prime(x[2]))

            def distance(spalls):
                return (d_prime(simulate([(sp,) for sp in spalls])) if spalls
                        else np.zeros(0))

            first = start_spall if d_twin <= d_refit else refit
            found, best_d, trace = search(first, min(d_twin, d_refit), distance, twin, ranges,
                                          gear, rng)
            summary.setdefault(level, []).append((d_twin, d_refit, best_d))
            mm = lambda s: "{:.2f} {:.2f} {:.2f} {:.2f}".format(   # noqa: E731
                s.center * 1e3, s.length * 1e3, s.width * 1e3, s.depth * 1e3)
            print(f"{level} {index:5d} | {d_twin:7.2f} {d_refit:7.2f} {best_d:7.2f} | "
                  f"{mm(found)} against {mm(twin)} (crack {crack.depth * 1e3:.2f} mm, "
                  f"SNR {it['snr_db']:.1f} dB; after the random rounds, each cycle: "
                  f"{' '.join(f'{t:.2f}' for t in trace)})", flush=True)
    print("\nseverity | median d' vs spall twin, stiffness refit, vibration search | oracle "
          "error against the search's spall (mean Phi(-d'/2))")
    for level, rows in sorted(summary.items()):
        a = np.array(rows)
        print(f"{level} | {np.median(a[:, 0]):.2f} {np.median(a[:, 1]):.2f} "
              f"{np.median(a[:, 2]):.2f} | {float(np.mean(ndtr(-a[:, 2] / 2))):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
