"""Validation report: our stiffness next to the thesis's and ISO 6336-1's values.

``python -m gearsim validate`` (or :func:`write_validation_report`) writes the report and its
figures (into ``outputs/validation/``; ``make validation`` regenerates ``docs/validation.md``
and ``docs/figures/``). Nothing here adjusts a model constant: the numbers are what
the models give with the constants documented in :mod:`gearsim.body`, :mod:`gearsim.tooth` and
:mod:`gearsim.hertz`.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from ._report import _curve, _finish, _new_axes
from .mesh import mesh_stiffness
from .presets import preset
from .validation_cases import THESIS_HEALTHY
from .validation_healthy import healthy_comparison, healthy_sections

__all__ = ["THESIS_HEALTHY", "healthy_comparison", "write_validation_report"]


def write_validation_report(out="outputs/validation/validation.md",
                            figures="outputs/validation/figures", progress: bool = True) -> Path:
    """Write the validation report and its figures; return the report's path.

    Parameters
    ----------
    out : str or Path
        The report (Markdown); ``make validation`` writes ``docs/validation.md``.
    figures : str or Path
        Folder of its figures (PNG), linked from the report by relative paths.
    progress : bool
        A tqdm bar on stderr over the report's sections.
    """
    from tqdm import tqdm

    out, figures = Path(out), Path(figures)
    figures.mkdir(parents=True, exist_ok=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    rel_fig = os.path.relpath(figures, out.parent)
    sections = [("healthy pairs", healthy_sections), ("faults", fault_sections),
                ("dynamics", dynamics_sections), ("FEM summary", fem_section)]
    lines = []
    with tqdm(sections, desc="validate", unit="section", disable=not progress,
              file=sys.stderr) as bar:
        for name, section in bar:
            bar.set_postfix_str(name)
            lines += section(figures, rel_fig)
    tmp = out.with_name(f".{out.name}.tmp{os.getpid()}")  # a report whole or none
    try:
        tmp.write_text("\n".join(lines))
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


# ============================================================================ faults
THESIS_FAULT_TABLE = {
    # Section 5 table: (average, maximum) stiffness reduction (%), sizes not given in the thesis
    "single root crack on pinion tooth": (4.8, 7.2),
    "single spall on pinion tooth": (3.5, 5.1),
    "crack and spall on adjacent teeth": (6.9, 11.3),
    "crack and spall on the same tooth": (8.2, 14.6),
    "crack on pinion + spall on gear": (7.5, 12.4),
}

# Section 4 spall table: length L_s, depth h_s, offset p, centre position, angle theta_s
THESIS_SPALL_TABLE = [
    (3e-3, 2e-3, 2.5e-3, 40e-3, 30.0),
    (3e-3, 2e-3, 4.0e-3, 40e-3, 30.0),
    (3e-3, 2e-3, 3.2e-3, 40e-3, 30.0),
    (2e-3, 1e-3, 5.5e-3, 41e-3, 40.0),
]


def fault_reduction(result, healthy_stiffness):
    """Mean and max relative stiffness loss (%) over the angles where a faulty tooth meshes."""
    d = (healthy_stiffness - result.stiffness) / healthy_stiffness
    mask = np.zeros(d.size, dtype=bool)
    for f in result.faults:
        teeth = result.pinion_tooth if f.member == "pinion" else result.gear_tooth
        mask |= np.any(teeth == f.tooth, axis=1)
    return 100.0 * float(d[mask].mean()), 100.0 * float(d.max())


def scenario_faults(pair):
    """The five Section 5 scenarios with the sizes we chose (the thesis gives none)."""
    from .faults import Crack, Spall

    crack = dict(depth=1.5e-3)
    spall = dict(length=2e-3, width=6e-3, depth=0.5e-3, offset=0.0)
    sp = lambda member, tooth: Spall(member, tooth, center=getattr(pair, member).pitch_radius,  # noqa
                                     **spall)
    return {
        "single root crack on pinion tooth": [Crack("pinion", 0, **crack)],
        "single spall on pinion tooth": [sp("pinion", 0)],
        "crack and spall on adjacent teeth": [Crack("pinion", 0, **crack), sp("pinion", 1)],
        "crack and spall on the same tooth": [Crack("pinion", 0, **crack), sp("pinion", 0)],
        "crack on pinion + spall on gear": [Crack("pinion", 0, **crack), sp("gear", 0)],
    }


def fault_sections(figures: Path, rel_fig: str) -> list[str]:
    """Markdown lines and figures for the thesis's Sections 3-5 cases."""
    from .faults import Crack, Spall

    lines = ["# Faulty teeth (thesis Sections 3-5)", "",
             "All cases use the `improved` body and the constant Hertz law. Reductions are "
             "(healthy - faulty) / healthy; *mean* is over the angles where a faulty tooth is in "
             "mesh, *max* over the whole period. Fault sizes the thesis does not give are stated "
             "with each case.", ""]
    val = preset("seed_validation")
    dyn = preset("seed_dynamics")
    ppm = 100

    # ------------------------------------------------------------ Section 3: cracks
    plt, fig, (ax,) = _new_axes()
    healthy = mesh_stiffness(val, revolutions=1, points_per_mesh=ppm)
    one = mesh_stiffness(val, faults=[Crack("pinion", 0, depth=1e-3)], points_per_mesh=ppm)
    two = mesh_stiffness(val, faults=[Crack("pinion", 0, depth=1e-3),
                                      Crack("pinion", 1, depth=1e-3)], points_per_mesh=ppm)
    window = (-0.5, 4.0)
    for r, lab, st in ((healthy, "healthy", "k-"), (one, "crack on pinion tooth 0", "--"),
                       (two, "cracks on pinion teeth 0 and 1", "-")):
        _curve(ax, r, lab, window, lw=1.2, ls=st[-1] if st != "k-" else "-",
               color="k" if st == "k-" else None)
    _finish(plt, fig, ax, "seed_validation: adjacent cracked pinion teeth, q1 = q2 = 1 mm "
            "(45°, root, uniform)", figures / "cracks_adjacent.png")
    m1, x1 = fault_reduction(one, healthy.stiffness)
    m2, x2 = fault_reduction(two, healthy.stiffness)
    together = np.all(np.sort(two.pinion_tooth, axis=1) == [0, 1], axis=1)
    loss_two = 100 * float(np.mean(1 - two.stiffness[together] / healthy.stiffness[together]))
    loss_one = 100 * float(np.mean(1 - one.stiffness[together] / healthy.stiffness[together]))
    lines += ["## Section 3: cracks", "",
              "### Two adjacent cracked pinion teeth (q1 = q2 = 1 mm)", "",
              f"![adjacent cracks]({rel_fig}/cracks_adjacent.png)", "",
              "| case | mean reduction | max reduction |", "|---|---|---|",
              f"| crack on tooth 0 | {m1:.2f} % | {x1:.2f} % |",
              f"| cracks on teeth 0 and 1 | {m2:.2f} % | {x2:.2f} % |", "",
              f"Where both cracked teeth mesh together (double contact, cycles 1 to "
              f"{val.contact_ratio:.2f}) the stiffness lies {loss_two:.2f} % below healthy with "
              f"two cracks against {loss_one:.2f} % with the crack on tooth 0 alone: adjacent "
              "cracks interact in double contact (thesis Section 3). The thesis's FEM comparison "
              "of this case cannot be repeated here (its FEM curve is not given as numbers); "
              "the open FEM cross-check is in docs/fem.md.", ""]

    # crack position sweep (adjacent cracks, second crack moved up the flank)
    plt, fig, (ax,) = _new_axes()
    _curve(ax, healthy, "healthy", window, color="k", lw=1.0)
    rows = ["| crack start above the fillet's 30° point (mm) | mean reduction | max reduction |",
            "|---|---|---|"]
    for start in (0.0, 1e-3, 2e-3, 3e-3):
        r = mesh_stiffness(val, faults=[Crack("pinion", 0, depth=1e-3, start=start),
                                        Crack("pinion", 1, depth=1e-3, start=start)],
                           points_per_mesh=ppm)
        _curve(ax, r, f"start {start * 1e3:g} mm", window, lw=1.0)
        mean, mx = fault_reduction(r, healthy.stiffness)
        rows.append(f"| {start * 1e3:g} | {mean:.2f} % | {mx:.2f} % |")
    _finish(plt, fig, ax, "seed_validation: adjacent cracks (1 mm) moved up the flank",
            figures / "cracks_position.png")
    lines += ["### Crack position", "",
              "The thesis's position d_cs is read as the height of the crack mouth above the "
              "root crack's mouth, the fillet point with a 30° tangent (`Crack.start`, "
              "`mouth='fillet'`).", "", f"![crack position]({rel_fig}/cracks_position.png)",
              "", *rows, "", "A crack far from the root matters less (thesis Section 3).", ""]

    # cracks on pinion and gear: the eight components (Table 3)
    plt, fig, axes = _new_axes(3, figsize=(9, 9))
    comp_rows = ["| gear crack on tooth | contact states over the revolution (mesh cycles) |",
                 "|---|---|"]
    healthy_rev = healthy
    for ax, k in zip(axes, (0, 1, 2)):
        r = mesh_stiffness(val, faults=[Crack("pinion", 0, depth=1e-3),
                                        Crack("gear", k, depth=1e-3)], points_per_mesh=ppm)
        x = r.angle / r.mesh_period_angle
        win = (x > -1) & (x < 5)
        ax.plot(x[win], healthy_rev.stiffness[win] / 1e8, "k", lw=0.8, label="healthy")
        ax.plot(x[win], r.stiffness[win] / 1e8, lw=1.2, label=f"pinion tooth 0 + gear tooth {k}")
        ax.set_ylabel("mesh stiffness (1e8 N/m)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        # contact state of each pair: H/C for pinion and gear tooth; duration of each combination
        cp = (r.pinion_tooth == 0)
        cg = (r.gear_tooth == k)
        label = np.where(r.in_contact, np.where(cp, "Cp", "Hp").astype(object)
                         + "-" + np.where(cg, "Cg", "Hg").astype(object), "")
        combos = {}
        for i in range(label.shape[0]):
            key = " + ".join(sorted(s for s in label[i] if s))
            combos[key] = combos.get(key, 0) + 1
        text = "; ".join(f"{key}: {n / ppm:.2f}" for key, n in sorted(combos.items())
                         if key != "Hp-Hg" and key != "Hp-Hg + Hp-Hg")
        comp_rows.append(f"| {k} | {text} |")
    axes[-1].set_xlabel("mesh cycles")
    axes[0].set_title("seed_validation: cracks (1 mm) on pinion tooth 0 and gear tooth k", fontsize=10)
    fig.tight_layout()
    fig.savefig(figures / "cracks_pinion_gear.png", dpi=120)
    plt.close(fig)
    lines += ["### Cracks on pinion and gear (the thesis's Table 3)", "",
              "With 40/40 teeth the pattern repeats every revolution. Depending on the relative "
              "position k of the cracked gear tooth, the pairs in contact combine healthy (H) "
              "and cracked (C) teeth of pinion (p) and gear (g) into the stiffness components of "
              "Table 3; durations in mesh cycles (all-healthy states omitted):", "",
              f"![cracks on pinion and gear]({rel_fig}/cracks_pinion_gear.png)", "", *comp_rows,
              "", "k = 0: the cracked teeth mesh with each other (component 2, cracked-cracked, "
              "one mesh cycle plus the double-contact overlaps); k = 1, 2: the cracked pinion and "
              "gear teeth mesh with healthy partners in neighbouring cycles, giving the mixed "
              "components (cracked pinion - healthy gear followed by healthy pinion - cracked "
              "gear, 1.5 and 2 cycle groups).", ""]

    # ------------------------------------------------------------ Section 4: spalls
    plt, fig, (ax,) = _new_axes()
    rp = val.pinion.pitch_radius
    sp1 = Spall("pinion", 0, center=rp, length=6e-3, width=6e-3, depth=0.9e-3, offset=4e-3)
    sp2 = Spall("pinion", 1, center=rp, length=4e-3, width=4e-3, depth=0.9e-3, offset=2e-3)
    r1 = mesh_stiffness(val, faults=[sp1], points_per_mesh=ppm)
    r12 = mesh_stiffness(val, faults=[sp1, sp2], points_per_mesh=ppm)
    _curve(ax, healthy, "healthy", window, color="k", lw=1.0)
    _curve(ax, r1, "spall on tooth 0", window, lw=1.0, ls="--")
    _curve(ax, r12, "spalls on teeth 0 and 1", window, lw=1.2)
    _finish(plt, fig, ax, "seed_validation: adjacent spalls (6 mm / 4 mm, offsets 4 / 2 mm, "
            "depth 0.9 mm)", figures / "spalls_adjacent.png")
    m1, x1 = fault_reduction(r1, healthy.stiffness)
    m2, x2 = fault_reduction(r12, healthy.stiffness)
    lines += ["## Section 4: spalls", "",
              "### Two adjacent spalled teeth", "",
              "The thesis gives L_s = 6 / 4 mm, p = 4 / 2 mm and h_s = 0.9 mm (for the second "
              "tooth we take the same depth). L_s is the extent across the face (its ratio "
              "C_Ls = L_s / L); the extent along the profile is not given: we take a square "
              "plan form (length = L_s) centred on the pitch circle.", "",
              f"![adjacent spalls]({rel_fig}/spalls_adjacent.png)", "",
              "| case | mean reduction | max reduction |", "|---|---|---|",
              f"| spall on tooth 0 | {m1:.2f} % | {x1:.2f} % |",
              f"| spalls on teeth 0 and 1 | {m2:.2f} % | {x2:.2f} % |", ""]

    # the spall table
    plt, fig, (ax,) = _new_axes()
    healthy_dyn = mesh_stiffness(dyn, revolutions=1, points_per_mesh=ppm)
    table_spalls = []
    teeth_of = (0, 1, 2, 1)  # spalls 2 and 4 overlap on tooth 1
    for (Ls, hs, p, centre, _angle), tooth in zip(THESIS_SPALL_TABLE, teeth_of):
        table_spalls.append(Spall("pinion", tooth, center=centre, length=Ls, width=Ls, depth=hs,
                                  offset=p))
    rows = ["| spall | tooth | L_s (mm) | h_s (mm) | p (mm) | centre radius (mm) | "
            "mean reduction alone | max alone |", "|---|---|---|---|---|---|---|---|"]
    for n, s in enumerate(table_spalls, 1):
        r = mesh_stiffness(dyn, faults=[s], points_per_mesh=ppm)
        mean, mx = fault_reduction(r, healthy_dyn.stiffness)
        rows.append(f"| {n} | {s.tooth} | {s.width * 1e3:g} | {s.depth * 1e3:g} | "
                    f"{s.offset * 1e3:g} | {s.center * 1e3:g} | {mean:.2f} % | {mx:.2f} % |")
    r_all = mesh_stiffness(dyn, faults=table_spalls, points_per_mesh=ppm)
    mean, mx = fault_reduction(r_all, healthy_dyn.stiffness)
    _curve(ax, healthy_dyn, "healthy", (-0.5, 5.0), color="k", lw=1.0)
    _curve(ax, r_all, "the four spalls of the table", (-0.5, 5.0), lw=1.2)
    _finish(plt, fig, ax, "seed_dynamics pinion: spalls 1-4 of the thesis's spall table",
            figures / "spalls_table.png")
    lines += ["### The spall table", "",
              "Reading of the columns (the thesis does not define them): *center position* is "
              "the radius of the spall centre on the flank, which puts the spalls on the "
              "26-tooth pinion of `seed_dynamics` (base radius 36.65 mm, tip 42 mm; on the other "
              "gears 40-41 mm is off the flank); *L_s* is the extent across the face and, with "
              "no other length given, also along the profile; *angle* θ_s is not used: read as "
              "a rotation of the plan form it would push spalls 1-3 past the tooth tip, and no "
              "other reading fits the geometry. Following Section 7 (three spalled teeth, one "
              "with two overlapping spalls) spalls 1, 2, 3 are on teeth 0, 1, 2 and spall 4 "
              "overlaps spall 2 on tooth 1.", "",
              f"![spall table]({rel_fig}/spalls_table.png)", "", *rows,
              f"| all four | | | | | | {mean:.2f} % | {mx:.2f} % |", ""]

    # ------------------------------------------------------- Section 5: composite faults
    rows = ["| scenario | thesis mean | thesis max | gearsim mean | gearsim max |",
            "|---|---|---|---|---|"]
    results = {}
    for name, faults in scenario_faults(dyn).items():
        r = mesh_stiffness(dyn, faults=faults, points_per_mesh=50)
        h = mesh_stiffness(dyn, angles=r.angle).stiffness
        mean, mx = fault_reduction(r, h)
        results[name] = (mean, mx)
        t = THESIS_FAULT_TABLE[name]
        rows.append(f"| {name} | {t[0]:.1f} % | {t[1]:.1f} % | {mean:.2f} % | {mx:.2f} % |")
    order_thesis = sorted(THESIS_FAULT_TABLE, key=lambda k: THESIS_FAULT_TABLE[k][1])
    order_ours = sorted(results, key=lambda k: results[k][1])
    lines += ["## Section 5: composite faults", "",
              "`seed_dynamics`; sizes chosen here (the thesis gives none): root crack q = 1.5 mm "
              "at 45°, uniform across the face; spall 2 mm along the profile x 6 mm across the "
              "face x 0.5 mm deep, centred on the pitch circle and the mid-plane.", "", *rows, "",
              "Ordering by maximum reduction: thesis " + " < ".join(order_thesis)
              + "; gearsim " + " < ".join(order_ours) + ".",
              "The numbers cannot be compared (the thesis's sizes and its definition of the "
              "average are unknown); the ordering can.", "",
              "### Order of crack and spall along the profile", ""]
    g = dyn.pinion
    from .fault_placement import flank_height
    y = lambda r: float(flank_height(g, r)) - g.root_axial_position  # noqa: E731
    r_lo, r_hi = 38.0e-3, 40.5e-3
    cases = {
        "crack low (mouth at r = 38 mm), spall high (r = 40.5 mm)":
            [Crack("pinion", 0, depth=1e-3, start=y(r_lo), mouth="root"),
             Spall("pinion", 0, center=r_hi, length=1.5e-3, width=6e-3, depth=0.5e-3)],
        "spall low (r = 38 mm), crack high (mouth at r = 40.5 mm)":
            [Spall("pinion", 0, center=r_lo, length=1.5e-3, width=6e-3, depth=0.5e-3),
             Crack("pinion", 0, depth=1e-3, start=y(r_hi), mouth="root")],
    }
    rows = ["| case | mean reduction | max reduction |", "|---|---|---|"]
    for name, faults in cases.items():
        r = mesh_stiffness(dyn, faults=faults, points_per_mesh=ppm)
        mean, mx = fault_reduction(r, healthy_dyn.stiffness)
        rows.append(f"| {name} | {mean:.2f} % | {mx:.2f} % |")
    lines += rows + ["",
                     "The thesis says the crack before the spall (nearer the root) reduces the "
                     "stiffness more. This model finds the opposite for the same two positions: a "
                     "crack makes the material above it on the loaded flank ineffective (the "
                     "boundary from the crack tip parallel to the centreline), and that region "
                     "contains the spall, so the two failure regions overlap and the spall "
                     "removes little that the crack had not already removed. With the spall "
                     "below the crack the regions are disjoint and both count. The thesis's "
                     "statement may rest on a different crack boundary; an FEM model of a cracked "
                     "and spalled tooth (docs/fem.md models cracks) can decide.", ""]
    return lines


# ========================================================================= dynamics
THESIS_TABLE7 = {"mesh frequency": 433.3, "2nd harmonic": 866.7, "3rd harmonic": 1300.0,
                 "sideband spacing": 16.67}


def dynamics_sections(figures: Path, rel_fig: str) -> list[str]:
    """Static equilibrium, Table 7 frequencies and the fault-case responses (Section 6)."""
    from .dynamics import Operating, natural_frequencies, simulate
    from .faults import Crack, Spall
    from .signals import amplitude_spectrum, find_peaks, sidebands

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pair = preset("seed_dynamics")
    op = Operating()
    fm, fp, fg = op.shaft_frequency * 26, op.shaft_frequency, op.shaft_frequency * 26 / 31
    rp, rg = pair.pinion.pitch_radius, pair.gear.pitch_radius
    crack = dict(depth=1.5e-3)
    spall = dict(length=2e-3, width=6e-3, depth=0.5e-3)
    cases = {
        "healthy": [],
        "crack (pinion tooth 0)": [Crack("pinion", 0, **crack)],
        "spall (pinion tooth 0)": [Spall("pinion", 0, center=rp, **spall)],
        "crack + spall, same tooth": [Crack("pinion", 0, **crack),
                                      Spall("pinion", 0, center=rp, **spall)],
        "crack + spall, adjacent teeth": [Crack("pinion", 0, **crack),
                                          Spall("pinion", 1, center=rp, **spall)],
        "crack on pinion + spall on gear": [Crack("pinion", 0, **crack),
                                            Spall("gear", 0, center=rg, **spall)],
    }
    results = {name: simulate(pair, faults=f, duration=1.2) for name, f in cases.items()}
    healthy = results["healthy"]
    k = mesh_stiffness(pair, points_per_mesh=400).stiffness
    W = op.load_torque / pair.gear.base_radius
    lines = ["# Dynamics (thesis Section 6)", "",
             "`seed_dynamics` at 1000 rpm and 30 N·m load, 20 kHz, mesh damping ratio 0.1, the "
             "default housing transfer path (`gearsim.dynamics.HousingModel`), 1.2 s after a "
             "0.05 s start-up.", "",
             "## Static equilibrium", "",
             "| quantity | expected | simulated |", "|---|---|---|",
             f"| mean mesh force × r_bg (N·m) | {op.load_torque:.3f} (load torque) | "
             f"{healthy.mesh_force.mean() * pair.gear.base_radius:.3f} |",
             f"| mean mesh force × r_bp (N·m) | {op.load_torque * pair.pinion.base_radius / pair.gear.base_radius:.3f} (T_p = T_g r_bp/r_bg) | "
             f"{healthy.mesh_force.mean() * pair.pinion.base_radius:.3f} |",
             f"| mean deflection (µm) | {W / k.mean() * 1e6:.4f} = T_p/(r_bp k̄); quasi-static "
             f"{W * np.mean(1 / k) * 1e6:.4f} = W ⟨1/k⟩ | {healthy.dte.mean() * 1e6:.4f} |", "",
             "With a time-varying stiffness the quasi-static mean deflection is W⟨1/k⟩, not "
             "W/k̄ (the two differ by the stiffness variation); the simulated mean lies within "
             f"{100 * abs(healthy.dte.mean() / (W * np.mean(1 / k)) - 1):.2f} % of W⟨1/k⟩.", "",
             "Linearised natural frequencies at the mean stiffness (Hz, rigid-body mode first): "
             + ", ".join(f"{f:.0f}" for f in natural_frequencies(pair, float(k.mean()))), ""]

    # Table 7 is the thesis's same-tooth crack + spall. Its frequencies are kinematic (the
    # speed times the teeth; a healthy run gives the same lines): the model's part is the
    # sidebands, measured against the healthy run's at the same orders.
    case = "crack + spall, same tooth"
    spectra = {n: amplitude_spectrum(results[n].housing_acceleration, 20_000.0, zero_pad=4)
               for n in ("healthy", case)}
    peaks, _ = find_peaks(*spectra[case], [fm, 2 * fm, 3 * fm], 5.0)
    sb = {n: sidebands(*spectra[n], fm, fp, count=3) for n in spectra}
    fg_est = sidebands(*amplitude_spectrum(
        simulate(pair, faults=[Crack("gear", 0, **crack)], duration=1.5).dte, 20_000.0,
        zero_pad=4), fm, fg, count=3, tolerance=2.0)["spacing_estimate"]
    ours = [peaks[0], peaks[1], peaks[2], sb[case]["spacing_estimate"]]
    lines += [f"## Table 7: frequencies ({case})", "",
              "| component | thesis simulation (Hz) | thesis experiment (Hz) | gearsim (Hz) |",
              "|---|---|---|---|"]
    exp = {"mesh frequency": 435.0, "2nd harmonic": 870.0, "3rd harmonic": 1305.0,
           "sideband spacing": 16.7}
    for (name, ref), value in zip(THESIS_TABLE7.items(), ours):
        lines.append(f"| {name} | {ref} | {exp[name]} | {value:.2f} |")
    ratio = [float(b / h) for side in ("lower", "upper")
             for b, h in zip(sb[case][side][1], sb["healthy"][side][1])]
    lines += ["", "These frequencies are kinematic, not a test of the model: the mesh line and "
              "its harmonics are the speed times the teeth (1000 rpm × 26 = 433.33 Hz, the same "
              "in a healthy run), and the sideband spacing is read from peaks searched within "
              "0.3 spacings of fm ± k fp, so it cannot stray far from 16.67 Hz. What the fault "
              "does is raise those sidebands: the first three below and above fm are "
              + ", ".join(f"{r:.1f}" for r in ratio) + " times the healthy run's "
              "(fm − fp, fm − 2fp, fm − 3fp, then fm + fp, fm + 2fp, fm + 3fp). A gear-tooth "
              f"crack gives sidebands {fg_est:.2f} Hz apart (gear shaft {fg:.2f} Hz). The "
              "experiment's 0.4 % higher frequencies come from the rig's speed (435 Hz mesh = "
              "1004 rpm); with `Operating(speed_rpm=1004)` the model reproduces them by "
              "construction.", ""]

    fig, axes = plt.subplots(len(cases), 2, figsize=(11, 2.1 * len(cases)))
    for (name, r), (ax0, ax1) in zip(results.items(), axes):
        sel = r.time < 0.25
        ax0.plot(r.time[sel], r.housing_acceleration[sel], lw=0.5)
        ax0.set_ylabel("acceleration (m/s²)", fontsize=7)
        ax0.set_title(name, fontsize=8)
        ff, aa = amplitude_spectrum(r.housing_acceleration, r.sample_rate, zero_pad=2)
        m = (ff > 300) & (ff < 560)
        ax1.semilogy(ff[m], aa[m], lw=0.6)
        ax1.set_title("spectrum around the mesh frequency", fontsize=8)
        ax1.set_ylabel("amplitude (m/s²)", fontsize=7)
    axes[-1, 0].set_xlabel("time (s)")
    axes[-1, 1].set_xlabel("frequency (Hz)")
    fig.tight_layout()
    fig.savefig(figures / "dynamics_cases.png", dpi=110)
    plt.close(fig)
    rows = ["| case | housing acc. RMS (m/s²) | kurtosis | crest factor | sideband fm+fp / fm |",
            "|---|---|---|---|---|"]
    from .signals import condition_indicators
    for name, r in results.items():
        ind = condition_indicators(r.housing_acceleration)
        ff, aa = amplitude_spectrum(r.housing_acceleration, r.sample_rate, zero_pad=4)
        _, car = find_peaks(ff, aa, [fm], 5.0)
        _, sbp = find_peaks(ff, aa, [fm + fp], 2.0)
        rows.append(f"| {name} | {ind['rms']:.2f} | {ind['kurtosis']:.2f} | "
                    f"{ind['crest_factor']:.2f} | {sbp[0] / car[0]:.2e} |")
    lines += ["## Fault cases: time response and spectrum", "",
              "Crack 1.5 mm (root, 45°), spall 2 × 6 × 0.5 mm at the pitch circle.", "",
              f"![dynamics cases]({rel_fig}/dynamics_cases.png)", "", *rows, "",
              "Impulses repeat once per revolution of the faulty gear (0.06 s for the pinion); "
              "sidebands around the mesh frequency are spaced by the faulty gear's shaft "
              "frequency; the healthy pair has none (tests: `tests/test_dynamics.py`).", ""]
    return lines


def fem_section(figures: Path, rel_fig: str) -> list[str]:
    """Summary of the FEM cross-check, from the digest its report leaves in ``figures``.

    The FEM runs are not repeated here (a few minutes): ``python -m gearsim fem-check --report
    docs/fem.md`` writes ``docs/fem.md``, the ``fem_*.png`` figures and ``fem_summary.json``.
    """
    import json

    lines = ["", "## FEM cross-check of tooth + body compliance", ""]
    path = Path(figures) / "fem_summary.json"
    if not path.exists():
        return lines + ["Not generated yet: run `python -m gearsim fem-check --report "
                        "docs/fem.md` (needs the `[fem]` extra)."]
    d = json.loads(path.read_text())
    if "bodies" not in d or not isinstance(next(iter(d["verdict"].values())), dict):
        return lines + ["Out of date: run `python -m gearsim fem-check --report docs/fem.md`."]

    def pct(x):  # signed
        return "-" if x is None else f"{100 * x:+.1f} %"

    def mag(x):  # a magnitude
        return "-" if x is None else f"{100 * abs(x):.1f} %"

    rec, bound = d["recommended"], d["agreement"]
    lines += [f"An open 2D finite-element model of the whole gear on the generated tooth "
              f"(scikit-fem P2 triangles, gmsh mesh of the ISO 53 rack-generated outline with its "
              f"trochoidal fillets, boundary nodes within {d['outline_max_deviation_m']:.0e} m of "
              f"the closed forms; plane stress, bore clamped) against the analytical bending + "
              f"shear + axial + body compliance of one tooth, without Hertz, over {d['points']} "
              f"contact positions. Full report, method and discussion: [fem.md]({d['report']})"
              f". FEM checks: cantilever against Timoshenko's exact "
              f"solution {d['cantilever_error']:+.1e}, discretisation error of the gear sweeps "
              f"{100 * (d['convergence_error'] or 0):.3f} %.", "",
              "| preset | body | mean abs (analytical - FEM)/FEM | max abs | range | coupling vs "
              "FEM: mean abs |", "|---|---|---|---|---|---|"]
    for name, p in d["presets"].items():
        for body in d["bodies"]:
            st, cpl = p[body], p["coupling"].get(body)
            lines.append(f"| {name} | {body} | {mag(st['mean_rel_diff'])} | "
                         f"{mag(st['max_rel_diff'])} | {pct(st['min_signed'])} .. "
                         f"{pct(st['max_signed'])} | "
                         f"{mag(cpl['mean_rel_diff']) if cpl else 'no coupling'} |")
    lines += ["", f"Cracked tooth (root crack at 45° from the fillet), against `{rec}`:", "",
              "| gear | depth | FEM compliance increase (mean) | analytical increase (mean) | "
              "max abs | mean abs |", "|---|---|---|---|---|---|"]
    for c in d["cracks"]:
        lines.append(f"| {c['gear']} | {1e3 * c['depth_m']:g} mm | {pct(c['fem_increase_mean'])} | "
                     f"{pct(c[f'analytical_increase_mean_{rec}'])} | "
                     f"{mag(c[rec]['max_rel_diff'])} | {mag(c[rec]['mean_rel_diff'])} |")
    missed = [k for k, v in d["verdict"].items() if not v["holds"]]
    worst = [f"{k}: {pct(v['worst_total'])} at s = {1e3 * v['worst_position_m']:.2f} mm"
             f"{' (low on its flank)' if v['worst_low_on_flank'] else ''}, of which the tooth "
             f"{pct(v['worst_from_tooth'])} and the body {pct(v['worst_from_body'])}"
             for k, v in d["verdict"].items() if not v["holds"] and "worst_total" in v]
    tooth_led = sum(abs(v["worst_from_tooth"]) > abs(v["worst_from_body"])
                    for v in d["verdict"].values() if not v["holds"] and "worst_total" in v)
    lines += ["", f"Requirement (FEM within {100 * bound:g} % of `{rec}` at every position): "
              + ("holds for every case." if not missed else
                 f"not met for {'; '.join(missed)}. Largest differences, split exactly into "
                 f"the tooth's and the body's parts: {'; '.join(worst)} (the tooth's part the "
                 f"larger in {tooth_led} of {len(worst)}); fem.md sections 8 and 9 give the "
                 f"split per position and body model and its cause."), ""]
    for name in d["presets"]:
        lines.append(f"![FEM {name}]({rel_fig}/fem_{name}.png)")
        lines.append("")
    lines.append(f"![FEM crack]({rel_fig}/fem_crack.png)")
    return lines
