"""The front end of the synchronous-average model: order tracking on the pinion's encoder,
the time-synchronous averages of both shafts (:class:`ShaftAverages`), and the channels each
branch reads from an average (:class:`ResidualChannels`)."""

from __future__ import annotations

import numbers

import torch

from ..frontend import (LINE_CLIP, check_tracking, clip_lines, minus_mesh_average, noise_floor,
                        order_track, standardise, unwrap, whiten)

__all__ = ["ShaftAverages", "ResidualChannels", "TurnAveraging"]


class ShaftAverages:
    """Time-synchronous averages of the pinion and of the gear from one encoder.

    The vibration is order-tracked (:func:`~train.frontend.order_track`, ``lanczos_taps`` and
    ``cutoff`` its kernel's) on the pinion's angle in channel ``angle_channel`` (rad) of
    ``in_channels`` with ``samples_per_mesh`` points per tooth mesh, so a pinion revolution is
    ``pinion_teeth x samples_per_mesh`` points and a gear revolution ``gear_teeth x
    samples_per_mesh`` points of the same grid (the gear turns ``pinion_teeth / gear_teeth``
    times as fast). Averaging the window over ``pinion_revolutions`` pinion revolutions keeps
    what repeats with the pinion (its local faults, run-out and pitch errors, the meshing) and
    divides the noise power, and what repeats with the gear, by the number of revolutions; the
    same over ``gear_revolutions`` gear revolutions for the gear (McFadden 1987, "A revised
    model for the extraction of periodic waveforms by time domain averaging", MSSP 1, 83).

    The window must hold ``max(pinion_revolutions, gear_revolutions x gear_teeth /
    pinion_teeth)`` pinion revolutions at the slowest speed (``python -m train`` checks it).
    With ``max_pinion_revolutions`` (and ``max_gear_revolutions``) above those counts, each
    window's averages use every whole revolution it holds, up to those maxima: a faster window
    holds more revolutions than the slowest, so its averages are less noisy (the noise power of
    an average falls as one over its revolutions). The window is then tracked over the maxima's
    length; what lies past its end is left out of the averages and of the RMS that the window is
    measured in (a window that holds fewer than the fixed counts, slower than any in training,
    averages the value at its end in place of the points it lacks, as without the maxima).
    ``None``: exactly ``pinion_revolutions`` and ``gear_revolutions`` in every window.
    ``python -m train`` resolves ``"auto"`` teeth from the dataset's gear pair and ``"auto"``
    revolutions from its windows.
    """

    def __init__(self, in_channels: int, pinion_teeth: int, gear_teeth: int,
                 angle_channel: int = -1, samples_per_mesh: int = 40,
                 pinion_revolutions: int = 10, gear_revolutions: int = 8,
                 max_pinion_revolutions=None, max_gear_revolutions=None,
                 lanczos_taps: int = 8, cutoff: float = 0.8):
        if in_channels < 2:
            raise ValueError("synchronous averaging needs a vibration channel and an angle "
                             "channel")
        for name, v in (("pinion_teeth", pinion_teeth), ("gear_teeth", gear_teeth)):
            if v == "auto" or int(v) < 2:
                raise ValueError(f"{name} must be a number of teeth >= 2 ('auto' is resolved "
                                 f"from the dataset by python -m train), got {v!r}")
        for name, v in (("samples_per_mesh", samples_per_mesh),
                        ("pinion_revolutions", pinion_revolutions),
                        ("gear_revolutions", gear_revolutions)):
            if v == "auto":
                raise ValueError(f"{name}='auto' is resolved from the dataset by python -m "
                                 f"train; give a number here")
            if int(v) < (4 if name == "samples_per_mesh" else 1):
                raise ValueError(f"{name} must be >= {4 if name == 'samples_per_mesh' else 1}, "
                                 f"got {v}")
        check_tracking(lanczos_taps, cutoff)
        self.angle_channel = angle_channel % in_channels
        self.pinion_teeth, self.gear_teeth = int(pinion_teeth), int(gear_teeth)
        self.samples_per_mesh = int(samples_per_mesh)
        self.pinion_revolutions, self.gear_revolutions = (int(pinion_revolutions),
                                                           int(gear_revolutions))
        for name, v, least in (("max_pinion_revolutions", max_pinion_revolutions,
                                self.pinion_revolutions),
                               ("max_gear_revolutions", max_gear_revolutions,
                                self.gear_revolutions)):
            if v == "auto":
                raise ValueError(f"{name}='auto' is resolved from the dataset by python -m "
                                 f"train; give a number here (or null)")
            if v is not None and (isinstance(v, bool) or int(v) != v or int(v) < least):
                raise ValueError(f"{name} must be an integer >= {least} (the "
                                 f"{name[4:]} every window averages) or null, got {v!r}")
        self.max_pinion_revolutions = (self.pinion_revolutions if max_pinion_revolutions is None
                                       else int(max_pinion_revolutions))
        self.max_gear_revolutions = (self.gear_revolutions if max_gear_revolutions is None
                                     else int(max_gear_revolutions))
        self.lanczos_taps, self.cutoff = int(lanczos_taps), float(cutoff)

    @property
    def pinion_period(self) -> int:
        """Grid points per pinion revolution."""
        return self.pinion_teeth * self.samples_per_mesh

    @property
    def gear_period(self) -> int:
        """Grid points per gear revolution."""
        return self.gear_teeth * self.samples_per_mesh

    @property
    def variable_revolutions(self) -> bool:
        """Whether a window's averages use every whole revolution it holds (up to the maxima)."""
        return (self.max_pinion_revolutions > self.pinion_revolutions
                or self.max_gear_revolutions > self.gear_revolutions)

    @property
    def pinion_revolutions_needed(self) -> float:
        """Pinion revolutions a window must hold."""
        return max(self.pinion_revolutions,
                   self.gear_revolutions * self.gear_teeth / self.pinion_teeth)

    def tsas(self, y, valid=None):
        """Pinion and gear synchronous averages of angle-domain signals (..., c, n); with
        ``valid`` (batch,), the number of tracked points of each window that lie inside it,
        each window's averages over every whole revolution in those points (at least the
        fixed counts, at most the maxima)."""
        lead = y.shape[:-1]
        if valid is not None:
            out = []
            for period, least, most in ((self.pinion_period, self.pinion_revolutions,
                                         self.max_pinion_revolutions),
                                        (self.gear_period, self.gear_revolutions,
                                         self.max_gear_revolutions)):
                revs = torch.div(valid, period, rounding_mode="floor").clamp(least, most)
                w = (torch.arange(most, device=y.device) < revs[:, None]).to(y.dtype)
                w = (w / revs[:, None].to(y.dtype)).reshape(
                    y.shape[0], *([1] * (len(lead) - 1)), most, 1)
                out.append((y[..., :period * most].reshape(*lead, most, period) * w).sum(-2))
            return tuple(out)
        p = y[..., :self.pinion_period * self.pinion_revolutions].reshape(
            *lead, self.pinion_revolutions, self.pinion_period).mean(-2)
        g = y[..., :self.gear_period * self.gear_revolutions].reshape(
            *lead, self.gear_revolutions, self.gear_period).mean(-2)
        return p, g

    def track(self, x, angle_channel=None):
        """The tracked vibration (batch, channels - 1, n); with variable revolutions also the
        number of its points that lie inside each window (batch,), else None."""
        variable = self.variable_revolutions
        n = max(self.pinion_period * self.max_pinion_revolutions,
                self.gear_period * self.max_gear_revolutions)
        a = self.angle_channel if angle_channel is None else angle_channel
        y, margin = order_track(x, a, self.pinion_period, n, self.lanczos_taps, self.cutoff)
        if not variable:
            return y, None
        # the grid runs from the angle of raw sample `margin` in steps of 2 pi / period and
        # stops at that of sample n_raw - 1 - margin (order_track); the points up to it count
        phi = unwrap(x[:, a % x.shape[1]].to(torch.float64))
        span = (torch.gather(phi, 1, (phi.shape[1] - 1 - margin)[:, None])
                - torch.gather(phi, 1, margin[:, None]))[:, 0]
        step = 2 * torch.pi / self.pinion_period
        valid = torch.floor(span / step + 1e-9).long() + 1
        return y, valid.clamp(1, n)

    def standardised(self, x):
        """The pinion (batch, c, pinion_period) and gear (batch, c, gear_period) averages of
        windows ``x`` (batch, channels, n), in units of the window's RMS."""
        if self.variable_revolutions:  # the mean and RMS over the points inside the window
            z = self.from_front_end(self.front_end(x))
            return z["pinion"], z["gear"]
        return self.tsas(standardise(self.track(x)[0]))

    def front_end(self, x, noise=None):
        """The part of :meth:`standardised` that does not change from epoch to epoch, for training
        on cached averages (``train/cache.py``).

        Order tracking and averaging are linear in the vibration for a given angle, and the
        standardisation is an affine map with the window's mean and RMS, so the averages of
        ``gain x + sigma noise`` follow exactly from the averages and the first and second
        moments of ``x`` and ``noise`` computed once (:meth:`from_front_end`).

        Parameters
        ----------
        x : tensor (batch, channels, n)
            Windows as the model sees them (normalised vibration, the angle in rad).
        noise : tensor (batch, realisations, channels - 1, n), optional
            Noise realisations for the vibration channels, in the same units.

        Returns
        -------
        dict of tensors, index 0 of the second axis the window and 1.. the noise realisations
            ``pinion`` (batch, R, c, pinion_period) and ``gear`` (batch, R, c, gear_period):
            averages of the tracked signals, not standardised; ``mean`` and ``var``
            (batch, R, c): their mean and variance over the tracked window; ``cross``
            (batch, R, c): the covariance of each with the window (``cross[:, 0] = var[:, 0]``).
        """
        a = self.angle_channel
        vib = torch.cat([x[:, :a], x[:, a + 1:]], dim=1)
        b, c, n = vib.shape
        parts = [vib[:, None]] if noise is None else [vib[:, None], noise.to(vib.dtype)]
        stacked = torch.cat(parts, dim=1)                         # (b, R, c, n)
        r = stacked.shape[1]
        y, valid = self.track(torch.cat([stacked.reshape(b, r * c, n), x[:, a:a + 1]],
                                         dim=1), -1)
        y = y.reshape(b, r, c, -1)
        y64 = y.to(torch.float64)
        if valid is None:
            mean = y64.mean(-1)
            centred = y64 - mean[..., None]
            var = centred.pow(2).mean(-1)
            cross = (centred * centred[:, :1]).mean(-1)
        else:  # over the points inside the window only
            inside = (torch.arange(y64.shape[-1], device=y64.device)
                      < valid[:, None])[:, None, None].to(y64.dtype)     # (b, 1, 1, n)
            count = inside.sum(-1)
            mean = (y64 * inside).sum(-1) / count
            centred = (y64 - mean[..., None]) * inside
            var = centred.pow(2).sum(-1) / count
            cross = (centred * centred[:, :1]).sum(-1) / count
        p, g = self.tsas(y, valid)
        return {"pinion": p, "gear": g, "mean": mean, "var": var, "cross": cross}

    @staticmethod
    def from_front_end(parts, gain=1.0, sigma=0.0, realisation=1, sign=1.0, eps=1e-8):
        """Standardised pinion and gear averages of ``gain x + sign sigma noise[realisation]``
        from the output of :meth:`front_end`, for one window (the batch axis dropped) or a
        batch (``gain``, ``realisation``, ``sign`` of shape (batch,), ``sigma`` (batch, c)).

        ``sigma`` (float or per-channel array) is the noise's standard deviation in the
        window's units; with ``sigma = 0`` the gain cancels and the result is that of
        :meth:`standardised` on the window. Returns ``{"pinion": (c, P), "gear": (c, G)}`` (with
        a leading batch axis for a batch), the input that
        :meth:`~train.models.synchronous.SynchronousAverages.forward` takes in place of windows.
        """
        single = parts["mean"].dim() == 2
        if single:
            parts = {key: v[None] for key, v in parts.items()}
        b, r, c = parts["mean"].shape
        f64, dev = torch.float64, parts["mean"].device  # on the front end's device (CUDA)
        gain = torch.as_tensor(gain, dtype=f64, device=dev).reshape(-1, 1).expand(b, 1)
        sigma = torch.as_tensor(sigma, dtype=f64, device=dev)
        sigma = sigma.reshape(1, 1) if sigma.dim() == 0 else sigma.reshape(-1, c)
        s = (torch.as_tensor(sign, dtype=f64, device=dev).reshape(-1, 1).expand(b, 1)
             * sigma.expand(b, c))
        if r == 1 and bool(torch.any(s != 0)):
            raise ValueError("noise augmentation needs noise realisations in the front end")
        k = torch.as_tensor(realisation, device=dev).reshape(-1).expand(b).clamp(max=r - 1)
        rows = torch.arange(b, device=dev)
        mean = gain * parts["mean"][:, 0] + s * parts["mean"][rows, k]
        var = (gain ** 2 * parts["var"][:, 0] + s ** 2 * parts["var"][rows, k]
               + 2 * gain * s * parts["cross"][rows, k])
        scale = (1.0 / (var.clamp(min=0).sqrt() + eps))[..., None]
        out = {}
        for shaft in ("pinion", "gear"):
            z = (gain[..., None] * parts[shaft][:, 0].to(f64)
                 + s[..., None] * parts[shaft][rows, k].to(f64))
            z = ((z - mean[..., None]) * scale).to(parts[shaft].dtype)
            out[shaft] = z[0] if single else z
        return out


class ResidualChannels:
    """The channels a branch of the synchronous-average model reads from an average (batch, c,
    n) of one revolution of a gear of ``n / samples_per_mesh`` teeth: the average and its
    residual (the average minus its tooth-mesh synchronous average: what differs from tooth to
    tooth), then as asked the residual cepstrally pre-whitened (``whitened``:
    :func:`~train.frontend.whiten`), with its strong lines clipped at ``line_clip`` times the
    median order magnitude (``clipped``: :func:`~train.frontend.clip_lines`), and that clipped
    residual in units of its noise floor (``noise_scaled``: :func:`~train.frontend.noise_floor`;
    there a fault's height is its detectability against the noise left in the average,
    whatever the window's SNR, where in units of the window's RMS the same fault sits over a
    noise floor that moves with the SNR).
    """

    def __init__(self, samples_per_mesh: int, whitened: bool = False, clipped: bool = False,
                 line_clip: float = LINE_CLIP, noise_scaled: bool = False):
        if not float(line_clip) > 1.0:
            raise ValueError(f"line_clip must be > 1 (times the median order magnitude), "
                             f"got {line_clip}")
        self.samples_per_mesh = int(samples_per_mesh)
        self.whitened, self.clipped = bool(whitened), bool(clipped)
        self.noise_scaled = bool(noise_scaled)
        self.line_clip = float(line_clip)

    @property
    def count(self) -> int:
        """Channels per vibration channel of the average: 2 to 5."""
        return 2 + self.whitened + self.clipped + self.noise_scaled

    def __call__(self, tsa):
        """The channels (batch, count x c, n) of averages ``tsa`` (batch, c, n), in that order
        (each group c channels)."""
        r = minus_mesh_average(tsa, self.samples_per_mesh)
        parts = [tsa, r]
        if self.whitened:
            parts.append(whiten(r))
        teeth = tsa.shape[-1] // self.samples_per_mesh
        if self.clipped or self.noise_scaled:
            clipped = clip_lines(r, teeth, self.line_clip)
        if self.clipped:
            parts.append(clipped)
        if self.noise_scaled:
            parts.append(clipped / (noise_floor(r, teeth) + 1e-12))
        return torch.cat(parts, dim=1)


class TurnAveraging:
    """The ``eval_turns`` of a model on the synchronous averages (mixed into its
    ``nn.Module``): in evaluation its logits are averaged over that many equal turns of the
    averages; an integer >= 1 (1: none)."""

    @property
    def eval_turns(self) -> int:
        """Turns of the averages whose logits are averaged in evaluation (1: none)."""
        return self._eval_turns

    @eval_turns.setter
    def eval_turns(self, value):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
            raise ValueError(f"eval_turns must be an integer >= 1, got {value!r}")
        self._eval_turns = int(value)
