"""Tooth faults: root and flank cracks, surface spalls (frozen, validated, SI units).

A fault sits on one tooth (``tooth``, 0-based, see :mod:`gearsim.mesh` for the indexing) of the
``pinion`` or the ``gear``. Several faults may share a tooth; their failure regions combine so that
no material is removed twice (see :mod:`gearsim.faulty_tooth`). Faults are always on the loaded
(driving-side) flank: a root crack starts where bending puts the root in tension, a spall is where
the teeth touch. Coordinates on the tooth:

* *height* Y: distance from the gear centre along the tooth centreline (m);
* *across the face* z: from the mid-plane of the face width, -L/2 ... L/2 (m); the *front face*
  is z = -L/2.

Documented defaults let the smallest description work: ``Crack(member="pinion", tooth=0,
depth=1e-3)`` is a root crack at 45° to the centreline, uniform across the whole face width.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Sequence

import numpy as np

from ._validation import (ParameterError, check_choice, check_finite, check_integer,
                          check_nonnegative, check_positive, check_range, excerpt)

__all__ = ["Crack", "Spall", "CRACK_FRONTS", "CRACK_MOUTHS", "CRACK_PATHS", "SPALL_SHAPES", "fault_from_dict",
           "faults_from_list", "FaultWarning"]

MEMBERS = ("pinion", "gear")
CRACK_FRONTS = ("uniform", "linear", "parabolic")
CRACK_MOUTHS = ("fillet", "root", "base")
CRACK_PATHS = ("straight", "curved")
SPALL_SHAPES = ("rectangular", "elliptical")


class FaultWarning(UserWarning):
    """A fault has no effect where it was put (e.g. a spall outside the active profile)."""


def _check_member_tooth(obj):
    check_choice("member", obj.member, MEMBERS)
    object.__setattr__(obj, "tooth", check_integer("tooth", obj.tooth, minimum=0))


@dataclasses.dataclass(frozen=True)
class Crack:
    """A crack in one tooth, straight in the transverse plane, possibly varying across the face.

    Parameters
    ----------
    member : {"pinion", "gear"}
    tooth : int
        Index of the cracked tooth.
    depth : float
        Crack depth q (m) along its path, at its deepest point across the face.
    angle : float
        Angle nu between the crack path and the tooth centreline (rad), default 45° (the usual
        choice of Chen & Shao 2011 and Mohammed et al. 2013). The path runs from the mouth on the
        loaded flank inwards and away from the root.
    start : float
        Height of the crack mouth above its reference point ``mouth`` along the centreline (m);
        0 (default) is the reference point itself. A positive value is a crack higher up the
        flank (the thesis's crack position d_cs).
    length : float or None
        Extent across the face width l_s (m), from the front face; ``None`` is the whole face.
    front : {"uniform", "linear", "parabolic"}
        Depth profile across the cracked length, with z' the distance from the front face:
        uniform q; linear q (1 - z'/l_s); parabolic q sqrt(1 - z'/l_s) (a parabolic crack front,
        Chen & Shao 2013).
    depths : sequence of float or None
        Explicit depths (m) of equal-width slices across the whole face width, front face first;
        overrides ``depth`` profile, ``length`` and ``front`` (``depth`` must then be their max).
    mouth : {"fillet", "root", "base"}
        Reference point of the mouth on the loaded flank: ``"fillet"`` (default) the point of the
        root fillet whose tangent makes 30° with the tooth centreline, ISO 6336-3's critical
        section, where tooth-root fatigue cracks start; ``"root"`` the root chord, where the
        fillet meets the root circle (only a crack steeper than the fillet there enters the
        tooth: with ``start`` > 0 a crack at that height above the root chord); ``"base"`` the
        flank point on the base circle (the mouth of models whose tooth starts there, e.g.
        Tian 2004).
    path : {"straight", "curved"}
        The crack's path in the transverse plane from its mouth to its tip. ``"straight"``
        (default) the straight line at ``angle`` of Chen & Shao 2011 (the thesis's).
        ``"curved"`` the parabola through the same mouth and tip (its chord is the straight
        crack: ``depth`` and ``angle`` name the tip) that leaves the mouth perpendicular to the
        tooth centreline, the direction normal to the tooth's bending stress in which a Mode I
        fatigue crack opens, and turns towards the centreline as it grows
        (:mod:`gearsim.faulty_tooth`; this project's construction, docs/faults.md).
    """

    member: str
    tooth: int
    depth: float
    angle: float = math.radians(45.0)
    start: float = 0.0
    length: float | None = None
    front: str = "uniform"
    depths: tuple | None = None
    mouth: str = "fillet"
    path: str = "straight"

    def __post_init__(self):
        _check_member_tooth(self)
        check_choice("mouth", self.mouth, CRACK_MOUTHS)
        check_choice("path", self.path, CRACK_PATHS)
        object.__setattr__(self, "depth", check_nonnegative("depth", self.depth))
        object.__setattr__(self, "angle", check_range("angle", self.angle, 0.0,
                                                      math.radians(80.0), unit="rad"))
        object.__setattr__(self, "start", check_nonnegative("start", self.start))
        if self.length is not None:
            object.__setattr__(self, "length", check_nonnegative("length", self.length))
        check_choice("front", self.front, CRACK_FRONTS)
        if self.depths is not None:
            if isinstance(self.depths, (str, bytes, dict)) or not hasattr(self.depths, "__len__"):
                raise ParameterError(f"depths must be a sequence of depths (m), got "
                                     f"{excerpt(self.depths)}")
            d = tuple(check_nonnegative(f"depths[{i}]", v) for i, v in enumerate(self.depths))
            if not d:
                raise ParameterError("depths must not be empty")
            if self.depth != max(d):
                raise ParameterError(f"depth must be the largest of depths ({max(d)!r} m) when "
                                     f"depths is given, got {self.depth!r}")
            object.__setattr__(self, "depths", d)

    @property
    def varies_across_face(self) -> bool:
        """True when the crack depth is not the same over the whole face width."""
        if self.depths is not None:
            return len(set(self.depths)) > 1
        return self.length is not None or self.front != "uniform"

    def depth_across(self, z, face_width: float):
        """Crack depth (m) at positions ``z`` across the face (m, mid-plane origin)."""
        z = np.asarray(z, dtype=float)
        from_front = z + 0.5 * face_width
        if self.depths is not None:
            d = np.asarray(self.depths)
            idx = np.clip((from_front / face_width * d.size).astype(int), 0, d.size - 1)
            return d[idx]
        length = face_width if self.length is None else self.length
        if length <= 0:
            return np.zeros_like(z)
        rel = np.clip(from_front / length, 0.0, None)
        inside = rel < 1.0
        if self.front == "uniform":
            shape = np.ones_like(rel)
        elif self.front == "linear":
            shape = 1.0 - rel
        else:
            shape = np.sqrt(np.clip(1.0 - rel, 0.0, None))
        return np.where(inside, self.depth * shape, 0.0)

    @property
    def is_null(self) -> bool:
        """True for a crack of zero size (it changes nothing)."""
        return self.depth == 0.0 or (self.length is not None and self.length == 0.0)


@dataclasses.dataclass(frozen=True)
class Spall:
    """A spall (pit) on the loaded flank of one tooth; the thesis's shape-free spall model.

    Parameters
    ----------
    member : {"pinion", "gear"}
    tooth : int
    center : float
        Radius of the spall centre on the flank (m).
    length : float
        Extent along the tooth height (m), before rotation.
    width : float
        Extent across the face width (m), before rotation (the thesis's L_s).
    depth : float
        Depth of material removed, normal to the flank (m) (the thesis's h_s).
    offset : float
        Distance of the spall centre from the face-width mid-plane (m) (the thesis's p), positive
        towards the back face: the same axial direction on the pinion and on the gear, so
        spalls on two teeth in contact with each other take the load off the union of the
        contact line they cover.
    shape : {"rectangular", "elliptical"} or 2-D array
        Plan form. An array is a depth map over the spall's length x width box (rows along the
        height from the root side, columns across the face from the front), values in [0, 1]
        scaling ``depth``: any shape (the thesis's "shape-independent" model).
    angle : float
        Rotation of the plan form in the flank plane (rad) about its centre, 0 = length along the
        tooth height. Not available with a depth map.
    """

    member: str
    tooth: int
    center: float
    length: float
    width: float
    depth: float
    offset: float = 0.0
    shape: object = "rectangular"
    angle: float = 0.0

    def __post_init__(self):
        _check_member_tooth(self)
        object.__setattr__(self, "center", check_positive("center", self.center))
        for name in ("length", "width", "depth"):
            object.__setattr__(self, name, check_nonnegative(name, getattr(self, name)))
        object.__setattr__(self, "offset", check_range("offset", self.offset, -1.0, 1.0,
                                                       unit="m"))
        object.__setattr__(self, "angle", check_range("angle", self.angle, -math.pi / 2,
                                                      math.pi / 2, unit="rad"))
        if isinstance(self.shape, str):
            check_choice("shape", self.shape, SPALL_SHAPES)
        else:
            try:
                m = np.asarray(self.shape, dtype=float)
            except (TypeError, ValueError, OverflowError):
                raise ParameterError(f"shape must be 'rectangular', 'elliptical' or a 2-D depth "
                                     f"map of numbers, got {excerpt(self.shape)}") from None
            if m.ndim != 2 or min(m.shape) < 1:
                raise ParameterError("shape must be 'rectangular', 'elliptical' or a 2-D depth map")
            if not np.all(np.isfinite(m)) or m.min() < 0 or m.max() > 1:
                raise ParameterError("shape depth map values must lie in [0, 1]")
            if self.angle != 0.0:
                raise ParameterError("angle must be 0 for a spall given by a depth map")
            m = m.copy()
            m.setflags(write=False)
            object.__setattr__(self, "shape", m)

    @property
    def is_null(self) -> bool:
        """True for a spall of zero size (it changes nothing)."""
        if self.length == 0 or self.width == 0 or self.depth == 0:
            return True
        return not isinstance(self.shape, str) and float(np.max(self.shape)) == 0.0

    @property
    def half_extents(self) -> tuple[float, float]:
        """Half extents of the rotated plan form's bounding box: (height, across face) (m)."""
        a, b, t = 0.5 * self.length, 0.5 * self.width, self.angle
        if isinstance(self.shape, str) and self.shape == "elliptical":
            return (math.sqrt((a * math.cos(t)) ** 2 + (b * math.sin(t)) ** 2),
                    math.sqrt((a * math.sin(t)) ** 2 + (b * math.cos(t)) ** 2))
        return (a * abs(math.cos(t)) + b * abs(math.sin(t)),
                a * abs(math.sin(t)) + b * abs(math.cos(t)))

    def rows(self, dy):
        """Extent across the face and depth at height offsets ``dy`` from the centre (m).

        Returns ``(z_low, z_high, depth)`` relative to the face mid-plane, for the analytic
        shapes; ``z_high <= z_low`` where the row misses the spall.
        """
        dy = np.asarray(dy, dtype=float)
        a, b, t = 0.5 * self.length, 0.5 * self.width, self.angle
        c, s = math.cos(t), math.sin(t)
        # local coordinates: u along the (rotated) length, v along the width
        # u = dy c + dz s, v = -dy s + dz c (dz across the face, relative to the centre)
        if self.shape == "elliptical":
            # (dy c + dz s)^2/a^2 + (-dy s + dz c)^2/b^2 <= 1  ->  A dz^2 + B dz + C <= 0
            A = s ** 2 / a ** 2 + c ** 2 / b ** 2
            B = 2 * dy * (c * s / a ** 2 - s * c / b ** 2)
            C = dy ** 2 * (c ** 2 / a ** 2 + s ** 2 / b ** 2) - 1.0
            disc = B ** 2 - 4 * A * C
            root = np.sqrt(np.clip(disc, 0.0, None))
            lo, hi = (-B - root) / (2 * A), (-B + root) / (2 * A)
            hi = np.where(disc > 0, hi, lo)
        else:
            lo, hi = np.full_like(dy, -np.inf), np.full_like(dy, np.inf)
            for (p, q, lim) in ((c, s, a), (-s, c, b)):
                # |dy p + dz q| <= lim
                if abs(q) < 1e-15:
                    inside = np.abs(dy * p) <= lim
                    lo = np.where(inside, lo, 0.0)
                    hi = np.where(inside, hi, 0.0)
                else:
                    z1, z2 = (-lim - dy * p) / q, (lim - dy * p) / q
                    lo = np.maximum(lo, np.minimum(z1, z2))
                    hi = np.minimum(hi, np.maximum(z1, z2))
        return lo + self.offset, hi + self.offset, np.full_like(dy, self.depth)


def fault_from_dict(d: dict):
    """Build a :class:`Crack` or :class:`Spall` from a mapping with a ``type`` key.

    Unknown keys raise :class:`ParameterError` naming them (no silent fallback). Angles may be
    given in degrees with an ``_deg`` suffix (``angle_deg: 45``).
    """
    if not isinstance(d, dict):
        raise ParameterError(f"a fault must be a mapping with a 'type' key, got {excerpt(d)}")
    d = dict(d)
    named = [k for k in d if not isinstance(k, str)]
    if named:
        raise ParameterError(f"a fault's field names must be text, got {excerpt(named)}")
    kind = d.pop("type", None)
    classes = {"crack": Crack, "spall": Spall}
    if not isinstance(kind, str) or kind not in classes:
        raise ParameterError(f"fault type must be 'crack' or 'spall', got {excerpt(kind)}")
    cls = classes[kind]
    def numeric(value):
        # YAML 1.1 reads "1e-3" (no dot) as a string: accept numeric text for numeric fields
        if isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                return value
        if isinstance(value, (list, tuple)):
            return type(value)(numeric(v) for v in value)
        return value

    for key, value in list(d.items()):
        if key not in ("member", "front", "shape", "mouth", "path"):
            d[key] = numeric(value)
    for key in list(d):
        if key.endswith("_deg"):
            if key[:-4] in d:
                raise ParameterError(f"give {key[:-4]} (rad) or {key} (degrees), not both")
            value = d.pop(key)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{key} must be a number of degrees, got {excerpt(value)}")
            d[key[:-4]] = math.radians(check_finite(key, value))
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise ParameterError(f"unknown {kind} field(s) {', '.join(unknown)}; known: "
                             f"{', '.join(sorted(names))}")
    if kind == "crack" and d.get("depths") is not None:
        if not isinstance(d["depths"], (list, tuple)) or not d["depths"]:
            raise ParameterError(f"crack depths must be a non-empty list of depths (m), got "
                                 f"{excerpt(d['depths'])}")
        d["depths"] = tuple(d["depths"])
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in d["depths"]):
            d.setdefault("depth", max(d["depths"]))
    try:
        return cls(**d)
    except TypeError as exc:
        raise ParameterError(f"{kind}: {exc}") from None


def faults_from_list(items: Sequence) -> tuple:
    """Faults from a list of mappings (e.g. a YAML file) or fault objects."""
    if items is None:
        return ()
    if isinstance(items, (Crack, Spall)):
        return (items,)
    if isinstance(items, (str, bytes, dict)) or not isinstance(items, (list, tuple)):
        raise ParameterError(f"faults must be a list of faults (Crack, Spall or mappings), got "
                             f"{type(items).__name__}")
    out = []
    for i, item in enumerate(items):
        if isinstance(item, (Crack, Spall)):
            out.append(item)
        else:
            try:
                out.append(fault_from_dict(item))
            except ParameterError as exc:
                raise ParameterError(f"faults[{i}]: {exc}") from None
    return tuple(out)


def _warn(msg):
    warnings.warn(msg, FaultWarning, stacklevel=4)
