"""Reliability of the generator, the ingest and the command line (docs/reliability.md): a
full or read-only disk is a one-line error and leaves no partial file; nothing the project
did not write is deleted or replaced; inputs are bounded (YAML, memory, disk); a resume
checks what it resumes."""

import errno
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from datagen.generate import run
from datagen.schema import DatasetError, check_dataset, stored_config, write_attributes_digest
from gearsim import ParameterError
from gearsim._io import WriteError, atomic_write

from _datasets import compose_datagen, read_dataset
from _faults import fill_disk, mounted_tmpfs, read_only_folder

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["n_instances=6", "shard_size=2", "windows_per_instance=2", "window_samples=1024",
         "record_duration=0.1", "transient=0.02", "progress=false"]

BOMB = "\n".join(
    ["a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    + [f"{c}: &{c} [{', '.join(['*' + p] * 9)}]" for p, c in zip("abcdefgh", "bcdefghi")]
    + ["faults: [*i]"]) + "\n"  # 9^9 = 387 million items in 550 bytes


def cfg_at(path, *overrides):
    return compose_datagen(path, *SMALL, *overrides)


def no_temporaries(folder: Path):
    return [p.name for p in folder.rglob("*") if ".tmp" in p.name]


def cli(*args, cwd=ROOT, timeout=120):
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout)


def one_line_error(proc):
    """The command failed with exit 2 and one ``error:`` line, without a traceback."""
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, proc.stderr[-2000:]
    return errors[0]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The SMALL dataset written without any fault."""
    path = tmp_path_factory.mktemp("ref") / "ref.h5"
    run(cfg_at(path))
    return read_dataset(path)


def same_data(a, b):
    """The same arrays (NaN where the other has NaN: a column a domain leaves undrawn)."""
    return a.keys() == b.keys() and all(
        np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a)


# ------------------------------------------------------------------ full and read-only disks
def test_atomic_write_on_a_full_disk_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "x.bin"
    target.write_bytes(b"old")
    fill_disk(monkeypatch, budget=10)
    with pytest.raises(WriteError, match=r"x.bin: No space left on device.*nothing partial"):
        with atomic_write(target, what="the test file") as fh:
            for _ in range(5):
                fh.write(b"0123456789")
    assert target.read_bytes() == b"old" and no_temporaries(tmp_path) == []


def test_a_full_disk_while_writing_shards_keeps_the_complete_ones(tmp_path, monkeypatch,
                                                                  reference, capsys):
    out = tmp_path / "d.h5"
    disk = fill_disk(monkeypatch, budget=0, match="shard_00002.h5")  # the third shard's file
    with pytest.raises(WriteError) as info:
        run(cfg_at(out))
    message = str(info.value)
    assert "\n" not in message and "No space left on device" in message
    assert "2 of 3 complete shards are kept" in message and "resume" in message
    assert disk.failures >= 1 and not out.exists() and no_temporaries(tmp_path) == []
    parts = tmp_path / "d.h5.parts"
    assert sorted(p.name for p in parts.glob("shard_*")) == [
        "shard_00000.h5", "shard_00000.sha256", "shard_00001.h5", "shard_00001.sha256"]
    disk.budget = 1 << 40  # space again: the same command resumes to the same data
    assert run(cfg_at(out))["resumed_shards"] == 2
    assert "resuming: 2 of 3" in capsys.readouterr().err
    assert same_data(read_dataset(out), reference)


def test_a_full_disk_while_assembling_leaves_no_dataset(tmp_path, monkeypatch, reference):
    out = tmp_path / "d.h5"
    disk = fill_disk(monkeypatch, budget=50_000, match=".d.h5.tmp")  # the final file only
    with pytest.raises(WriteError, match=r"cannot write the dataset .*No space left.*the 3 "
                                         r"shards are kept"):
        run(cfg_at(out))
    assert not out.exists() and no_temporaries(tmp_path) == []
    assert len(list((tmp_path / "d.h5.parts").glob("shard_*.sha256"))) == 3
    disk.budget = 1 << 40
    assert run(cfg_at(out))["generated_shards"] == 0
    assert same_data(read_dataset(out), reference)


def test_a_disk_too_small_is_refused_before_computing(tmp_path, monkeypatch):
    import gearsim._io as io
    monkeypatch.setattr(io, "free_bytes", lambda folder: 100_000)
    t0 = time.perf_counter()
    with pytest.raises(WriteError, match=r"needs about .* and its filesystem has 97.7 KiB free"):
        run(cfg_at(tmp_path / "d.h5"))
    assert time.perf_counter() - t0 < 5 and list(tmp_path.iterdir()) == []


_UNDER_A_REAL_FULL_DISK = """
import sys
import gearsim._io as io
import datagen.generate as gen
io.check_free_space = gen.check_free_space = lambda *a, **k: None  # reach the real write
sys.path.insert(0, "tests")
from _datasets import compose_datagen
from gearsim import ParameterError
try:
    gen.run(compose_datagen(sys.argv[1], f"n_instances={sys.argv[2]}", "shard_size=8",
                            "progress=false", "window_samples=4096", "record_duration=0.25",
                            "transient=0.02", f"workers={sys.argv[3]}"))
except ParameterError as exc:
    print(f"error: {exc}", file=sys.stderr)
    sys.exit(2)
"""


@pytest.mark.parametrize("where, instances, workers", [
    ("shard", 48, 1), ("shard", 48, 2), ("the dataset", 24, 1)])
def test_datagen_on_a_real_full_tmpfs(tmp_path, where, instances, workers):
    # a shard of 8 instances takes about 470 kB: 2 MiB hold 4 of 6 shards, or 3 shards and
    # not their assembled copy. HDF5 meets the full disk inside its writes, where h5py's own
    # driver crashed the process (exit 139, after 300 lines of HDF5 errors)
    with mounted_tmpfs(tmp_path / "disk", "2m") as disk:
        proc = cli("-c", _UNDER_A_REAL_FULL_DISK, str(disk / "d.h5"), str(instances),
                   str(workers))
        line = one_line_error(proc)
        assert f"cannot write {where}" in line and "No space left on device" in line
        assert "shards are kept" in line and "HDF5" not in proc.stderr
        assert not (disk / "d.h5").exists() and no_temporaries(disk) == []
        # and the plain command refuses it before computing, with the figures
        line = one_line_error(cli("-m", "datagen", f"out={disk / 'e.h5'}", "n_instances=64",
                                  "progress=false", f"hydra.run.dir={tmp_path / 'hydra'}"))
        assert "needs about" in line and "free" in line


def test_read_only_folders_are_one_line_errors(tmp_path):
    with read_only_folder(tmp_path / "ro") as ro:
        line = one_line_error(cli("-m", "datagen", f"out={ro / 'd.h5'}", *SMALL,
                                  f"hydra.run.dir={tmp_path / 'hydra'}"))
        assert str(ro) in line and ("Read-only file system" in line
                                    or "Permission denied" in line)
        with pytest.raises(WriteError, match="nothing partial"):
            with atomic_write(ro / "x.txt", "w") as fh:
                fh.write("x")
        assert list(ro.iterdir()) == []


def test_ingest_and_inspect_on_read_only_or_full_disks(tmp_path, monkeypatch):
    from datagen.ingest import ingest, main as ingest_main
    from datagen.inspect import main as inspect_main
    np.save(tmp_path / "rec.npy", np.sin(np.arange(4096) * 0.3))
    (tmp_path / "labels.csv").write_text("file,fault_type,severity,location\n"
                                         "rec.npy,healthy,0,none\n")
    args = ["--labels", str(tmp_path / "labels.csv"), "--sample-rate", "20000",
            "--window", "1024"]
    disk = fill_disk(monkeypatch, budget=0, match="o.h5")
    with pytest.raises(WriteError, match="No space left"):
        ingest(tmp_path / "o.h5", tmp_path / "labels.csv", 20000.0, window=1024)
    assert ingest_main(["--out", str(tmp_path / "o.h5"), *args]) == 2
    assert not (tmp_path / "o.h5").exists() and no_temporaries(tmp_path) == []
    disk.budget = 1 << 40
    assert ingest_main(["--out", str(tmp_path / "o.h5"), *args]) == 0
    disk.budget, disk.written, disk.match = 0, 0, "fig.png"
    assert inspect_main([str(tmp_path / "o.h5"), "--plot", str(tmp_path / "fig.png")]) == 2
    assert not (tmp_path / "fig.png").exists() and no_temporaries(tmp_path) == []
    monkeypatch.undo()
    with read_only_folder(tmp_path / "ro") as ro:
        assert ingest_main(["--out", str(ro / "o.h5"), *args]) == 2
        assert inspect_main([str(tmp_path / "o.h5"), "--plot", str(ro / "f.png")]) == 2
        assert list(ro.iterdir()) == []


# ------------------------------------------------------------- nothing foreign is touched
@pytest.mark.parametrize("kind", ["text", "hdf5 without format", "hdf5 of another format"])
def test_a_foreign_file_at_out_is_never_replaced(tmp_path, kind):
    out = tmp_path / "x.h5"
    if kind == "text":
        out.write_text("the user's notes")
    else:
        with h5py.File(out, "w") as f:
            f["data"] = np.arange(3)
            if kind != "hdf5 without format":
                f.attrs["format"] = "someone-else"
    before = out.read_bytes()
    for overwrite in ("false", "true"):
        with pytest.raises(ParameterError, match=r"not a gearsim dataset.*even with "
                                                 r"overwrite=true"):
            run(cfg_at(out, f"overwrite={overwrite}"))
    from datagen.ingest import ingest
    with pytest.raises(ParameterError, match="not a gearsim dataset"):
        ingest(out, tmp_path / "none.csv", 20000.0, overwrite=True)
    assert out.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["x.h5"]


def test_a_gearsim_dataset_at_out_is_replaced_with_overwrite(tmp_path):
    out = tmp_path / "x.h5"
    run(cfg_at(out))
    assert run(cfg_at(out, "seed=1", "overwrite=true"))["status"] == "written"
    assert check_dataset(out)["windows"] == 12


@pytest.mark.parametrize("kind", ["folder of the user", "file", "link"])
def test_a_foreign_parts_folder_is_left_as_it_is(tmp_path, kind):
    out, parts = tmp_path / "x.h5", tmp_path / "x.h5.parts"
    if kind == "folder of the user":
        parts.mkdir()
        (parts / "notes.txt").write_text("mine")
        (parts / "shard_00000.h5").write_text("my own file of that name")
    elif kind == "file":
        parts.write_text("mine")
    else:
        (tmp_path / "elsewhere").mkdir()
        (tmp_path / "elsewhere" / "keep.txt").write_text("mine")
        parts.symlink_to(tmp_path / "elsewhere")
    for overwrite in ("false", "true"):
        with pytest.raises(ParameterError, match=r"x.h5.parts (exists and was not written by "
                                                 r"gearsim|is a file|is a symbolic link)"):
            run(cfg_at(out, f"overwrite={overwrite}"))
    assert not out.exists()
    if kind == "folder of the user":
        assert sorted(p.name for p in parts.iterdir()) == ["notes.txt", "shard_00000.h5"]
        assert (parts / "shard_00000.h5").read_text() == "my own file of that name"
    elif kind == "file":
        assert parts.read_text() == "mine"
    else:
        assert parts.is_symlink() and (tmp_path / "elsewhere" / "keep.txt").exists()


def test_files_dropped_into_a_runs_parts_folder_are_kept(tmp_path, capsys):
    out, parts = tmp_path / "x.h5", tmp_path / "x.h5.parts"
    cfg = cfg_at(out, "keep_parts=true")
    run(cfg)
    (parts / "notes.txt").write_text("mine")
    out.unlink()
    run(cfg_at(out, "seed=1", "overwrite=true"))  # its old shards go, the note stays
    assert "left in place" in capsys.readouterr().err
    assert sorted(p.name for p in parts.iterdir()) == [".gearsim-parts", "config_hash",
                                                       "notes.txt"]  # still marked as a run's


# ------------------------------------------------------------------------ verified resume
def _swap(parts, source, target):
    for suffix in (".h5", ".sha256"):
        (parts / f"shard_{target:05d}{suffix}").write_bytes(
            (parts / f"shard_{source:05d}{suffix}").read_bytes())


def test_a_shard_copied_over_another_is_regenerated(tmp_path, reference, capsys):
    out, parts = tmp_path / "d.h5", tmp_path / "d.h5.parts"
    cfg = cfg_at(out, "keep_parts=true")
    run(cfg)
    _swap(parts, 1, 0)  # shard 1 and its checksum under shard 0's names
    out.unlink()
    summary = run(cfg)
    assert summary["generated_shards"] == 1
    assert "shard_00000.h5: it holds shard 1" in capsys.readouterr().err
    got = read_dataset(out)
    assert np.array_equal(got["instance_id"], np.repeat(np.arange(6), 2))
    assert same_data(got, reference)


def test_a_shard_that_lies_about_its_number_is_regenerated(tmp_path, reference, capsys):
    from datagen.generate import _sha256
    out, parts = tmp_path / "d.h5", tmp_path / "d.h5.parts"
    cfg = cfg_at(out, "keep_parts=true")
    run(cfg)
    _swap(parts, 2, 0)
    with h5py.File(parts / "shard_00000.h5", "r+") as f:  # renumbered, its checksum redone
        f.attrs["shard"] = 0
    (parts / "shard_00000.sha256").write_text(_sha256(parts / "shard_00000.h5"))
    out.unlink()
    run(cfg)
    assert "it holds instances [4, 5], not 0 to 1" in capsys.readouterr().err
    assert same_data(read_dataset(out), reference)


def test_a_shard_of_another_config_under_the_same_name_is_regenerated(tmp_path, reference,
                                                                      capsys):
    out, parts = tmp_path / "d.h5", tmp_path / "d.h5.parts"
    other = tmp_path / "o.h5.parts"
    run(cfg_at(tmp_path / "o.h5", "seed=5", "keep_parts=true"))
    cfg = cfg_at(out, "keep_parts=true")
    run(cfg)
    for suffix in (".h5", ".sha256"):
        (parts / f"shard_00001{suffix}").write_bytes((other / f"shard_00001{suffix}")
                                                     .read_bytes())
    out.unlink()
    run(cfg)
    assert "shard_00001.h5: it holds data of another config" in capsys.readouterr().err
    assert same_data(read_dataset(out), reference)


def _edit(path, ids_table, ids_windows):
    with h5py.File(path, "r+", libver=("v110", "v110")) as f:
        f["instances/instance_id"][...] = ids_table
        f["labels/instance_id"][...] = ids_windows
        write_attributes_digest(f)


def test_the_checker_refuses_duplicate_or_missing_instances(tmp_path):
    import shutil
    out = tmp_path / "d.h5"
    run(cfg_at(out))
    check_dataset(out)
    dup = tmp_path / "dup.h5"  # what the swapped shard used to give: 2 and 3 twice
    shutil.copy(out, dup)
    _edit(dup, [2, 3, 2, 3, 4, 5], np.repeat([2, 3, 2, 3, 4, 5], 2))
    with pytest.raises(DatasetError, match=r"names 2 instance\(s\) more than once"):
        check_dataset(dup)
    gap = tmp_path / "gap.h5"  # unique, but instance 0 missing
    shutil.copy(out, gap)
    _edit(gap, [6, 1, 2, 3, 4, 5], np.repeat([6, 1, 2, 3, 4, 5], 2))
    with pytest.raises(DatasetError, match=r"1 are missing \(e.g. 0\)"):
        check_dataset(gap)
    lonely = tmp_path / "lonely.h5"  # an instance without a window
    shutil.copy(out, lonely)
    _edit(lonely, [0, 1, 2, 3, 4, 5], np.repeat([0, 1, 2, 3, 4, 4], 2))
    with pytest.raises(DatasetError, match=r"1 instance\(s\) of /instances have no window"):
        check_dataset(lonely)


# --------------------------------------------------------------------------- bounded YAML
def test_an_alias_bomb_is_refused_at_once(tmp_path):
    from gearsim._yaml import load_yaml
    from gearsim.cli import load_faults
    t0 = time.perf_counter()
    with pytest.raises(ParameterError, match="expands to more than 100000 YAML nodes"):
        load_yaml(BOMB)
    path = tmp_path / "faults.yaml"
    path.write_text(BOMB)
    with pytest.raises(ParameterError, match=r"--faults: .*faults.yaml expands to more") as e:
        load_faults(path)
    assert time.perf_counter() - t0 < 2 and len(str(e.value)) < 300
    line = one_line_error(cli("-m", "gearsim", "tvms", "--preset", "seed_dynamics",
                              "--faults", str(path), timeout=60))
    assert "expands to more than" in line


@pytest.mark.parametrize("text, words", [
    ("&a [*a]\n", "refers to a node that contains it"),
    ("[" * 100 + "]" * 100 + "\n", "nests lists and mappings"),
    ("x: " + "y" * (2 << 20) + "\n", "more than"),
    ("{[1, 2]: 3}\n", "found unhashable key (line 1, column 2)"),
    ("a: 1\na: 2\n", "names a twice in one mapping (line 1)"),
    ("- [unclosed\n", "not valid YAML: expected ',' or ']'"),
])
def test_yaml_outside_the_bounds_is_a_clear_error(text, words):
    from gearsim._yaml import load_yaml
    with pytest.raises(ParameterError, match=".*".join(map(__import__("re").escape,
                                                           words.split("*")))):
        load_yaml(text, what="the text")


def test_fault_errors_quote_a_bounded_excerpt():
    from gearsim._yaml import load_yaml
    from gearsim.faults import faults_from_list
    shared = load_yaml(BOMB.replace("faults: [*i]", "faults: [{type: crack, member: pinion,"
                                    " tooth: 0, depth: *e}]"), max_nodes=10 ** 9)
    t0 = time.perf_counter()
    with pytest.raises(ParameterError) as e:  # depth: 9^5 nested items, shared
        faults_from_list(shared["faults"])
    assert time.perf_counter() - t0 < 1 and len(str(e.value)) < 300


def test_a_stored_config_alias_bomb_is_refused(tmp_path):
    import shutil
    out = tmp_path / "d.h5"
    run(cfg_at(out))
    assert stored_config(out)["n_instances"] == 6
    bad = tmp_path / "bomb.h5"
    shutil.copy(out, bad)
    with h5py.File(bad, "r+", libver=("v110", "v110")) as f:
        f.attrs["config"] = BOMB
        write_attributes_digest(f)
    t0 = time.perf_counter()
    for reader in (check_dataset, stored_config):
        with pytest.raises(DatasetError, match="/config expands to more than"):
            reader(bad)
    assert time.perf_counter() - t0 < 2
    line = one_line_error(cli("-m", "datagen.inspect", str(bad), "--plot",
                              str(tmp_path / "f.png")))
    assert "expands to more than" in line


# ------------------------------------------------------------------ memory and tracebacks
def test_records_beyond_memory_are_refused_before_allocating(tmp_path, monkeypatch):
    with pytest.raises(ParameterError, match=r"2000000000 samples a record.*needs about "
                                             r"373 GiB of memory"):
        run(cfg_at(tmp_path / "d.h5", "record_duration=1e5", "window_samples=1024"))
    import gearsim._io as io
    monkeypatch.setattr(io, "available_memory", lambda: 1 << 30)  # a 1 GiB machine
    with pytest.raises(ParameterError, match=r"10000000 samples a record.*needs about 2.31 "
                                             r"GiB of memory .*1 GiB is available"):
        run(cfg_at(tmp_path / "d.h5", "sample_rate=1e8", "shard_size=8", "n_instances=8"))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, words", [
    (["tvms", "--preset", "seed_dynamics", "--revolutions", "1e9"], "2.6e+12 points needs"),
    (["simulate", "--preset", "seed_dynamics", "--duration", "1e7"], "2e+11 samples needs"),
    (["simulate", "--preset", "seed_dynamics", "--duration", "1e300", "--sample-rate", "1e300"],
     "inf samples needs about more than any"),
])
def test_cli_requests_beyond_memory_are_refused(args, words):
    line = one_line_error(cli("-m", "gearsim", *args, timeout=60))
    assert words in line and "of memory" in line


@pytest.mark.parametrize("override, words", [
    ("out=''", "out must name the dataset file"),
    ("out=/", "is a folder"),
])
def test_bad_out_is_a_clear_error(tmp_path, override, words):
    with pytest.raises(ParameterError, match=words):
        run(compose_datagen(tmp_path / "d.h5", *SMALL, override))


WEIRD = [None, True, [1], {"a": 1}, [], [[1]], b"x", 1j, "x", float("nan"), 10 ** 400]


@pytest.mark.parametrize("field", ["type", "member", "tooth", "depth", "angle", "start",
                                   "length", "front", "depths", "angle_deg"])
def test_any_crack_field_value_is_a_parameter_error(field):
    from gearsim.faults import faults_from_list
    valid = {"length": [None], "depths": [None], "tooth": [10 ** 400]}.get(field, [])
    for value in [v for v in WEIRD if not any(type(v) is type(w) and v == w for w in valid)]:
        with pytest.raises(ParameterError):
            faults_from_list([{"type": "crack", "member": "pinion", "tooth": 0,
                               "depth": 1e-3, field: value}])


@pytest.mark.parametrize("field", ["type", "member", "center", "width", "offset", "shape",
                                   "angle_deg"])
def test_any_spall_field_value_is_a_parameter_error(field):
    from gearsim.faults import faults_from_list
    for value in [v for v in WEIRD if not (field == "shape" and v == [[1]])]:
        with pytest.raises(ParameterError):
            faults_from_list([{"type": "spall", "member": "pinion", "tooth": 0,
                               "center": 0.039, "length": 1e-3, "width": 5e-3,
                               "depth": 1e-4, field: value}])


def test_fault_type_as_a_list_on_the_command_line(tmp_path):
    path = tmp_path / "f.yaml"
    path.write_text("- {type: [crack], member: pinion, tooth: 0, depth: 1e-3}\n"
                    "- {type: crack, 5: 1}\n")
    line = one_line_error(cli("-m", "gearsim", "tvms", "--preset", "seed_dynamics",
                              "--faults", str(path), timeout=60))
    assert "faults[0]: fault type must be 'crack' or 'spall', got ['crack']" in line


def test_an_oserror_at_an_entry_point_is_one_line(capsys):
    from gearsim.overrides import exit_on_parameter_error

    @exit_on_parameter_error
    def entry():
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), "/somewhere/file")
    with pytest.raises(SystemExit) as e:
        entry()
    assert e.value.code == 2
    assert capsys.readouterr().err == "error: /somewhere/file: Read-only file system\n"


def test_the_cli_writes_its_outputs_atomically(tmp_path, monkeypatch):
    from gearsim.cli import main
    (tmp_path / "k.csv").write_text("the old curve")
    fill_disk(monkeypatch, budget=0, match="k.csv")
    assert main(["tvms", "--preset", "seed_dynamics", "--points-per-mesh", "8",
                 "--csv", str(tmp_path / "k.csv")]) == 2
    assert (tmp_path / "k.csv").read_text() == "the old curve"
    assert no_temporaries(tmp_path) == []
    json.dumps({})  # (the json module is used by the tests above)
