"""Checkpoints (train/checkpoint.py): loaded safely, refused when foreign, crafted or of a
dropped option, written whole or not at all, and resumed to what the uninterrupted run gives."""

import numpy as np
import pytest
import torch

from gearsim import ParameterError
from train.checkpoint import load_checkpoint
from train.loop import run

from _training import train_cfg, weights


def test_checkpoint_of_another_model_or_a_foreign_file_is_refused(dataset, tmp_path):
    run(train_cfg(dataset, tmp_path / "a", "trainer.max_epochs=1"))
    ck = torch.load(tmp_path / "a" / "best.pt", weights_only=True)
    ck["config"] = ck["config"].replace("train.models.wdcnn.WDCNN", "train.models.resnet.ResNet1D")
    torch.save(ck, tmp_path / "bad.pt")
    with pytest.raises(ParameterError, match="does not match model"):
        load_checkpoint(tmp_path / "bad.pt")
    torch.save({"weights": torch.zeros(3)}, tmp_path / "foreign.pt")
    with pytest.raises(ParameterError, match="not a gearsim-checkpoint"):
        load_checkpoint(tmp_path / "foreign.pt")
    (tmp_path / "junk.pt").write_bytes(b"\x00" * 100)
    with pytest.raises(ParameterError, match="cannot be loaded safely"):
        load_checkpoint(tmp_path / "junk.pt")
    good = torch.load(tmp_path / "a" / "best.pt", weights_only=True)
    old = dict(good, schema_version=good["schema_version"] - 1)
    torch.save(old, tmp_path / "old.pt")
    with pytest.raises(ParameterError, match="trained on dataset schema"):
        load_checkpoint(tmp_path / "old.pt")


def test_a_checkpoints_config_cannot_make_hydra_call_a_function(dataset, tmp_path, capsys):
    # weights_only=True guards the pickle; the stored config is YAML that Hydra instantiates,
    # and a nested _target_ is built before the model: it must name one of the models
    import re

    import yaml
    run(train_cfg(dataset, tmp_path / "a", "trainer.max_epochs=1"))
    good = torch.load(tmp_path / "a" / "best.pt", weights_only=True)
    from train.models import WDCNN
    assert isinstance(load_checkpoint(tmp_path / "a" / "best.pt")[0], WDCNN)   # it loads
    marker = "a crafted checkpoint ran this"

    def crafted(edit, name):
        cfg = yaml.safe_load(good["config"])
        edit(cfg["model"])
        torch.save(dict(good, config=yaml.safe_dump(cfg)), tmp_path / name)
        return tmp_path / name

    cases = [
        (lambda m: m.update(width={"_target_": "builtins.print", "_args_": [marker]}),
         "model.width._target_ is 'builtins.print'"),
        (lambda m: m.update(_target_="os.system"), "model._target_ is 'os.system'"),
        (lambda m: m.update(_args_=[marker]), "model._args_ is not a model parameter"),
        # an interpolation that decodes into a node: a resolver call, refused before any
        # resolution (so is ${oc.env:HOME}, which reads this machine's environment)
        (lambda m: m.update(width="${oc.decode:'{_target_: builtins.print, _args_: [x]}'}"),
         "model.width is \"${oc.decode:"),
        (lambda m: m.update(width="${oc.env:HOME}"),
         "model.width is '${oc.env:HOME}', a resolver call, not a value; a checkpoint's "
         "model parameters are plain data"),
        # an escaped one, which the first resolution turns into an interpolation that
        # instantiate would resolve again
        (lambda m: m.update(width="\\${oc.create:{_target_: builtins.print, _args_: [x]}}"),
         "model.width is an interpolation after its config was resolved"),
        (lambda m: m.update(_target_=["train.models.wdcnn.WDCNN"]), "model._target_ is ['train"),
    ]
    for i, (edit, words) in enumerate(cases):
        with pytest.raises(ParameterError, match=re.escape(words)):
            load_checkpoint(crafted(edit, f"crafted{i}.pt"))
    # the arguments merged into the config beside it: the heads and the channels
    node = {"_target_": "builtins.print", "_args_": [marker]}
    for i, change in enumerate(({"classes": dict(good["classes"], fault_type=node)},
                                {"classes": dict(good["classes"], extra=3)},
                                {"in_channels": node}, {"in_channels": "1"})):
        torch.save(dict(good, **change), tmp_path / f"heads{i}.pt")
        with pytest.raises(ParameterError, match="are not those of this code's schema"):
            load_checkpoint(tmp_path / f"heads{i}.pt")
    assert marker not in capsys.readouterr().out
    with pytest.raises(ParameterError, match="no readable model config"):
        load_checkpoint(crafted(lambda m: m.clear() or m.update(a="${missing}"), "res.pt"))


def test_a_stored_config_with_a_dropped_option_reads_only_where_it_was_off(trained, tmp_path):
    # the displacement residual and the centred views were tried and removed: a checkpoint
    # whose config holds them off (and the centred views' settings, which did nothing then)
    # loads and resumes as without them; one that used them is refused, naming the option
    import yaml

    from train.checkpoint import _comparable_model, _current_model_config
    good = torch.load(trained, weights_only=True)
    cfg = yaml.safe_load(good["config"])
    off = {"displacement_residual": False, "centred_view_meshes": None,
           "centred_view_width": 32, "centred_view_features": 128}
    cfg["model"].update(off)
    torch.save(dict(good, config=yaml.safe_dump(cfg)), tmp_path / "off.pt")
    model, _ = load_checkpoint(tmp_path / "off.pt")
    reference, _ = load_checkpoint(trained)
    assert all(torch.equal(a, b) for a, b in zip(model.state_dict().values(),
                                                  reference.state_dict().values()))
    plain = yaml.safe_load(good["config"])["model"]
    assert _comparable_model(_current_model_config(cfg["model"], "x")) == _comparable_model(plain)
    for key, used in (("displacement_residual", True), ("centred_view_meshes", 6)):
        cfg["model"] = dict(plain, **{key: used})
        torch.save(dict(good, config=yaml.safe_dump(cfg)), tmp_path / f"{key}.pt")
        with pytest.raises(ParameterError, match=f"model.{key}={used}, an option this code no "
                                                 "longer has"):
            load_checkpoint(tmp_path / f"{key}.pt")


def test_resume_reads_configs_from_before_the_evaluation_turns_and_padding():
    # the model config of a last.pt written before model.eval_turns and model.inner.padding
    # existed compares equal to one with those keys at their old values; eval_turns may change
    # on resume, a padding other than the old one not
    from train.checkpoint import _comparable_model
    before = {"_target_": "train.models.synchronous.SynchronousAverages", "random_turn": True,
              "inner": {"_target_": "train.models.wdcnn.WDCNN", "width": 32}}
    now = {**before, "eval_turns": 8, "inner": {**before["inner"], "padding": "zeros"}}
    assert _comparable_model(now) == _comparable_model(before)
    assert _comparable_model({**now, "eval_turns": 1}) == _comparable_model(before)
    circular = {**now, "inner": {**now["inner"], "padding": "circular"}}
    assert _comparable_model(circular) != _comparable_model(before)
    assert _comparable_model({**now, "random_turn": False}) != _comparable_model(before)


def test_a_checkpoint_is_written_whole_or_not_at_all(tmp_path, monkeypatch, dataset):
    # a save cut short (a walltime kill, a requeue's signal) left half a last.pt that no
    # resume could read; now the previous checkpoint stays, and a file that cannot be read is
    # a clear error
    from train.checkpoint import save_checkpoint
    path = tmp_path / "last.pt"
    save_checkpoint({"epoch": 1}, path)

    def read(p):  # the checkpoint without the digest of its tensors (train.integrity)
        ck = torch.load(p, weights_only=True)
        assert len(ck.pop("tensors_sha256")) == 64
        return ck
    assert read(path) == {"epoch": 1}

    def cut_short(obj, fh):
        fh.write(b"PK\x03\x04 half")
        raise KeyboardInterrupt

    monkeypatch.setattr(torch, "save", cut_short)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint({"epoch": 2}, path)
    monkeypatch.undo()
    assert read(path) == {"epoch": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == [".gearsim-written", "last.pt"]
    out = tmp_path / "run"
    out.mkdir()
    (out / "last.pt").write_bytes(b"PK\x03\x04 not a whole zip archive")
    with pytest.raises(ParameterError, match=r"last.pt cannot be read .* remove it"):
        run(train_cfg(dataset, out, "trainer.max_epochs=1"))
    # a file of the legacy (non-zip) pickle format, and a pickle weights_only refuses
    import pickle
    (out / "last.pt").write_bytes(b"\x00" * 64)
    with pytest.raises(ParameterError, match=r"last.pt cannot be read"):
        run(train_cfg(dataset, out, "trainer.max_epochs=1"))
    with open(out / "last.pt", "wb") as fh:
        torch.save({"f": pickle.loads}, fh)      # a function: refused by weights_only
    with pytest.raises(ParameterError, match=r"last.pt cannot be read"):
        run(train_cfg(dataset, out, "trainer.max_epochs=1"))
    torch.save([1, 2, 3], out / "last.pt")       # loads, but is no checkpoint
    with pytest.raises(ParameterError, match=r"last.pt is not a gearsim-checkpoint-1 checkpoint"):
        run(train_cfg(dataset, out, "trainer.max_epochs=1"))


def test_the_checkpoints_speed_range_is_that_of_its_training_windows(trained, dataset):
    # python -m train.predict warns of a speed outside the training range: the training
    # split's, not the whole file's (the validation and test instances reach further here)
    import h5py
    with h5py.File(dataset) as f:
        split, ids = f["labels/split"][()], f["labels/instance_id"][()]
        speeds = f["instances/speed_rpm"][()]
    training = speeds[np.unique(ids[split == 0])]
    assert load_checkpoint(trained)[1]["speed_range_rpm"] == [float(training.min()),
                                                              float(training.max())]
    assert [training.min(), training.max()] != [speeds.min(), speeds.max()]


@pytest.mark.slow
def test_a_resumed_run_is_the_uninterrupted_run(dataset, tmp_path):
    # dropout draws from torch's generator: seeded per epoch from (seed, epoch, rank), so that
    # epochs 1 and 2 after a resume draw what they drew in one go
    straight = run(train_cfg(dataset, tmp_path / "a", "trainer.max_epochs=3",
                             "trainer.patience=3"))
    run(train_cfg(dataset, tmp_path / "b", "trainer.max_epochs=1", "trainer.patience=3"))
    resumed = run(train_cfg(dataset, tmp_path / "b", "trainer.max_epochs=3",
                            "trainer.patience=3"))
    assert [h["loss"] for h in resumed["history"]] == [h["loss"] for h in straight["history"]]
    a, b = weights(tmp_path / "a" / "last.pt"), weights(tmp_path / "b" / "last.pt")
    assert all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.slow
def test_a_resume_on_other_data_is_refused(dataset, other_dataset, tmp_path):
    other = other_dataset
    run(train_cfg(dataset, tmp_path / "r", "trainer.max_epochs=1"))
    with pytest.raises(ParameterError, match=r"another training data \(data.path"):
        run(train_cfg(other, tmp_path / "r", "trainer.max_epochs=2"))
    # the same data under another name resumes
    import shutil
    shutil.copy(dataset, tmp_path / "copy.h5")
    m = run(train_cfg(tmp_path / "copy.h5", tmp_path / "r", "trainer.max_epochs=2"))
    assert [h["epoch"] for h in m["history"]] == [0, 1]


@pytest.mark.slow
def test_an_early_stopped_run_launched_again_trains_no_more(dataset, tmp_path):
    over = ("trainer.max_epochs=8", "trainer.patience=1", "optim.lr=0.05")
    first = run(train_cfg(dataset, tmp_path / "e", *over))
    assert len(first["history"]) < 8  # it stopped early (else this tests nothing)
    best = weights(tmp_path / "e" / "best.pt")
    again = run(train_cfg(dataset, tmp_path / "e", *over))
    assert again["history"] == first["history"] and again["best_epoch"] == first["best_epoch"]
    assert again["test"]["fault_type"] == first["test"]["fault_type"]
    now = weights(tmp_path / "e" / "best.pt")
    assert all(torch.equal(best[k], now[k]) for k in best)
    # a larger patience goes on from where it stopped
    more = run(train_cfg(dataset, tmp_path / "e", "trainer.max_epochs=8", "trainer.patience=8",
                         "optim.lr=0.05"))
    assert len(more["history"]) == 8


@pytest.mark.slow
def test_a_resume_takes_the_learning_rate_of_the_config(dataset, tmp_path):
    run(train_cfg(dataset, tmp_path / "l", "optim.lr=0.01", "trainer.max_epochs=1"))
    m = run(train_cfg(dataset, tmp_path / "l", "optim.lr=0.001", "optim.weight_decay=0.01",
                      "trainer.max_epochs=2"))
    assert [h["lr"] for h in m["history"]] == [0.01, 0.001]
    group = torch.load(tmp_path / "l" / "last.pt", weights_only=True)["optimizer_state"][
        "param_groups"][0]
    assert group["lr"] == 0.001 and group["weight_decay"] == 0.01
