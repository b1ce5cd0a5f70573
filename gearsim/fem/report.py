"""The ``docs/fem.md`` report of the FEM cross-check and its figures.

``python -m gearsim fem-check --report docs/fem.md`` runs :func:`write_fem_report`: the cantilever
validation, the outline of the mesh against the generated tooth, the mesh convergence (healthy and
cracked), the sector-support study, the sweeps of both presets (plane stress, tooth and body
separately; plane strain as a sensitivity), the coupling, root cracks of several depths, and the
check of the 5 % requirement with the cause of every miss. Every number in the report is
computed by the run; a progress bar (tqdm, on stderr) counts the FEM solves.
"""

from __future__ import annotations

import datetime
import json
import time
from pathlib import Path

import numpy as np

from .. import __version__
from ..faults import Crack
from ..presets import preset
from .check import tooth_sweep
from .models import BODY_NAMES, RECOMMENDED_BODY
from .comparison import (AGREEMENT, _agreement_section, _coupling_section,
                         _crack_section, _discussion_section, _healthy_section, _pct)
from .plots import (_plt, plot_components, plot_convergence, plot_cracks, plot_mesh,
                    plot_sweeps)
from .solver import cantilever_check
from .studies import convergence_study, outline_study, support_study
from .summary import sweep_summary

__all__ = ["write_fem_report", "fem_digest", "members_of", "REPORT_CRACK_DEPTHS"]

REPORT_CRACK_DEPTHS = (0.5e-3, 1.0e-3, 1.5e-3, 2.0e-3)
"""Root-crack depths of the report (m), 45° to the centreline; 1 mm is the thesis's example."""

PRESETS = ("seed_validation", "seed_dynamics")


def members_of(pair):
    """Members with distinct geometry: ("pinion",) when both gears are the same, else both."""
    return ("pinion",) if pair.pinion == pair.gear else ("pinion", "gear")


class _Progress:
    """A tqdm bar over the FEM solves (a no-op without tqdm or when disabled)."""

    def __init__(self, total, enabled):
        self.bar = None
        if enabled:
            try:
                from tqdm import tqdm
                self.bar = tqdm(total=total, desc="fem-check", unit="solve", leave=True)
            except ImportError:  # the progress bar is a convenience, not a dependency
                self.bar = None

    def step(self, what=""):
        if self.bar is not None:
            if what:
                self.bar.set_postfix_str(what, refresh=False)
            self.bar.update(1)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def write_fem_report(out="docs/fem.md", figures="docs/figures", *, mesh_size_divisions=20,
                     points=20, progress=True) -> Path:
    """Run every study and write the markdown report and its ``fem_*.png`` figures.

    Parameters
    ----------
    out, figures : path
        The report and its figure folder (with ``fem_summary.json``, the digest that
        ``docs/validation.md`` quotes).
    mesh_size_divisions : int
        The sweeps' element size, module / this (the convergence study meshes module/5, /10,
        /20 and this).
    points : int
        Contact positions per sweep.
    progress : bool
        Show a tqdm progress bar on stderr.
    """
    t_start = time.perf_counter()
    out, figures = Path(out), Path(figures)
    figures.mkdir(parents=True, exist_ok=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        rel_fig = figures.resolve().relative_to(out.parent.resolve()).as_posix()
    except ValueError:
        rel_fig = figures.resolve().as_posix()
    plt = _plt()
    h_div = mesh_size_divisions
    divisions = tuple(sorted({5, 10, 20, h_div}))
    crack_divisions = divisions
    pair_v, pair_d = preset("seed_validation"), preset("seed_dynamics")
    # progress steps: cantilever, 4 outlines, the two convergence studies, 7 sector sweeps,
    # 3 gears in plane stress (one from the convergence study) and strain, the cracks
    n_cracks = len(REPORT_CRACK_DEPTHS) - (1.0e-3 in REPORT_CRACK_DEPTHS and h_div in
                                           crack_divisions) + 1
    n_solves = 1 + 4 + len(divisions) + len(crack_divisions) + 7 + 2 + 3 + n_cracks
    bar = _Progress(n_solves, progress)
    timing = {}
    try:
        L = _intro(out)
        L += _cantilever_section(bar)
        outline = _outline_section(L, pair_v, pair_d, h_div, figures, rel_fig, plt, bar)
        t0 = time.perf_counter()
        conv = convergence_study(pair_d, "pinion", divisions=divisions, points=points,
                                 tooth_alone=True,
                                 progress=lambda: bar.step("convergence, healthy"))
        crack_1mm = Crack("pinion", 0, depth=1.0e-3)
        conv_c = convergence_study(pair_d, "pinion", divisions=crack_divisions, points=points,
                                   crack=crack_1mm,
                                   progress=lambda: bar.step("convergence, cracked"))
        timing["convergence"] = time.perf_counter() - t0
        _convergence_section(L, conv, conv_c, h_div, figures, rel_fig, plt)
        t0 = time.perf_counter()
        sup = support_study(pair_v, "pinion", teeth=(3, 5, 7), points=5,
                            progress=lambda: bar.step("sector cuts"))
        timing["sectors"] = time.perf_counter() - t0
        _support_section(L, sup)

        # ------------------------------------------------------------- preset sweeps
        t0 = time.perf_counter()
        sweeps, strain = {}, {}
        for name, pair in (("seed_validation", pair_v), ("seed_dynamics", pair_d)):
            sweeps[name], strain[name] = [], []
            for m in members_of(pair):
                if name == "seed_dynamics" and m == "pinion":
                    s = conv["sweeps"][divisions.index(h_div)]
                else:
                    s = tooth_sweep(pair, m, points=points,
                                    mesh_size=getattr(pair, m).module / h_div, tooth_alone=True)
                    bar.step(f"{name} {m}")
                sweeps[name].append(s)
                # a sensitivity: at module/10 (0.01 % from the converged value, section 3)
                strain[name].append(tooth_sweep(pair, m, points=points, plane="strain",
                                                mesh_size=getattr(pair, m).module / 10))
                bar.step(f"{name} {m}, plane strain")
        timing["presets"] = time.perf_counter() - t0
        summaries = {name: sweep_summary(v) for name, v in sweeps.items()}
        summaries_strain = {name: sweep_summary(v) for name, v in strain.items()}
        for name, v in sweeps.items():
            plt.close(plot_sweeps(v, figures / f"fem_{name}.png",
                                  title=f"{name}: FEM (plane stress) vs analytical, tooth + body"))
            plt.close(plot_components(v, figures / f"fem_{name}_components.png",
                                      title=f"{name}: tooth and body, FEM vs analytical"))
        _healthy_section(L, sweeps, summaries, summaries_strain, h_div, points, rel_fig)
        _coupling_section(L, summaries)

        # ------------------------------------------------------------- cracks
        t0 = time.perf_counter()
        healthy_d = sweeps["seed_dynamics"][0]
        cracked = []
        for q in REPORT_CRACK_DEPTHS:
            if q == crack_1mm.depth and h_div in crack_divisions:  # solved in section 3
                cracked.append(conv_c["sweeps"][crack_divisions.index(h_div)])
                continue
            cracked.append(tooth_sweep(pair_d, "pinion", points=points,
                                       mesh_size=pair_d.pinion.module / h_div,
                                       crack=Crack("pinion", 0, depth=q)))
            bar.step(f"crack {q * 1e3:g} mm")
        crack_v = tooth_sweep(pair_v, "pinion", points=points,
                              mesh_size=pair_v.pinion.module / h_div, crack=crack_1mm)
        bar.step("crack, seed_validation")
        timing["cracks"] = time.perf_counter() - t0
        plt.close(plot_cracks(healthy_d, cracked, figures / "fem_crack.png",
                              title="seed_dynamics pinion, root crack at 45° from the fillet",
                              body=RECOMMENDED_BODY))
        crack_rows = _crack_section(L, pair_d, healthy_d, cracked, sweeps["seed_validation"][0],
                                    crack_v, rel_fig)
        verdict = _agreement_section(L, sweeps, crack_rows)
        _discussion_section(L, sweeps, summaries, summaries_strain, crack_rows)
    finally:
        bar.close()
    total = time.perf_counter() - t_start
    L.append(f"Total report time: {total:.0f} s (convergence {timing.get('convergence', 0):.0f} "
             f"s, sector study {timing.get('sectors', 0):.0f} s, preset sweeps "
             f"{timing.get('presets', 0):.0f} s, cracks {timing.get('cracks', 0):.0f} s).")
    out.write_text("\n".join(L) + "\n")
    digest = fem_digest(out.name, h_div, points, summaries, summaries_strain, crack_rows,
                        verdict, cantilever_error=float(_CANTILEVER[0]),
                        outline_max_deviation=max(o["max_deviation_m"] for o in outline.values()),
                        convergence_error=float(np.max(np.abs(conv["error_vs_extrapolated"][
                            divisions.index(h_div)]))), time_s=total)
    (figures / "fem_summary.json").write_text(json.dumps(digest, indent=1) + "\n")
    return out


_CANTILEVER = [float("nan")]


def fem_digest(report_name, h_div, points, summaries, summaries_strain, crack_rows, verdict, *,
               cantilever_error, outline_max_deviation, convergence_error, time_s) -> dict:
    """The figures of the report that ``docs/validation.md`` quotes (``fem_summary.json``):
    per preset the summaries of :func:`gearsim.fem.summary.sweep_summary`, the crack rows of
    :func:`gearsim.fem.summary.crack_summary`, the verdict of the 5 % requirement per case."""
    return {"generated": datetime.date.today().isoformat(), "report": report_name,
            "mesh_size_divisions": h_div, "points": points, "recommended": RECOMMENDED_BODY,
            "agreement": AGREEMENT, "bodies": list(BODY_NAMES),
            "cantilever_error": cantilever_error,
            "outline_max_deviation_m": outline_max_deviation,
            "convergence_error": convergence_error,
            "presets": {name: {**{b: sm[b] for b in BODY_NAMES}, "tooth": sm["tooth"],
                               "body_root": sm["body_root"], "coupling": sm["coupling"],
                               "plane_strain": {b: summaries_strain[name][b]
                                                for b in BODY_NAMES}}
                        for name, sm in summaries.items()},
            "cracks": crack_rows, "verdict": verdict, "time_s": time_s}


def _intro(out):
    L = ["# FEM cross-check of the stiffness model", "",
         f"Generated by `python -m gearsim fem-check --report {out.as_posix()}` (gearsim "
         f"{__version__}). Code: `gearsim/fem/`. Every number "
         "below is computed by that run; no constant of the analytical model or of the FEM was "
         "adjusted to make the two agree.", "", "## The model", ""]
    L.append(
        "* **Geometry**: the generated tooth of `gearsim.profile` (`Gear.profile`, ISO 53 basic "
        "rack, profile A by default), not the analytical model's assumptions: on each flank the "
        "trochoidal root fillet that the rack's tip rounding generates, from the root circle to "
        "the form circle, and the involute from there to the tip circle (one gmsh spline per "
        "piece through points of their closed forms, evenly spaced in arc length; the mesh nodes "
        "on them are then put onto the closed forms), the root land (root-circle arcs between "
        "neighbouring fillets), the tip land, the bore. An undercut tooth keeps the corner where "
        "its fillet cuts the involute. The whole gear is meshed (no sector cuts; section 4 shows "
        "what cuts would do).\n"
        "* **Elements**: six-node quadratic (P2) triangles, scikit-fem; mesh by gmsh "
        "(Frontal-Delaunay) with element size h over the loaded tooth, its two neighbours and "
        "the body below them, h/4 along their root fillets (where the bending stress "
        "concentrates), h/8 at a crack tip, growing to module/2 elsewhere.\n"
        "* **Plane stress**, E and nu of the preset, thickness = face width. The analytical "
        "tooth terms use E (plane stress, `docs/stiffness.md`); plane strain is shown as a "
        "sensitivity.\n"
        "* **Support**: the bore is clamped (u = 0), as in the elastic ring of Sainsot et al. "
        "(2004) and Xie et al. (2018), whose inner boundary is fixed.\n"
        "* **Load**: 1 N (whole face) along the line of action on the right flank of tooth 0 at "
        "the involute point of the generated profile, distributed as a Hertzian semi-elliptic "
        "pressure of half width b = sqrt(4 F' R / (pi E*)) (Johnson 1985, *Contact Mechanics*, "
        "§4.2) for the operating torque of the preset (30 N·m) on one tooth; positions from the "
        "start to the end of active contact, solved as right-hand sides of one factorisation.\n"
        "* **Measure, and the contact singularity**: a force on a 2D flank has a "
        "logarithmically singular displacement under it, so the deflection is not read at the "
        "load. The energy method's deflection is that of the contact point moving with the plane "
        "section through it; the FEM counterpart is read on that section: the displacement along "
        "the line of action of the centreline point at the contact height, plus the section's "
        "rotation (from the axial displacements at +-h_c/2) times the contact point's lever. The "
        "flattening between the flank and the centreline is the contact (Hertz) term, which the "
        "analytical model counts apart and which is not compared here (the split of Weber 1949, "
        "also used by Cornell 1981, J. Mech. Des. 103, 447). P_c, where the line of action "
        "crosses the centreline (Weber's point), is a second reading.\n"
        "* **Tooth and body, separately** (a continuum has no unique split; two readings, each "
        "the counterpart of one analytical convention): (i) *root motion*: in the whole gear, "
        "the rigid motion of tooth 0's root chord (between the points where its fillets meet "
        "the root circle, the energy method's clamp) fitted by least squares to the "
        "displacements at 16 Gauss points along it (the motion work-conjugate to uniform shear "
        "and linear normal stress on the chord), carried rigidly to the contact point: the "
        "deflection that the body's deformation gives a rigid tooth, the definition of the body "
        "terms of Sainsot et al. and Xie et al.; the tooth's own part is the total minus it. "
        "With it, (analytical - FEM) / FEM splits exactly into a tooth and a body contribution "
        "(section 9). (ii) *tooth alone*: tooth 0 meshed alone and clamped on that chord (the "
        "energy method's support exactly); its body is the total minus the tooth alone. The two "
        "differ by the constraint a rigid clamp puts on a chord that in the gear warps.\n"
        "* **Analytical side**, per tooth, without Hertz: bending + shear + axial "
        "(`gearsim.tooth`, over the same generated profile) + the self term of each body model "
        f"of `gearsim.body`: {', '.join(f'`{b}`' for b in BODY_NAMES)}; the coupled models' "
        f"coupling terms. The docs recommend `{RECOMMENDED_BODY}` (the default of "
        "`gearsim.mesh_stiffness`). Relative difference = (analytical - FEM) / FEM.")
    L.append("")
    return L


def _cantilever_section(bar):
    cc = cantilever_check((1, 2, 4, 8), slenderness=5.0)
    _CANTILEVER[0] = float(cc.error_exact_bc[-1])
    L = ["## 1. The FEM itself: cantilever against Timoshenko", "",
         "Plane-stress cantilever, l/D = 5, end load as a parabolic shear traction. (a) The exact "
         "elasticity solution of Timoshenko & Goodier (1951, §21; in the form of Augarde & Deeks "
         "2008) prescribed on the clamped end: the FEM must converge to it. (b) End fully clamped "
         "(u = 0, as the energy method's tooth root), against the Timoshenko beam formula "
         "P l³/(3EI) + 1.2 P l/(GA) that the tooth model uses.", "",
         "| elements through depth | dofs | (a) error vs exact solution | "
         "(b) clamped FEM vs beam formula |", "|---|---|---|---|"]
    for d, n, e, b in zip(cc.divisions, cc.dofs, cc.error_exact_bc, cc.diff_clamped_beam):
        L.append(f"| {d} | {n} | {e:+.2e} | {100 * b:+.2f} % |")
    L += ["", f"Observed order of (a) between successive halvings: "
          f"{', '.join(f'{o:.2f}' for o in cc.observed_order())} (P2 elements: the end deflection "
          "converges at about h^4 for this smooth solution).", "",
          "Short, deep cantilevers (the shape of a gear tooth, l/D about 1), fully clamped FEM "
          "(8 elements through the depth) against the beam formula:", "",
          "| l/D | clamped FEM vs beam formula |", "|---|---|"]
    for sl in (0.5, 1.0, 2.0, 5.0, 10.0):
        c = cantilever_check((8,), slenderness=sl)
        L.append(f"| {sl:g} | {100 * float(c.diff_clamped_beam[0]):+.1f} % |")
    L += ["", "The beam formula is more compliant than the clamped continuum when the beam is "
          "short: plane sections and the shear factor 1.2 do not hold within a depth of the clamp "
          "(Saint-Venant zone).", ""]
    bar.step("cantilever")
    return L


def _outline_section(L, pair_v, pair_d, h_div, figures, rel_fig, plt, bar):
    g14 = pair_d.pinion.replace(teeth=14, bore_radius=0.008)
    gears = {"seed_validation (z = 40)": pair_v.pinion,
             f"seed_dynamics pinion (z = {pair_d.pinion.teeth})": pair_d.pinion,
             f"seed_dynamics gear (z = {pair_d.gear.teeth})": pair_d.gear,
             "z = 14, undercut (seed_dynamics pinion's rack, bore 8 mm)": g14}
    res = {}
    for label, g in gears.items():
        res[label] = outline_study(g, mesh_size=g.module / h_div)
        bar.step("outline")
    gm = outline_study(pair_d.pinion, mesh_size=pair_d.pinion.module / h_div,
                       crack=Crack("pinion", 0, depth=1e-3))["gear_mesh"]
    plt.close(plot_mesh(gm, figures / "fem_mesh.png",
                        title=f"seed_dynamics pinion, 1 mm root crack: {gm.elements} P2 triangles"))
    plt.close(plot_mesh(res[list(gears)[-1]]["gear_mesh"], figures / "fem_mesh_undercut.png",
                        title="z = 14, undercut tooth"))
    L += ["## 2. The mesh follows the generated tooth", "",
          f"Element size h = module/{h_div}. Deviation of the mesh's boundary nodes from the "
          "generated outline by its closed forms (`gearsim.fem.outline.closed_form_deviation`: a "
          "flank node at radius R against the flank point of `ToothProfile.half_angle(R)`; lands "
          "and bore against their circles); edges along the root fillets of the three fine teeth; "
          "the fillet's smallest radius of curvature rho_min and the sagitta h_f²/(8 rho_min) of "
          "the straight element edges there (the geometric error between the nodes).", "",
          "| gear | boundary nodes | max deviation (m) | fillet edges (mm) | elements along a "
          "fillet | rho_min (mm) | sagitta (m) |", "|---|---|---|---|---|---|---|"]
    for label, r in res.items():
        L.append(f"| {label} | {r['boundary_nodes']} | {r['max_deviation_m']:.1e} | "
                 f"{r['fillet_edge_min_m'] * 1e3:.4f} .. {r['fillet_edge_max_m'] * 1e3:.4f} | "
                 f"{r['fillet_elements']} | {r['fillet_rho_min_m'] * 1e3:.3f} | "
                 f"{r['sagitta_m']:.1e} |")
    L += ["", f"![mesh]({rel_fig}/fem_mesh.png)", "",
          f"![undercut mesh]({rel_fig}/fem_mesh_undercut.png)", ""]
    return res


def _convergence_section(L, conv, conv_c, h_div, figures, rel_fig, plt):
    L += ["## 3. Mesh convergence", "",
          "`seed_dynamics` pinion, compliance of the loaded tooth at five of the sweep's "
          "positions, element size h = module / n over the loaded teeth (h/4 along the fillets, "
          "h/8 at a crack tip, module/2 in the far body).", ""]
    for label, c in (("healthy", conv), ("1 mm root crack", conv_c)):
        sel = np.unique(np.linspace(0, c["position"].size - 1, 5).round().astype(int))
        head = " | ".join(f"s = {c['position'][j] * 1e3:.2f} mm" for j in sel)
        L += [f"**{label}**", "", f"| n | elements | dofs | {head} |",
              "|---|---|---|" + "---|" * sel.size]
        for i, d in enumerate(c["divisions"]):
            cells = " | ".join(f"{c['fem'][i, j] * 1e9:.5f} ({c['error_vs_extrapolated'][i, j]:+.1e})"
                               for j in sel)
            L.append(f"| {d} | {c['elements'][i]} | {c['dofs'][i]} | {cells} |")
        L.append("| Richardson | | | " + " | ".join(f"{c['extrapolated'][j] * 1e9:.5f}"
                                                    for j in sel) + " |")
        at = c["divisions"].index(h_div) if h_div in c["divisions"] else None
        err = (f"; the sweeps below (n = {h_div}) are within "
               f"{100 * np.max(np.abs(c['error_vs_extrapolated'][at])):.3f} % of it"
               if at is not None else "")
        L += ["", f"Values in 1e-9 m/N, in brackets the relative difference to the Richardson "
              f"extrapolation from the three finest meshes; observed order there: median "
              f"{c['order_median']:.2f} (range {np.nanmin(c['order']):.2f} .. "
              f"{np.nanmax(c['order']):.2f}){err}.", ""]
    plt.close(plot_convergence([("healthy", conv), ("1 mm crack", conv_c)],
                               figures / "fem_convergence.png",
                               title="mesh convergence, seed_dynamics pinion"))
    L += [f"![convergence]({rel_fig}/fem_convergence.png)", ""]


def _support_section(L, sup):
    L += ["## 4. Sector or whole gear: what the cuts do", "",
          "`seed_validation` pinion (h = module/10), sectors of 3, 5 and 7 teeth around the "
          "loaded tooth, radial cuts at mid-gap from the bore to the root circle, clamped "
          "(`fixed`) or traction-free (`free`), against the whole gear: the relative difference "
          "of largest magnitude over 5 contact positions (signed):", "",
          "| teeth | sides | loaded tooth vs whole gear | coupling (tooth +1 / -1) vs whole |",
          "|---|---|---|---|"]

    def extreme(x):  # the signed value of largest magnitude
        x = np.asarray(x)[np.isfinite(x)]
        return float(x[np.argmax(np.abs(x))]) if x.size else float("nan")

    for c in sup["cases"]:
        L.append(f"| {c['teeth']} | {c['sides']} | {_pct(extreme(c['rel_to_whole']))} | "
                 f"{_pct(extreme(c['coupling_rel'][1]))} / "
                 f"{_pct(extreme(c['coupling_rel'][-1]))} |")
    L += ["", "The body is deep (bore 20 mm under a 56 mm root circle) and the torque of the "
          "tooth load is carried by the whole ring: free cuts leave a sector too soft, clamped "
          "cuts too stiff, the coupling most of all. The whole gear costs little (coarse elements "
          "away from the loaded teeth), so the cross-check meshes the whole gear.", ""]


