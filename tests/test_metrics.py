"""Evaluation (train/metrics.py): ensembles, the breakdowns by SNR, arrangement and class, the
predictions CSV, the split a checkpoint is scored on, and what it refuses."""

import json

import numpy as np
import pytest
import torch

from gearsim import ParameterError
from train.checkpoint import load_checkpoint
from train.loop import run
from train.metrics import evaluate

from _training import ROOT, train_cfg


def test_an_ensemble_is_evaluated_on_its_mean_probabilities(trained, dataset, tmp_path):
    from sklearn.metrics import confusion_matrix

    from train.data import TASKS, GearWindows, _loader, split_indices
    from train.metrics import _predict

    run(train_cfg(dataset, tmp_path / "b", "trainer.max_epochs=1", "seed=1"))
    other = tmp_path / "b" / "best.pt"
    assert evaluate([trained, trained], dataset, "test") == evaluate(trained, dataset, "test")
    both = evaluate([trained, other], dataset, "test")
    assert both == evaluate([other, trained], dataset, "test")
    probs = []
    for c in (trained, other):
        model, ck = load_checkpoint(c)
        ds = GearWindows(dataset, split_indices(dataset, "test"), ck["mean"], ck["std"])
        # the members' calibrated probabilities (their temperatures from the validation split)
        _, p, truth = _predict(model, _loader(ds, 64, False, 0, 0), torch.device("cpu"),
                               ck["temperature"])
        probs.append(p)
    for t in TASKS:
        expected = np.argmax(probs[0][t] + probs[1][t], axis=1)
        labels = list(range(len(both[t]["confusion"])))
        assert both[t]["confusion"] == confusion_matrix(truth[t], expected, labels=labels).tolist()
    with pytest.raises(ParameterError, match="non-empty list"):
        evaluate([], dataset, "test")


def test_evaluation_breaks_the_accuracy_down_by_severity_and_snr(trained, dataset, tmp_path):
    # the clean tiny set has no noise: no breakdown; with SNRs written into a copy's instance
    # table, the bands (5 dB) hold every test window once and their window-weighted accuracy
    # is the overall one; a hand-made case gives its known rows
    import shutil

    import h5py

    from train.metrics import _by_snr
    assert "by_snr" not in evaluate(trained, dataset, "test")
    noisy = tmp_path / "noisy.h5"
    shutil.copy(dataset, noisy)
    with h5py.File(noisy, "r+") as f:
        n = f["instances/snr_db"].shape[0]
        f["instances/snr_db"][...] = np.linspace(3.0, 28.0, n)
    m = evaluate(trained, noisy, "test", out_dir=tmp_path / "ev")
    rows = m["by_snr"]["rows"]
    total = sum(r["windows"] for r in rows)
    assert total == sum(map(sum, m["fault_type"]["confusion"]))
    assert sum(r["fault_type_accuracy"] * r["windows"] for r in rows) / total == pytest.approx(
        m["fault_type"]["accuracy"])
    assert m["by_snr"]["band_edges_db"][0] == 0.0 and np.all(
        np.diff(m["by_snr"]["band_edges_db"]) == 5.0)
    assert (tmp_path / "ev" / "by_snr_noisy_test.png").exists()
    # the command line prints the task metrics, then the breakdown
    import subprocess
    import sys
    out = subprocess.run(
        [sys.executable, "-m", "train.evaluate", f"checkpoint={trained}", f"data.path={noisy}",
         "data.split=test", f"hydra.run.dir={tmp_path / 'h'}", f"out_dir={tmp_path / 'cli'}"],
        cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip().splitlines()
    printed = [json.loads(line) for line in out[-3:]]
    assert printed[0]["fault_type"]["accuracy"] == pytest.approx(m["fault_type"]["accuracy"])
    # before them, per class: precision, recall and the confusion matrix's row
    from train.evaluate import class_table
    table = class_table("fault_type", m["fault_type"]).splitlines()
    assert "\n".join(table) in "\n".join(out)
    for line, row, name in zip(table[1:], m["fault_type"]["confusion"],
                               ("healthy", "crack", "spall", "crack_spall")):
        assert line.split()[0] == name and [int(c) for c in line.split()[-4:]] == row
        if name in m["fault_type"]["recall"]:
            assert f"{m['fault_type']['recall'][name]:.3f}" in line
    assert printed[1]["by_snr"]["rows"] == rows
    # and with out_dir all of it in a file, with what it was measured on
    written = json.loads((tmp_path / "cli" / "metrics_noisy_test.json").read_text())
    assert written["by_snr"]["rows"] == rows
    assert written["fault_type"]["confusion"] == m["fault_type"]["confusion"]
    assert written["checkpoint"] == [str(trained)] and written["split"] == "test"
    assert printed[2]["by_arrangement"] == m["by_arrangement"]

    truth = {"fault_type": np.array([0, 1, 1, 2, 2, 3]), "severity": np.array([0, 1, 1, 1, 2, 2])}
    pred = {"fault_type": np.array([0, 0, 1, 2, 2, 0])}
    by = _by_snr(pred, truth, np.array([12.0, 11.0, 24.0, 13.0, 21.0, 22.0]))
    assert by["band_edges_db"] == [10.0, 15.0, 20.0, 25.0]
    got = {(r["severity"], r["snr_db"][0]): (r["windows"], r["fault_type_accuracy"],
                                             r["called_healthy"]) for r in by["rows"]}
    assert got == {("0", 10.0): (1, 1.0, 1.0), ("1", 10.0): (2, 0.5, 0.5),
                   ("1", 20.0): (1, 1.0, 0.0), ("2", 20.0): (2, 0.5, 0.5)}


def test_fault_arrangement_names_where_the_faults_sit():
    from train.metrics import fault_arrangement as where

    def f(member, tooth):
        return {"member": member, "tooth": tooth}
    assert where([], 26, 31) is None
    assert where([f("pinion", 4), f("pinion", 4)], 26, 31) == "one tooth"  # crack + spall
    assert where([f("gear", 7), f("gear", 8)], 26, 31) == "adjacent teeth"
    assert where([f("gear", 30), f("gear", 0)], 26, 31) == "adjacent teeth"  # round the gear
    assert where([f("gear", 30), f("gear", 0)], 26, 32) == "separate teeth"  # 30, 31, 0
    assert where([f("pinion", 3), f("pinion", 4), f("pinion", 6), f("pinion", 7)], 26, 31) \
        == "separate teeth"
    assert where([f("pinion", 25), f("pinion", 0), f("pinion", 1)], 26, 31) == "adjacent teeth"
    assert where([f("pinion", 3), f("gear", 3)], 26, 31) == "pinion and gear"


def test_evaluation_writes_every_windows_prediction_and_the_arrangement_breakdown(
        trained, dataset, tmp_path):
    # the CSV's (true, predicted) pairs are the confusion matrix, its probabilities sum to one
    # and its windows are the split's; the breakdown holds every faulty window once; a
    # hand-made case gives its known rows
    import csv

    from datagen.schema import CLASS_NAMES
    from train.data import split_indices
    from train.metrics import _by_arrangement
    m = evaluate(trained, dataset, "test", out_dir=tmp_path / "ev")
    with open(tmp_path / "ev" / "predictions_d_test.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["window"]) for r in rows] == split_indices(dataset, "test").tolist()
    names = CLASS_NAMES["fault_type"]
    confusion = np.zeros((len(names), len(names)), dtype=int)
    for r in rows:
        confusion[names.index(r["true_fault_type"]), names.index(r["predicted_fault_type"])] += 1
        p = [float(r[f"p_fault_type_{c}"]) for c in names]
        assert sum(p) == pytest.approx(1.0, abs=1e-5)
        assert names[int(np.argmax(p))] == r["predicted_fault_type"]
    assert confusion.tolist() == m["fault_type"]["confusion"]
    faulty = sum(r["true_fault_type"] != "healthy" for r in rows)
    assert sum(r["windows"] for r in m["by_arrangement"]["rows"]) == faulty

    truth = {"fault_type": np.array([0, 3, 3, 3, 3, 1])}
    pred = {"fault_type": np.array([0, 3, 2, 3, 1, 1])}
    arrangement = np.array(["", "one tooth", "one tooth", "pinion and gear", "pinion and gear",
                            "adjacent teeth"], dtype=object)
    by = {(r["fault_type"], r["arrangement"]): (r["windows"], r["fault_type_accuracy"],
                                                r["predicted"]["spall"], r["predicted"]["crack"])
          for r in _by_arrangement(pred, truth, arrangement)["rows"]}
    assert by == {("crack", "adjacent teeth"): (1, 1.0, 0, 1),
                  ("crack_spall", "one tooth"): (2, 0.5, 1, 0),
                  ("crack_spall", "pinion and gear"): (2, 0.5, 0, 1)}


def test_evaluate_refuses_a_dataset_or_checkpoint_that_does_not_fit(trained, dataset, tmp_path):
    import shutil

    import h5py
    from datagen.schema import DatasetError
    other = tmp_path / "rate.h5"
    shutil.copy(dataset, other)
    with h5py.File(other, "r+") as f:
        f.attrs["sample_rate"] = 40000.0
    with pytest.raises(DatasetError, match="attributes do not match their SHA-256 digest"):
        evaluate(trained, other, "test")  # an edit not signed reads as damage
    from datagen.schema import LIBVER, write_attributes_digest
    with h5py.File(other, "r+", libver=LIBVER) as f:
        write_attributes_digest(f)
    with pytest.raises(DatasetError, match="sampled at 40000 Hz, the checkpoint"):
        evaluate(trained, other, "test")
    codes = tmp_path / "codes.h5"
    shutil.copy(dataset, codes)
    with h5py.File(codes, "r+") as f:
        f["labels/fault_type"][0] = 9
    with pytest.raises(DatasetError, match="/labels/fault_type holds codes 0 to 9; the schema's "
                                           "are 0 to 3"):
        evaluate(trained, codes, "test")
    ck = torch.load(trained, weights_only=True)
    del ck["mean"]
    torch.save(ck, tmp_path / "nomean.pt")
    with pytest.raises(ParameterError, match="incomplete: no mean"):
        evaluate(tmp_path / "nomean.pt", dataset, "test")
    (tmp_path / "afile").write_text("")
    with pytest.raises(ParameterError, match="out_dir=.*afile is a file"):
        evaluate(trained, dataset, "test", out_dir=tmp_path / "afile")
    with pytest.raises(ParameterError, match="eval_turns: only the synchronous-average"):
        evaluate(trained, dataset, "test", eval_turns=4)  # trained is a cnn1d


def test_evaluate_scores_the_held_out_windows_of_the_training_data_by_default(
        dataset, other_dataset, tmp_path):
    import shutil
    from train.metrics import evaluation_split
    run(train_cfg(dataset, tmp_path / "a", "trainer.max_epochs=1"))
    ck = tmp_path / "a" / "best.pt"
    assert evaluation_split(ck, dataset) == "test"
    shutil.copy(dataset, tmp_path / "copy.h5")  # the same config_hash: the training data
    assert evaluation_split(ck, tmp_path / "copy.h5") == "test"
    from _datasets import TINY_TRAINING, compose_datagen
    from datagen.generate import run as generate
    generate(compose_datagen(tmp_path / "kin.h5", *TINY_TRAINING, "windows_per_instance=1"))
    with pytest.warns(UserWarning, match="generated with seed 0, like the training data"):
        assert evaluation_split(ck, tmp_path / "kin.h5") == "all"
    auto = evaluate(ck, dataset, "auto")
    assert auto["fault_type"]["confusion"] == evaluate(ck, dataset, "test")["fault_type"][
        "confusion"]
    with pytest.warns(UserWarning, match="trained or validated on"):
        evaluate(ck, dataset, "all")
    assert evaluation_split(ck, other_dataset) == "all"
    assert evaluation_split(ck, other_dataset, "val") == "val"


def test_macro_f1_counts_a_predicted_class_that_the_split_lacks():
    from train.metrics import _metrics
    truth = {t: np.zeros(4, dtype=int) for t in ("fault_type", "severity", "location")}
    pred = {t: np.array([0, 0, 0, 2]) for t in truth}  # class 2 predicted, never true
    m = _metrics(pred, truth)["fault_type"]
    names = m["precision"].keys()
    assert len(names) == 2 and m["precision"][list(names)[1]] == 0.0  # its precision shown
    assert m["macro_f1"] == pytest.approx((2 * 0.75 / 1.75 + 0.0) / 2)  # and its F1 of 0
    assert list(m["recall"]) == [list(names)[0]]  # recall only where there are windows
