"""Learning-rate schedules as closed forms of the epoch (``scheduler=cosine``).

A schedule sets the optimiser's learning rate at the start of each epoch from the epoch number
alone, so a resumed run needs no schedule state: it continues on the schedule of its own
config (with a larger ``trainer.max_epochs``, on the longer schedule, whose learning rate at the
resumed epoch is higher than the shorter one's).
"""

from __future__ import annotations

import math

__all__ = ["Cosine"]


class Cosine:
    """Cosine annealing without restarts (Loshchilov and Hutter 2017, "SGDR: stochastic
    gradient descent with warm restarts", ICLR): from each group's learning rate at
    construction (``optim.lr``) down to ``eta_min`` at epoch ``epochs``,
    ``eta_min + (lr - eta_min) (1 + cos(pi e / epochs)) / 2``; ``eta_min`` after that.

    Parameters
    ----------
    optimizer : torch.optim.Optimizer
    epochs : int
        Length of the schedule (``trainer.max_epochs``).
    eta_min : float
        Final learning rate.
    """

    def __init__(self, optimizer, epochs: int, eta_min: float = 0.0):
        if int(epochs) < 1:
            raise ValueError(f"scheduler.epochs must be >= 1, got {epochs}")
        self.optimizer = optimizer
        self.epochs = int(epochs)
        self.eta_min = float(eta_min)
        self.base = [float(g["lr"]) for g in optimizer.param_groups]
        if any(self.eta_min > b for b in self.base):
            raise ValueError(f"scheduler.eta_min={eta_min} exceeds optim.lr={self.base[0]}")

    def lr(self, epoch: int) -> list:
        """Learning rate of each parameter group in ``epoch`` (0-based)."""
        f = (1 + math.cos(math.pi * min(epoch, self.epochs) / self.epochs)) / 2
        return [self.eta_min + (b - self.eta_min) * f for b in self.base]

    def set_epoch(self, epoch: int) -> None:
        """Set the optimiser's learning rates for ``epoch``."""
        for g, v in zip(self.optimizer.param_groups, self.lr(epoch)):
            g["lr"] = v
