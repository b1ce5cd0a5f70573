"""Recordings into the dataset schema (datagen.ingest, datagen.recordings), and evaluated there."""

import numpy as np
import pytest

from gearsim import ParameterError
from gearsim._io import WriteError
from train.metrics import evaluate

from _training import ROOT, recording


def test_ingest_then_evaluate(trained, dataset, tmp_path):
    from datagen.ingest import ingest
    recording(tmp_path, dataset, "csv")
    recording(tmp_path, dataset, "npy")
    (tmp_path / "labels.csv").write_text(
        "file,fault_type,severity,location,rpm\n"
        "rec.csv,healthy,0,none,1000\nrec.npy,crack,2,pinion,1000\n")
    r = ingest(tmp_path / "rec.h5", tmp_path / "labels.csv", 20000.0, window=1024)
    assert r == {"recordings": 2, "windows": 6}
    m = evaluate(trained, tmp_path / "rec.h5", "test")
    assert sum(map(sum, m["fault_type"]["confusion"])) == 6
    assert "by_arrangement" not in m  # recordings: no fault lists, no gear pair
    from train.data import dataset_config
    assert dataset_config(tmp_path / "rec.h5") is None
    assert dataset_config(dataset).__dict__["_pair"].pinion.teeth == 26
    (tmp_path / "bad.csv").write_text("file,fault_type,severity,location\nrec.csv,broken,0,none\n")
    with pytest.raises(ParameterError, match="fault_type must be one of"):
        ingest(tmp_path / "bad.h5", tmp_path / "bad.csv", 20000.0, window=1024)
    assert not (tmp_path / "bad.h5").exists()


def test_ingest_refuses_bad_labels_and_arguments(dataset, tmp_path):
    from datagen.ingest import ingest
    recording(tmp_path, dataset, "npy")
    header = "file,fault_type,severity,location,rpm\n"
    bad = {"rec.npy,crack\n": "labels line 2: not the 5 fields",
           "rec.npy,crack,2,pinion,fast\n": "labels line 2: rpm must be a number, got 'fast'",
           "rec.npy,crack,2,pinion,-10\n": "rpm must be > 0",
           "rec.npy,healthy,3,both,1000\n": "contradict each other",
           "rec.npy,crack,0,none,1000\n": "contradict each other"}
    for i, (line, words) in enumerate(bad.items()):
        (tmp_path / f"l{i}.csv").write_text(header + line)
        with pytest.raises(ParameterError, match=words):
            ingest(tmp_path / f"o{i}.h5", tmp_path / f"l{i}.csv", 20000.0, window=1024)
        assert not (tmp_path / f"o{i}.h5").exists()
    # a BOM and spaces after the commas are read
    (tmp_path / "ok.csv").write_text("\ufefffile, fault_type, severity, location\n"
                                     "rec.npy, crack, 2, pinion\n", encoding="utf-8")
    assert ingest(tmp_path / "ok.h5", tmp_path / "ok.csv", 20000.0, window=1024)["windows"] == 3
    with pytest.raises(ParameterError, match="exists; pass --overwrite"):
        ingest(tmp_path / "ok.h5", tmp_path / "ok.csv", 20000.0, window=1024)
    assert ingest(tmp_path / "ok.h5", tmp_path / "ok.csv", 20000.0, window=512,
                  overwrite=True)["windows"] == 6
    for kwargs, words in (({"window": 0}, "window must be an integer >= 1"),
                          ({"hop": -5}, "hop must be an integer >= 1"),
                          ({"sample_rate": 0.0}, "sample_rate must be > 0")):
        args = {"sample_rate": 20000.0, "window": 1024, **kwargs}
        with pytest.raises(ParameterError, match=words):
            ingest(tmp_path / "x.h5", tmp_path / "ok.csv", **args)
    with pytest.raises(ParameterError, match="no such directory"):
        ingest(tmp_path / "nodir" / "x.h5", tmp_path / "ok.csv", 20000.0, window=1024)
    with pytest.raises(ParameterError, match="no such file"):
        ingest(tmp_path / "x.h5", tmp_path / "missing.csv", 20000.0, window=1024)
    assert not (tmp_path / "x.h5").exists()


@pytest.mark.slow
def test_ingest_terminated_leaves_nothing(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time
    np.save(tmp_path / "big.npy", np.random.default_rng(0).standard_normal((1, 6_000_000)))
    (tmp_path / "labels.csv").write_text("file,fault_type,severity,location\n"
                                         "big.npy,healthy,0,none\n")
    proc = subprocess.Popen(
        [sys.executable, "-m", "datagen.ingest", "--out", str(tmp_path / "o.h5"), "--labels",
         str(tmp_path / "labels.csv"), "--sample-rate", "20000", "--window", "1024"],
        cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob(".o.h5.tmp*")) and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.005)
    if proc.poll() is not None:
        pytest.skip("the ingest finished before it could be interrupted")
    proc.send_signal(signal.SIGTERM)
    rc = proc.wait(timeout=60)
    if rc == 0:  # it finished between the poll and the signal: then whole, and nothing else
        from datagen.schema import check_dataset
        assert check_dataset(tmp_path / "o.h5")["windows"] == 5859
        assert sorted(p.name for p in tmp_path.iterdir()) == ["big.npy", "labels.csv", "o.h5"]
        return
    assert rc == 128 + signal.SIGTERM
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.npy", "labels.csv"]


def test_a_wav_with_a_metadata_chunk_is_read(tmp_path):
    # a Broadcast WAV's 'bext' chunk, which scipy skips with a warning, is no reason to refuse
    import struct
    import warnings

    from scipy.io import wavfile

    from datagen.recordings import read_recording
    x = np.sin(np.arange(4096) / 7.0).astype(np.float32)
    wavfile.write(tmp_path / "plain.wav", 20000, x)
    raw = (tmp_path / "plain.wav").read_bytes()
    extra = b"bext" + struct.pack("<I", 8) + b"\x00" * 8
    fmt_end = raw.index(b"data")
    body = raw[12:fmt_end] + extra + raw[fmt_end:]
    (tmp_path / "bext.wav").write_bytes(b"RIFF" + struct.pack("<I", 4 + len(body)) + b"WAVE"
                                        + body)
    with warnings.catch_warnings():  # scipy says it skips the chunk: a warning, not an error
        warnings.simplefilter("ignore")
        y, rate = read_recording(tmp_path / "bext.wav")
    assert rate == 20000.0 and np.array_equal(y[0], x.astype(np.float64))
    (tmp_path / "cut.wav").write_bytes(raw[:len(raw) // 2])  # a truncated one is refused
    with pytest.raises(ParameterError, match="cut.wav: cannot read"):
        read_recording(tmp_path / "cut.wav")


def test_a_mat_file_with_several_arrays_needs_its_variable_and_npy_reads_either_layout(
        tmp_path):
    # a time vector beside the signal, of the same length: which one is the signal is not for
    # the reader to guess (it took the first of the largest, here the time vector)
    from scipy.io import savemat

    from datagen.recordings import read_recording
    t = np.arange(3000) / 20000.0
    acc = np.sin(2 * np.pi * 500 * t)
    savemat(tmp_path / "tv.mat", {"t": t[None, :], "acc": acc[None, :], "fs": 20000.0})
    with pytest.raises(ParameterError, match=r"holds 2 arrays \(acc \(1, 3000\), t \(1, 3000\)"
                                             r"\); name the signal's with variable=NAME"):
        read_recording(tmp_path / "tv.mat")
    np.testing.assert_array_equal(read_recording(tmp_path / "tv.mat", "acc")[0], acc[None])
    savemat(tmp_path / "one.mat", {"acc": acc[None, :], "fs": 20000.0})  # a scalar beside it
    np.testing.assert_array_equal(read_recording(tmp_path / "one.mat")[0], acc[None])
    two = np.stack([acc, 2 * acc])
    np.save(tmp_path / "rows.npy", two)
    np.save(tmp_path / "columns.npy", two.T)  # (samples, channels), as MATLAB and CSV lay it
    for name in ("rows.npy", "columns.npy"):
        np.testing.assert_array_equal(read_recording(tmp_path / name)[0], two)


def test_ingest_names_the_line_of_a_recording_it_refuses_and_writes_nothing(dataset, tmp_path,
                                                                            monkeypatch):
    import datagen.ingest as ingest_module
    from datagen.ingest import ingest
    rec = np.load(recording(tmp_path, dataset, "npy"))
    cases = {  # recording -> words of the error
        "short.npy": (rec[:500], r"labels line 3: recording of 500 samples is shorter than one "
                                 r"window of 1024"),
        "flat.npy": (np.full(rec.size, 0.25), r"labels line 3: input .*flat.npy: channel 0 is "
                                              r"constant over window 0"),
        "huge.npy": (rec * 1e38, r"labels line 3: input .*huge.npy: values up to .* exceed "
                                 r"float32"),
        "two.npy": (np.stack([rec, rec]), r"labels line 3: .*two.npy has 2 channel\(s\), "
                                          r"--channels names 1 \(housing_acceleration, in this "
                                          r"order\)"),
    }
    for name, (x, words) in cases.items():
        np.save(tmp_path / name, x)
        (tmp_path / "l.csv").write_text("file,fault_type,severity,location\n"
                                        f"rec.npy,healthy,0,none\n{name},crack,1,gear\n")
        with pytest.raises(ParameterError, match=words):
            ingest(tmp_path / "o.h5", tmp_path / "l.csv", 20000.0, window=1024)
        assert not (tmp_path / "o.h5").exists()
    x = np.tile(rec, 3)  # flat from sample 5000 to 6200: window 20 of a hop of 256 holds
    # samples 5120 to 6144
    x[5000:6200] = 0.0
    np.save(tmp_path / "gap.npy", x)
    (tmp_path / "l.csv").write_text("file,fault_type,severity,location\ngap.npy,healthy,0,none\n")
    with pytest.raises(ParameterError, match="constant over window 20 \\(samples 5120 to 6144"):
        ingest(tmp_path / "o.h5", tmp_path / "l.csv", 20000.0, window=1024, hop=256)
    with pytest.raises(ParameterError, match="--channels must name each channel once, from "
                                             "housing_acceleration, dte"):
        ingest(tmp_path / "o.h5", tmp_path / "l.csv", 20000.0, window=1024,
               channels="housing_acceleration,pinion_angel")
    # an error while the file is written (a full disk, say) leaves no temporary file behind
    (tmp_path / "l.csv").write_text("file,fault_type,severity,location\nrec.npy,healthy,0,none\n")
    calls, original = [], ingest_module.create_dataset

    def failing(f, name, data, **kw):  # the signals and the first labels, then the disk is full
        calls.append(name)
        if len(calls) > 2:
            raise OSError("No space left on device")
        return original(f, name, data, **kw)
    monkeypatch.setattr(ingest_module, "create_dataset", failing)
    with pytest.raises(WriteError, match=r"cannot write --out \(.*o.h5: No space left on "
                                         r"device\); nothing partial"):
        ingest(tmp_path / "o.h5", tmp_path / "l.csv", 20000.0, window=1024)
    assert len(calls) == 3 and not (tmp_path / "o.h5").exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".o.h5")] == []
