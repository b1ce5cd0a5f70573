import errno
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from hydra.errors import ConfigCompositionException
from omegaconf.errors import ConfigKeyError

from datagen.generate import run
from datagen.schema import DatasetError, check_dataset
from gearsim import ParameterError

from _datasets import compose_datagen

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["n_instances=6", "shard_size=2", "windows_per_instance=2", "window_samples=1024",
         "record_duration=0.1", "transient=0.02", "progress=false"]


def make_cfg(tmp_path, *overrides, name="d.h5"):
    return compose_datagen(tmp_path / name, *SMALL, *overrides)


def read(path):
    with h5py.File(path, "r") as f:
        return {"signals": f["signals"][()],
                **{k: f[f"labels/{k}"][()] for k in f["labels"]}}


def test_generates_a_valid_dataset(tmp_path):
    cfg = make_cfg(tmp_path)
    out = run(cfg)
    assert out["status"] == "written"
    info = check_dataset(tmp_path / "d.h5")
    assert info["windows"] == 12 and info["samples"] == 1024 and info["instances"] == 6
    with h5py.File(tmp_path / "d.h5", "r") as f:
        assert list(f["labels/fault_type"].attrs["class_names"]) == [
            "healthy", "crack", "spall", "crack_spall"]
        assert f.attrs["channel_units"][0] == "m/s^2"
        assert "n_instances: 6" in f.attrs["config"]
        ids = f["labels/instance_id"][()]
        split = f["labels/split"][()]
        for i in np.unique(ids):  # splits are by instance, never by window
            assert len(set(split[ids == i])) == 1
        assert np.all(np.isfinite(f["signals"][()]))
    assert not (tmp_path / "d.h5.parts").exists()


def test_shaft_encoder_channel(tmp_path):
    # an absolute encoder: the pinion angle in [0, 2 pi) whose rate is the instance's speed
    cfg = make_cfg(tmp_path, "channels=[housing_acceleration,pinion_angle]")
    run(cfg)
    with h5py.File(tmp_path / "d.h5", "r") as f:
        assert list(f.attrs["channel_units"]) == ["m/s^2", "rad"]
        angle = f["signals"][:, 1, :].astype(float)
        ids = f["labels/instance_id"][()]
        rpm = dict(zip(f["instances/instance_id"][()], f["instances/speed_rpm"][()]))
    assert angle.min() >= 0 and angle.max() < 2 * np.pi
    rate = np.diff(np.unwrap(angle, axis=1), axis=1).mean(axis=1) * cfg.sample_rate
    want = np.array([rpm[i] for i in ids]) * 2 * np.pi / 60
    assert np.allclose(rate, want, rtol=0.02)


def test_encoder_transmission_error_channel(tmp_path):
    # what two ideal shaft encoders read (m along the line of action): beside the
    # accelerometer it changes none of its bytes; its mean is the load's deflection (a few
    # micrometres at the rig's 15-45 N m: mesh and bearings) plus that of e(t), and it reads
    # the rig's run-outs and pitch errors (to 5 and 1 um) that the mesh deflection hardly shows
    run(make_cfg(tmp_path, "domain=rig", name="a.h5"))
    run(make_cfg(tmp_path, "domain=rig",
                 "channels=[housing_acceleration,encoder_transmission_error,dte]",
                 name="te.h5"))
    a, te = read(tmp_path / "a.h5"), read(tmp_path / "te.h5")
    assert np.array_equal(a["signals"][:, 0], te["signals"][:, 0])
    with h5py.File(tmp_path / "te.h5", "r") as f:
        assert list(f.attrs["channel_units"]) == ["m/s^2", "m", "m"]
        torque = dict(zip(f["instances/instance_id"][()], f["instances/load_torque"][()]))
    q, deflection = te["signals"][:, 1].astype(float), te["signals"][:, 2].astype(float)
    mean = q.mean(axis=1)
    assert np.all((mean > 0.5e-6) & (mean < 20e-6))
    load = np.array([torque[i] for i in te["instance_id"]])
    assert np.corrcoef(load, mean)[0, 1] > 0.8  # the deflection grows with the load
    assert np.median(q.std(axis=1) / deflection.std(axis=1)) > 2


def test_same_bytes_with_one_and_two_workers(tmp_path):
    run(make_cfg(tmp_path, "workers=1", name="w1.h5"))
    run(make_cfg(tmp_path, "workers=2", name="w2.h5"))
    a, b = read(tmp_path / "w1.h5"), read(tmp_path / "w2.h5")
    for key in a:
        assert np.array_equal(a[key], b[key]), key


def test_workers_are_spawned_when_the_caller_runs_threads(tmp_path):
    # forking a process with other threads copies their locks: the pool is spawned then, and
    # gives the same bytes as the forked one
    import threading

    import datagen.generate as generate
    assert generate._start_method() == ("fork" if sys.platform.startswith("linux")
                                        else "spawn")
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:
        assert generate._start_method() == "spawn"
        run(make_cfg(tmp_path, "workers=2", name="spawned.h5"))
    finally:
        stop.set()
        thread.join()
    run(make_cfg(tmp_path, "workers=2", name="forked.h5"))
    a, b = read(tmp_path / "spawned.h5"), read(tmp_path / "forked.h5")
    for key in a:
        assert np.array_equal(a[key], b[key]), key


def test_rerun_does_nothing_and_other_config_is_refused(tmp_path, capsys):
    run(make_cfg(tmp_path))
    again = run(make_cfg(tmp_path))
    assert again["status"] == "complete" and again["generated_shards"] == 0
    assert "already complete" in capsys.readouterr().out
    with pytest.raises(ParameterError, match="different config"):
        run(make_cfg(tmp_path, "seed=1"))
    assert run(make_cfg(tmp_path, "seed=1", "overwrite=true"))["status"] == "written"


def test_corrupt_shard_is_regenerated(tmp_path):
    ref = make_cfg(tmp_path, name="ref.h5")
    run(ref)
    cfg = make_cfg(tmp_path, "keep_parts=true")
    run(cfg)
    parts = tmp_path / "d.h5.parts"
    (tmp_path / "d.h5").unlink()
    shard = parts / "shard_00001.h5"
    data = bytearray(shard.read_bytes())
    data[len(data) // 2] ^= 0xFF
    shard.write_bytes(bytes(data))
    (parts / "shard_00002.h5").unlink()
    out = run(cfg)
    assert out["generated_shards"] == 2 and out["resumed_shards"] == 1
    a, b = read(tmp_path / "ref.h5"), read(tmp_path / "d.h5")
    for key in a:
        assert np.array_equal(a[key], b[key]), key


def test_assembly_copies_the_workers_compressed_windows(tmp_path):
    # the shards store /signals as the final file does (one window a chunk, shuffle, gzip 4,
    # Fletcher-32), and the assembly copies their chunks byte for byte; a shard stored
    # otherwise (an earlier version's, uncompressed) is recompressed into the same bytes
    from datagen.generate import _sha256
    cfg = make_cfg(tmp_path, "keep_parts=true")
    run(cfg)
    parts, out = tmp_path / "d.h5.parts", tmp_path / "d.h5"
    with h5py.File(out, "r") as f, h5py.File(parts / "shard_00001.h5", "r") as p:
        assert p["signals"].compression == "gzip" and p["signals"].fletcher32
        for i in range(p["signals"].shape[0]):  # shard 1 holds windows 4.. (2 instances x 2)
            assert (f["signals"].id.read_direct_chunk((4 + i, 0, 0))
                    == p["signals"].id.read_direct_chunk((i, 0, 0)))
        chunks = [f["signals"].id.read_direct_chunk((j, 0, 0)) for j in range(12)]
        data = f["signals"][()]
    shard = parts / "shard_00001.h5"
    with h5py.File(shard, "r+") as p:  # rewritten the old way, its sidecar with it
        s = p["signals"][()]
        del p["signals"]
        p.create_dataset("signals", data=s)
    shard.with_suffix(".sha256").write_text(_sha256(shard))
    out.unlink()
    assert run(cfg)["resumed_shards"] == 3
    with h5py.File(out, "r") as f:
        assert np.array_equal(f["signals"][()], data)
        assert [f["signals"].id.read_direct_chunk((j, 0, 0)) for j in range(12)] == chunks


def _cli(tmp_path, name, *extra):
    return [sys.executable, "-m", "datagen", f"out={tmp_path / name}", *SMALL,
            "n_instances=8", "shard_size=1", *extra]


def _interruptible():
    """In the child before exec: SIGINT at its default and unblocked, as for a command started
    from a terminal. A child inherits an ignored SIGINT, and Python then keeps ignoring it: a
    test suite started in the background of a non-interactive shell (``pytest &``, as POSIX
    shells without job control do) has SIGINT ignored, and this test failed there, on SIGINT
    only."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _children(pid):
    """Process ids whose parent is ``pid`` (Linux /proc)."""
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry.name))
    return out


def _alive(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT, signal.SIGTERM])
def test_interrupted_run_resumes_to_the_same_data(tmp_path, sig):
    subprocess.run(_cli(tmp_path, "ref.h5"), check=True, capture_output=True, cwd=ROOT)
    proc = subprocess.Popen(_cli(tmp_path, "d.h5", "workers=2"), cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=_interruptible)
    parts = tmp_path / "d.h5.parts"
    deadline = time.time() + 120
    while time.time() < deadline and not list(parts.glob("shard_*.sha256")):
        time.sleep(0.05)
    workers = _children(proc.pid)
    proc.send_signal(sig)
    proc.wait(timeout=60)
    assert not (tmp_path / "d.h5").exists(), (proc.returncode, proc.stderr.read()[-3000:])
    # no worker outlives its main process, even one killed outright (they waited for the next
    # task for ever)
    deadline = time.time() + 15
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert workers and not any(_alive(w) for w in workers), workers
    if sig == signal.SIGINT:
        assert proc.returncode == 130
        assert b"run the same command again to resume" in proc.stderr.read()
    time.sleep(0.5)  # orphaned workers of a killed main process may still finish a shard
    done = subprocess.run(_cli(tmp_path, "d.h5", "workers=2"), cwd=ROOT, capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr
    a, b = read(tmp_path / "ref.h5"), read(tmp_path / "d.h5")
    for key in a:
        assert np.array_equal(a[key], b[key]), key


@pytest.mark.parametrize("override, words", [
    ("operating.speed_rpm=[1200,800]", "operating.speed_rpm: min 1200 must be <= max 800"),
    ("scenario.fault_type_probabilities.healthy=0.5", "must sum to 1"),
    ("window_samples=4096", "must not exceed the simulated record"),
    ("domain.snr_db=[30,10]", "domain.snr_db: min"),
    ("scenario=sizes scenario.crack_depth=[[1e-3,2e-3],[0.5e-3,1e-3],[2e-3,3e-3]]", "overlaps"),
    ("channels=[velocity]", "channels must be"),
    ("channels=[housing_acceleration,housing_acceleration]", "each named once"),
    ("transient=-1", "transient must be >= 0"),
    ("seed=-1", "seed must be an integer >= 0"),
    ("body=classik", "body must be one of"),
    ("sample_rate=800 window_samples=64", "must exceed twice the mesh frequency"),
    ("operating.speed_rpm=[nan,1000]", "operating.speed_rpm must be a finite"),
    ("scenario.fault_type_probabilities.healthy=nan", "probabilities must be finite"),
    ("domain.adc_headroom=[0,0]", "domain.adc_headroom: min must be >= 1"),
    ("operating.speed_rpm=[1e-5,1e-5]", "operating.speed_rpm: min must be >= 1"),
    ("+domain.exclude.snr_db=[0,100]", "covers the whole range"),
    ("domain.snr_db=[20,20] +domain.exclude.snr_db=[15,25]", "covers the whole range"),
    ("window_samples=2000 record_duration=0.1", "would be copies of one another"),
    ("scenario=sizes scenario.crack_depth=[[0.3e-3,0.8e-3],[0.8e-3,1.5e-3],[3.5e-3,6e-3]]",
     "scenario.crack_depth (level 3, largest, on the pinion): crack depth must be <"),
    # a level of size 0 labels healthy pairs faulty; one size for two levels, two labels
    ("scenario=sizes scenario.crack_depth=[[0.0,0.0],[0.8e-3,1.5e-3],[1.5e-3,2.5e-3]]",
     "scenario.crack_depth[0]: min must be > 0"),
    ("scenario=sizes scenario.spall_width_fraction=[[0.0,0.2],[0.2,0.35],[0.35,0.5]]",
     "scenario.spall_width_fraction[0]: min must be > 0"),
    ("scenario=sizes scenario.spall_depth=[[1e-4,1e-4],[1e-4,1e-4],[1e-4,1e-4]]",
     "scenario.spall_depth[1] is level 1's size again"),
    # the stiffness-loss levels (the default): a gap between levels, reachable losses
    ("scenario.crack_stiffness_loss=[[0.003,0.0045],[0.0045,0.0135],[0.027,0.036]]",
     "scenario.crack_stiffness_loss[1] starts at 0.0045, not above level 1's largest loss"),
    ("scenario.spall_stiffness_loss=[[0.0,0.0015],[0.003,0.0045],[0.009,0.0135]]",
     "scenario.spall_stiffness_loss[0]: min must be > 0"),
    ("scenario.crack_stiffness_loss=[[0.003,0.0045],[0.009,0.0135],[0.3,0.4]]",
     "scenario.crack_stiffness_loss[2] (largest, mouth at the fillet, straight path, on the "
     "pinion): no front "
     "and angle of the scenario's reaches it"),
    ("scenario.spall_stiffness_loss=[[0.001,0.0015],[0.003,0.0045],[0.4,0.5]]",
     "scenario.spall_stiffness_loss[2] (largest, aspect 0.1, mid-flank, on the pinion): "
     "spall on the pinion at radius 39.567 mm: the largest allowed (1 x the face width"),
    ("scenario.severity_definition=depth", "scenario.severity_definition must be one of"),
    ("domain.housing_kind=measured", "domain.housing_kind must be one of"),
    ("domain.housing_kind=modes domain.housing_modes=[0,3]", "domain.housing_modes: min"),
    ("domain.housing_kind=modes domain.housing_mode_band=[500,12000]",
     "domain.housing_mode_band: max must be <= 10000"),
    ("domain.sensor_bearing_probabilities.gear=0.6", "must sum to 1"),
    ("domain.anti_alias_cutoff=[0.3,0.6]", "domain.anti_alias_cutoff: max must be <= 0.5"),
    ("+domain.noise_colour_probabilities.brown=0.5 domain.noise_colour_probabilities.white=0.5",
     "unknown key(s) ['brown']"),
    ("domain.speed_random=[0,0.05] domain.speed_random_terms=16",
     "the speed fluctuation's amplitudes"),
    ("+domain.body_probabilities.classik=1.0", "unknown key(s) ['classik']"),
    ("domain.mesh_damping_ratio=[0.03,0.8]", "domain.mesh_damping_ratio: max must be <= 0.5"),
    ("domain.bearing_stiffness_factor=[0.05,2]",
     "domain.bearing_stiffness_factor: min must be >= 0.1"),
    ("domain.manufacturing=iso13280", "domain.manufacturing must be one of"),
    ("domain.manufacturing=iso1328 method=rk4", "method=rk4 cannot simulate"),
])
def test_invalid_config_is_a_clear_error_and_writes_nothing(tmp_path, override, words):
    with pytest.raises(ParameterError, match=re.escape(words)):
        run(make_cfg(tmp_path, *override.split()))
    assert not (tmp_path / "d.h5").exists()


def test_a_fixed_value_beside_an_exclusion_is_drawn(tmp_path):
    from datagen.sampling import _uniform
    rng = np.random.default_rng(0)
    assert _uniform(rng, [1.0, 1.0], [2.0, 3.0]) == 1.0
    assert 3.0 <= _uniform(rng, [0.0, 4.0], [0.0, 3.0]) <= 4.0


def test_a_parts_folder_without_shards_does_not_block_a_run(tmp_path):
    # a run that stopped before its first shard (another config) leaves only its marker
    parts = tmp_path / "d.h5.parts"
    parts.mkdir()
    (parts / "config_hash").write_text("0123456789abcdef")
    assert run(make_cfg(tmp_path))["status"] != "complete"
    assert check_dataset(tmp_path / "d.h5")["windows"] == 12
    # with a shard of another config inside, it is refused without overwrite=true
    parts = tmp_path / "e.h5.parts"
    parts.mkdir()
    (parts / "config_hash").write_text("0123456789abcdef")
    (parts / "shard_00000.h5").write_bytes(b"")
    with pytest.raises(ParameterError, match="holds shards of another config"):
        run(make_cfg(tmp_path, name="e.h5"))


def test_config_typo_names_the_key(tmp_path):
    with pytest.raises((ConfigCompositionException, ConfigKeyError), match="n_instance"):
        make_cfg(tmp_path, "n_instance=3")
    with pytest.raises(ConfigCompositionException):
        make_cfg(tmp_path, "n_instances=many")


def test_a_failed_overwrite_leaves_the_old_dataset(tmp_path, monkeypatch):
    import datagen.generate as gen
    run(make_cfg(tmp_path))
    before = read(tmp_path / "d.h5")
    real = gen.generate_shard

    def fails_at_the_second(cfg, shard, parts):
        if shard == 1:
            raise KeyboardInterrupt
        return real(cfg, shard, parts)
    monkeypatch.setattr(gen, "generate_shard", fails_at_the_second)
    with pytest.raises(SystemExit):
        run(make_cfg(tmp_path, "seed=3", "overwrite=true", "workers=1"))
    after = read(tmp_path / "d.h5")  # still there, still the seed-0 data
    assert all(np.array_equal(before[k], after[k]) for k in before)
    monkeypatch.setattr(gen, "generate_shard", real)
    run(make_cfg(tmp_path, "seed=3", "overwrite=true", "workers=1"))  # resumes, then replaces
    assert not np.array_equal(read(tmp_path / "d.h5")["signals"], before["signals"])


def _killed_at_the_second_shard(args):
    """A pool worker that dies (as if killed for memory) on shard 1 (picklable: module level)."""
    if args[1] == 1:
        os.kill(os.getpid(), signal.SIGKILL)
    return _REAL_WORKER(args)


from datagen.generate import _worker as _REAL_WORKER  # noqa: E402 - beside its one user


@pytest.mark.slow
def test_a_killed_worker_is_an_error_not_a_hang(tmp_path, monkeypatch):
    import datagen.generate as gen
    if gen._start_method() != "fork":
        pytest.skip("the patched worker reaches the pool's processes only when they fork")
    real = gen._worker
    monkeypatch.setattr(gen, "_worker", _killed_at_the_second_shard)
    t0 = time.perf_counter()
    with pytest.raises(ParameterError, match="a worker process died.*run the same command "
                                             "again to resume"):
        run(make_cfg(tmp_path, "workers=2", "n_instances=8"))
    assert time.perf_counter() - t0 < 120
    assert not (tmp_path / "d.h5").exists()
    monkeypatch.setattr(gen, "_worker", real)
    run(make_cfg(tmp_path, "workers=2", "n_instances=8"))  # the same command again: done
    assert check_dataset(tmp_path / "d.h5")["windows"] == 16


def test_full_disk_leaves_no_final_file(tmp_path, monkeypatch):
    import datagen.generate as gen

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(gen, "_assemble", full)
    with pytest.raises(ParameterError, match="No space left on device"):
        run(make_cfg(tmp_path))
    assert not (tmp_path / "d.h5").exists()


def test_foreign_and_corrupt_files_are_refused(tmp_path):
    (tmp_path / "text.h5").write_text("not hdf5")
    with pytest.raises(DatasetError, match="not a readable HDF5 file"):
        check_dataset(tmp_path / "text.h5")
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f["x"] = [1]
    with pytest.raises(DatasetError, match="foreign HDF5 file"):
        check_dataset(tmp_path / "other.h5")
    run(make_cfg(tmp_path))
    data = (tmp_path / "d.h5").read_bytes()
    (tmp_path / "cut.h5").write_bytes(data[: len(data) // 2])
    with pytest.raises(DatasetError):
        check_dataset(tmp_path / "cut.h5")


def _flip_bit(src, dst, offset):
    data = bytearray(Path(src).read_bytes())
    data[offset] ^= 1
    Path(dst).write_bytes(bytes(data))


def _chunk_start(dataset, index=0):
    return dataset.id.get_chunk_info(index).byte_offset


def test_labels_that_contradict_their_instances_are_refused(tmp_path):
    import shutil
    from datagen.schema import LIBVER
    run(make_cfg(tmp_path))  # 6 instances x 2 windows
    for name, edit, words in (
            ("ghost.h5", lambda f: f["labels/instance_id"].__setitem__(0, 99),
             r"window\(s\) of instances not in /instances/instance_id \(e.g. 99\)"),
            ("split.h5", lambda f: f["labels/split"].__setitem__(
                1, (f["labels/split"][0] + 1) % 3), "several /labels/split codes"),
            ("type.h5", lambda f: f["labels/fault_type"].__setitem__(
                1, (f["labels/fault_type"][0] + 1) % 4), "several /labels/fault_type codes")):
        shutil.copy(tmp_path / "d.h5", tmp_path / name)
        with h5py.File(tmp_path / name, "r+", libver=LIBVER) as f:
            edit(f)
        with pytest.raises(DatasetError, match=words):
            check_dataset(tmp_path / name)
    # a window never written (its chunk absent) would read back as zeros
    with h5py.File(tmp_path / "d.h5", "r") as src, h5py.File(tmp_path / "hole.h5", "w",
                                                               libver=LIBVER) as dst:
        for key, value in src.attrs.items():
            dst.attrs[key] = value
        for name in ("labels", "instances"):
            src.copy(src[name], dst, name=name)
        if "attributes_sha256" in src:
            src.copy(src["attributes_sha256"], dst, name="attributes_sha256")
        sig = src["signals"]
        out = dst.create_dataset("signals", shape=sig.shape, dtype=sig.dtype, chunks=sig.chunks)
        for i in range(sig.shape[0]):
            if i != 5:
                out[i] = sig[i]
    with pytest.raises(DatasetError, match="/signals has 11 of its 12 chunks"):
        check_dataset(tmp_path / "hole.h5")


def test_a_flipped_bit_is_an_error_never_a_wrong_value(tmp_path):
    # every dataset carries a Fletcher-32 checksum per chunk and the metadata (the object
    # headers holding the attributes) the 1.10 format's checksums: one flipped bit in a
    # label code, an instance's speed, its fault list, the stored config or a window is an
    # error, where the earlier files (no checksums) gave another value without a word
    run(make_cfg(tmp_path))
    path, bad = tmp_path / "d.h5", tmp_path / "bad.h5"
    with h5py.File(path, "r") as f:
        names = []
        f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
        assert "instances/faults" in names and all(f[n].fletcher32 for n in names)
        places = {"label code": _chunk_start(f["labels/fault_type"]),
                  "speed": _chunk_start(f["instances/speed_rpm"]) + 6,
                  "fault list": _chunk_start(f["instances/faults"]) + 2,
                  "window 3": _chunk_start(f["signals"], 3) + 40}
    raw = path.read_bytes()
    places["format attribute"] = raw.index(b"gearsim-dataset")  # damage, not a foreign file
    places["config attribute"] = raw.index(b"n_instances: 6")
    for what, offset in places.items():
        _flip_bit(path, bad, offset)
        if what == "window 3":  # the checker touches the first and last window only
            check_dataset(bad)
            from train.data import GearWindows
            windows = GearWindows(bad, np.arange(6), np.zeros(1), np.ones(1))
            windows[2]
            with pytest.raises(DatasetError, match="window 3 of /signals cannot be read"):
                windows[3]
        else:
            words = {"label code": "/labels/fault_type cannot be read",
                     "speed": "/instances/speed_rpm cannot be read",
                     "fault list": "/instances/faults cannot be read"}.get(
                what, "attributes do not match their SHA-256")
            with pytest.raises(DatasetError, match=words):
                check_dataset(bad)
    # the last one, the stored config: its text is not in a checksummed block of HDF5's own
    out = subprocess.run([sys.executable, "-m", "datagen.inspect", str(bad)],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2 and "attributes do not match their SHA-256" in out.stderr


def test_files_written_before_the_checksums_still_read(tmp_path):
    # the earlier format: HDF5's default (1.8) file format, no chunk checksums, variable-length
    # text, no attribute digest; rebuilt here from a new file, dataset by dataset
    from train.data import GearWindows, fault_size_targets, split_indices
    run(make_cfg(tmp_path))
    new, old = tmp_path / "d.h5", tmp_path / "old.h5"
    with h5py.File(new, "r") as src, h5py.File(old, "w") as dst:
        for key, value in src.attrs.items():
            dst.attrs[key] = value

        def copy(name, obj):
            if isinstance(obj, h5py.Dataset) and name != "attributes_sha256":
                data = obj[()]
                if data.dtype.kind == "S":
                    dst.create_dataset(name, data=data.astype(object),
                                       dtype=h5py.string_dtype())
                else:
                    dst.create_dataset(name, data=data)
                for key, value in obj.attrs.items():
                    dst[name].attrs[key] = value
        src.visititems(copy)
    with h5py.File(old, "r") as f:
        assert not f["signals"].fletcher32 and f["instances/faults"].dtype.kind == "O"
    assert check_dataset(old) == check_dataset(new)
    idx = split_indices(old, "train")
    a = GearWindows(old, idx, np.zeros(1), np.ones(1))[0]
    b = GearWindows(new, idx, np.zeros(1), np.ones(1))[0]
    assert bool((a[0] == b[0]).all()) and a[1] == b[1]
    np.testing.assert_array_equal(fault_size_targets(old, idx)[0],
                                  fault_size_targets(new, idx)[0])


def test_text_is_stored_as_utf8_and_only_text_is_taken(tmp_path):
    from datagen.schema import LIBVER, create_dataset
    with h5py.File(tmp_path / "t.h5", "w", libver=LIBVER) as f:
        create_dataset(f, "names", np.array(["Zahnrad_Prüfstand.wav", "b.csv"], dtype=object))
        with pytest.raises(TypeError, match="holds str or bytes, got NoneType"):
            create_dataset(f, "bad", np.array(["a", None], dtype=object))
    with h5py.File(tmp_path / "t.h5", "r") as f:
        assert f["names"].fletcher32
        assert f["names"].asstr()[()].tolist() == ["Zahnrad_Prüfstand.wav", "b.csv"]


def test_a_complete_but_damaged_output_is_not_taken_for_done(tmp_path):
    cfg = make_cfg(tmp_path)
    run(cfg)
    path = tmp_path / "d.h5"
    with h5py.File(path, "r") as f:
        at = _chunk_start(f["labels/split"])
    _flip_bit(path, path, at)
    with pytest.raises(ParameterError, match="does not read back .*overwrite=true"):
        run(cfg)


def test_inspect_cli(tmp_path, capsys):
    from datagen.inspect import main
    run(make_cfg(tmp_path))
    out = subprocess.run([sys.executable, "-m", "datagen.inspect", str(tmp_path / "d.h5"),
                          "--plot", str(tmp_path / "ex.png")], capture_output=True, text=True,
                         cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "ex.png").stat().st_size > 1000
    # the counts are the labels' own, per split
    with h5py.File(tmp_path / "d.h5", "r") as f:
        ft, split = f["labels/fault_type"][()], f["labels/split"][()]
    from datagen.schema import CLASS_NAMES
    for s, name in enumerate(CLASS_NAMES["split"]):
        line = next(x for x in out.stdout.splitlines() if x.strip().startswith(name + " ")
                    and "healthy=" in x)
        assert line.split()[1:] == [f"{c}={int(np.sum((ft == k) & (split == s)))}"
                                    for k, c in enumerate(CLASS_NAMES["fault_type"])]
    assert "housing_acceleration" in out.stdout.splitlines()[0]
    # a figure that cannot be written is refused before anything is read or written
    for bad, words in ((tmp_path / "nodir" / "x.png", "no folder"),
                       (tmp_path / "x.xyz", "must end in one of")):
        assert main([str(tmp_path / "d.h5"), "--plot", str(bad)]) == 2
        assert words in capsys.readouterr().err and not bad.exists()
    # a missing file, a text file, a foreign HDF5 file: one error line each
    (tmp_path / "text.h5").write_text("not HDF5")
    with h5py.File(tmp_path / "foreign.h5", "w") as f:
        f["x"] = np.zeros(3)
    for path, words in (("missing.h5", "no such file"), ("text.h5", "not a readable HDF5"),
                        ("foreign.h5", "")):
        assert main([str(tmp_path / path), "--plot", str(tmp_path / "y.png")]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and words in err and err.count("\n") == 1
    assert not (tmp_path / "y.png").exists()
    assert not list(tmp_path.glob(".*.tmp*"))
    # without --plot, a missing file in a missing folder is named as such
    assert main([str(tmp_path / "nodir" / "d.h5")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_speed_bands_hold_each_instance_on_a_narrow_grid(tmp_path):
    # each instance is integrated on the grid of the bands that hold its speed range: fixed by
    # the config, at most SPEED_BAND_RATIO wide (one band unless its fluctuation crosses an edge)
    from datagen.generate import prepare_config
    from datagen.sampling import (SPEED_BAND_RATIO, grid_speed_range, sample_instance,
                                  speed_bands, speed_bounds)
    cfg = prepare_config(make_cfg(tmp_path, "n_instances=40"))
    edges = speed_bands(cfg)
    lo, hi = speed_bounds(cfg)
    assert edges[0] == pytest.approx(lo) and edges[-1] == pytest.approx(hi)
    assert np.all(edges[1:] / edges[:-1] <= SPEED_BAND_RATIO * (1 + 1e-12))
    assert edges.size > 3  # 788-1218 rpm: several bands
    for i in range(40):
        op = sample_instance(cfg, i, cfg.__dict__["_pair"])["operating"]
        amp = sum(a for _, a, _ in op.speed_fluctuation)
        a, b = grid_speed_range(edges, op)
        assert a <= op.speed_rpm * (1 - amp) and op.speed_rpm * (1 + amp) <= b
        assert b / a <= SPEED_BAND_RATIO ** 2 * (1 + 1e-12)
        assert a in edges and b in edges


def test_rig_nominal_at_the_thesis_operating_point_fixes_every_nuisance_and_keeps_the_faults(
        tmp_path):
    # domain=rig_nominal operating=thesis (docs/training.md, "Without the rig's nuisances"):
    # every instance at 1000 rpm, 30 N·m, the housing at the middle of rig's ranges, no
    # fluctuation or manufacturing error, 20 dB; and the same faults as domain=rig of the same
    # seed, since an instance draws its faults before anything else
    from datagen.config import validate
    from datagen.generate import prepare_config
    from datagen.sampling import sample_instance
    nominal = make_cfg(tmp_path, "n_instances=24", "domain=rig_nominal", "operating=thesis",
                       name="n.h5")
    validate(nominal)
    nominal = prepare_config(nominal)
    rig = prepare_config(make_cfg(tmp_path, "n_instances=24", "domain=rig"))
    pair = nominal.__dict__["_pair"]
    kinds = set()
    for i in range(24):
        a, b = sample_instance(nominal, i, pair), sample_instance(rig, i, pair)
        t = a["table"]
        assert (t["speed_rpm"], t["load_torque"], t["snr_db"]) == (1000.0, 30.0, 20.0)
        assert (t["housing_frequency_scale"], t["housing_damping"],
                t["gear_bearing_weight"], t["adc_headroom"]) == (1.0, 0.035, 0.5, 2.0)
        assert a["operating"].speed_fluctuation == () and a["operating"].load_fluctuation == ()
        assert a["parameters"].transmission_error_terms == ()
        assert a["labels"]["fault_type"] == b["labels"]["fault_type"]
        assert a["labels"]["severity"] == b["labels"]["severity"]
        assert a["faults"] == b["faults"]
        kinds.add(a["labels"]["fault_type"])
        # the rig instance does vary: a rig draw is not the nominal one
        assert b["table"]["speed_rpm"] != 1000.0 and b["table"]["snr_db"] != 20.0
    assert len(kinds) >= 3  # the comparison covers faults, not only healthy instances


def _detectability(*overrides, nearest=False, severity=False):
    from datagen.detectability import detection_indices
    from _datasets import compose_datagen
    cfg = compose_datagen("unused.h5", "n_instances=6", "windows_per_instance=2",
                          "window_samples=1024", "record_duration=0.1", "transient=0.02",
                          "scenario.fault_type_probabilities={healthy: 0.0, crack: 0.5, "
                          "spall: 0.5, crack_spall: 0.0}", "domain.adc_bits=null", *overrides)
    return detection_indices(cfg, nearest=nearest, severity=severity)


def test_detection_index_scales_with_snr_and_severity():
    from scipy.special import ndtr
    from datagen.detectability import ORACLE_99, summarise
    assert ndtr(-ORACLE_99 / 2) == pytest.approx(0.01, abs=1e-5)
    small = _detectability("domain.snr_db=[20,20]", "scenario.severity_probabilities=[1,0,0]")
    assert small["d_prime"].size == 12 and np.all(small["fault_type"] > 0)
    # the same instances (same draws) 6.02 dB quieter: d' doubles exactly
    quiet = _detectability("domain.snr_db=[26.0206,26.0206]",
                           "scenario.severity_probabilities=[1,0,0]")
    np.testing.assert_allclose(quiet["d_prime"], 2 * small["d_prime"], rtol=1e-6)
    # the same teeth with the largest faults: a larger signature on every window
    large = _detectability("domain.snr_db=[20,20]", "scenario.severity_probabilities=[0,0,1]")
    assert np.all(large["severity"] == 3)
    assert np.median(large["d_prime"] / small["d_prime"]) > 2
    rows = summarise(large)
    # the equal-prior error of the matched filter, Phi(-d'/2) = erfc(d' / (2 sqrt 2)) / 2,
    # averaged over every window of the "all" row
    assert rows[-1]["windows"] == 12
    assert rows[-1]["oracle_error"] == pytest.approx(np.mean(
        [0.5 * math.erfc(v / (2 * math.sqrt(2))) for v in large["d_prime"]]), rel=1e-12)
    clean = _detectability("domain=clean")
    assert np.all(np.isinf(clean["d_prime"]))


@pytest.fixture
def simulated(monkeypatch):
    """The fault sets of every batch that datagen.detectability simulates, batch by batch."""
    import datagen.detectability as detectability
    from gearsim import simulate_batch
    batches = []

    def recording(pair, cases, **kw):
        batches.append([tuple(c["faults"]) for c in cases])
        return simulate_batch(pair, cases, **kw)

    monkeypatch.setattr(detectability, "simulate_batch", recording)
    return batches


def test_detectability_of_a_crack_beside_its_spall(simulated):
    """Crack + spall instances get the spall and the crack twin; nothing else does."""
    from scipy.special import ndtr
    from datagen.detectability import summarise, table
    from gearsim import Crack, Spall
    composite = ("scenario.fault_type_probabilities={healthy: 0.0, crack: 0.0, spall: 0.5, "
                 "crack_spall: 0.5}")
    d = _detectability("domain.snr_db=[20,20]", composite)
    both = d["fault_type"] == 3
    assert both.any() and (~both).any()
    # the twins: as drawn, healthy, and for a crack + spall its spalls alone, its cracks alone
    for batch in simulated:
        i = 0
        while i < len(batch):
            drawn = batch[i]
            assert batch[i + 1] == ()
            kinds = {type(f) for f in drawn}
            if kinds == {Crack, Spall}:
                assert batch[i + 2] == tuple(f for f in drawn if isinstance(f, Spall))
                assert batch[i + 3] == tuple(f for f in drawn if isinstance(f, Crack))
                i += 4
            else:
                i += 2
    for twin in ("spall", "crack"):
        v = d[f"d_prime_vs_{twin}"]
        assert np.all(np.isnan(v[~both]))
        assert np.all(np.isfinite(v[both]) & (v[both] > 0))
    quiet = _detectability("domain.snr_db=[26.0206,26.0206]", composite)
    for twin in ("spall", "crack"):
        np.testing.assert_allclose(quiet[f"d_prime_vs_{twin}"][both],
                                   2 * d[f"d_prime_vs_{twin}"][both], rtol=1e-6)
    rows = summarise(d)
    assert all(np.isnan(r["median_d_prime_vs_spall"]) for r in rows if r["fault_type"] == "spall")
    assert rows[-1]["oracle_error_vs_spall"] == pytest.approx(
        float(np.mean(ndtr(-d["d_prime_vs_spall"][both] / 2))))
    text = table(rows)
    assert "against the spall twin" in text
    assert len({line.count("|") for line in text.splitlines()}) == 1  # all columns, every row


def test_nearest_single_type_recovers_a_known_fault():
    # a spall (a crack) refitted from other sizes towards a spall (a crack) finds it again;
    # towards a crack + spall on one tooth the spall cannot make the crack's part of the
    # stiffness, and the refit is never worse than the twin it starts from (the severity
    # levels of size ranges, scenario=sizes)
    import dataclasses
    import math

    from omegaconf import OmegaConf

    import gearsim
    from datagen.detectability import nearest_single_type
    scenario = OmegaConf.load(ROOT / "conf" / "scenario" / "sizes.yaml")
    pair = gearsim.preset("seed_dynamics")
    r = pair.pinion.pitch_radius
    target = gearsim.Spall("pinion", 3, center=1.01 * r, length=1.6e-3, width=5e-3,
                           depth=0.5e-3)
    start = gearsim.Spall("pinion", 3, center=0.99 * r, length=1.0e-3, width=3e-3,
                          depth=0.3e-3)
    (fit,), residual = nearest_single_type(pair, [target], [start], scenario)
    assert residual < 2e-3
    assert fit.center == pytest.approx(target.center, rel=1e-3)
    assert fit.length == pytest.approx(target.length, rel=0.025)
    assert fit.width == pytest.approx(target.width, rel=5e-3)
    crack = gearsim.Crack("gear", 5, depth=1.2e-3, angle=math.radians(45))
    (fit,), residual = nearest_single_type(
        pair, [crack], [gearsim.Crack("gear", 5, depth=0.8e-3, angle=math.radians(40))],
        scenario)
    assert residual < 1e-4
    assert fit.depth == pytest.approx(1.2e-3, rel=1e-3)
    assert fit.angle == pytest.approx(math.radians(45), rel=1e-3)
    spall = gearsim.Spall("gear", 5, center=pair.gear.pitch_radius, length=1.5e-3, width=6e-3,
                          depth=0.5e-3)
    from datagen.detectability import _contact_angles
    angles = _contact_angles(pair, [crack, spall], 40)
    k = {name: gearsim.mesh_stiffness(pair, f, angles=angles).stiffness
         for name, f in (("both", [crack, spall]), ("spall", [spall]), ("healthy", []))}
    twin = np.linalg.norm(k["spall"] - k["both"]) / np.linalg.norm(k["both"] - k["healthy"])
    _, nearest = nearest_single_type(pair, [crack, spall], [spall], scenario)
    assert 0.1 < nearest <= twin
    with pytest.raises(gearsim.ParameterError, match="all cracks or all spalls"):
        nearest_single_type(pair, [crack, spall], [crack, spall], scenario)
    # a range of one value is not refitted: the angle stays, the depth is found
    fixed = OmegaConf.merge(scenario, {"crack_angle_deg": [40.0, 40.0]})
    start = gearsim.Crack("gear", 5, depth=0.8e-3, angle=math.radians(40))
    (fit,), residual = nearest_single_type(
        pair, [dataclasses.replace(crack, angle=math.radians(40))], [start], fixed)
    assert fit.angle == start.angle and fit.depth == pytest.approx(1.2e-3, rel=1e-3)
    assert residual < 1e-4
    none_free = OmegaConf.merge(fixed, {"crack_depth": [[0.8e-3, 0.8e-3]]})
    (fit,), residual = nearest_single_type(pair, [crack], [start], none_free)
    assert fit == start and 0.1 < residual < 1.0
    # ... whatever its value: a start outside the one value is kept as it is
    other = dataclasses.replace(start, angle=math.radians(50))
    (fit,), _ = nearest_single_type(pair, [crack], [other], fixed)
    assert fit.angle == other.angle


def test_detectability_against_the_nearest_spall_and_crack(simulated):
    """With ``nearest`` every crack + spall also gets its refitted spalls and cracks."""
    from datagen.detectability import summarise, table
    from gearsim import Crack, Spall
    d = _detectability("domain.snr_db=[20,20]", "n_instances=4", "scenario.fault_type_"
                       "probabilities={healthy: 0.0, crack: 0.0, spall: 0.5, crack_spall: 0.5}",
                       nearest=True)
    both = d["fault_type"] == 3
    assert both.any() and (~both).any()
    for batch in simulated:
        i = 0
        while i < len(batch):
            if {type(f) for f in batch[i]} == {Crack, Spall}:
                spalls, cracks = batch[i + 2], batch[i + 3]
                near_spalls, near_cracks = batch[i + 4], batch[i + 5]
                assert [(f.member, f.tooth, type(f)) for f in near_spalls] == [
                    (f.member, f.tooth, type(f)) for f in spalls]
                assert [(f.member, f.tooth, type(f)) for f in near_cracks] == [
                    (f.member, f.tooth, type(f)) for f in cracks]
                i += 6
            else:
                i += 2
    for key in ("d_prime_vs_nearest_spall", "d_prime_vs_nearest_crack",
                "nearest_spall_residual", "nearest_crack_residual"):
        assert np.all(np.isnan(d[key][~both])) and np.all(d[key][both] > 0)
    text = table(summarise(d))
    assert "nearest spall" in text
    assert len({line.count("|") for line in text.splitlines()}) == 1


def test_nearest_at_severity_trades_a_crack_depth_against_its_angle():
    # with levels of size ranges (scenario=sizes) the ranges touch: a crack just below the
    # level-1/2 boundary has a level-2 twin at the boundary; and a 1 mm crack at 35 deg
    # (level 2) weakens the tooth like a level-1 crack at a larger angle (the depth-angle
    # trade that bounded the severity of schema version 1)
    import math

    from omegaconf import OmegaConf

    import gearsim
    from datagen.detectability import nearest_at_severity
    scenario = OmegaConf.load(ROOT / "conf" / "scenario" / "sizes.yaml")
    pair = gearsim.preset("seed_dynamics")
    near = gearsim.Crack("pinion", 2, depth=0.79e-3, angle=math.radians(45))
    (fit,), residual = nearest_at_severity(pair, [near], 2, scenario)
    assert 0.8e-3 <= fit.depth <= 1.5e-3 and residual < 0.03
    deep = gearsim.Crack("pinion", 2, depth=1.0e-3, angle=math.radians(35))
    (fit,), residual = nearest_at_severity(pair, [deep], 1, scenario)
    assert 0.3e-3 <= fit.depth <= 0.8e-3 and math.degrees(fit.angle) > 40
    assert residual < 0.03
    # on the generated tooth (root crack from the fillet's 30° point): 0.80 mm at 42.2 deg
    # within 1.2 %; a 1.3 mm crack at 35 deg like a 0.80 mm one at 53.2 deg within 2.6 % (the
    # level-1 depth at its limit)
    assert fit.depth > 0.79e-3 and 41 < math.degrees(fit.angle) < 44.5 and residual < 0.015
    (fit,), residual = nearest_at_severity(
        pair, [gearsim.Crack("pinion", 2, depth=1.3e-3, angle=math.radians(35))], 1, scenario)
    assert fit.depth > 0.79e-3 and 52 < math.degrees(fit.angle) < 55
    assert 0.015 < residual < 0.03
    # far from any boundary at that angle, a level-3 crack is not near level 1
    (fit,), far = nearest_at_severity(pair, [gearsim.Crack("pinion", 2, depth=2.3e-3,
                                                           angle=math.radians(55))], 2,
                                      scenario)
    assert far > 0.1 and fit.depth <= 1.5e-3
    # a spall refitted into a wider level stays on the face: its offset is clipped
    spall = gearsim.Spall("gear", 4, center=pair.gear.pitch_radius, length=0.8e-3,
                          width=0.15 * pair.gear.face_width, depth=0.2e-3,
                          offset=0.4 * pair.gear.face_width)
    (fit,), residual = nearest_at_severity(pair, [spall], 3, scenario)
    assert 0.35 * pair.gear.face_width <= fit.width <= 0.5 * pair.gear.face_width
    assert abs(fit.offset) <= 0.5 * (pair.gear.face_width - fit.width) + 1e-15
    assert 2e-3 <= fit.length <= 3e-3 and 0.6e-3 <= fit.depth <= 1e-3
    assert 0 < residual < math.inf
    # a short spall near the tip, refitted into a longer level: its start is off the tooth,
    # its centre is moved down until it fits (it was reported as nothing fitting)
    tip = gearsim.Spall("gear", 4, center=0.0492, length=0.5e-3,
                        width=0.1 * pair.gear.face_width, depth=0.1e-3,
                        offset=0.44 * pair.gear.face_width)
    (fit,), residual = nearest_at_severity(pair, [tip], 2, scenario)
    assert residual < math.inf and 1e-3 <= fit.length <= 2e-3 and fit.center < tip.center
    for level in (0, 4, True, 1.5):
        with pytest.raises(gearsim.ParameterError, match="level must be"):
            nearest_at_severity(pair, [deep], level, scenario)


def test_detectability_rows_line_up_with_every_alternative(monkeypatch):
    """With ``nearest`` and ``severity`` together each window is measured against the right
    simulation: rows of a fake simulation are constants equal to their index, so d' against
    an alternative is its offset from the faulty row times d' against the healthy twin."""
    import datagen.detectability as detectability

    def constant_rows(pair, cases, duration, sample_rate, **kw):
        n = int(round(duration * sample_rate))
        return {"housing_acceleration": np.stack([np.full(n, float(i))
                                                  for i in range(len(cases))])}

    monkeypatch.setattr(detectability, "simulate_batch", constant_rows)
    monkeypatch.setattr(detectability, "nearest_single_type",
                        lambda pair, target, start, scenario, body, **kw: (tuple(start), 0.5))
    monkeypatch.setattr(detectability, "nearest_at_severity",
                        lambda pair, faults, level, scenario, body, **kw: (tuple(faults),
                                                                           0.1 * level))
    composite = ("scenario.fault_type_probabilities={healthy: 0.0, crack: 0.3, spall: 0.3, "
                 "crack_spall: 0.4}")
    for nearest in (False, True):
        d = _detectability("domain.snr_db=[20,20]", "n_instances=10", composite,
                           nearest=nearest, severity=True)
        both = d["fault_type"] == 3
        assert both.any() and (~both).any()
        unit = d["d_prime"]  # the healthy twin: offset 1
        offsets = {"spall": 2, "crack": 3, **({"nearest_spall": 4, "nearest_crack": 5}
                                              if nearest else {})}
        for name, offset in offsets.items():
            np.testing.assert_allclose(d[f"d_prime_vs_{name}"][both], offset * unit[both])
            assert np.all(np.isnan(d[f"d_prime_vs_{name}"][~both]))
        other = d["d_prime_vs_other_severity"]
        np.testing.assert_allclose(other[both], (6 if nearest else 4) * unit[both])
        np.testing.assert_allclose(other[~both], 2 * unit[~both])
        # the nearer of the two levels around (residual 0.1 x level): the one below
        expected = np.where(d["severity"] > 1, d["severity"] - 1, 2)
        np.testing.assert_array_equal(d["other_severity"], expected)
        np.testing.assert_allclose(d["other_severity_residual"], 0.1 * expected)


def test_detectability_against_the_nearest_other_severity(simulated, monkeypatch):
    """With ``severity`` every faulty instance also gets its faults refitted within an
    adjacent severity; the severity oracle error is the larger of its two errors."""
    from scipy.special import ndtr
    import datagen.detectability as detectability
    from datagen.detectability import summarise, table
    # the refit is in the stiffness, which the noise does not enter: the quieter run below
    # takes the first run's refits (each fitted once, the fits are most of the time)
    fitted, refit = {}, detectability.nearest_at_severity

    def remembered(pair, faults, level, scenario, **kw):
        key = (tuple(faults), level)
        if key not in fitted:
            fitted[key] = refit(pair, faults, level, scenario, **kw)
        return fitted[key]

    monkeypatch.setattr(detectability, "nearest_at_severity", remembered)
    d = _detectability("domain.snr_db=[20,20]", "n_instances=4",
                       "scenario.severity_probabilities=[0.5,0.5,0]", severity=True)
    assert d["d_prime"].size == 8
    assert np.all(np.abs(d["other_severity"] - d["severity"]) == 1)
    assert np.all(np.isfinite(d["d_prime_vs_other_severity"]))
    for batch in simulated:  # drawn, healthy, two empty twin places, then the other severity
        assert len(batch) % 3 == 0
        for i in range(0, len(batch), 3):
            drawn, other = batch[i], batch[i + 2]
            assert batch[i + 1] == ()
            assert [(type(f), f.member, f.tooth) for f in other] == [
                (type(f), f.member, f.tooth) for f in drawn]
            assert other != drawn
    # 6.02 dB quieter: d' against the other severity doubles exactly (its own simulation)
    fits = len(fitted)
    quiet = _detectability("domain.snr_db=[26.0206,26.0206]", "n_instances=4",
                           "scenario.severity_probabilities=[0.5,0.5,0]", severity=True)
    assert fits > 0 and len(fitted) == fits  # the same faults drawn: nothing new to fit
    np.testing.assert_allclose(quiet["d_prime_vs_other_severity"],
                               2 * d["d_prime_vs_other_severity"], rtol=1e-6)
    rows = summarise(d)
    assert rows[-1]["without_other_severity"] == 0
    # per window the larger of the two errors; a window without another severity (marked
    # -1) counts with the healthy twin's alone
    assert rows[-1]["severity_oracle_error"] == pytest.approx(float(np.mean(np.maximum(
        ndtr(-d["d_prime"] / 2), ndtr(-d["d_prime_vs_other_severity"] / 2)))))
    from datagen.detectability import _twin_columns
    d["d_prime_vs_other_severity"][0] = np.nan
    cols = _twin_columns(d, np.ones(d["d_prime"].size, dtype=bool))
    assert cols["without_other_severity"] == 1
    expected = np.maximum(ndtr(-d["d_prime"] / 2), ndtr(-d["d_prime_vs_other_severity"] / 2))
    expected[0] = ndtr(-d["d_prime"][0] / 2)
    assert cols["severity_oracle_error"] == pytest.approx(float(np.mean(expected)))
    text = table(rows)
    assert "other severity" in text
    assert len({line.count("|") for line in text.splitlines()}) == 1


def test_detectability_cli_reports_and_refuses_typos(tmp_path, capsys):
    from datagen.detectability import main
    args = ["n_instances=3", "windows_per_instance=1", "window_samples=1024",
            "record_duration=0.08", "transient=0.02", "domain.adc_bits=null",
            "scenario.fault_type_probabilities={healthy: 0.0, crack: 1.0, spall: 0.0, "
            "crack_spall: 0.0}"]
    assert main([*args, "--json", str(tmp_path / "rows.json"), "--plot",
                 str(tmp_path / "d.png")]) == 0
    out = capsys.readouterr().out
    assert "| crack |" in out and (tmp_path / "d.png").stat().st_size > 0
    def no_nan(constant):
        raise AssertionError(f"{constant} is not JSON")
    rows = json.loads((tmp_path / "rows.json").read_text(), parse_constant=no_nan)["rows"]
    assert rows[-1]["windows"] == 3
    assert rows[-1]["median_signature_to_noise"] is None   # not defined for all rows together
    with pytest.raises(SystemExit) as e:
        main(["domian=rig"])
    assert e.value.code == 2 and "domian" in capsys.readouterr().err


def test_the_oracle_counts_the_adc_quantisation_in_its_noise():
    # the rig domain's 16-bit ADC at a low headroom and a high SNR: the noise variance the
    # oracle's d' uses (additive noise plus step^2 / 12) is that of the acquired and quantised
    # record minus the clean one
    from datagen.acquisition import acquire
    from datagen.detectability import _noise_variance
    from datagen.generate import _quantise
    rng = np.random.default_rng(0)
    t = np.arange(20_000) / 20_000.0
    x = np.sin(2 * np.pi * 433.3 * t) + 0.3 * np.sin(2 * np.pi * 16.67 * t)
    inst = {"snr_db": 60.0, "adc_headroom": 1.5}
    bits = 8                          # coarse, so the quantisation dominates the noise
    predicted = _noise_variance(x, inst, bits, np.random.default_rng(1))
    measured = np.mean([np.var(_quantise(acquire(x, 60.0, None, 20_000.0, rng)[0], bits, 1.5)
                               - x)
                        for _ in range(20)])
    quantisation = (2 * 1.5 * np.max(np.abs(x)) / 2 ** bits) ** 2 / 12
    assert quantisation > 10 * np.mean(x ** 2) / 1e6      # the ADC's share dominates
    assert predicted == pytest.approx(measured, rel=0.05)
    assert _noise_variance(x, inst, None, rng) == pytest.approx(np.mean(x ** 2) / 1e6)
