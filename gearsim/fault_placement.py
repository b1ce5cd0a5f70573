"""Where a fault sits on the tooth: flank heights and half thicknesses, a crack's mouth and path,
and the checks that a crack or a spall fits the generated tooth (SI units: m, rad).

Heights Y are measured along the tooth's centreline as in :mod:`gearsim.faulty_tooth` (which
integrates the faulty tooth's compliance over them); the flank is the involute from the base
circle to the tip, the crack's mouth one of :data:`gearsim.faults.CRACK_MOUTHS` on the generated
root (:mod:`gearsim.profile`).
"""

from __future__ import annotations

import math

import numpy as np

from ._validation import ParameterError
from .faults import Crack, _warn
from .geometry import Gear

__all__ = ["flank_height", "flank_half_thickness", "crack_depth_limit", "mouth_height",
           "crack_path_boundary", "validate_fault"]


def _involute_alpha_at_height(gear: Gear, y):
    """Foot angle alpha of the involute point at centreline height ``y`` (vectorised)."""
    return gear.base_half_angle - gear.profile.involute_roll_at_height(y)


def _y_base(gear: Gear) -> float:
    """Height where the involute starts: the form point."""
    return gear.profile.form_height


def _y_tip(gear: Gear) -> float:
    return gear.profile.tip_height


def flank_half_thickness(gear: Gear, y):
    """Half thickness h (m) of the healthy tooth at centreline height ``y`` (m)."""
    return gear.profile.half_thickness(y)


def flank_height(gear: Gear, radius):
    """Centreline height Y (m) of the flank point at ``radius`` (m)."""
    return gear.profile.height_at_radius(radius)


def mouth_height(gear: Gear, mouth: str) -> float:
    """Centreline height (m) of a crack mouth's reference point ``mouth`` (``Crack.mouth``):
    ``"fillet"`` the fillet point with a 30° tangent to the centreline (ISO 6336-3), ``"root"``
    the root chord, ``"base"`` the flank point on the base circle."""
    prof = gear.profile
    if mouth == "fillet":
        return float(prof.fillet_point(prof.critical_fillet_gamma)[1])
    if mouth == "root":
        return prof.root_height
    if mouth == "base":
        if gear.base_radius <= gear.root_radius:
            raise ParameterError(
                f"crack mouth 'base' needs the base circle on the flank, but it lies inside the "
                f"gear body (base radius {gear.base_radius:.6g} m <= root radius "
                f"{gear.root_radius:.6g} m); use mouth='fillet' or 'root'")
        return float(prof.height_at_radius(gear.base_radius))
    raise ParameterError(f"mouth must be one of 'fillet', 'root', 'base', got {mouth!r}")


def _crack_mouth(gear: Gear, crack: Crack):
    y_m = mouth_height(gear, crack.mouth) + crack.start
    return y_m, float(flank_half_thickness(gear, y_m))


def crack_depth_limit(gear: Gear, crack: Crack) -> float:
    """Largest crack depth (m) that leaves the tooth in one piece for this angle and start.

    The crack must end before its boundary reaches the opposite flank anywhere up to the tip:
    h_q > -h_tip, i.e. q < (h_m + h_tip) / sin(nu) (and its tip must stay below the tip circle).
    """
    y_m, h_m = _crack_mouth(gear, crack)
    h_tip = float(flank_half_thickness(gear, _y_tip(gear)))
    limit = (h_m + h_tip) / max(math.sin(crack.angle), 1e-12)
    height_limit = (_y_tip(gear) - y_m) / max(math.cos(crack.angle), 1e-12)
    return min(limit, height_limit)


def _check_crack_path_inside(gear: Gear, crack: Crack, member_name: str, depth: float):
    """The crack runs from its mouth into the tooth: its line h_m - (Y - Y_m) tan(nu) must stay
    inside the loaded flank up to its tip (a crack flatter than the flank's taper runs through
    the air beside the tooth, and its stated depth would cut nothing)."""
    y_m, h_m = _crack_mouth(gear, crack)
    if depth <= 0.0:
        return
    y_tip = y_m + depth * math.cos(crack.angle)
    ys = y_m + (y_tip - y_m) * np.linspace(0.0, 1.0, 65)[1:]
    line = crack_path_boundary(h_m, ys - y_m, depth, crack.angle, crack.path)
    flank = flank_half_thickness(gear, np.minimum(ys, _y_tip(gear)))
    outside = line > flank + 1e-9 * max(h_m, 1e-12)
    if outside.any():
        dy = 1e-7 * gear.module
        taper = math.degrees(math.atan(-float(flank_half_thickness(gear, y_m + dy)
                                              - flank_half_thickness(gear, y_m)) / dy))
        raise ParameterError(
            f"crack angle {math.degrees(crack.angle):.1f}° (mouth={crack.mouth!r}, start "
            f"{crack.start:g} m) on the {member_name} runs out through the loaded flank (its "
            f"line leaves the tooth {float(ys[outside][0] - y_m):.3g} m above the mouth): the "
            f"crack must make a larger angle with the tooth centreline than the flank, which "
            f"makes {taper:.1f}° with it at the mouth")


def crack_path_boundary(h_m, u, depth, angle, path: str = "straight"):
    """Half thickness (m) of a crack's path at heights ``u`` (m) above its mouth, for
    0 <= u <= depth cos(angle) (broadcast): the straight line h_m - u tan(angle), or the
    curved path h_m - depth sin(angle) sqrt(u / (depth cos(angle))) (``Crack.path``)."""
    u = np.asarray(u, dtype=float)
    if path == "straight":
        return h_m - u * math.tan(angle)
    depth = np.asarray(depth, dtype=float)
    rise = depth * math.cos(angle)
    ratio = np.divide(np.clip(u, 0.0, None), rise, out=np.zeros(np.broadcast(u, rise).shape),
                      where=rise > 0)
    return h_m - depth * math.sin(angle) * np.sqrt(np.clip(ratio, 0.0, 1.0))


def validate_fault(gear: Gear, fault, member_name: str, active_radii):
    """Check a fault against the tooth geometry; raise ParameterError naming field and limit."""
    if fault.tooth >= gear.teeth:
        raise ParameterError(f"tooth must be < {gear.teeth} (teeth of the {member_name}), got "
                             f"{fault.tooth}")
    if isinstance(fault, Crack):
        y_m, _ = _crack_mouth(gear, fault)
        if y_m >= _y_tip(gear):
            limit = _y_tip(gear) - mouth_height(gear, fault.mouth)
            raise ParameterError(f"crack start must be < {limit:.6g} m (the tooth height above "
                                 f"its mouth's reference, mouth={fault.mouth!r}), got "
                                 f"{fault.start!r}")
        q_max = crack_depth_limit(gear, fault)
        _check_crack_path_inside(gear, fault, member_name, min(fault.depth, q_max))
        if fault.depth >= q_max:
            raise ParameterError(f"crack depth must be < {q_max:.6g} m for angle "
                                 f"{math.degrees(fault.angle):.1f}° and start {fault.start:g} m on "
                                 f"the {member_name} (deeper cuts the tooth off), got {fault.depth!r}")
        if fault.length is not None and fault.length > gear.face_width * (1 + 1e-12):
            raise ParameterError(f"crack length must be <= face_width {gear.face_width:g} m, got "
                                 f"{fault.length!r}")
        return
    # spall
    L = gear.face_width
    dy, dz = fault.half_extents
    if 2 * dz > L * (1 + 1e-12):
        raise ParameterError(f"spall width must be <= face_width {L:g} m (across the face, after "
                             f"rotation), got {2 * dz:.6g} m")
    if abs(fault.offset) + dz > 0.5 * L * (1 + 1e-12):
        raise ParameterError(f"spall offset must keep the spall on the face: |offset| <= "
                             f"{0.5 * L - dz:.6g} m for this width, got {fault.offset!r}")
    if not gear.root_radius < fault.center < gear.addendum_radius:
        raise ParameterError(f"spall center must lie on the flank, between the root radius "
                             f"{gear.root_radius:.6g} m and the tip radius "
                             f"{gear.addendum_radius:.6g} m, got {fault.center!r}")
    y_c = float(flank_height(gear, fault.center))
    lo, hi = y_c - dy, y_c + dy
    if lo < gear.root_axial_position or hi > _y_tip(gear):
        raise ParameterError(f"spall length must keep it on the tooth: heights {lo:.6g}..{hi:.6g} m"
                             f" exceed the flank {gear.root_axial_position:.6g}.."
                             f"{_y_tip(gear):.6g} m")
    ys = np.linspace(lo, hi, 33)
    h_min = float(np.min(flank_half_thickness(gear, ys)))
    if fault.depth >= 2 * h_min:
        raise ParameterError(f"spall depth must be < the tooth thickness {2 * h_min:.6g} m where "
                             f"it lies, got {fault.depth!r}")
    y_sap, y_tip = (float(flank_height(gear, r)) for r in active_radii)
    if hi <= y_sap or lo >= y_tip:
        _warn(f"spall on {member_name} tooth {fault.tooth} lies outside the active profile "
              f"(heights {y_sap:.6g}..{y_tip:.6g} m): it never meets the mating tooth")
