"""What a training run reads from its datasets: the evaluation sets and their names, the seed
a dataset was generated with, the instance speeds, the gear pair's teeth and the revolutions a
window holds (the model config's ``auto`` values), the training subset and the fingerprint of
the training data."""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from datagen.schema import DatasetError, check_dataset
from gearsim import ParameterError

from .data import instance_column, pair_teeth


def _evaluation_sets(cfg) -> dict:
    """The final evaluations, name -> (dataset path, split): ``test`` (the training file's
    test split) and each of ``data.extra_eval`` whole, under its file's stem. Two extra files
    of one stem, an extra named ``test`` or the training file itself would overwrite another
    set's metrics, figures and predictions: a ParameterError naming ``data.extra_eval``."""
    evals = {"test": (str(cfg.data.path), "test")}
    extras = OmegaConf.select(cfg, "data.extra_eval", default=None) or []
    seed = generation_seed(cfg.data.path) if extras else None
    for extra in extras:
        name = Path(str(extra)).stem
        if _same_file(extra, cfg.data.path):
            raise ParameterError(f"data.extra_eval: {extra} is the training file data.path, "
                                 "whose test split is evaluated already (and whose other "
                                 "windows were trained on)")
        try:  # now, not after the training
            check_dataset(extra)
        except DatasetError as exc:
            raise ParameterError(f"data.extra_eval: {exc}") from None
        if seed is not None and generation_seed(extra) == seed:
            raise ParameterError(
                f"data.extra_eval: {extra} was generated with seed {seed}, like the training "
                f"file {cfg.data.path}: datagen draws each instance's faults, speed and load "
                "first, whatever the domain, so its instances are the training split's under "
                "other nuisances; generate it with another seed")
        if name in evals:
            raise ParameterError(
                f"data.extra_eval: {extra} would be reported as {name!r}, the name of "
                + ("the training file's test split" if name == "test" else
                   f"{evals[name][0]}") + "; give each extra evaluation set a file name of "
                "its own")
        evals[name] = (str(extra), "all")
    return evals


def generation_seed(path):
    """The ``seed`` that ``python -m datagen`` generated the dataset at ``path`` with (None
    for a file without a generator config, such as an ingested recording). Two datasets of
    one seed share their instances' faults, speeds and loads, whatever their domains."""
    from datagen.schema import DatasetError, stored_config
    try:
        parsed = stored_config(path)  # bounded: a document of nested aliases is refused
    except DatasetError:  # a missing or foreign file, a config beyond the bounds
        return None
    if parsed is None:
        return None
    seed = parsed.get("seed")
    return None if seed is None else int(seed)


def _same_file(a, b) -> bool:
    """Whether two paths name one existing file (False where either is missing)."""
    try:
        return Path(a).samefile(b)
    except OSError:
        return False


def _speed_range(path, windows=None) -> list:
    """The lowest and highest instance speed (rpm) of a dataset, or of the instances of
    ``windows`` (window indices); [0, inf] where none is recorded (a recording ingested
    without rpm or encoder has NaN).

    The front end's sizes (``auto`` revolutions, the check that every window can average them)
    take the range of the whole file: a window's speed is an input that its own encoder
    gives, not a label, and every window of the file must fit. The checkpoint's
    ``speed_range_rpm``, which ``python -m train.predict`` warns against, is the training
    windows' own."""
    import h5py
    with h5py.File(path, "r") as f:
        if "instances/speed_rpm" not in f:
            return [0.0, float("inf")]
        sp = f["instances/speed_rpm"][()]
    if windows is not None:
        sp = instance_column(path, windows, "speed_rpm")
    sp = sp[np.isfinite(sp)]
    if not sp.size:
        return [0.0, float("inf")]
    return [float(sp.min()), float(sp.max())]


def _averaged_revolutions(info, speed_range_rpm) -> float:
    """Pinion revolutions a synchronous average can use in the slowest window: the window's
    revolutions at the slowest speed less the interpolation kernel's margins (about 2 x 16 raw
    samples) and 2 % for a speed that fluctuates within the window."""
    revs = info["samples"] / info["sample_rate"] * float(speed_range_rpm[0]) / 60.0
    return revs * max(0.0, 1.0 - 40.0 / info["samples"]) * 0.98


def _geometry(cfg):
    """Where the model config holds the gear pair's teeth and the revolutions a window averages,
    and its name: ``model.averaging`` (the synchronous-average model) or ``model``."""
    averaging = cfg.model.get("averaging")
    if isinstance(averaging, DictConfig):
        return averaging, "model.averaging"
    return cfg.model, "model"


def _resolve_teeth(cfg, path) -> None:
    """``mesh_teeth`` / ``pinion_teeth`` / ``gear_teeth`` of the model (:func:`_geometry`):
    ``auto`` becomes the number of teeth of the dataset's gear pair (the encoder is on the
    pinion); a number given by hand must match it."""
    keys = {"mesh_teeth": "pinion", "pinion_teeth": "pinion", "gear_teeth": "gear"}
    node, name = _geometry(cfg)
    wanted = [k for k in keys if node.get(k) is not None]
    if not wanted:
        return
    teeth_of = pair_teeth(path)
    if teeth_of is None:  # recordings (datagen.ingest) carry no gear pair: numbers as given
        auto = [k for k in wanted if node[k] == "auto"]
        if auto:
            raise ParameterError(f"{path} holds no generator config, so {name}.{auto[0]}=auto "
                                 "cannot be read from its gear pair: give the number of teeth")
        return
    teeth_of = dict(zip(("pinion", "gear"), teeth_of))
    for key in wanted:
        teeth = teeth_of[keys[key]]
        given = node[key]
        if given == "auto":
            OmegaConf.update(cfg, f"{name}.{key}", teeth)
        elif int(given) != teeth:
            raise ParameterError(f"{name}.{key}={given} but the dataset's {keys[key]} has "
                                 f"{teeth} teeth: use {name}.{key}=auto")


def _resolve_revolutions(cfg, info, path) -> None:
    """``pinion_revolutions`` / ``gear_revolutions`` of the model (:func:`_geometry`): ``auto``
    becomes every whole revolution of that shaft the slowest window holds
    (:func:`_averaged_revolutions`), so the averages use all of a window: the noise power falls
    with the number of revolutions. ``max_pinion_revolutions`` / ``max_gear_revolutions``:
    ``auto`` becomes the revolutions a window at the fastest instance speed spans (a faster
    window's averages are capped there), never fewer than the fixed counts."""
    node, name = _geometry(cfg)
    keys = [k for k in ("pinion_revolutions", "gear_revolutions")
            if node.get(k) == "auto"]
    most = [k for k in ("max_pinion_revolutions", "max_gear_revolutions")
            if node.get(k) == "auto"]
    if not keys and not most:
        return
    speeds = _speed_range(path)
    revs = _averaged_revolutions(info, speeds)
    gear_ratio = int(node.pinion_teeth) / int(node.gear_teeth)
    ratio = {"pinion_revolutions": 1.0, "gear_revolutions": gear_ratio}
    for key in keys:
        n = int(math.floor(revs * ratio[key]))
        if n < 1:
            raise ParameterError(f"{name}.{key}=auto: a window of {info['samples']} samples "
                                 f"holds less than one revolution at the slowest speed; "
                                 f"generate longer windows (window_samples, record_duration)")
        OmegaConf.update(cfg, f"{name}.{key}", n)
    if most:
        if not math.isfinite(speeds[1]):
            raise ParameterError(f"{path} records no instance speeds, so {name}.{most[0]}=auto "
                                 f"cannot be resolved: give a number or null")
        fastest = info["samples"] / info["sample_rate"] * speeds[1] / 60.0
        for key in most:
            least = int(node[key[4:]])
            n = int(math.floor(fastest * ratio[key[4:]]))
            OmegaConf.update(cfg, f"{name}.{key}", max(least, n))


def _training_subset(cfg, train_idx):
    """``data.train_windows``: the first N windows of a seeded random permutation of the
    training split, in the split's order (learning curves: for one seed the subsets are nested,
    the smaller inside the larger); ``null`` keeps the whole split. The normalisation
    statistics and the feature baseline use the same subset."""
    from gearsim._validation import check_integer

    n = OmegaConf.select(cfg, "data.train_windows", default=None)
    if n is None:
        return train_idx
    check_integer("data.train_windows", n, minimum=1)
    if int(n) > train_idx.size:
        raise ParameterError(f"data.train_windows must be at most the training split's "
                             f"{train_idx.size} windows of {cfg.data.path}, got {n}")
    order = np.random.default_rng([int(cfg.seed), TRAIN_SUBSET_STREAM]).permutation(
        train_idx.size)
    return train_idx[np.sort(order[:int(n)])]


#: second word of the seed of data.train_windows' permutation (its own stream beside the
#: training's)
TRAIN_SUBSET_STREAM = 0x5E7


def _data_fingerprint(train_idx, val_idx, mean, std) -> str:
    """What a resumed run must train on again: the training and validation windows (their
    indices in the file) and the training split's channel statistics, which differ between
    any two datasets that are not the same data (a hex digest)."""
    h = hashlib.sha256()
    for a in (train_idx, val_idx):
        h.update(np.ascontiguousarray(a, dtype=np.int64).tobytes())
        h.update(b"|")
    for a in (mean, std):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]
