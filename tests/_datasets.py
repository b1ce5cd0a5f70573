"""Small datasets and readers shared by the generator, training and scale-out tests."""

from pathlib import Path

import h5py
from hydra import compose, initialize_config_dir

from datagen.config import register
from datagen.generate import run

ROOT = Path(__file__).resolve().parents[1]
TINY_TRAINING = ["n_instances=16", "shard_size=4", "windows_per_instance=2",
                 "window_samples=1024", "record_duration=0.1", "transient=0.02",
                 "progress=false", "domain=clean", "split_fractions=[0.5,0.25,0.25]",
                 "scenario=sizes"]
# (the severity levels of size ranges: the same draws, hence the same splits and labels, as
# the training tests were written for; the default scenario solves each fault's size for
# its level's stiffness loss, which draws otherwise)


def compose_datagen(out, *overrides):
    """The datagen config writing to ``out`` with the given overrides."""
    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="datagen", overrides=[f"out={out}", *overrides])


def read_dataset(path):
    """``/signals``, every label and every instance column of a dataset, as arrays."""
    with h5py.File(path, "r") as f:
        return {"signals": f["signals"][()], **{k: f[f"labels/{k}"][()] for k in f["labels"]},
                **{f"instances/{k}": f[f"instances/{k}"][()] for k in f["instances"]}}


def tiny_training_dataset(folder):
    """16 instances x 2 windows of 1024 samples, clean domain; the splits are drawn per instance
    (fractions 0.5, 0.25, 0.25): 22 train, 2 val and 8 test windows."""
    path = Path(folder) / "d.h5"
    run(compose_datagen(path, *TINY_TRAINING))
    return path
