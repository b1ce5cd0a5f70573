"""Typed configuration of ``python -m train`` (Hydra structured configs).

The YAML files under ``conf/`` fill these schemas: a typo in a key or a value of the wrong type
(``trainer.max_epochs=three``, ``targets.acuracy=0.9``) is an error naming the key when the
config is composed (OmegaConf struct mode). The ranges (``trainer.max_epochs >= 1``, shares in
[0, 1], ...) and what depends on the dataset are checked by ``python -m train`` before anything
is written (train/checks.py). The model, the optimiser and the schedule are ``_target_``
configs of their own classes, which check their arguments.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional

from omegaconf import MISSING

__all__ = ["AugmentConfig", "DataConfig", "LossWeights", "TrainerConfig", "TargetsConfig",
           "TrainConfig", "register"]


@dataclass
class AugmentConfig:
    """Training-time augmentation of the normalised windows (train/data.py)."""
    noise: float = 0.05                  # std of added white noise (normalised units)
    snr_db: Optional[List[float]] = None   # [low, high] dB: noise at an SNR drawn per window
    gain: float = 0.1                    # max relative gain change
    shift: int = 256                     # max circular shift (samples)


@dataclass
class DataConfig:
    path: str = MISSING                  # a dataset written by python -m datagen
    batch_size: int = 64
    num_workers: int = 0
    augment: Optional[AugmentConfig] = field(default_factory=AugmentConfig)
    train_windows: Optional[int] = None  # a seeded random subset of the training split
    extra_eval: List[str] = field(default_factory=list)   # further datasets evaluated whole
    reference: bool = False              # train against each instance's healthy reference record


@dataclass
class LossWeights:
    """The weight of each task's cross-entropy, and of the fault-size head's MSE (> 0 adds
    the head)."""
    fault_type: float = 1.0
    severity: float = 1.0
    location: float = 0.5
    fault_size: float = 0.0


@dataclass
class TrainerConfig:
    max_epochs: int = 30
    patience: int = 6                    # early stopping on the monitored validation metric
    monitor: Any = field(default_factory=lambda: ["fault_type", "severity"])  # task or tasks
    device: str = "auto"                 # auto, cpu, cuda or cuda:N
    resume: bool = True                  # continue from last.pt in the output directory
    loss_weights: LossWeights = field(default_factory=LossWeights)
    cache_front_end: Any = "auto"        # auto, true or false
    noise_realisations: int = 4          # unit-noise records per window for the cache


@dataclass
class TargetsConfig:
    """The project's quality targets, set against the results in report.md (shares); each
    ``reference_*`` one with the reference records (a run with ``data.reference=true``)."""
    fault_type_accuracy: Optional[float] = None
    severity_macro_f1: Optional[float] = None
    reference_fault_type_accuracy: Optional[float] = None
    reference_severity_macro_f1: Optional[float] = None
    shifted_set: Optional[str] = None    # the data.extra_eval set (file stem) of the shifted domain
    shifted_fault_type_accuracy: Optional[float] = None
    shifted_reference_fault_type_accuracy: Optional[float] = None
    heldout_set: Optional[str] = None    # the data.extra_eval set (file stem) of the held-out domain
    heldout_fault_type_accuracy: Optional[float] = None
    heldout_reference_fault_type_accuracy: Optional[float] = None


@dataclass
class TrainConfig:
    data: DataConfig = field(default_factory=DataConfig)
    model: Any = MISSING                 # a _target_ config of train/models/
    optim: Any = MISSING                 # a _partial_ _target_ config of a torch optimiser
    scheduler: Any = None                # a _partial_ _target_ config of train/schedules.py
    trainer: TrainerConfig = field(default_factory=TrainerConfig)
    seed: int = 0
    baseline: bool = True
    targets: Optional[TargetsConfig] = field(default_factory=TargetsConfig)
    output_dir: str = MISSING


def register() -> None:
    """Register the schema with Hydra's ConfigStore (idempotent): ``conf/train.yaml`` names it
    first in its defaults."""
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name="train_schema", node=TrainConfig)
