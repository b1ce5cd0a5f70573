"""The synchronous-average model (``model=tsa_cnn``): the averages of both shafts, each with
its residuals, a CNN branch for each and the task heads."""

from __future__ import annotations

import torch
from torch import nn

from .averaging import ResidualChannels, ShaftAverages, TurnAveraging
from .heads import MultiHead, probe_width

__all__ = ["SynchronousAverages"]


class SynchronousAverages(TurnAveraging, nn.Module):
    """Time-synchronous averages of the pinion and of the gear from one encoder, each with its
    residual, and a CNN branch for each.

    ``averaging`` configures the order tracking and the averages of both shafts
    (:class:`~train.models.averaging.ShaftAverages`: the teeth, the grid points per tooth mesh,
    the revolutions averaged, the tracking's kernel); ``residuals`` the channels each branch
    reads from its average (:class:`~train.models.averaging.ResidualChannels`: the average and
    its residual after the tooth-mesh average, what differs from tooth to tooth of that gear,
    and optionally its whitened, line-clipped and noise-scaled forms), all in units of the
    window's RMS (so the level of a fault relative to the meshing stays a feature).

    Each branch sees its channels through the ``features`` of an ``inner`` model built from its
    config (e.g. the WDCNN with ``standardise: false``); the two feature vectors are
    concatenated in front of the task heads, so the location head sees which shaft a fault
    turns with. ``factorised_fault_type`` makes the fault-type head two part detectors (crack
    present, spall present; :class:`~train.models.heads.MultiHead`).

    In training (``module.train()``) each average is turned by a random angle, the pinion's
    and the gear's independently (``random_turn=True``): where a window starts on either shaft
    carries no information about the fault, and the turn makes every window many. The draws
    come from torch's global generator, so a seeded run stays deterministic. In evaluation the
    logits are averaged over ``eval_turns`` equal turns of both averages.
    """

    def __init__(self, in_channels: int, classes: dict, inner, averaging, residuals=None,
                 random_turn: bool = True, factorised_fault_type: bool = False,
                 eval_turns: int = 1):
        super().__init__()
        from hydra.utils import instantiate
        self.random_turn = bool(random_turn)
        self.eval_turns = eval_turns
        self.shafts = ShaftAverages(in_channels, **averaging)
        self.residuals = ResidualChannels(self.shafts.samples_per_mesh, **(residuals or {}))
        c = self.residuals.count * (in_channels - 1)
        self.pinion_features = instantiate(inner, in_channels=c, classes=classes).features
        self.gear_features = instantiate(inner, in_channels=c, classes=classes).features
        n = (probe_width(self.pinion_features, c, self.shafts.pinion_period)
             + probe_width(self.gear_features, c, self.shafts.gear_period))
        self.heads = MultiHead(n, classes, factorised_fault_type=factorised_fault_type)

    @property
    def angle_channel(self) -> int:
        """The input channel of the pinion's encoder angle."""
        return self.shafts.angle_channel

    def averages(self, x):
        """Pinion (batch, k c, pinion_period) and gear (batch, k c, gear_period) inputs of the
        branches for windows ``x`` (batch, channels, n): each average followed by its
        residuals (:attr:`residuals`, k = ``residuals.count``), in units of the window's
        RMS."""
        p, g = self.shafts.standardised(x)
        return self.residuals(p), self.residuals(g)

    def front_end(self, x, noise=None):
        """The epoch-invariant part of :meth:`averages`, for training on cached averages
        (``train/cache.py``): :meth:`ShaftAverages.front_end
        <train.models.averaging.ShaftAverages.front_end>`."""
        return self.shafts.front_end(x, noise)

    #: the standardised averages from the output of :meth:`front_end` (with a gain and a noise
    #: realisation): :meth:`ShaftAverages.from_front_end
    #: <train.models.averaging.ShaftAverages.from_front_end>`
    from_front_end = staticmethod(ShaftAverages.from_front_end)

    @staticmethod
    def _turn(z):
        """Each sample of (batch, c, period) rotated by its own random number of points."""
        b, _, n = z.shape
        shift = torch.randint(0, n, (b, 1, 1), device=z.device)
        idx = (torch.arange(n, device=z.device) + shift) % n
        return torch.gather(z, 2, idx.expand(-1, z.shape[1], -1))

    def forward(self, x):
        """Logits per task for windows ``x`` (batch, channels, n), or for standardised
        averages ``{"pinion": (batch, c, P), "gear": (batch, c, G)}`` (cached training)."""
        if isinstance(x, dict):
            p, g = self.residuals(x["pinion"]), self.residuals(x["gear"])
        else:
            p, g = self.averages(x)
        if self.training and self.random_turn:
            p, g = self._turn(p), self._turn(g)
        elif not self.training and self.eval_turns > 1:
            return self._turned_mean(p, g)
        parts = [self.pinion_features(p), self.gear_features(g)]
        return self.heads(torch.cat(parts, dim=1))

    def _turned_mean(self, p, g):
        """Logits averaged over ``eval_turns`` turns of both averages by equal steps.

        The branches' convolutions pad with zeros, so a fault near the start of an average
        is seen through its edge; evaluated at several turns and averaged, the prediction no
        longer depends on where the window began (the test-time counterpart of
        ``random_turn``)."""
        k = self.eval_turns
        b = p.shape[0]

        def turned(z):
            n = z.shape[-1]
            return torch.cat([torch.roll(z, -(j * n) // k, dims=-1) for j in range(k)], dim=0)

        parts = [self.pinion_features(turned(p)), self.gear_features(turned(g))]
        out = self.heads(torch.cat(parts, dim=1))
        return {t: v.reshape(k, b, *v.shape[1:]).mean(0) for t, v in out.items()}


#: the keys of the flat model config of checkpoints written before the model's parameters
#: were grouped: those of :class:`~train.models.averaging.ShaftAverages`, and those of
#: :class:`~train.models.averaging.ResidualChannels` under their former names
FLAT_AVERAGING_KEYS = ("angle_channel", "pinion_teeth", "gear_teeth", "samples_per_mesh",
                       "pinion_revolutions", "gear_revolutions", "max_pinion_revolutions",
                       "max_gear_revolutions", "lanczos_taps", "cutoff")
FLAT_RESIDUAL_KEYS = {"whitened_residual": "whitened", "clipped_residual": "clipped",
                      "line_clip": "line_clip", "noise_scaled_residual": "noise_scaled"}


def grouped_config(flat: dict) -> dict:
    """A flat model config of :class:`SynchronousAverages` (one key per parameter) as the
    grouped one it takes now: the averaging's keys under ``averaging``, the residuals' under
    ``residuals`` (renamed), the rest as they are."""
    out = {k: v for k, v in flat.items()
           if k not in FLAT_AVERAGING_KEYS and k not in FLAT_RESIDUAL_KEYS}
    out["averaging"] = {k: flat[k] for k in FLAT_AVERAGING_KEYS if k in flat}
    out["residuals"] = {new: flat[old] for old, new in FLAT_RESIDUAL_KEYS.items() if old in flat}
    return out
