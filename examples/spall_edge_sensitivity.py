"""How far apart are two spalls whose edges differ by a few micrometres? (docs/studies/detectability.md)

A spall on pinion tooth 3 of ``seed_dynamics`` (centre at 1.01 pitch radii, 1.6 mm along the
flank, 5 mm wide, 0.5 mm deep; 1000 rpm, 30 N·m, no manufacturing errors) against copies with
one edge moved along the flank, or another width or depth. Printed: the relative RMS distance
||x_copy - x_spall|| / ||x_spall - x_healthy|| of the mesh stiffness (over the tooth's
contact, with the contact band of the operating torque at the spall's edges), of the dynamic
transmission error and of the housing acceleration (0.3 s after a 0.05 s transient, 20 kHz):
1 is as far as removing the spall; then the ratio of the distances for 1 and 10 um (a tenth
where the response is continuous in the edge's position). Run:
``python examples/spall_edge_sensitivity.py``.
"""

import dataclasses

import numpy as np

import gearsim
from gearsim.fault_placement import flank_height


def main():
    pair = gearsim.preset("seed_dynamics")
    gear = pair.pinion
    spall = gearsim.Spall("pinion", 3, center=1.01 * gear.pitch_radius, length=1.6e-3,
                          width=5e-3, depth=0.5e-3)
    radii = np.linspace(pair.start_of_active_profile("pinion"), gear.addendum_radius, 4001)
    heights = flank_height(gear, radii)
    y = float(flank_height(gear, spall.center))

    def with_edges(low, high):  # edges as centreline heights (m)
        return dataclasses.replace(spall, length=high - low,
                                   center=float(np.interp(0.5 * (low + high), heights, radii)))

    lo, hi = y - 0.5 * spall.length, y + 0.5 * spall.length
    cases = [("the spall itself", spall)]
    for d in (1e-6, 10e-6, 25e-6, 50e-6, 100e-6, 200e-6):
        cases.append((f"upper edge {d * 1e6:+.0f} um", with_edges(lo, hi + d)))
        cases.append((f"lower edge {-d * 1e6:+.0f} um", with_edges(lo - d, hi)))
    for f in (0.95, 1.05):
        cases.append((f"width x {f:g}", dataclasses.replace(spall, width=f * spall.width)))
    for f in (0.8, 1.2):
        cases.append((f"depth x {f:g}", dataclasses.replace(spall, depth=f * spall.depth)))

    op = gearsim.Operating(speed_rpm=1000.0, load_torque=30.0)
    configs = [{"operating": op, "faults": [s]} for _, s in cases] + [{"operating": op}]
    res = gearsim.simulate_batch(pair, configs, duration=0.3, transient=0.05)
    angles = np.linspace(2 * pair.mesh_angle, 6 * pair.mesh_angle, 4000)  # tooth 3's contact
    torque = op.load_torque * gear.base_radius / pair.gear.base_radius  # the pinion's
    k = np.stack([gearsim.mesh_stiffness(pair, c.get("faults", ()), angles=angles,
                                         torque=torque).stiffness for c in configs])
    signals = {"mesh stiffness": k, "DTE": res["dte"], "housing acceleration":
               res["housing_acceleration"]}
    print("| copy of the spall | " + " | ".join(signals) + " |")
    print("|---|" + "---|" * len(signals))
    dist = {}
    for i, (name, _) in enumerate(cases):
        cells = []
        for key, x in signals.items():
            ref, healthy = x[0], x[-1]
            dist[name, key] = np.linalg.norm(x[i] - ref) / np.linalg.norm(ref - healthy)
            cells.append(f"{dist[name, key]:.3f}")
        print(f"| {name} | " + " | ".join(cells) + " |")
    for edge, sign in (("upper", "+"), ("lower", "-")):
        print(f"{edge} edge, 1 um over 10 um: " + ", ".join(
            f"{key} {dist[f'{edge} edge {sign}1 um', key] / dist[f'{edge} edge {sign}10 um', key]:.3f}"
            for key in signals))
    # the contact point's roll angle grows at the shaft speed: dy/dt = dy/d(roll) * omega
    roll = np.sqrt(np.maximum((radii / gear.base_radius) ** 2 - 1.0, 0.0))
    pitch = int(np.argmin(np.abs(radii - gear.pitch_radius)))
    rate = np.gradient(heights, roll)[pitch] * op.speed_rpm * 2 * np.pi / 60  # m/s
    print(f"\nnear the pitch point the contact moves along the flank height at {rate:.2f} m/s: "
          f"50 um in {50e-6 / abs(rate) * 1e6:.0f} us (a sample at 20 kHz is 50 us)")
    # the Hertzian half-width of the contact band at the pitch point, all the load on one pair
    # (Johnson, Contact Mechanics, 1985, eq. 4.43: b^2 = 4 P R / (pi E*), P per unit length)
    a = pair.working_pressure_angle
    R = 1.0 / (1.0 / (gear.pitch_radius * np.sin(a)) + 1.0 / (pair.gear.pitch_radius * np.sin(a)))
    E = 1.0 / ((1 - gear.poisson_ratio ** 2) / gear.youngs_modulus
               + (1 - pair.gear.poisson_ratio ** 2) / pair.gear.youngs_modulus)
    P = op.load_torque / gear.base_radius / min(gear.face_width, pair.gear.face_width)
    print(f"Hertzian half-width at the pitch point, {op.load_torque:g} N·m on one pair: "
          f"{np.sqrt(4 * P * R / (np.pi * E)) * 1e6:.0f} um")

if __name__ == "__main__":
    main()
