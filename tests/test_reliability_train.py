"""Reliability of training, evaluation and prediction (docs/reliability.md): a classifier
that is broken, or asked about a signal unlike its training data, says so; never a silent
"healthy"."""

import json
import math

import numpy as np
import pytest
import torch

from gearsim import ParameterError
from train.integrity import (FAR_OUTSIDE, TrainingDiverged, check_finite_outputs,
                             check_inputs, check_training_step, check_weights,
                             json_text, tensors_digest, verify_checkpoint, window_scales)


def small_checkpoint():
    torch.manual_seed(0)
    model = torch.nn.Linear(4, 3)
    return {"model_state": model.state_dict(), "mean": [0.1], "std": [2.0],
            "window_scale_range": [[1.0, 3.0]], "channel_names": ["housing_acceleration"]}


# ---------------------------------------------------------------- checkpoints' tensors
def test_the_digest_covers_every_tensor_byte():
    ck = small_checkpoint()
    digest = tensors_digest(ck)
    assert digest == tensors_digest(small_checkpoint())  # deterministic
    for change in ("weight", "bias", "mean", "range"):
        other = small_checkpoint()
        if change in ("weight", "bias"):
            t = other["model_state"][change]
            flat = t.view(-1)
            flat[0] = torch.nextafter(flat[0], torch.tensor(math.inf))  # one ulp
        elif change == "mean":
            other["mean"] = [0.1 + 1e-12]
        else:
            other["window_scale_range"] = [[1.0, 3.0000001]]
        assert tensors_digest(other) != digest, change


def test_a_damaged_or_poisoned_checkpoint_is_refused():
    ck = small_checkpoint()
    ck["tensors_sha256"] = tensors_digest(ck)
    verify_checkpoint(ck, "ok.pt")
    ck["model_state"]["weight"][0, 0] += 1.0  # a changed byte: the digest no longer holds
    with pytest.raises(ParameterError, match="damaged: its tensors do not match"):
        verify_checkpoint(ck, "x.pt")
    ck = small_checkpoint()
    ck["model_state"]["bias"][1] = float("nan")  # NaN, digest recomputed: still refused
    ck["tensors_sha256"] = tensors_digest(ck)
    with pytest.raises(ParameterError, match=r"not finite \(model_state.bias\).*refused"):
        verify_checkpoint(ck, "x.pt")
    ck = small_checkpoint()  # a checkpoint from before the digest: checked for finite values
    ck["std"] = [float("inf")]
    with pytest.raises(ParameterError, match=r"not finite \(std\[0\]\)"):
        verify_checkpoint(ck, "old.pt")


# ------------------------------------------------------------------- training divergence
def test_a_non_finite_loss_or_gradient_stops_training():
    model = torch.nn.Linear(3, 2)
    x = torch.ones(4, 3)
    loss = model(x).sum()
    loss.backward()
    assert check_training_step(loss, model, 0, 0, 1e-3) == pytest.approx(loss.item())
    model.zero_grad()
    loss = (model(x) * float("inf")).sum()
    loss.backward()
    with pytest.raises(TrainingDiverged, match=r"epoch 2, batch 5: the loss is (inf|nan).*"
                                               r"optim.lr=1e\+11 now: a tenth of it"):
        check_training_step(loss, model, 2, 5, 1e11)
    model.zero_grad()
    loss = model(torch.full((4, 3), 1e38)).sum() * 0 + 1.0  # finite loss, infinite gradient
    (model(torch.full((4, 3), 1e38)) * 1e38).sum().backward()
    with pytest.raises(TrainingDiverged, match="the gradients' norm is"):
        check_training_step(loss, model, 0, 1, 1.0)
    with torch.no_grad():
        model.weight[0, 0] = float("nan")
    with pytest.raises(TrainingDiverged, match=r"the weights weight are not finite"):
        check_weights(model, 3, 1e12)


# ------------------------------------------------------------------------------ outputs
def test_non_finite_outputs_are_refused():
    check_finite_outputs({"fault_type": torch.zeros(3, 4)}, "here")
    out = torch.zeros(3, 4)
    out[2, 1] = float("nan")
    with pytest.raises(ParameterError, match=r"fault_type outputs are not finite for 1 of 3 "
                                             r"windows \(e.g. window 12\).*refusing"):
        check_finite_outputs({"fault_type": out}, "here", first_window=10)


def test_json_never_holds_nan():
    text = json_text({"a": float("nan"), "b": [np.float32(np.inf), 1.5], "c": np.int64(3)})
    assert json.loads(text) == {"a": None, "b": [None, 1.5], "c": 3}
    assert "NaN" not in text and "Infinity" not in text


# ------------------------------------------------------------------- inputs out of range
def test_signals_unlike_the_training_data_are_warned_of_or_refused():
    ck = small_checkpoint()  # trained on windows of standard deviation 1 to 3
    rng = np.random.default_rng(0)
    inside = rng.standard_normal((5, 1, 512)) * 2.0
    assert check_inputs(window_scales(inside), ck, "rec") == []
    warned = check_inputs(window_scales(inside * 10), ck, "rec")
    assert len(warned) == 1 and "(5 of 5 windows outside it)" in warned[0]
    assert "extrapolation" in warned[0]
    tail = inside.copy()  # one window beyond the range, the typical one inside: no warning
    tail[0] *= 10
    assert check_inputs(window_scales(tail), ck, "rec") == []
    for factor in (1e38, 1e-38, FAR_OUTSIDE * 10):
        with pytest.raises(ParameterError, match="times beyond what the model was trained "
                                                 "on.*refusing"):
            check_inputs(window_scales(inside * factor), ck, "rec")
    constant = np.ones((2, 1, 512))
    with pytest.raises(ParameterError, match="constant over window 0"):
        check_inputs(window_scales(constant), ck, "rec")
    assert check_inputs(window_scales(inside * 1e38), {}, "rec") == []  # no range stored
    ck["window_mean_range"] = [[-0.5, 0.5]]  # the training windows' means
    means = inside.mean(axis=2)
    assert check_inputs(window_scales(inside), ck, "rec", means=means) == []
    assert check_inputs(window_scales(inside), ck, "rec", means=means + 3.0) == []  # < 3.5
    warned = check_inputs(window_scales(inside), ck, "rec", means=means + 10.0)
    assert len(warned) == 1 and "an offset the model never saw" in warned[0]
    with pytest.raises(ParameterError, match="whose mean lies .* refusing to classify"):
        check_inputs(window_scales(inside), ck, "rec", means=means + 1e6)


# ------------------------------------------------------- the training, evaluation, prediction
def _poisoned(trained, tmp_path, edit, name="poisoned.pt", redigest=True):
    """A copy of the checkpoint ``trained`` with ``edit(ck)`` applied (and its digest
    recomputed, as a writer that does not check would)."""
    ck = torch.load(trained, weights_only=True)
    edit(ck)
    if redigest:
        ck["tensors_sha256"] = tensors_digest(ck)
    torch.save(ck, tmp_path / name)
    return tmp_path / name


def test_a_diverging_training_stops_and_writes_no_checkpoint(dataset, tmp_path):
    from _training import train_cfg
    from train.loop import run
    out = tmp_path / "run"
    with pytest.raises(TrainingDiverged, match=r"training diverged at epoch 0, batch \d+: .*"
                                               r"optim.lr=1e\+12 now.*trainer.resume=false"):
        run(train_cfg(dataset, out, "optim.lr=1e12"))
    assert not (out / "best.pt").exists() and not (out / "last.pt").exists()


def test_no_checkpoint_with_non_finite_tensors_is_written(tmp_path):
    from train.checkpoint import save_checkpoint
    state = {"w": torch.tensor([1.0, float("nan")])}
    with pytest.raises(TrainingDiverged, match="model_state hold values that are not finite"):
        save_checkpoint({"model_state": state, "epoch": 0}, tmp_path / "x.pt")
    assert list(tmp_path.iterdir()) == []


def test_a_poisoned_checkpoint_is_refused_by_evaluate_predict_and_resume(trained, dataset,
                                                                         tmp_path):
    from _training import recording, train_cfg
    from train.loop import run
    from train.metrics import evaluate
    from train.predict import predict_recording

    def one_nan(ck):
        key = next(k for k, v in ck["model_state"].items() if v.is_floating_point())
        ck["model_state"][key].view(-1)[0] = float("nan")
    stale = _poisoned(trained, tmp_path, one_nan, "stale.pt", redigest=False)
    nan = _poisoned(trained, tmp_path, one_nan, "nan.pt")
    rec = recording(tmp_path, dataset, "npy")
    for path, words in ((stale, "damaged: its tensors do not match their SHA-256"),
                        (nan, "hold values that are not finite")):
        with pytest.raises(ParameterError, match=words):
            evaluate(path, dataset, "test")
        with pytest.raises(ParameterError, match=words):
            predict_recording(path, rec, 20000.0)
    out = tmp_path / "run"  # a last.pt poisoned: the resume refuses it too
    run(train_cfg(dataset, out, "trainer.max_epochs=1"))
    _poisoned(out / "last.pt", out, one_nan, "last.pt")
    with pytest.raises(ParameterError, match="last.pt: 1 tensor.* not finite"):
        run(train_cfg(dataset, out, "trainer.max_epochs=2"))


def test_non_finite_outputs_of_finite_weights_are_refused(trained, dataset, tmp_path):
    from _training import recording
    from train.metrics import evaluate
    from train.predict import predict_recording

    def overflow(ck):  # finite (3e38 < 3.4e38), but the heads' sums overflow float32
        heads = [v for key, v in ck["model_state"].items()
                 if key.startswith("heads") and v.is_floating_point()]
        assert heads
        for v in heads:
            v.fill_(3e38)
    path = _poisoned(trained, tmp_path, overflow)
    with pytest.raises(ParameterError, match=r"outputs are not finite for \d+ of \d+ "
                                             r"windows.*refusing to classify"):
        evaluate(path, dataset, "test")
    with pytest.raises(ParameterError, match="outputs are not finite"):
        predict_recording(path, recording(tmp_path, dataset, "npy"), 20000.0)


def test_predict_says_when_a_recording_is_unlike_the_training_data(trained, dataset,
                                                                   tmp_path):
    from _training import recording
    from train.predict import predict_recording
    good = recording(tmp_path, dataset, "npy")
    x = np.load(good)
    assert predict_recording(trained, good, 20000.0)["warnings"] == []
    np.save(tmp_path / "loud.npy", x * 30)  # outside the range: classified, with a warning
    r = predict_recording(trained, tmp_path / "loud.npy", 20000.0)
    assert any("outside the training windows' range" in w for w in r["warnings"]), r["warnings"]
    np.save(tmp_path / "offset.npy", x + 1e7 * x.std())  # a sensor's bias: refused
    with pytest.raises(ParameterError, match="whose mean lies"):
        predict_recording(trained, tmp_path / "offset.npy", 20000.0)
    for factor in (1e6, 1e-8, 1e38):  # a wrong unit or a broken sensor: refused
        np.save(tmp_path / "far.npy", x * factor)
        with pytest.raises(ParameterError, match="times beyond what the model was trained on|"
                                                 "overflow the model's float32 input"):
            predict_recording(trained, tmp_path / "far.npy", 20000.0)
    with pytest.raises(ParameterError, match=r"sample_rate must be 20000 Hz.*got 10000 Hz"):
        predict_recording(trained, good, 10000.0)  # a rate the model never saw


def test_predict_takes_a_wav_files_rate(trained, dataset, tmp_path):
    from _training import recording
    from train.predict import predict_recording
    wav = recording(tmp_path, dataset, "wav")  # written at 20 kHz
    assert predict_recording(trained, wav)["sample_rate"] == 20000.0
    with pytest.raises(ParameterError, match=r"give its sample rate \(sample_rate=HZ\); only "
                                             r"a WAV file carries its own"):
        predict_recording(trained, recording(tmp_path, dataset, "npy"))
    from scipy.io import wavfile
    wavfile.write(tmp_path / "slow.wav", 10000, np.load(tmp_path / "rec.npy").astype(np.float32))
    with pytest.raises(ParameterError, match=r"got 10000 Hz \(the rate in the header of"):
        predict_recording(trained, tmp_path / "slow.wav")


def test_the_predict_command_without_a_sample_rate(trained, dataset, tmp_path):
    import subprocess
    import sys
    from _training import ROOT, recording
    npy, wav = recording(tmp_path, dataset, "npy"), recording(tmp_path, dataset, "wav")
    proc = subprocess.run([sys.executable, "-m", "train.predict", f"checkpoint={trained}",
                           f"input={npy}"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert "give its sample rate (sample_rate=HZ)" in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "train.predict", f"checkpoint={trained}",
                           f"input={wav}"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    json.loads(proc.stdout.splitlines()[-1])  # strict JSON (no NaN)


def test_a_model_that_cannot_take_the_windows_is_a_clear_error(tmp_path):
    from _datasets import TINY_TRAINING, compose_datagen
    from _training import train_cfg
    from datagen.generate import run as generate
    from train.loop import run
    short = tmp_path / "short.h5"  # 64-sample windows: datagen allows them
    generate(compose_datagen(short, *[o for o in TINY_TRAINING if "window_samples" not in o],
                             "window_samples=64"))
    with pytest.raises(ParameterError, match=r"model train.models.wdcnn.WDCNN cannot take the "
                                             r"windows of .*short.h5 \(64 samples x 1 "
                                             r"channels\): .*longer windows"):
        run(train_cfg(short, tmp_path / "run", "model=cnn1d"))
    assert not (tmp_path / "run").exists()


def test_training_on_a_full_or_read_only_disk(dataset, tmp_path, monkeypatch):
    from _faults import fill_disk, read_only_folder
    from _training import train_cfg
    from gearsim._io import WriteError
    from train.loop import run
    fill_disk(monkeypatch, budget=0, match="last.pt")
    out = tmp_path / "run"
    with pytest.raises(WriteError, match=r"cannot write the checkpoint \(.*last.pt: No space "
                                         r"left on device"):
        run(train_cfg(dataset, out, "trainer.max_epochs=1"))
    assert sorted(p.name for p in out.iterdir()) == [".gearsim-written", "best.pt"]
    monkeypatch.undo()
    with read_only_folder(tmp_path / "ro") as ro:
        with pytest.raises(WriteError, match="best.pt: (Read-only file system|Permission)"):
            run(train_cfg(dataset, ro, "trainer.max_epochs=1"))
        assert list(ro.iterdir()) == []


def test_evaluate_and_predict_into_read_only_folders(trained, dataset, tmp_path):
    from _faults import read_only_folder
    from _training import recording
    from gearsim._io import WriteError
    from train.metrics import evaluate
    from train.predict import predict_recording, write_predictions
    r = predict_recording(trained, recording(tmp_path, dataset, "npy"), 20000.0)
    with read_only_folder(tmp_path / "ro") as ro:
        with pytest.raises(WriteError, match="(Read-only file system|Permission denied)"):
            evaluate(trained, dataset, "test", out_dir=ro)
        with pytest.raises(WriteError, match="(Read-only file system|Permission denied)"):
            evaluate(trained, dataset, "test", out_dir=ro / "sub")
        with pytest.raises(WriteError, match="(Read-only file system|Permission denied)"):
            write_predictions(r, ro / "p.csv")
        assert list(ro.iterdir()) == []


_TRAIN_ON_A_FULL_TMPFS = """
import sys
sys.path.insert(0, "tests")
from _training import train_cfg
from gearsim import ParameterError
from train.loop import run
try:
    run(train_cfg(sys.argv[1], sys.argv[2], "trainer.max_epochs=1"))
except ParameterError as exc:
    print(f"error: {exc}", file=sys.stderr)
    sys.exit(2)
"""


def test_training_on_a_real_full_tmpfs(dataset, tmp_path):
    import subprocess
    import sys
    from _faults import mounted_tmpfs
    from _training import ROOT
    with mounted_tmpfs(tmp_path / "disk", "200k") as disk:  # best.pt (120 kB) fits, last.pt not
        proc = subprocess.run([sys.executable, "-c", _TRAIN_ON_A_FULL_TMPFS, str(dataset),
                               str(disk / "run")], capture_output=True, text=True, cwd=ROOT,
                              timeout=300)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr[-3000:]
        assert "No space left on device" in proc.stderr
        assert not [p for p in (disk / "run").iterdir() if ".tmp" in p.name]


@pytest.mark.parametrize("name, content", [
    ("report.md", b"my notes on the rig"),
    ("best.pt", b"not a checkpoint"),
    ("confusion_d_test.png", b"\x89PNG\r\n\x1a\n a photo of the rig"),
    ("metrics.json", b'{"mine": 1}')])
def test_training_never_replaces_a_users_file_in_its_output_dir(dataset, tmp_path, name,
                                                                content):
    from _training import train_cfg
    from train.loop import run
    out = tmp_path / "run"
    out.mkdir()
    (out / name).write_bytes(content)
    with pytest.raises(ParameterError, match=f"output_dir: .*{name} exists and was not "
                                             "written by gearsim.*left as it is"):
        run(train_cfg(dataset, out, "trainer.max_epochs=1", "trainer.resume=false"))
    assert (out / name).read_bytes() == content
    assert sorted(p.name for p in out.iterdir()) == [name]


def test_a_runs_own_outputs_are_replaced_by_the_next_run(dataset, tmp_path):
    from _training import train_cfg
    from train.loop import run
    out = tmp_path / "run"
    run(train_cfg(dataset, out, "trainer.max_epochs=1"))
    (out / ".gearsim-written").unlink()  # as written before the list: recognised by content
    run(train_cfg(dataset, out, "trainer.max_epochs=1", "trainer.resume=false"))
    (out / "report.md").write_text("# Training report\nedited by hand")  # still the report
    run(train_cfg(dataset, out, "trainer.max_epochs=1", "trainer.resume=false"))
    assert (out / "report.md").read_text().startswith("# Training report\n\nModel")
