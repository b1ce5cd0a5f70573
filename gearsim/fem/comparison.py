"""The comparison sections of ``docs/fem.md``: per component and body model, the coupling, the
cracked tooth, the 5 % requirement and where the differences come from (the exact split of each
difference into its tooth and body parts)."""

from __future__ import annotations

import math

import numpy as np

from ..fault_placement import crack_depth_limit
from .models import BODY_NAMES, RECOMMENDED_BODY
from .outline import gear_profile
from .summary import crack_summary

__all__ = ["contributions", "AGREEMENT"]

AGREEMENT = 0.05
"""The requirement: FEM and the recommended analytical model within 5 %."""


def _pct(x, digits=1):
    return "-" if x is None or not np.isfinite(x) else f"{100 * x:+.{digits}f} %"


def _abs(x, digits=1):
    """A magnitude, unsigned."""
    return "-" if x is None or not np.isfinite(x) else f"{100 * abs(x):.{digits}f} %"


def _range(st):
    return f"{_pct(st['min_signed'])} .. {_pct(st['max_signed'])}"


def contributions(sweep, body):
    """Exact split of (analytical - FEM) / FEM into its tooth and body parts (root-section split):
    ((tooth_an - tooth_fem) / FEM, (body_an - body_fem) / FEM), arrays over the sweep."""
    return ((sweep.analytical_tooth - sweep.fem_tooth("root")) / sweep.fem,
            (sweep.body[body] - sweep.fem_body_root) / sweep.fem)


def _healthy_section(L, sweeps, summ, summ_s, h_div, points, rel_fig):
    L += ["## 5. Healthy teeth: FEM against the analytical model, per component", "",
          f"Plane stress, h = module/{h_div}, {points} contact positions per gear "
          "(`seed_validation`: pinion and gear are the same gear, one sweep). Means over the "
          "sweep; the difference is (analytical - FEM) / FEM, its mean and its signed range over "
          "the sweep. 'Tooth' is bending + shear + axial; the FEM's tooth and body by the root "
          "motion (and, for the tooth, the tooth alone); 'total' is tooth + body, the quantity "
          "the mesh stiffness uses (without Hertz).", "",
          "| preset | member | component | analytical (1e-9 m/N) | FEM (1e-9 m/N) | "
          "difference: mean | range |", "|---|---|---|---|---|---|---|"]
    for name, v in sweeps.items():
        for s in v:
            def row(label, an, fem):
                rel = an / fem - 1.0
                L.append(f"| {name} | {s.member} | {label} | {np.mean(an) * 1e9:.4f} | "
                         f"{np.mean(fem) * 1e9:.4f} | {_pct(np.mean(rel))} | "
                         f"{_pct(rel.min())} .. {_pct(rel.max())} |")
            row("tooth (FEM: root motion)", s.analytical_tooth, s.fem_tooth("root"))
            row("tooth (FEM: tooth alone)", s.analytical_tooth, s.fem_tooth_alone)
            for b in s.body:
                row(f"body, {b}", s.body[b], s.fem_body_root)
            for b in s.body:
                row(f"**total, {b}**", s.analytical(b), s.fem)
    L += ["", "Totals over each preset (both members), with the other reading (P_c) and plane "
          "strain:", "",
          "| preset | body | mean abs | max abs | range | P_c reading: max abs | plane strain "
          "(h = module/10): max abs |", "|---|---|---|---|---|---|---|"]
    for name in sweeps:
        for b in BODY_NAMES:
            a, c, d = summ[name][b], summ[name]["other_measure"][b], summ_s[name][b]
            L.append(f"| {name} | {b} | {_abs(a['mean_rel_diff'])} | {_abs(a['max_rel_diff'])} "
                     f"| {_range(a)} | {_abs(c['max_rel_diff'])} | {_abs(d['max_rel_diff'])} |")
    L.append("")
    for name, v in sweeps.items():
        L += [f"### `{name}`", "", f"![{name}]({rel_fig}/fem_{name}.png)", "",
              f"![{name} components]({rel_fig}/fem_{name}_components.png)", ""]
        for s in v:
            L += [f"{s.member}: {s.mesh['elements']} elements, {s.mesh['dofs']} dofs. Values in "
                  "1e-9 m/N, differences in brackets.", "",
                  "| s (mm) | load angle | FEM total | FEM tooth (root motion / alone) | "
                  "energy-method tooth | FEM body (root motion) | "
                  + " | ".join(f"{b} body" for b in s.body) + " | "
                  + " | ".join(f"{b} total" for b in s.body) + " |",
                  "|---|---|---|---|---|---|" + "---|" * (2 * len(s.body))]
            sel = np.unique(np.linspace(0, s.position.size - 1, 7).round().astype(int))
            ft, an_t = s.fem_tooth("root"), s.analytical_tooth
            for i in sel:
                bodies = " | ".join(f"{s.body[b][i] * 1e9:.3f} "
                                    f"({_pct(s.body[b][i] / s.fem_body_root[i] - 1)})"
                                    for b in s.body)
                totals = " | ".join(f"{s.analytical(b)[i] * 1e9:.3f} "
                                    f"({_pct(s.rel_diff(b)[i])})" for b in s.body)
                L.append(f"| {s.position[i] * 1e3:.2f} | {math.degrees(s.load_angle[i]):.1f}° | "
                         f"{s.fem[i] * 1e9:.3f} | {ft[i] * 1e9:.3f} / "
                         f"{s.fem_tooth_alone[i] * 1e9:.3f} | {an_t[i] * 1e9:.3f} "
                         f"({_pct(an_t[i] / ft[i] - 1)}) | {s.fem_body_root[i] * 1e9:.3f} | "
                         f"{bodies} | {totals} |")
            L.append("")
        t = sum(s.timings.get(k, 0.0) for s in v for k in s.timings)
        L += [f"Solve time of the sweeps (mesh, assembly, factorisation, {points + 3} load cases "
              f"per gear, the tooth alone included): {t:.1f} s. A point force instead of the "
              f"Hertzian patch (three positions) changes the deflection by at most "
              f"{100 * summ[name]['point_load_vs_patch_max_rel']:.4f} %.", ""]


def _coupling_section(L, summ):
    L += ["## 6. Structural coupling", "",
          "Unit load on tooth 0; deflection of tooth +1 (on the loaded flank's side, contact one "
          "base pitch further along the line of action) and tooth -1 at their contact points, "
          "where they are in contact at the same time (double contact), against each coupled "
          "body model's coupling term. The `classic` model has no coupling (zero).", "",
          "| preset | FEM mean (1e-9 m/N) | FEM coupling / own compliance | model | model mean | "
          "model vs FEM: mean abs | max abs | range |", "|---|---|---|---|---|---|---|---|"]
    for name, sm in summ.items():
        c = sm["coupling"]
        for b in (k for k in BODY_NAMES if k in c):
            L.append(f"| {name} | {c['fem_mean_m_per_n'] * 1e9:.4f} | "
                     f"{c['fem_ratio_to_own_mean']:.3f} | {b} | "
                     f"{c[b]['mean_m_per_n'] * 1e9:.4f} | {_abs(c[b]['mean_rel_diff'])} | "
                     f"{_abs(c[b]['max_rel_diff'])} | {_range(c[b])} |")
    L.append("")


def _crack_section(L, pair_d, healthy_d, cracked, healthy_v, crack_v, rel_fig):
    c0 = cracked[0].crack
    gear = pair_d.pinion
    prof = gear_profile(gear)
    mouth = cracked[0].gear_mesh.crack_mouth
    on_fillet = mouth[1] < prof.form_height
    limit = crack_depth_limit(gear, c0)
    L += ["## 7. Cracked tooth", "",
          f"Root crack at {math.degrees(c0.angle):.0f}° to the centreline, mouth "
          f"`{getattr(c0, 'mouth', 'root')}` (`gearsim.Crack(\"pinion\", 0, depth=q)`), on the "
          f"{'fillet' if on_fillet else 'involute'} of the generated tooth at "
          f"Y = {mouth[1] * 1e3:.3f} mm, X = {mouth[0] * 1e3:.3f} mm (the root chord at "
          f"Y = {prof.root_height * 1e3:.3f} mm, the form point at "
          f"Y = {prof.form_height * 1e3:.3f} mm). Cut into the mesh as a slit of zero width "
          "(duplicated nodes, free faces: the loaded side's root is in tension and the crack "
          "opens). Analytical: the slice model of `gearsim.faulty_tooth` with one slice (uniform "
          f"crack), the body with its root factor. The model's depth limit for this crack is "
          f"{limit * 1e3:.2f} mm. Points where the crack would cut the section between the "
          "contact point and the measuring points are left out (the column says how many).", "",
          "| gear | depth q | FEM increase (mean / max) | analytical increase (mean), tooth + "
          f"{RECOMMENDED_BODY} | tooth only: FEM / analytical | "
          + " | ".join(f"{b} vs FEM: mean abs / max abs" for b in BODY_NAMES)
          + " | left out |", "|---|---|---|---|---|" + "---|" * len(BODY_NAMES) + "---|"]
    rows = []
    for label, healthy, s in ([("seed_dynamics pinion", healthy_d, c) for c in cracked]
                              + [("seed_validation", healthy_v, crack_v)]):
        cs = crack_summary(s, healthy)
        cs["gear"] = label
        rows.append(cs)
        per_body = " | ".join(f"{_abs(cs[b]['mean_rel_diff'])} / {_abs(cs[b]['max_rel_diff'])}"
                              for b in BODY_NAMES)
        L.append(f"| {label} | {s.crack.depth * 1e3:g} mm | {_pct(cs['fem_increase_mean'])} / "
                 f"{_pct(cs['fem_increase_max'])} | "
                 f"{_pct(cs[f'analytical_increase_mean_{RECOMMENDED_BODY}'])} | "
                 f"{_pct(cs.get('fem_tooth_increase_mean'))} / "
                 f"{_pct(cs['tooth_analytical_increase_mean'])} | {per_body} | "
                 f"{cs['excluded_points']} |")
    L += ["", f"![crack]({rel_fig}/fem_crack.png)", ""]
    return rows


def _agreement_section(L, sweeps, crack_rows):
    b = RECOMMENDED_BODY
    L += [f"## 8. The requirement: tooth + body within {100 * AGREEMENT:g} % of `{b}`", "",
          "The requirement is for the FEM's tooth + body compliance on the generated tooth to "
          f"lie within {100 * AGREEMENT:g} % of the analytical model the docs recommend (`{b}`), for both "
          "presets and a cracked tooth. Per gear, over every sweep position:", "",
          "| case | max abs | mean abs | positions within | holds |", "|---|---|---|---|---|"]
    verdict = {}
    for name, v in sweeps.items():
        for s in v:
            rel = np.abs(s.rel_diff(b))
            ok = bool(np.all(rel <= AGREEMENT))
            i = int(np.argmax(rel))
            dt, dbd = contributions(s, b)
            verdict[f"{name} {s.member}"] = {
                "holds": ok, "worst_position_m": float(s.position[i]),
                "worst_low_on_flank": bool(_low_contact(s, i)),
                "worst_total": float(s.rel_diff(b)[i]), "worst_from_tooth": float(dt[i]),
                "worst_from_body": float(dbd[i])}
            L.append(f"| {name} {s.member} | {_abs(rel.max())} | {_abs(rel.mean())} | "
                     f"{int(np.sum(rel <= AGREEMENT))} / {rel.size} | {'yes' if ok else 'no'} |")
    for cs in crack_rows:
        ok = cs[b]["max_rel_diff"] <= AGREEMENT
        key = f"{cs['gear']}, crack {cs['depth_m'] * 1e3:g} mm"
        verdict[key] = {"holds": bool(ok)}
        within = cs[b]["within"]
        L.append(f"| {key} | {_abs(cs[b]['max_rel_diff'])} | {_abs(cs[b]['mean_rel_diff'])} | "
                 f"{within} / {cs[b]['points']} | {'yes' if ok else 'no'} |")
    L.append("")
    # where and why: the exact tooth/body split of the worst position of each gear
    L += ["Where the difference comes from: at the position of each gear's largest difference "
          "and at the two ends of the sweep, the total difference split exactly into its tooth "
          "part (analytical tooth - FEM tooth) / FEM and its body part (analytical body - FEM "
          "body) / FEM, both by the root-motion reading of section 5, for every body model:", "",
          "| gear | body | s (mm) | where | total | from the tooth | from the body |",
          "|---|---|---|---|---|---|---|"]
    for name, v in sweeps.items():
        for s in v:
            for body in s.body:
                rel = s.rel_diff(body)
                dt, dbd = contributions(s, body)
                worst = int(np.argmax(np.abs(rel)))
                where = {0: ["start of contact"], rel.size - 1: ["end of contact"]}
                where.setdefault(worst, []).append("largest")
                for i in sorted(where):
                    low = " (low on the flank)" if _low_contact(s, i) else ""
                    L.append(f"| {name} {s.member} | {body} | {s.position[i] * 1e3:.2f} | "
                             f"{', '.join(where[i])}{low} | {_pct(rel[i])} | {_pct(dt[i])} | "
                             f"{_pct(dbd[i])} |")
    L.append("")
    return verdict


def _tooth_shares(s, i):
    """Shares of the analytical tooth compliance at sweep point i: shear / tooth, and the part of
    the tooth integrated over the fillet (root chord to form point) / tooth (healthy tooth)."""
    from ..tooth import SHEAR_FACTOR, fillet_moments
    g = s.gear
    E, L = g.youngs_modulus, g.face_width
    G = E / (2.0 * (1.0 + g.poisson_ratio))
    a1 = s.load_angle[i]
    h_c, y_c = gear_profile(g).involute_point(s.roll[i])
    m0, m1, m2, a0 = fillet_moments(g.profile)
    c, sn = math.cos(a1), math.sin(a1)
    fillet = ((c * c * (y_c ** 2 * m0 - 2 * y_c * m1 + m2) - 2 * c * sn * h_c * (y_c * m0 - m1)
               + sn * sn * h_c ** 2 * m0) / (E * L) + SHEAR_FACTOR * c * c * a0 / (G * L)
              + sn * sn * a0 / (E * L))
    tooth = s.analytical_tooth[i]
    return s.tooth["shear"][i] / tooth, fillet / tooth


def _low_contact(s, i):
    """Whether sweep point i lies on the lower half of the gear's active flank."""
    return s.roll[i] < 0.5 * (s.roll.min() + s.roll.max())


def _discussion_section(L, sweeps, summ, summ_s, crack_rows):
    all_s = [s for v in sweeps.values() for s in v]
    tooth_root = np.concatenate([s.analytical_tooth / s.fem_tooth("root") - 1 for s in all_s])
    tooth_alone = np.concatenate([s.analytical_tooth / s.fem_tooth_alone - 1 for s in all_s])
    low = np.concatenate([[_low_contact(s, i) for i in range(s.roll.size)] for s in all_s])

    def body_line(b):
        parts = []
        for name, v in sweeps.items():
            for s in v:
                r = s.body[b] / s.fem_body_root - 1
                parts.append(f"{name} {s.member} {_pct(r[np.argmin(s.roll)])} at its lowest "
                             f"contact, {_pct(r[np.argmax(s.roll)])} at its highest")
        return "; ".join(parts)

    L += ["## 9. Where the differences come from", ""]
    L.append(
        f"* **Tooth**: the energy method's cantilever over the generated profile is more "
        f"compliant than the FEM's tooth: by {_pct(tooth_root[low].min())} .. "
        f"{_pct(tooth_root[low].max())} on the lower half of the active flank and "
        f"{_pct(tooth_root[~low].min())} .. {_pct(tooth_root[~low].max())} on the upper half "
        f"(root-motion reading; against the tooth alone on its chord "
        f"{_pct(tooth_alone.min())} .. {_pct(tooth_alone.max())}). The gap grows as the contact "
        "moves down the flank, where the load arm is short and the tooth is short and deep "
        "below it: plane sections, the shear factor 1.2 and the beam's clamp on the root chord "
        "do not hold within a tooth depth of the root (section 1's Saint-Venant effect, larger "
        "on a tapering tooth that widens into its fillet). It is the beam-theory assumption of "
        "the energy method, not a mesh effect (section 3). "
        + "At each gear's lowest contact the energy-method tooth is "
        + "; ".join(f"{name} {s.member} (s = {s.position[i] * 1e3:.2f} mm): "
                    f"{100 * sh:.0f} % shear, {100 * fi:.0f} % from the fillet below the form "
                    f"point, {_pct(s.analytical_tooth[i] / s.fem_tooth('root')[i] - 1)} above "
                    "the FEM's tooth"
                    for name, v in sweeps.items() for s in v
                    for i in [int(np.argmin(s.roll))] for sh, fi in [_tooth_shares(s, i)])
        + ": the overestimate is the beam's shear over the short, wide part of the tooth "
        "between the root chord and the contact.")
    for b in BODY_NAMES:
        L.append(f"* **Body, `{b}`** against the FEM's root motion: {body_line(b)}.")
    L.append(
        "* **Totals**: where the tooth's and the body's differences have the same sign they add "
        "(the pinion's start of contact), where they have opposite signs they cancel. Section 8 "
        "gives the split at every gear's worst point.\n"
        "* **Plane state**: plane strain makes the FEM stiffer (the energy method's E is plane "
        "stress); the 'plane strain' column of section 5 shows by how much the differences "
        "move.\n"
        "* **Cracks**: the compliance grows monotonically with the depth in both; the cracked "
        "totals inherit the healthy gap at each position (section 7).")
    L.append("")
