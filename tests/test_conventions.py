"""What a user meets at the command line: the torque convention, default output folders under
outputs/, a word before a numba compile, the end of a training run, and no stray files."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

import gearsim
from gearsim.cli import build_parser, main


def test_simulate_torque_is_the_pinions(capsys):
    # the mean mesh force along the line of action carries the pinion torque: F = T_p / r_bp
    pair = gearsim.preset("seed_dynamics")  # 26 / 31 teeth: the two torques differ
    assert main(["simulate", "--preset", "seed_dynamics", "--torque", "20", "--duration",
                 "0.05", "--summary"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["mean_mesh_force_n"] == pytest.approx(20.0 / pair.pinion.base_radius, rel=0.01)


def test_simulate_default_load_is_30_nm_on_the_gear(capsys):
    pair = gearsim.preset("seed_dynamics")
    assert main(["simulate", "--preset", "seed_dynamics", "--duration", "0.05",
                 "--summary"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["mean_mesh_force_n"] == pytest.approx(30.0 / pair.gear.base_radius, rel=0.01)


def test_report_commands_write_under_outputs_by_default():
    p = build_parser()
    v = p.parse_args(["validate"])
    assert v.out.startswith("outputs/") and v.figures.startswith("outputs/")
    assert p.parse_args(["fem-check", "--report", "x/r.md"]).figures is None  # beside it


def test_a_numba_compile_is_announced_and_a_loaded_kernel_is_not(tmp_path, monkeypatch):
    pkg = tmp_path / "kpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "_toy_kernel.py").write_text(textwrap.dedent("""
        import numba as nb

        @nb.njit(cache=True)
        def _inner(x):
            return 2.0 * x

        @nb.njit(cache=True)
        def twice(x):
            return _inner(x)
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    import io

    from gearsim._compile import announce_compiles
    stream = io.StringIO()
    listener = announce_compiles("kpkg.", stream=stream)
    import kpkg._toy_kernel as k
    assert k.twice(1.5) == 3.0
    lines = stream.getvalue().splitlines()
    assert listener.announced == 1  # the callee's compilation is part of the caller's
    assert lines[0].startswith("compiling kpkg._toy_kernel.twice with numba")
    assert lines[1].startswith("compiled in ") and len(lines) == 2
    # another process finds both in the cache and compiles nothing
    code = ("import sys, io; sys.path.insert(0, sys.argv[1]); from gearsim._compile import "
            "announce_compiles; s = io.StringIO(); a = announce_compiles('kpkg.', stream=s); "
            "import kpkg._toy_kernel as k; assert k.twice(2.0) == 4.0; print(a.announced)")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True,
                         text=True, env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "0"


def test_train_output_dir_is_hydras_run_folder():
    from train.__main__ import _run_folder_follows_output_dir as follow
    assert follow(["data.path=d.h5", "output_dir=o/t"]) == ["data.path=d.h5", "output_dir=o/t",
                                                          "hydra.run.dir=o/t"]
    for argv in (["data.path=d.h5"], ["output_dir=o", "hydra.run.dir=h"],
                 ["-m", "output_dir=o", "seed=0,1"]):
        assert follow(argv) == argv


def test_train_ends_on_its_metrics_and_paths():
    from train.__main__ import summary_lines
    m = {"best_epoch": 3,
         "test": {"fault_type": {"accuracy": 0.8125}, "severity": {"macro_f1": 0.5}},
         "rig_shifted": {"fault_type": {"accuracy": 0.625}, "severity": {"macro_f1": 0.25}},
         "baseline_fault_type_accuracy": {"test": 0.5}, "baseline_severity_macro_f1":
         {"test": 0.375}}
    lines = summary_lines(m, "outputs/run").splitlines()
    assert lines == [
        "test: fault type accuracy 0.812, severity macro-F1 0.500 (feature baseline 0.500 "
        "and 0.375)",
        "rig_shifted: fault type accuracy 0.625, severity macro-F1 0.250",
        "outputs in outputs/run/: report outputs/run/report.md, metrics "
        "outputs/run/metrics.json, checkpoint outputs/run/best.pt"]


def test_datagen_writes_nothing_but_its_dataset(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run(
        [sys.executable, "-m", "datagen", "out=data/d.h5", "n_instances=2", "shard_size=2",
         "windows_per_instance=1", "window_samples=512", "record_duration=0.05",
         "transient=0.01", "domain=clean"],
        cwd=tmp_path, capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")) == [
        "data", "data/d.h5"]
    assert "instance" in out.stderr  # the tqdm bar
    assert out.stdout.startswith("wrote data/d.h5: 2 windows from 2 instances")


@pytest.mark.parametrize("name", ["datagen", "train", "evaluate", "predict"])
def test_hydra_writes_under_outputs_or_nowhere(name):
    from pathlib import Path

    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    import datagen.config
    import train.config
    datagen.config.register()
    train.config.register()
    conf = Path(__file__).resolve().parents[1] / "conf"
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        cfg = compose(config_name=name, return_hydra_config=True,
                      overrides=["checkpoint=x.pt", "data.path=x.h5"] if name == "evaluate"
                      else [])
    h = cfg.hydra
    run_dir = OmegaConf.to_container(h.run, resolve=False)["dir"]
    # no folder of Hydra's beside the code: its run folder is "." only where it writes nothing
    if run_dir == ".":
        assert h.output_subdir is None
        assert "file" not in (h.job_logging.get("handlers") or {})
    else:
        assert run_dir.startswith("outputs/")
    sweep = OmegaConf.to_container(h.sweep, resolve=False)["dir"]
    assert sweep.startswith("outputs/") or name in ("evaluate", "predict")


def test_a_training_epoch_shows_its_batches_and_learns(capsys):
    """The in-epoch progress bar reports every batch on stderr (rank 0), and the epoch's
    summed loss is what the model's cross-entropies add up to."""
    import torch

    from train.data import CLASS_COUNTS, TASKS
    from train.loop import _train_epoch

    class Toy(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.heads = torch.nn.ModuleDict({t: torch.nn.Linear(4, n)
                                              for t, n in CLASS_COUNTS.items()})

        def forward(self, x):
            return {t: head(x) for t, head in self.heads.items()}

    torch.manual_seed(0)
    x = torch.randn(24, 4)
    y = {t: torch.randint(0, n, (24,)) for t, n in CLASS_COUNTS.items()}
    loader = [(x[i:i + 8], {t: v[i:i + 8] for t, v in y.items()}) for i in range(0, 24, 8)]
    model = Toy()
    weights = ({t: 1.0 for t in TASKS}, 0.0)
    with torch.no_grad():
        first = sum(torch.nn.functional.cross_entropy(model(x[:8])[t], y[t][:8]) for t in TASKS)
    optimizer = torch.optim.SGD(model.parameters(), lr=0.0)  # lr 0: the loss is the model's
    total, seen = _train_epoch(model, loader, optimizer, weights, "cpu", 3, progress=True)
    err = capsys.readouterr().err
    assert "epoch 3" in err and "/3 [" in err  # the bar counts the loader's 3 batches
    assert seen == 24
    with torch.no_grad():
        expected = sum(8 * sum(torch.nn.functional.cross_entropy(model(xb)[t], yb[t])
                               for t in TASKS) for xb, yb in loader)
    assert abs(total - float(expected)) < 1e-4 * float(expected)
    assert float(first) > 0
    _train_epoch(model, loader, optimizer, weights, "cpu", 4, progress=False)
    assert "epoch 4" not in capsys.readouterr().err
