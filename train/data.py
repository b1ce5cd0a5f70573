"""Torch datasets over the gearsim dataset schema (docs/dataset.md).

The HDF5 file is opened lazily in each process that reads it (each DataLoader worker), never
before the loader forks. Normalisation statistics come from the training split only.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset


from datagen.schema import CLASS_NAMES, DatasetError, check_dataset, read_window

__all__ = ["GearWindows", "split_indices", "channel_statistics", "dataset_config", "pair_teeth",
           "fault_size_targets", "instance_column", "reference_rows", "TASKS", "SIZE_TARGETS",
           "CLASS_COUNTS", "REFERENCE_STREAM"]

TASKS = ("fault_type", "severity", "location")

#: the fault sizes a model may also estimate (``trainer.loss_weights.fault_size`` > 0), each the
#: largest over the window's instance's faults (0 where it has none of that kind), divided by the
#: largest the dataset's scenario draws (:func:`fault_size_targets`)
SIZE_TARGETS = ("crack_depth", "spall_length", "spall_width", "spall_depth")

#: the number of classes of each task
CLASS_COUNTS = {t: len(CLASS_NAMES[t]) for t in TASKS}


def split_indices(path, split: str) -> np.ndarray:
    """Window indices of a split (train, val, test, or all)."""
    import h5py

    check_dataset(path)
    with h5py.File(path, "r") as f:
        s = f["labels/split"][()]
    if split == "all":
        if s.size == 0:
            raise DatasetError(f"{path}: the dataset holds no windows")
        return np.arange(s.size)
    names = CLASS_NAMES["split"]
    if split not in names:
        raise DatasetError(f"data.split must be one of {', '.join(names)} or all, got {split!r}")
    idx = np.flatnonzero(s == names.index(split))
    if idx.size == 0:
        raise DatasetError(f"{path}: split {split!r} is empty")
    return idx


def channel_statistics(path, indices, window_scales: bool = False):
    """Mean and standard deviation per channel over the given windows (float64); with
    ``window_scales`` also each window's standard deviation and mean per channel (two arrays
    (windows, channels)), read in the same pass (:func:`train.integrity.window_scales`)."""
    import h5py

    with h5py.File(path, "r") as f:
        sig = f["signals"]
        total = np.zeros(sig.shape[1])
        total2 = np.zeros(sig.shape[1])
        n = 0
        scales = []
        for i in np.sort(indices):
            x = read_window(sig, int(i), path).astype(np.float64)
            total += x.sum(axis=1)
            total2 += (x ** 2).sum(axis=1)
            n += x.shape[1]
            if window_scales:
                scales.append((x.std(axis=1), x.mean(axis=1)))
    mean = total / n
    std = np.sqrt(np.maximum(total2 / n - mean ** 2, 1e-30))
    if window_scales:
        per = np.array(scales).reshape(-1, 2, sig.shape[1])
        return mean, std, (per[:, 0], per[:, 1])
    return mean, std


def instance_column(path, idx, name):
    """Column ``name`` of /instances for each window of ``idx`` (through the windows'
    labels/instance_id), or None where the dataset has no such column."""
    import h5py

    with h5py.File(path, "r") as f:
        if name not in f.get("instances", {}):
            return None
        ids = f["instances/instance_id"][()]
        column = f[f"instances/{name}"][()]
        win = f["labels/instance_id"][()][idx]
    order = np.argsort(ids)
    pos = order[np.clip(np.searchsorted(ids, win, sorter=order), 0, ids.size - 1)]
    if not np.array_equal(ids[pos], win):
        raise DatasetError(f"{path}: labels/instance_id names instances not in /instances")
    return column[pos]


def reference_rows(path, idx) -> np.ndarray:
    """The row of ``/reference/signals`` (the same machine healthy at an operating point of its
    own) of each window of ``idx``, through the windows' instance ids; a DatasetError naming
    the file where it holds no reference records (a schema-1 file, one generated without
    ``reference.record=true``, an ingested recording)."""
    import h5py

    info = check_dataset(path)
    if not info.get("reference"):
        raise DatasetError(f"{path}: the dataset holds no reference records (generate it with "
                           "reference.record=true; docs/dataset.md, \"Reference records\")")
    with h5py.File(path, "r") as f:
        ids = f["reference/instance_id"][()]
        win = f["labels/instance_id"][()][np.asarray(idx)]
    order = np.argsort(ids)
    pos = order[np.clip(np.searchsorted(ids, win, sorter=order), 0, ids.size - 1)]
    if not np.array_equal(ids[pos], win):
        raise DatasetError(f"{path}: /reference/instance_id lacks instances of its windows")
    return pos


#: second word of the seed of a reference record's augmentation (its own stream beside the
#: record's)
REFERENCE_STREAM = 0x4EF


def dataset_config(path):
    """The generator's config stored in a dataset, prepared (``datagen.generate.prepare_config``:
    its gear pair is ``.__dict__["_pair"]``), or None for a file without one (recordings,
    whose ``config`` attribute says where they were ingested from)."""
    from omegaconf import OmegaConf

    from datagen.generate import config_from_yaml
    from datagen.schema import stored_config
    parsed = stored_config(path)  # bounded: a document of nested aliases is refused
    if parsed is None:
        return None
    return config_from_yaml(OmegaConf.to_yaml(parsed))


def pair_teeth(path):
    """(pinion, gear) teeth of a generated dataset's gear pair, or None for a file without a
    generator config (recordings)."""
    cfg = dataset_config(path)
    if cfg is None:
        return None
    pair = cfg.__dict__["_pair"]
    return int(pair.pinion.teeth), int(pair.gear.teeth)


def fault_size_targets(path, indices) -> tuple[np.ndarray, np.ndarray]:
    """The :data:`SIZE_TARGETS` of the windows ``indices`` of a generated dataset.

    Returns the targets (n, 4), dimensionless in [0, 1], and their scales (4,): the largest
    crack depth (m), spall length (m), spall width (as a share of the face width) and spall
    depth (m) of the dataset's scenario (``conf/scenario``, from the config stored in the
    file). A spall's width enters as its share of its gear's face width. Recordings (no fault
    lists, no scenario) raise :class:`DatasetError`.
    """
    import json

    stored = instance_column(path, np.asarray(indices), "faults")
    cfg = dataset_config(path)
    if stored is None or cfg is None:
        raise DatasetError(f"{path}: no fault sizes (instances/faults and the generator's "
                           "config): trainer.loss_weights.fault_size needs a generated dataset")
    pair = cfg.__dict__["_pair"]
    sc = cfg.scenario
    scales = np.array([np.max(sc.crack_depth), np.max(sc.spall_length),
                       np.max(sc.spall_width_fraction), np.max(sc.spall_depth)], dtype=float)
    per_instance = {}  # by the fault list's text: the windows of an instance share it
    out = np.zeros((len(stored), len(SIZE_TARGETS)), dtype=np.float32)
    for j, text in enumerate(stored):
        k = text.decode() if isinstance(text, bytes) else str(text)
        if k not in per_instance:
            v = np.zeros(len(SIZE_TARGETS))
            for fault in json.loads(k):
                if fault["type"] == "crack":
                    v[0] = max(v[0], float(fault["depth"]))
                else:
                    face = getattr(pair, fault["member"]).face_width
                    v[1:] = np.maximum(v[1:], [float(fault["length"]),
                                               float(fault["width"]) / face,
                                               float(fault["depth"])])
            per_instance[k] = v / scales
        out[j] = per_instance[k]
    return out, scales


class GearWindows(Dataset):
    """Windows of one split with their labels, normalised with given statistics.

    Parameters
    ----------
    path : str
    indices : array of window indices
    mean, std : per-channel normalisation (from the training split)
    augment : dict or None
        ``noise`` (std of added white noise, in normalised units), ``snr_db`` (``[low, high]``
        dB: white noise at an SNR drawn uniformly per window, relative to the window's own
        RMS, which already holds the recorded noise; for domains noisier than the training
        data), ``gain`` (max relative gain change), ``shift`` (max circular time shift in
        samples). Training only.
    seed : int
        Seed of the augmentation stream (deterministic per epoch and index).
    fixed_channels : sequence of int
        Channels that noise and gain leave alone (an encoder's angle).
    fault_sizes : array (n, 4), optional
        :func:`fault_size_targets` of the windows, given to the model as the label
        ``fault_size`` beside the classes.
    reference : bool
        Give each window with its instance's reference record (``/reference/signals``, the
        same machine healthy at an operating point of its own): an item's input is then
        ``{"signal": window, "reference": reference window, "has_reference": True}``, the
        reference normalised alike and augmented with draws of its own.
    """

    def __init__(self, path, indices, mean, std, augment=None, seed=0, fixed_channels=(),
                 fault_sizes=None, reference=False):
        self.path = str(path)
        self.indices = np.asarray(indices)
        self.mean = np.asarray(mean, dtype=np.float32)[:, None]
        self.std = np.asarray(std, dtype=np.float32)[:, None]
        self.augment = dict(augment or {})
        self.seed = seed
        self.fixed = np.zeros(self.mean.shape[0], dtype=bool)
        self.fixed[list(fixed_channels)] = True
        self.epoch = 0
        self._file = None
        import h5py
        with h5py.File(self.path, "r") as f:
            for task in TASKS:
                if f"labels/{task}" not in f:
                    raise DatasetError(f"{path}: missing /labels/{task} needed for training")
            self.labels = {t: f[f"labels/{t}"][()][self.indices].astype(np.int64) for t in TASKS}
        if fault_sizes is not None:
            fault_sizes = np.asarray(fault_sizes, dtype=np.float32)
            if fault_sizes.shape != (self.indices.size, len(SIZE_TARGETS)):
                raise ValueError(f"fault_sizes must have shape ({self.indices.size}, "
                                 f"{len(SIZE_TARGETS)}), got {fault_sizes.shape}")
            self.labels["fault_size"] = fault_sizes
        self.reference_rows = reference_rows(path, self.indices) if reference else None

    @property
    def reference(self) -> bool:
        """Whether the items carry their reference records."""
        return self.reference_rows is not None

    def __len__(self):
        return self.indices.size

    def _signals(self):
        if self._file is None:  # opened in the reading process (after any fork)
            import h5py
            self._file = h5py.File(self.path, "r")
        return self._file["signals"]

    def window(self, i):
        """Window ``i`` normalised, without augmentation (channels, samples), float32."""
        x = (read_window(self._signals(), int(self.indices[i]), self.path) - self.mean) / self.std
        return np.ascontiguousarray(x, dtype=np.float32)

    def reference_window(self, i):
        """Window ``i``'s reference record normalised, without augmentation."""
        self._signals()  # opens the file in this process
        ref = self._file["reference/signals"]
        x = (read_window(ref, int(self.reference_rows[i]), self.path) - self.mean) / self.std
        return np.ascontiguousarray(x, dtype=np.float32)

    def __getitem__(self, i):
        x = self._augmented(self.window(i), [self.seed, self.epoch, int(i)])
        y = {t: v[i] for t, v in self.labels.items()}
        if self.reference:
            r = self._augmented(self.reference_window(i),
                                [self.seed, self.epoch, int(i), REFERENCE_STREAM])
            return {"signal": x, "reference": r, "has_reference": torch.tensor(True)}, y
        return x, y

    def _augmented(self, x, seed):
        """A normalised window with this epoch's augmentation (seeded by ``seed``), as a
        tensor."""
        if self.augment:
            rng = np.random.default_rng(seed)
            free = ~self.fixed[:, None]
            if self.augment.get("gain"):
                x = np.where(free, x * (1 + rng.uniform(-1, 1) * self.augment["gain"]), x)
            if self.augment.get("noise"):
                x = np.where(free, x + rng.standard_normal(x.shape).astype(np.float32)
                             * self.augment["noise"], x)
            if self.augment.get("snr_db") is not None:
                lo, hi = (float(v) for v in self.augment["snr_db"])
                level = np.sqrt(np.mean(x ** 2, axis=-1, keepdims=True)) / 10 ** (
                    rng.uniform(lo, hi) / 20)
                x = np.where(free, x + rng.standard_normal(x.shape).astype(np.float32) * level, x)
            if self.augment.get("shift"):
                x = np.roll(x, int(rng.integers(-self.augment["shift"], self.augment["shift"] + 1)),
                            axis=-1)
        return torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_file"] = None
        return state


def _loader(ds, batch_size, shuffle, num_workers, seed, sampler=None):
    g = torch.Generator()
    g.manual_seed(seed)
    return DataLoader(ds, batch_size=batch_size, shuffle=shuffle and sampler is None,
                      sampler=sampler, num_workers=num_workers, generator=g,
                      persistent_workers=False)


def _to(x, device):
    """A batch (a tensor, or a dict of tensors from a cached front end) on ``device``."""
    if isinstance(x, dict):
        return {k: v.to(device) for k, v in x.items()}
    return x.to(device)


def _batch_size(x) -> int:
    return next(iter(x.values())).shape[0] if isinstance(x, dict) else x.shape[0]
