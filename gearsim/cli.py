"""Command line: ``python -m gearsim tvms ...`` (and ``simulate``, ``validate``, ``fem-check``).

Units at this edge are SI like the library, with one convenience: a ``--set`` value may carry the
suffix ``deg`` for angles (``--set both.pressure_angle=25deg``).
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings

from ._io import error_line, json_text
from ._validation import ParameterError
from .faults import faults_from_list
from .mesh import BODY_MODELS, mesh_stiffness
from .hertz import HERTZ_LAWS
from .overrides import apply_overrides
from .presets import PRESETS, preset

__all__ = ["main", "load_faults"]


def load_faults(path):
    """Faults from a YAML file: a list of mappings (``type: crack`` or ``type: spall`` plus the
    dataclass fields, SI units, angles also as ``angle_deg``), or a mapping with a ``faults`` list.

    The file is read within the bounds of :func:`gearsim._yaml.read_yaml_file` (size, aliases
    expanded, nesting), and a mapping that names a key twice is refused.
    """
    from ._yaml import read_yaml_file

    try:
        data = read_yaml_file(path, what=f"--faults: {path}")
    except ParameterError as exc:
        text = str(exc)
        raise ParameterError(text if text.startswith("--faults") else f"--faults: {text}") \
            from None
    if isinstance(data, dict) and "faults" in data:
        data = data["faults"]
    if data is None:
        warnings.warn(f"--faults: {path} lists no faults: a healthy pair", stacklevel=2)
        return ()
    if not isinstance(data, list):
        raise ParameterError(f"--faults: {path} must hold a list of faults, got "
                             f"{type(data).__name__}")
    return faults_from_list(data)


#: the sign and unit convention of ``--torque`` in every command
TORQUE_HELP = ("pinion torque (N·m, > 0): the torque that drives the pinion, in its sense of "
               "rotation; the gear carries it times z_gear / z_pinion")


def _check_torque(value):
    """``--torque``: a finite pinion torque above zero (the models have no back-flank contact,
    so a reversed torque has no meaning here), or None."""
    if value is None:
        return None
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(f"--torque must be a finite pinion torque > 0 N·m (it drives the "
                             f"pinion; the model has no back-flank contact), got {value}")
    return value


def _check_output_paths(files=(), plot=None) -> None:
    """Output files whose folder exists and a plot whose format matplotlib writes: checked
    before the computation, so a typo costs no time and leaves no partial set of outputs."""
    from pathlib import Path

    from ._validation import check_output_file
    for option, path in [*files, ("--plot", plot)]:
        if path is not None:
            check_output_file(option, path)
    if plot is not None:
        from matplotlib.backend_bases import FigureCanvasBase
        ext = Path(plot).suffix.lower().lstrip(".")
        formats = FigureCanvasBase.get_supported_filetypes()
        if ext not in formats:
            raise ParameterError(f"--plot {plot}: format {ext!r} not supported; use one of "
                                 f"{', '.join(sorted(formats))}")


def _read_faults(path):
    """The faults of ``--faults`` (none without it), its warnings printed as warning lines."""
    if not path:
        return ()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        faults = load_faults(path)
    _print_warnings(caught)
    return faults


def _print_warnings(caught) -> None:
    """Each distinct warning once, as ``warning: ...`` on stderr (a computation that calls
    the stiffness model twice warns twice)."""
    for message in dict.fromkeys(str(w.message) for w in caught):
        print(f"warning: {message}", file=sys.stderr)


#: bytes a point of the stiffness curve holds in :class:`~gearsim.mesh.MeshStiffness` (the
#: angle, the stiffness, and per tooth pair the share, load, contact, teeth and nine
#: compliances; 322 B measured on seed_dynamics, two pairs): the least a curve needs
TVMS_BYTES_PER_POINT = 320
#: float64 values a recorded sample holds in :class:`~gearsim.dynamics.SimulationResult`:
#: time, 4 signals, 3 x 6 degrees of freedom, 4 bearing forces (27 x 8 = 216 B, as measured);
#: the kernel's buffers at 4 times the rate hold 3 times more while it runs (809 B measured)
SIMULATE_BYTES_PER_SAMPLE = 216


def _check_tvms_memory(pair, args) -> None:
    """``--revolutions`` x teeth x ``--points-per-mesh`` points must fit in memory."""
    from ._io import check_memory
    if args.revolutions is None or not math.isfinite(args.revolutions) or args.revolutions <= 0:
        return  # the default period, or a value mesh_stiffness refuses with its own message
    points = args.revolutions * pair.pinion.teeth * max(args.points_per_mesh, 1)
    check_memory(f"--revolutions {args.revolutions:g} x {pair.pinion.teeth} teeth x "
                 f"--points-per-mesh {args.points_per_mesh} = {points:.3g} points",
                 points * TVMS_BYTES_PER_POINT,
                 f"at least {TVMS_BYTES_PER_POINT} B a point")


def _write_outputs(writers) -> None:
    """Run ``(option, path, write)`` writers, each atomically: a failed write leaves no
    partial file and is a one-line error naming the option. ``write`` gets a binary file
    object (:func:`gearsim._io.atomic_write`), or, for a figure, whose format matplotlib
    reads from the name, a temporary path with the same suffix
    (:func:`~gearsim._io.atomic_path`). Each file written is named on stderr."""
    from ._io import atomic_path, atomic_write
    for option, path, write in writers:
        if not path:
            continue
        if option == "--plot":
            with atomic_path(path, what=option) as tmp:
                write(tmp)
        else:
            with atomic_write(path, "wb", what=option) as fh:
                write(fh)
        print(f"wrote {path}", file=sys.stderr)  # stdout keeps the JSON summary alone


def _cmd_tvms(args) -> int:
    _check_output_paths([("--csv", args.csv)], args.plot)
    _check_torque(args.torque)
    pair = apply_overrides(preset(args.preset), args.set or [])
    _check_tvms_memory(pair, args)
    faults = _read_faults(args.faults)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = mesh_stiffness(pair, faults=faults, body=args.body, hertz=args.hertz,
                                torque=args.torque, points_per_mesh=args.points_per_mesh,
                                revolutions=args.revolutions, slices=args.slices)
    _print_warnings(caught)
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
    _write_outputs([("--csv", args.csv, result.to_csv),
                    ("--plot", args.plot, result.plot_overview)])
    if args.summary or not (args.csv or args.plot):
        print(json_text(result.summary()))
    return 0


def _cmd_simulate(args) -> int:
    import numpy as np

    from .dynamics import Operating, simulate
    from .signals import amplitude_spectrum, find_peaks

    _check_output_paths([("--save", args.save)], args.plot)
    if args.save is not None and not args.save.endswith(".npz"):
        raise ParameterError(f"--save {args.save}: the signals are written as a NumPy .npz "
                             "archive; give a file name ending in .npz")
    pair = apply_overrides(preset(args.preset), args.set or [])
    faults = _read_faults(args.faults)
    ratio = pair.gear.teeth / pair.pinion.teeth
    pinion_torque = (_check_torque(args.torque) if args.torque is not None
                     else SIMULATE_GEAR_TORQUE / ratio)
    op = Operating(speed_rpm=args.rpm, load_torque=pinion_torque * ratio)
    fm = op.shaft_frequency * pair.pinion.teeth
    if (math.isfinite(args.duration) and math.isfinite(args.sample_rate)
            and args.duration > 0 and args.sample_rate > 0):
        from ._io import check_memory
        samples = args.duration * args.sample_rate
        check_memory(f"--duration {args.duration:g} s x --sample-rate {args.sample_rate:g} Hz "
                     f"= {samples:.3g} samples", samples * SIMULATE_BYTES_PER_SAMPLE,
                     f"at least {SIMULATE_BYTES_PER_SAMPLE} B a sample")
    show_summary = args.summary or not (args.save or args.plot)
    if show_summary and args.duration < SUMMARY_MESH_PERIODS / fm:
        raise ParameterError(
            f"--duration must be >= {SUMMARY_MESH_PERIODS / fm:.4g} s ({SUMMARY_MESH_PERIODS} "
            f"mesh periods at {fm:.4g} Hz) for the summary's spectrum to resolve the mesh line, "
            f"got {args.duration}")
    from ._compile import announce_compiles
    announce_compiles()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = simulate(pair, operating=op, faults=faults, duration=args.duration,
                          sample_rate=args.sample_rate)
    _print_warnings(caught)

    def save(path):
        np.savez_compressed(path, time=result.time,
                            housing_acceleration=result.housing_acceleration,
                            mesh_force=result.mesh_force, dte=result.dte,
                            displacement=result.displacement, velocity=result.velocity,
                            acceleration=result.acceleration, bearing_force=result.bearing_force,
                            sample_rate=result.sample_rate)
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
    _write_outputs([("--save", args.save, save),
                    ("--plot", args.plot, result.plot)])
    if show_summary:
        f, a = amplitude_spectrum(result.housing_acceleration, result.sample_rate, zero_pad=4)
        peak_f, peak_a = find_peaks(f, a, [fm], tolerance=0.05 * fm)
        print(json_text({
            "mesh_frequency_hz": float(peak_f[0]), "mesh_amplitude": float(peak_a[0]),
            "housing_acceleration_rms": float(np.sqrt(np.mean(
                result.housing_acceleration ** 2))),
            "mean_mesh_force_n": float(result.mesh_force.mean()),
            "dte_mean_m": float(result.dte.mean()), "dte_std_m": float(result.dte.std()),
            "samples": int(result.time.size), "sample_rate_hz": result.sample_rate}))
    return 0


def _close(fig) -> None:
    import matplotlib.pyplot as plt
    plt.close(fig)


#: the load on the gear (N·m) that ``simulate`` runs at without ``--torque``: the thesis's
#: operating point (Section 6, 1000 rpm and about 30 N·m; ``gearsim.presets.OPERATING_POINTS``)
SIMULATE_GEAR_TORQUE = 30.0

#: ``simulate --summary`` needs this many mesh periods for its spectrum to resolve the mesh
#: line (a bin of fm / 40 with the 4-fold zero padding, inside the peak search's 5 %)
SUMMARY_MESH_PERIODS = 10


def _check_report_paths(out, figures, out_option="--out", figures_option="--figures"):
    """A report file that is not a folder (its folder is made when missing), and a figure
    folder that is not a file: checked before the (minutes of) computation."""
    from pathlib import Path

    if Path(out).is_dir():
        raise ParameterError(f"{out_option} {out} is a folder; give the report's file name")
    if Path(out).parent.exists() and not Path(out).parent.is_dir():
        raise ParameterError(f"{out_option} {out}: {Path(out).parent} is a file, not a folder")
    if Path(figures).exists() and not Path(figures).is_dir():
        raise ParameterError(f"{figures_option} {figures} is a file; give a folder for the "
                             "figures")


def _cmd_validate(args) -> int:
    from .validation import write_validation_report
    _check_report_paths(args.out, args.figures)
    path = write_validation_report(args.out, figures=args.figures)
    print(f"wrote {path}")
    return 0


def _cmd_fem_check(args) -> int:
    """FEM cross-check of the tooth + body compliance (needs the [fem] extra)."""
    import time

    _check_output_paths([], args.plot)
    if args.report:
        from pathlib import Path
        if args.figures is None:
            args.figures = str(Path(args.report).parent / "figures")
        _check_report_paths(args.report, args.figures, "--report")
    if not args.preset:
        if not args.report:
            raise ParameterError("--preset is required (unless --report is given)")
        # the report runs its own fixed studies: a sweep's options without a --preset sweep
        # would be ignored
        defaults = vars(build_parser().parse_args(["fem-check"]))  # argparse's, not copies
        for key in ("faults", "member", "points", "mesh_size", "plane", "measure", "teeth",
                    "sides", "plot", "summary"):
            option = f"--{key.replace('_', '-')}"
            if getattr(args, key) != defaults[key]:
                raise ParameterError(f"{option} sets up a --preset sweep; --report alone runs "
                                     "its own fixed studies: add --preset, or leave it out")
    if args.preset:  # the faults are read before any study runs
        faults = _read_faults(args.faults)
    if args.report:
        from .fem.report import write_fem_report
        path = write_fem_report(args.report, figures=args.figures)
        print(f"wrote {path}")
        if not args.preset:
            return 0
    from .fem.check import tooth_sweep
    from .fem.summary import crack_summary, sweep_summary
    from .fem.plots import plot_cracks, plot_sweeps
    from .fem.report import members_of
    from .faults import Crack

    pair = preset(args.preset)
    cracks = []
    for i, f in enumerate(faults):
        if not isinstance(f, Crack):
            raise ParameterError(f"faults[{i}]: the 2D FEM cross-check models cracks only, got a "
                                 f"{type(f).__name__.lower()}")
        if f.varies_across_face:
            raise ParameterError(f"faults[{i}]: the 2D FEM cross-check needs a crack uniform "
                                 "across the face (no length, front or depths)")
        cracks.append(f)
    members = members_of(pair) if args.member == "both" else (args.member,)
    opts = dict(points=args.points, plane=args.plane, teeth=args.teeth, sides=args.sides,
                measure=args.measure)
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sweeps = []
        for m in members:
            h = args.mesh_size if args.mesh_size is not None else getattr(pair, m).module / 20
            sweeps.append(tooth_sweep(pair, m, mesh_size=h, **opts))
        summary = {"preset": args.preset, "members": list(members), **sweep_summary(sweeps)}
        crack_entries, cracked = [], []
        for i, c in enumerate(cracks):
            healthy = next((s for s in sweeps if s.member == c.member), None)
            h = args.mesh_size if args.mesh_size is not None else getattr(
                pair, c.member).module / 20
            if healthy is None:
                healthy = tooth_sweep(pair, c.member, mesh_size=h, **opts)
            try:
                sc = tooth_sweep(pair, c.member, mesh_size=h, crack=c, **opts)
            except ParameterError as exc:
                raise ParameterError(f"faults[{i}] (crack on {c.member}): {exc}") from None
            cracked.append((healthy, sc))
            crack_entries.append({"fault": i, **crack_summary(sc, healthy)})
    _print_warnings(caught)
    if crack_entries:
        summary["cracks"] = crack_entries
    summary["plane"] = args.plane
    summary["measure"] = args.measure
    summary["mesh"] = {s.member: s.mesh for s in sweeps}
    summary["points"] = args.points
    summary["time_s"] = time.perf_counter() - t0
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        writers = [("--plot", args.plot, lambda p: _close(plot_sweeps(
            sweeps, p, title=f"{args.preset}: FEM vs analytical")))]
        for i, (healthy, sc) in enumerate(cracked):
            stem, dot, ext = args.plot.rpartition(".")
            path = f"{stem}_crack{i}.{ext}" if dot else f"{args.plot}_crack{i}"
            writers.append(("--plot", path, lambda p, h=healthy, c=sc, i=i: _close(plot_cracks(
                h, [c], p, title=f"{args.preset}: crack {i}"))))
        _write_outputs(writers)
    if args.summary or not args.plot:
        print(json_text(summary))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m gearsim",
                                     description="Spur gear mesh stiffness and vibration.")
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("tvms", help="time-varying mesh stiffness of a preset gear pair")
    t.add_argument("--preset", required=True, choices=sorted(PRESETS))
    t.add_argument("--body", default="improved", choices=BODY_MODELS)
    t.add_argument("--hertz", default="constant", choices=HERTZ_LAWS)
    t.add_argument("--torque", type=float, default=None,
                   help=TORQUE_HELP + "; needed by --hertz load_dependent")
    t.add_argument("--set", action="append", metavar="MEMBER.FIELD=VALUE",
                   help="override a Gear field (member pinion, gear or both) or a pair field")
    t.add_argument("--faults", metavar="FILE.yaml",
                   help="YAML list of faults (type: crack|spall, fields as gearsim.Crack/Spall)")
    t.add_argument("--slices", type=int, default=None,
                   help="slices across the face width of faulty teeth (default: automatic)")
    t.add_argument("--points-per-mesh", type=int, default=100)
    t.add_argument("--revolutions", type=float, default=None,
                   help="pinion revolutions to cover (default: the repeat period)")
    t.add_argument("--summary", action="store_true", help="print a JSON summary (N/m)")
    t.add_argument("--csv", help="write the curve to this CSV file")
    t.add_argument("--plot", help="write a plot to this image file")
    t.set_defaults(func=_cmd_tvms)
    d = sub.add_parser("simulate", help="six-DOF vibration of a preset gear pair")
    d.add_argument("--preset", required=True, choices=sorted(PRESETS))
    d.add_argument("--faults", metavar="FILE.yaml", help="YAML list of faults")
    d.add_argument("--set", action="append", metavar="MEMBER.FIELD=VALUE")
    d.add_argument("--rpm", type=float, default=1000.0, help="pinion speed (rpm)")
    d.add_argument("--torque", type=float, default=None,
                   help=TORQUE_HELP + "; default: that of a 30 N·m load on the gear, the "
                   "thesis's operating point")
    d.add_argument("--duration", type=float, default=1.0, help="recorded seconds")
    d.add_argument("--sample-rate", type=float, default=20_000.0, help="Hz")
    d.add_argument("--summary", action="store_true", help="print a JSON summary")
    d.add_argument("--plot", help="write time signal and spectrum to this image")
    d.add_argument("--save", help="write all signals to this .npz file")
    d.set_defaults(func=_cmd_simulate)
    f = sub.add_parser("fem-check", help="FEM cross-check of tooth + body compliance "
                                         "(needs the [fem] extra)")
    f.add_argument("--preset", choices=sorted(PRESETS), default=None)
    f.add_argument("--faults", metavar="FILE.yaml",
                   help="YAML list of cracks (uniform across the face) to cut into the mesh")
    f.add_argument("--member", default="both", choices=("both", "pinion", "gear"))
    f.add_argument("--points", type=int, default=20, help="contact positions of the sweep")
    f.add_argument("--mesh-size", type=float, default=None,
                   help="element size at the loaded teeth (m), default module/20")
    f.add_argument("--plane", default="stress", choices=("stress", "strain"))
    f.add_argument("--measure", default="section", choices=("section", "pc"),
                   help="where the deflection is read (see gearsim.fem.check)")
    f.add_argument("--teeth", type=int, default=None,
                   help="teeth in the model: odd >= 3 for a sector, default the whole gear")
    f.add_argument("--sides", default="fixed", choices=("fixed", "free"),
                   help="support of a sector's radial cuts")
    f.add_argument("--summary", action="store_true", help="print a JSON summary")
    f.add_argument("--plot", help="write the comparison plot to this image file")
    f.add_argument("--report", metavar="FILE.md",
                   help="run all studies (both presets, a cracked tooth) and write a report")
    f.add_argument("--figures", default=None,
                   help="figure folder of --report (default: figures/ beside the report)")
    f.set_defaults(func=_cmd_fem_check)
    v = sub.add_parser("validate", help="the validation report and its figures (into "
                                        "outputs/validation/; make validation regenerates "
                                        "docs/validation.md)")
    v.add_argument("--out", default="outputs/validation/validation.md")
    v.add_argument("--figures", default="outputs/validation/figures")
    v.set_defaults(func=_cmd_validate)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ParameterError, OSError, MemoryError) as exc:
        print(f"error: {error_line(exc)}", file=sys.stderr)
        return 2
