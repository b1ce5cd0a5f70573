"""Training runs of ``python -m train`` (train/loop.py): the metrics, report and checkpoints a
run writes, determinism, the monitored tasks, the training subset, the schedules, the encoder
models on their datasets, the cached front end and the fault-size head."""

import json

import numpy as np
import pytest
import torch

from gearsim import ParameterError
from train.checkpoint import load_checkpoint
from train.loop import run
from train.metrics import evaluate

from _training import accuracy_is_the_confusion_trace, recording, train_cfg


def test_train_writes_metrics_report_and_safe_checkpoints(dataset, tmp_path):
    from train.baseline import run_baseline
    m = run(train_cfg(dataset, tmp_path / "a", "baseline=true"))
    n_test = int(np.asarray(m["test"]["fault_type"]["confusion"]).sum())
    # the baseline's accuracy on the test split counts whole windows of it; on its own
    # training windows the forest is nearly perfect (labels and features line up)
    assert m["baseline_fault_type_accuracy"]["test"] * n_test == pytest.approx(
        round(m["baseline_fault_type_accuracy"]["test"] * n_test), abs=1e-9)
    own = run_baseline(dataset, {"train": (dataset, "train")}, 0)
    assert own["fault_type_accuracy"]["train"] > 0.9 and own["severity_macro_f1"]["train"] > 0.9
    # the report's baseline figures are the forest's on the test split, trained as the run did
    test = run_baseline(dataset, {"test": (dataset, "test")}, 0)
    assert m["baseline_severity_macro_f1"]["test"] == test["severity_macro_f1"]["test"]
    assert m["baseline_fault_type_accuracy"]["test"] == test["fault_type_accuracy"]["test"]
    assert (tmp_path / "a" / "metrics.json").exists() and (tmp_path / "a" / "report.md").exists()
    saved = json.loads((tmp_path / "a" / "metrics.json").read_text())
    # the clean tiny set has no SNR column: no breakdown by SNR, but one by arrangement; the
    # calibration errors, whether it was read against references (not: none in the set) and
    # the share of windows out of the training data's ranges
    assert set(saved["test"]) == {"fault_type", "severity", "location", "by_arrangement",
                                  "calibration", "reference", "out_of_distribution"}
    assert saved["test"]["reference"] is False
    assert 0.0 <= saved["test"]["out_of_distribution"] <= 1.0
    for task in ("fault_type", "severity", "location"):
        accuracy_is_the_confusion_trace(m["test"][task])
    report = (tmp_path / "a" / "report.md").read_text()
    acc = m["test"]["fault_type"]["accuracy"]
    assert (f"| test: fault type accuracy >= 0.95 | {acc:.3f} | "
            f"{'yes' if acc >= 0.95 else '**no**'} |") in report
    # no extra_eval set of those stems
    assert "| rig_shifted: fault type accuracy >= 0.85 | not evaluated" in report
    assert "| rig_heldout + reference: fault type accuracy >= 0.95 | not evaluated" in report
    from train.report import fault_type_errors      # a target missed: where the errors lie
    assert fault_type_errors("test", m["test"]) in report
    ck = torch.load(tmp_path / "a" / "best.pt", weights_only=True)
    assert ck["format"].startswith("gearsim-checkpoint")
    model, _ = load_checkpoint(tmp_path / "a" / "best.pt")
    assert all(torch.equal(v, ck["model_state"][k]) for k, v in model.state_dict().items())
    again = evaluate(tmp_path / "a" / "best.pt", dataset, "test")
    assert again["fault_type"]["confusion"] == m["test"]["fault_type"]["confusion"]


@pytest.mark.slow
def test_training_is_deterministic_on_cpu(dataset, tmp_path):
    a = run(train_cfg(dataset, tmp_path / "a"))
    b = run(train_cfg(dataset, tmp_path / "b"))
    assert [h["loss"] for h in a["history"]] == [h["loss"] for h in b["history"]]


@pytest.mark.slow
def test_other_model_and_resume(dataset, tmp_path):
    run(train_cfg(dataset, tmp_path / "r", "model=resnet1d", "trainer.max_epochs=1"))
    m = run(train_cfg(dataset, tmp_path / "r", "model=resnet1d", "trainer.max_epochs=2"))
    assert [h["epoch"] for h in m["history"]] == [0, 1]  # epoch 0 came from the checkpoint
    with pytest.raises(ParameterError, match="another model.*trainer.resume=false"):
        run(train_cfg(dataset, tmp_path / "r", "model=resnet1d", "model.width=16",
                      "trainer.max_epochs=3"))
    s = run(train_cfg(dataset, tmp_path / "s", "model=spectrum_cnn", "trainer.max_epochs=1"))
    accuracy_is_the_confusion_trace(s["test"]["fault_type"])


@pytest.mark.slow
def test_the_checkpoint_follows_the_monitored_tasks(dataset, tmp_path):
    # trainer.monitor=[fault_type, severity]: the score is the mean of the two validation
    # macro-F1s, and best.pt is the epoch with the highest mean (not the highest fault type)
    m = run(train_cfg(dataset, tmp_path / "m", "trainer.max_epochs=4", "trainer.patience=4",
                      "trainer.monitor=[fault_type,severity]"))
    h = m["history"]
    for e in h:
        assert e["val_monitored"] == pytest.approx(
            0.5 * (e["val_fault_type_macro_f1"] + e["val_severity_macro_f1"]))
    scores = [e["val_monitored"] for e in h]
    assert m["best_epoch"] == h[int(np.argmax(scores))]["epoch"]
    assert torch.load(tmp_path / "m" / "best.pt", weights_only=True)["epoch"] == m["best_epoch"]
    assert "by the mean of the validation macro-F1s of fault_type and severity" in (
        tmp_path / "m" / "report.md").read_text()
    # seed 3: a run whose severity F1 peaks (epoch 1) before its fault-type F1 (epoch 3) on the
    # tiny dataset's 2 validation windows (with seed 0 the fault-type F1 stays 0 and both peak
    # at epoch 0: the choice would go untested)
    s = run(train_cfg(dataset, tmp_path / "s", "trainer.max_epochs=4", "trainer.patience=4",
                      "trainer.monitor=severity", "seed=3"))
    severity = [e["val_severity_macro_f1"] for e in s["history"]]
    fault_type = [e["val_fault_type_macro_f1"] for e in s["history"]]
    assert np.argmax(severity) != np.argmax(fault_type)  # else this would not test the choice
    assert s["best_epoch"] == s["history"][int(np.argmax(severity))]["epoch"]
    # the best score so far is of another metric: resuming under another monitor is refused
    with pytest.raises(ParameterError, match=r"another trainer.monitor.*"
                       r"trainer.monitor=\[fault_type,severity\] to resume"):
        run(train_cfg(dataset, tmp_path / "m", "trainer.max_epochs=5",
                      "trainer.monitor=fault_type"))
    # the same tasks in another order are the same mean: it resumes
    again = run(train_cfg(dataset, tmp_path / "m", "trainer.max_epochs=5", "trainer.patience=5",
                          "trainer.monitor=[severity,fault_type]"))
    assert [e["epoch"] for e in again["history"]] == [0, 1, 2, 3, 4]


def test_a_training_subset_for_learning_curves(dataset, tmp_path, monkeypatch):
    from train.data import channel_statistics, split_indices
    from train.datasets import _training_subset
    full = split_indices(dataset, "train")
    five = _training_subset(train_cfg(dataset, tmp_path / "x", "data.train_windows=5"), full)
    nine = _training_subset(train_cfg(dataset, tmp_path / "x", "data.train_windows=9"), full)
    other = _training_subset(train_cfg(dataset, tmp_path / "x", "data.train_windows=5",
                                       "seed=1"), full)
    assert five.size == 5 and np.all(np.diff(five) > 0) and set(five) <= set(full)
    assert set(five) <= set(nine)  # nested for one seed
    assert not np.array_equal(five, other)  # another seed, another subset
    assert np.array_equal(_training_subset(train_cfg(dataset, tmp_path / "x"), full), full)
    import train.baseline
    baseline_on = []

    def baseline(path, evals, seed, train_idx=None, workers=1):
        baseline_on.append(train_idx)
        return {"fault_type_accuracy": {name: 0.5 for name in evals},
                "severity_macro_f1": {name: 0.5 for name in evals}, "features": ["x"],
                "windows_without_averages": {}}

    monkeypatch.setattr(train.baseline, "run_baseline", baseline)
    m = run(train_cfg(dataset, tmp_path / "s", "data.train_windows=5", "trainer.max_epochs=1",
                      "baseline=true"))
    assert m["train_windows"] == 5 and np.array_equal(baseline_on[0], five)
    assert (f"random 5 of the training split's {full.size} windows"
            in (tmp_path / "s" / "report.md").read_text())
    ck = torch.load(tmp_path / "s" / "best.pt", weights_only=True)
    mean, std = channel_statistics(dataset, five)  # the statistics of the subset, not the split
    assert np.allclose(ck["mean"], mean) and np.allclose(ck["std"], std)
    assert not np.allclose(ck["mean"], channel_statistics(dataset, full)[0])
    # a resume on another subset would mix two training sets
    for other in ("data.train_windows=9", "seed=1"):  # another N, or another draw of it
        with pytest.raises(ParameterError, match=r"another training subset \(data.train_windows"):
            run(train_cfg(dataset, tmp_path / "s", "data.train_windows=5", "trainer.max_epochs=2",
                          other))
    with pytest.raises(ParameterError, match=f"data.train_windows must be at most the training "
                                             f"split's {full.size} windows"):
        run(train_cfg(dataset, tmp_path / "t", f"data.train_windows={full.size + 1}"))
    assert not (tmp_path / "t").exists()


@pytest.mark.slow
def test_cosine_schedule_and_its_resume(dataset, tmp_path):
    import math
    over = ("scheduler=cosine", "optim.lr=0.01", "scheduler.eta_min=0.001",
            "trainer.patience=10")
    m = run(train_cfg(dataset, tmp_path / "c", *over, "trainer.max_epochs=3"))
    cosine = [0.001 + 0.009 * (1 + math.cos(math.pi * e / 3)) / 2 for e in range(3)]
    assert [h["lr"] for h in m["history"]] == pytest.approx(cosine)
    # resumed to 5 epochs: epochs 3 and 4 on the 5-epoch schedule
    m = run(train_cfg(dataset, tmp_path / "c", *over, "trainer.max_epochs=5"))
    longer = [0.001 + 0.009 * (1 + math.cos(math.pi * e / 5)) / 2 for e in (3, 4)]
    assert [h["lr"] for h in m["history"]] == pytest.approx(cosine + longer)
    with pytest.raises(ParameterError, match="eta_min"):
        run(train_cfg(dataset, tmp_path / "bad", "scheduler=cosine", "scheduler.eta_min=1"))
    flat = run(train_cfg(dataset, tmp_path / "f", "optim.lr=0.01", "trainer.max_epochs=2"))
    assert [h["lr"] for h in flat["history"]] == [0.01, 0.01]


def test_an_empty_split_fails_before_any_epoch(tmp_path, trained):
    from _datasets import TINY_TRAINING, compose_datagen
    from datagen.generate import run as generate
    from datagen.schema import DatasetError
    path = tmp_path / "notest.h5"
    generate(compose_datagen(path, *[o for o in TINY_TRAINING if "split_fractions" not in o],
                             "split_fractions=[0.5,0.5,0.0]", "seed=5"))
    with pytest.raises(DatasetError, match="split 'test' is empty"):
        run(train_cfg(path, tmp_path / "out"))
    assert not (tmp_path / "out" / "last.pt").exists()   # refused before the first epoch
    with pytest.raises(DatasetError, match="split 'test' is empty"):
        evaluate(trained, path, "test")
    from train.data import split_indices
    val = evaluate(trained, path, "val")["fault_type"]["confusion"]
    assert sum(map(sum, val)) == split_indices(path, "val").size > 0   # the other splits score


def test_a_dataset_without_the_labels_a_task_needs_is_refused(dataset, trained, tmp_path):
    import shutil

    import h5py
    from datagen.schema import LIBVER, DatasetError, write_attributes_digest
    path = tmp_path / "nolabels.h5"
    shutil.copy(dataset, path)
    with h5py.File(path, "r+", libver=LIBVER) as f:
        del f["labels/severity"]
        write_attributes_digest(f)   # an edit signed: not damage, but a dataset short of labels
    with pytest.raises(DatasetError, match="missing dataset /labels/severity"):
        run(train_cfg(path, tmp_path / "out"))
    with pytest.raises(DatasetError, match="missing dataset /labels/severity"):
        evaluate(trained, path, "test")


def test_fault_sizes_as_a_regression_target(dataset, tmp_path):
    # the targets are the largest crack depth and spall sizes over each window's faults over
    # the scenario's largest; a model trained with the head estimates them in evaluation; a
    # loss weight that names no task is refused
    import json as json_

    import h5py

    from train.data import SIZE_TARGETS, fault_size_targets, split_indices
    idx = split_indices(dataset, "train")
    target, scales = fault_size_targets(dataset, idx)
    assert target.shape == (idx.size, len(SIZE_TARGETS)) and target.dtype == np.float32
    assert scales.tolist() == [2.5e-3, 3.0e-3, 0.5, 1.0e-3]  # conf/scenario/default.yaml
    with h5py.File(dataset) as f:
        ids = f["instances/instance_id"][()].tolist()
        faults = f["instances/faults"][()]
        window_ids = f["labels/instance_id"][()][idx]
        face = 0.025  # both members of seed_dynamics
    for j, inst in enumerate(window_ids):
        fl = json_.loads(faults[ids.index(int(inst))])
        cracks = [f["depth"] for f in fl if f["type"] == "crack"]
        spalls = [f for f in fl if f["type"] == "spall"]
        assert target[j, 0] == pytest.approx(max(cracks, default=0.0) / 2.5e-3, rel=1e-6)
        assert target[j, 1] == pytest.approx(max((f["length"] for f in spalls), default=0.0)
                                             / 3.0e-3, rel=1e-6)
        assert target[j, 2] == pytest.approx(max((f["width"] for f in spalls), default=0.0)
                                             / face / 0.5, rel=1e-6)
        assert target[j, 3] == pytest.approx(max((f["depth"] for f in spalls), default=0.0)
                                             / 1.0e-3, rel=1e-6)
    assert np.all((target >= 0) & (target <= 1)) and target.any()
    m = run(train_cfg(dataset, tmp_path / "z", "trainer.max_epochs=1",
                      "trainer.loss_weights.fault_size=10.0"))
    sizes = m["test"]["fault_size"]
    assert set(sizes) <= set(SIZE_TARGETS) and sizes
    for r in sizes.values():
        assert r["windows"] > 0 and r["mean"] > 0
    model, ck = load_checkpoint(tmp_path / "z" / "best.pt")
    assert ck["classes"]["fault_size"] == len(SIZE_TARGETS)
    assert list(ck["fault_size_scales"].values()) == scales.tolist()
    # the errors are those of the head's outputs times the checkpoint's scales, in metres
    from train.data import GearWindows
    test = split_indices(dataset, "test")
    windows = GearWindows(dataset, test, ck["mean"], ck["std"])
    with torch.no_grad():
        raw = model.eval()(torch.stack([windows[i][0] for i in range(len(test))]))["fault_size"]
    est = np.clip(raw.numpy(), 0.0, None) * scales
    true = fault_size_targets(dataset, test)[0] * scales
    cracked = true[:, 0] > 0
    assert sizes["crack_depth"]["mean_absolute_error"] == pytest.approx(
        np.mean(np.abs(est[cracked, 0] - true[cracked, 0])), rel=1e-5)
    from train.predict import predict_recording
    r = predict_recording(tmp_path / "z" / "best.pt", recording(tmp_path, dataset, "npy"),
                          20000.0)
    assert len(r["per_window"]["fault_size"]) == 3 and r["per_window"]["fault_type"]
    per_window = np.array([list(w.values()) for w in r["per_window"]["fault_size"]])
    np.testing.assert_allclose(per_window.mean(axis=0),
                               list(r["aggregate"]["fault_size"].values()))
    with h5py.File(dataset) as f:  # the recording is the first 3 windows of the dataset
        first = torch.from_numpy(((f["signals"][:3] - np.asarray(ck["mean"])[:, None])
                                  / np.asarray(ck["std"])[:, None]).astype(np.float32))
    with torch.no_grad():
        raw = model(first)["fault_size"].numpy()
    np.testing.assert_allclose(per_window, np.clip(raw, 0.0, None) * scales, rtol=1e-5,
                               atol=1e-12)
    assert "Fault sizes estimated" in (tmp_path / "z" / "report.md").read_text()
    with pytest.raises(ParameterError, match="unknown task.*fault_typ"):
        run(train_cfg(dataset, tmp_path / "t", "+trainer.loss_weights.fault_typ=1.0"))
    # resuming the run without the head is refused before it fails in load_state_dict
    with pytest.raises(ParameterError, match="another heads"):
        run(train_cfg(dataset, tmp_path / "z", "trainer.max_epochs=2"))


def test_snr_augmentation_adds_noise_at_the_drawn_level(dataset, tmp_path):
    from train.data import GearWindows, channel_statistics, split_indices
    idx = split_indices(dataset, "train")
    mean, std = channel_statistics(dataset, idx)
    plain = GearWindows(dataset, idx, mean, std)
    for snr in (0.0, 20.0):
        aug = GearWindows(dataset, idx, mean, std, augment={"snr_db": [snr, snr]}, seed=3)
        ratios = []
        for i in range(4):
            x, y = plain[i][0].numpy(), aug[i][0].numpy()
            ratios.append(np.mean((y - x) ** 2) / np.mean(x ** 2))
        assert np.allclose(ratios, 10 ** (-snr / 10), rtol=0.1)
    with pytest.raises(ParameterError, match="snr_db"):
        run(train_cfg(dataset, tmp_path / "bad", "data.augment.snr_db=[20,10]"))


def test_order_spectrum_model_trains_on_an_encoder_dataset(tmp_path):
    from _datasets import TINY_TRAINING, compose_datagen
    from datagen.generate import run as generate
    data = tmp_path / "enc.h5"
    generate(compose_datagen(data, *TINY_TRAINING, "channels=[housing_acceleration,pinion_angle]"))
    with pytest.raises(ParameterError, match="data.augment.shift"):
        run(train_cfg(data, tmp_path / "bad", "model=order_spectrum_cnn"))
    with pytest.warns(UserWarning, match="covers only"):  # 1024 samples: < 1 revolution
        m = run(train_cfg(data, tmp_path / "o", "model=order_spectrum_cnn",
                          "data.augment.shift=0", "model.revolutions=1", "trainer.max_epochs=1"))
    accuracy_is_the_confusion_trace(m["test"]["fault_type"])
    ck = torch.load(tmp_path / "o" / "best.pt", weights_only=True)
    assert ck["mean"][1] == 0.0 and ck["std"][1] == 1.0  # the angle is not normalised
    again = evaluate(tmp_path / "o" / "best.pt", data, "test")
    assert again["fault_type"]["accuracy"] == m["test"]["fault_type"]["accuracy"]


def test_residual_and_synchronous_models_read_the_teeth_from_the_dataset(encoder_dataset,
                                                                          tmp_path):
    data = encoder_dataset
    m = run(train_cfg(data, tmp_path / "r", "model=order_residual_cnn", "data.augment.shift=0",
                      "trainer.max_epochs=1"))
    accuracy_is_the_confusion_trace(m["test"]["fault_type"])
    model, ck = load_checkpoint(tmp_path / "r" / "best.pt")
    assert model.mesh_teeth == 26 and "mesh_teeth: 26" in ck["config"]
    # a checkpoint of the models module whose order tracking was band-limited loads as the
    # same model; one from before, without model.interpolation, learnt on linear
    # interpolation, which is gone: refused
    old = ck["config"].replace("train.models.order_tracked.OrderTracked",
                               "train.models.OrderTracked")
    assert old.count("\n  lanczos_taps:") == 1
    torch.save(dict(ck, config=old.replace("\n  lanczos_taps:", "\n  interpolation: lanczos\n"
                                           "  lanczos_taps:")), tmp_path / "lanczos.pt")
    assert evaluate(tmp_path / "lanczos.pt", data, "test") == evaluate(tmp_path / "r" / "best.pt",
                                                                      data, "test")
    torch.save(dict(ck, config=old), tmp_path / "old.pt")
    with pytest.raises(ParameterError, match="interpolates linearly .*train the model anew"):
        load_checkpoint(tmp_path / "old.pt")
    with pytest.raises(ParameterError, match="pinion has 26 teeth"):
        run(train_cfg(data, tmp_path / "bad", "model=order_residual_cnn",
                      "data.augment.shift=0", "model.mesh_teeth=25"))
    with pytest.raises(ParameterError, match="multiple of mesh_teeth"):
        run(train_cfg(data, tmp_path / "bad2", "model=order_residual_cnn",
                      "data.augment.shift=0", "model.samples_per_rev=1024"))
    # ten pinion revolutions do not fit in 2.05: a clear error before any training
    with pytest.raises(ParameterError, match="pinion_revolutions=10.*holds only 1.9"):
        run(train_cfg(data, tmp_path / "bad3", "model=tsa_cnn", "data.augment.shift=0",
                      "model.averaging.pinion_revolutions=10",
                      "model.averaging.gear_revolutions=8"))
    # the default, auto: every whole revolution of each shaft in the slowest window (1.9
    # pinion revolutions, 1.9 x 26 / 31 = 1.6 of the gear), stored resolved in the checkpoint
    m = run(train_cfg(data, tmp_path / "s", "model=tsa_cnn", "data.augment.shift=0",
                      "trainer.max_epochs=1"))
    model, ck = load_checkpoint(tmp_path / "s" / "best.pt")
    assert (model.shafts.pinion_teeth, model.shafts.gear_teeth) == (26, 31)
    assert (model.shafts.pinion_revolutions, model.shafts.gear_revolutions) == (1, 1)
    assert "pinion_revolutions: 1" in ck["config"] and "gear_revolutions: 1" in ck["config"]
    again = evaluate(tmp_path / "s" / "best.pt", data, "test")
    assert again["fault_type"]["accuracy"] == m["test"]["fault_type"]["accuracy"]
    # a checkpoint written while the models were one module: its targets there, and the
    # synchronous-average model's parameters flat; it loads as the same model and resumes
    import yaml

    from train.checkpoint import _comparable_model, _current_model_config
    stored = yaml.safe_load(ck["config"])
    grouped = stored["model"]
    flat = {k: v for k, v in grouped.items() if k not in ("averaging", "residuals")}
    flat.update(grouped["averaging"])
    flat.update({(k if k == "line_clip" else f"{k}_residual"): v
                 for k, v in grouped["residuals"].items()})
    flat["_target_"] = "train.models.SynchronousAverages"
    flat["inner"] = dict(flat["inner"], _target_="train.models.WDCNN")
    torch.save(dict(ck, config=yaml.safe_dump(dict(stored, model=flat))), tmp_path / "flat.pt")
    old = evaluate(tmp_path / "flat.pt", data, "test")
    assert old == again
    assert _comparable_model(_current_model_config(flat, "flat.pt")) == _comparable_model(grouped)
    # max_*_revolutions=auto: the whole revolutions a window at the fastest speed spans (2.05
    # pinion revolutions at 1200 rpm, 1.7 of the gear)
    from datagen.schema import check_dataset
    from train.datasets import _resolve_revolutions, _resolve_teeth
    cfg = train_cfg(data, tmp_path / "x", "model=tsa_cnn",
                    "model.averaging.max_pinion_revolutions=auto",
                    "model.averaging.max_gear_revolutions=auto")
    _resolve_teeth(cfg, data)
    _resolve_revolutions(cfg, check_dataset(data), data)
    averaging = cfg.model.averaging
    assert (averaging.pinion_revolutions, averaging.max_pinion_revolutions) == (1, 2)
    assert (averaging.gear_revolutions, averaging.max_gear_revolutions) == (1, 1)
    # never fewer than a fixed count given (which _check_order_tracking then refuses)
    cfg = train_cfg(data, tmp_path / "y", "model=tsa_cnn", "model.averaging.pinion_revolutions=3",
                    "model.averaging.max_pinion_revolutions=auto")
    _resolve_teeth(cfg, data)
    _resolve_revolutions(cfg, check_dataset(data), data)
    assert cfg.model.averaging.max_pinion_revolutions == 3


def test_factorised_head_and_fault_sizes_train_on_cached_averages_and_reload(encoder_dataset,
                                                                             tmp_path):
    m = run(train_cfg(encoder_dataset, tmp_path / "f", "model=tsa_cnn", "data.augment.shift=0",
                      "trainer.max_epochs=1", "model.factorised_fault_type=true",
                      "trainer.loss_weights.fault_size=10.0"))
    model, ck = load_checkpoint(tmp_path / "f" / "best.pt")
    assert model.heads.factorised_fault_type and "factorised_fault_type: true" in ck["config"]
    assert model.heads.heads["fault_type"].out_features == 2
    assert model.heads.heads["fault_size"].out_features == 4
    again = evaluate(tmp_path / "f" / "best.pt", encoder_dataset, "test")
    assert again["fault_type"]["accuracy"] == m["test"]["fault_type"]["accuracy"]
    assert again["fault_size"] == m["test"]["fault_size"]


@pytest.mark.slow
def test_training_on_the_cached_front_end_is_deterministic(encoder_dataset, tmp_path):
    over = ("model=tsa_cnn", "data.augment.shift=0", "model.averaging.pinion_revolutions=1",
            "model.averaging.gear_revolutions=1", "trainer.max_epochs=2",
            "data.augment.snr_db=[0,20]")
    a = run(train_cfg(encoder_dataset, tmp_path / "a", *over))
    b = run(train_cfg(encoder_dataset, tmp_path / "b", *over))
    assert a["history"] == b["history"]
    assert a["test"]["fault_type"] == b["test"]["fault_type"]
    # the uncached path trains the same model on the raw windows
    c = run(train_cfg(encoder_dataset, tmp_path / "c", *over, "trainer.cache_front_end=false"))
    assert len(c["history"]) == 2 and c["history"] != a["history"]
    with pytest.raises(ParameterError, match="no cacheable front end"):
        run(train_cfg(encoder_dataset, tmp_path / "d", "model=cnn1d", "data.augment.shift=0",
                      "trainer.cache_front_end=true"))
    with pytest.raises(ParameterError, match="cache_front_end must be"):
        run(train_cfg(encoder_dataset, tmp_path / "e", *over, "trainer.cache_front_end=maybe"))
