"""Speed of the FEM cross-check: one preset's sweep of 20 contact positions.

Prints figures in words and, as the last line, one JSON object. The target is one preset's sweep
(both gears, converged mesh: element size module/20) in under 2 minutes on 2 cores. Each gear is
meshed once, its stiffness matrix factorised once, and the 23 load cases (20 Hertzian patches,
3 point forces) are right-hand sides of that factorisation.
"""

from __future__ import annotations

import json
import time

import gearsim
from gearsim.fem.check import sweep_summary, tooth_sweep
from gearsim.fem.report import members_of


def main():
    figures = {}
    # untimed warm-up: the lazy imports of scikit-fem and gmsh and their first calls would
    # otherwise count in the first preset's time
    warm = gearsim.preset("seed_dynamics")
    tooth_sweep(warm, "pinion", points=2, mesh_size=warm.pinion.module / 3, teeth=1)
    for name in ("seed_validation", "seed_dynamics"):
        pair = gearsim.preset(name)
        t0 = time.perf_counter()
        sweeps = [tooth_sweep(pair, m, points=20) for m in members_of(pair)]
        elapsed = time.perf_counter() - t0
        summ = sweep_summary(sweeps)
        dofs = sum(s.mesh["dofs"] for s in sweeps)
        elements = sum(s.mesh["elements"] for s in sweeps)
        parts = {k: round(sum(s.timings[k] for s in sweeps), 2)
                 for k in ("mesh_s", "assemble_factor_s", "solve_s")}
        print(f"{name}: sweep of 20 contact positions on {len(sweeps)} gear(s), {elements} P2 "
              f"triangles, {dofs} dofs in all: {elapsed:.1f} s (target < 120 s); mesh "
              f"{parts['mesh_s']} s, assembly + factorisation {parts['assemble_factor_s']} s, "
              f"23 load cases per gear {parts['solve_s']} s. classic max |rel diff| "
              f"{100 * summ['classic']['max_rel_diff']:.1f} %, improved "
              f"{100 * summ['improved']['max_rel_diff']:.1f} %.")
        figures[name] = {"sweep_s": round(elapsed, 2), "dofs": dofs, "elements": elements,
                         "gears": len(sweeps), **parts,
                         "target_ratio": round(120.0 / elapsed, 2)}
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
