import json
import subprocess
import sys

import pytest

import gearsim
from gearsim.cli import main
from gearsim.overrides import apply_overrides


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "gearsim", *args], capture_output=True,
                          text=True)


def test_tvms_summary_json():
    out = run_cli("tvms", "--preset", "seed_validation", "--body", "classic", "--summary")
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert {"k_max", "k_min", "k_mean", "contact_ratio"} <= set(s)
    r = gearsim.mesh_stiffness(gearsim.preset("seed_validation"), body="classic")
    assert s["k_max"] == pytest.approx(r.stiffness.max(), rel=1e-12)


def test_overrides_apply_to_both_gears_and_degrees():
    pair = apply_overrides(gearsim.preset("seed_dynamics"),
                           ["both.face_width=0.02", "pinion.teeth=62",
                            "both.pressure_angle=25deg"])
    assert pair.pinion.face_width == pair.gear.face_width == 0.02
    assert pair.pinion.teeth == 62 and pair.gear.teeth == 31
    assert pair.gear.pressure_angle == pytest.approx(0.4363323, rel=1e-6)


def test_files_are_written(tmp_path, capsys):
    csv, png = tmp_path / "k.csv", tmp_path / "k.png"
    assert main(["tvms", "--preset", "seed_dynamics", "--csv", str(csv), "--plot", str(png),
                 "--summary"]) == 0
    assert csv.stat().st_size > 0 and png.stat().st_size > 1000
    assert json.loads(capsys.readouterr().out)["contact_ratio"] == pytest.approx(1.6408, abs=1e-4)


@pytest.mark.parametrize("args, words", [
    (["--set", "pinion.tooth=3"], "unknown gear field 'tooth'"),
    (["--set", "wheel.teeth=3"], "unknown member 'wheel'"),
    (["--set", "both.module=-1"], "module must be > 0"),
    (["--set", "both.bore_radius=0.06"], "bore_radius must be < root radius"),
    (["--set", "teeth=30"], "member.field"),
])
def test_bad_overrides_are_clear_errors(args, words):
    out = run_cli("tvms", "--preset", "seed_validation", *args)
    assert out.returncode == 2
    assert words in out.stderr


def test_faults_yaml(tmp_path):
    f = tmp_path / "faults.yaml"
    f.write_text("- {type: crack, member: pinion, tooth: 0, depth: 1.5e-3, angle_deg: 45}\n"
                 "- {type: spall, member: gear, tooth: 2, center: 0.0465, length: 2.0e-3,\n"
                 "   width: 6.0e-3, depth: 0.5e-3}\n")
    png = tmp_path / "k.png"
    out = run_cli("tvms", "--preset", "seed_dynamics", "--faults", str(f), "--summary",
                  "--points-per-mesh", "10", "--plot", str(png))
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    healthy = gearsim.mesh_stiffness(gearsim.preset("seed_dynamics"))
    assert s["k_min"] < healthy.stiffness.min()
    assert s["points"] == 26 * 31 * 10  # faults on both gears: the hunting period
    assert png.stat().st_size > 1000


def test_example_fault_file_runs():
    out = run_cli("tvms", "--preset", "seed_dynamics", "--faults",
                  "examples/faults_seed_dynamics.yaml", "--summary", "--points-per-mesh", "8")
    assert out.returncode == 0, out.stderr


@pytest.mark.parametrize("text, words", [
    ("- {type: crack, member: pinion, tooth: 0, depht: 1e-3}\n", "unknown crack field(s) depht"),
    ("- {type: crack, member: pinion, tooth: 0, depth: 9e-3}\n", "crack depth must be <"),
    ("- {type: spall, member: pinion, tooth: 0, center: 0.039, length: 1e-3, width: 0.03, "
     "depth: 1e-4}\n", "spall width must be <= face_width"),
    ("{not a list: 1}\n", "must hold a list"),
    ("- [unclosed\n", "not valid YAML"),
    ("- {type: crack, member: pinion, tooth: 0, tooth: 5, depth: 1e-3}\n", "names tooth twice"),
    ("- {type: crack, member: pinion, tooth: 0, depth: 1e-3, angle: 0.2, angle_deg: 60}\n",
     "give angle (rad) or angle_deg (degrees), not both"),
])
def test_bad_fault_files(tmp_path, text, words):
    f = tmp_path / "faults.yaml"
    f.write_text(text)
    out = run_cli("tvms", "--preset", "seed_dynamics", "--faults", str(f))
    assert out.returncode == 2
    assert words in out.stderr


def test_simulate_cli(tmp_path):
    npz, png = tmp_path / "v.npz", tmp_path / "v.png"
    out = run_cli("simulate", "--preset", "seed_dynamics", "--duration", "0.3", "--summary",
                  "--save", str(npz), "--plot", str(png))
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert s["mesh_frequency_hz"] == pytest.approx(433.33, abs=0.1)
    import numpy as np
    data = np.load(npz)
    assert data["housing_acceleration"].shape == (6000,)
    assert data["displacement"].shape == (6000, 6)
    assert png.stat().st_size > 1000


def test_fault_files_may_use_yaml_merge_keys(tmp_path):
    f = tmp_path / "faults.yaml"
    f.write_text("base: &b {type: crack, member: pinion, depth: 1e-3}\n"
                 "faults:\n  - {<<: *b, tooth: 0}\n  - {<<: *b, tooth: 5, depth: 5e-4}\n")
    from gearsim.cli import load_faults
    a, b = load_faults(f)
    assert (a.tooth, a.depth, b.tooth, b.depth) == (0, 1e-3, 5, 5e-4)


def test_bad_output_paths_are_refused_before_computing(tmp_path):
    out = run_cli("tvms", "--preset", "seed_dynamics", "--csv", str(tmp_path / "k.csv"),
                  "--plot", str(tmp_path / "k.unknownext"))
    assert out.returncode == 2 and "format 'unknownext' not supported" in out.stderr
    assert list(tmp_path.iterdir()) == []
    out = run_cli("simulate", "--preset", "seed_dynamics", "--duration", "0.02", "--save",
                  str(tmp_path / "nodir" / "x.npz"))
    assert out.returncode == 2 and "no such directory" in out.stderr
    (tmp_path / "bin.yaml").write_bytes(b"\xff\xfe\x00garbage")
    out = run_cli("tvms", "--preset", "seed_dynamics", "--faults", str(tmp_path / "bin.yaml"))
    assert out.returncode == 2 and "not a UTF-8 text (YAML) file" in out.stderr


def test_simulate_cli_bad_speed():
    out = run_cli("simulate", "--preset", "seed_dynamics", "--rpm", "-5")
    assert out.returncode == 2 and "speed_rpm must be > 0" in out.stderr


@pytest.mark.parametrize("args, words", [
    # the suffix deg is for angles: a face width of "1deg" ran as 17.45 mm
    (["tvms", "--preset", "seed_dynamics", "--set", "both.face_width=1deg"],
     "--set both.face_width: the suffix deg is for angles"),
    (["tvms", "--preset", "seed_dynamics", "--set", "pair.name=[1]"],
     "name must be a string"),
    # numpy added .npz to any other name: the file came out elsewhere
    (["simulate", "--preset", "seed_dynamics", "--duration", "0.1", "--save", "{tmp}/s.dat"],
     "ending in .npz"),
    # the summary's spectrum cannot resolve the mesh line: refused before simulating
    (["simulate", "--preset", "seed_dynamics", "--duration", "0.001"],
     "--duration must be >= 0.02308 s (10 mesh periods at 433.3 Hz)"),
    # options that --report alone ignored
    (["fem-check", "--report", "{tmp}/r.md", "--points", "5"],
     "--points sets up a --preset sweep"),
    (["fem-check", "--report", "{tmp}/r.md", "--faults", "{tmp}/typo.yaml"],
     "--faults sets up a --preset sweep"),
    (["fem-check", "--preset", "seed_validation", "--plot", "{tmp}/nodir/x.png"],
     "no such directory"),
    (["tvms", "--preset", "seed_validation", "--hertz", "load_dependent", "--torque", "-30"],
     "--torque must be a finite pinion torque > 0 N·m"),
    (["simulate", "--preset", "seed_dynamics", "--torque", "nan"],
     "--torque must be a finite pinion torque > 0 N·m"),
    (["validate", "--out", "{tmp}"], "is a folder; give the report's file name"),
    (["validate", "--out", "{tmp}/v.md", "--figures", "{tmp}/afile"],
     "--figures {tmp}/afile is a file"),
])
def test_cli_input_is_checked_before_any_computation(tmp_path, args, words):
    (tmp_path / "afile").write_text("x")
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    out = run_cli(*args)
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert words.replace("{tmp}", str(tmp_path)) in out.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]   # nothing written


def test_a_warning_is_printed_once_as_a_warning_line(tmp_path):
    # a spall below the active profile: simulate called the stiffness model twice and printed
    # Python's raw warning (with the source line) twice
    f = tmp_path / "w.yaml"
    f.write_text("- {type: spall, member: pinion, tooth: 0, center: 0.0360, length: 1.0e-3, "
                 "width: 5.0e-3, depth: 0.3e-3}\n")
    out = run_cli("simulate", "--preset", "seed_dynamics", "--faults", str(f), "--duration",
                  "0.05", "--summary")
    assert out.returncode == 0, out.stderr
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("warning: spall on pinion tooth 0 lies "
                                                   "outside the active profile")


def test_an_empty_fault_file_is_a_warning_line_and_a_healthy_pair(tmp_path):
    f = tmp_path / "none.yaml"
    f.write_text("# nothing yet\n")
    out = run_cli("tvms", "--preset", "seed_dynamics", "--faults", str(f), "--summary")
    assert out.returncode == 0, out.stderr
    assert out.stderr.strip() == f"warning: --faults: {f} lists no faults: a healthy pair"
    healthy = run_cli("tvms", "--preset", "seed_dynamics", "--summary")
    assert json.loads(out.stdout) == json.loads(healthy.stdout)


def test_no_library_module_imports_the_command_line():
    # the command line builds on the library, never the reverse: apply_overrides and
    # exit_on_parameter_error live in gearsim.overrides for datagen's and train's entry points
    import ast
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    importers = []
    for path in sorted(p for pkg in ("gearsim", "datagen", "train")
                       for p in (root / pkg).rglob("*.py")):
        if path.relative_to(root).as_posix() in ("gearsim/cli.py", "gearsim/__main__.py"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [f"{'.' * node.level}{node.module or ''}"]
                     if isinstance(node, ast.ImportFrom) else [])
            if any(n in ("gearsim.cli", ".cli") or n.startswith("gearsim.cli.") for n in names):
                importers.append(path.relative_to(root).as_posix())
    assert importers == []
