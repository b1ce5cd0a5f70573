"""The records of a shard: its simulations batched as they must be, their measurement chain
and windows, and the reference records' part of the shard and final files (schema version 2's
``/twin`` and ``/reference``, docs/dataset.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gearsim.dynamics import simulate_batch

from .acquisition import acquire, noise_at_speed
from .sampling import batch_key, grid_steps, speed_bands

__all__ = ["simulate_cases", "integrator_options", "reference_table", "write_reference_records",
           "stiffness_law"]


def integrator_options(cfg, pair, body, band) -> dict:
    """``simulate_batch``'s integrator arguments for the config's records of speed band
    ``band`` (rpm): its ``method``, and for ``rk4`` the grid fixed per band
    (:func:`.sampling.grid_steps`; the exponential integrator steps by the output sample, the
    same for every record whatever its bearings and damping)."""
    if cfg.method == "rk4":
        return {"method": "rk4", "steps_per_mesh": grid_steps(cfg, pair, body, band)}
    return {"method": cfg.method}


def simulate_cases(cfg, pair, cases) -> list:
    """Records of ``cases`` (instance, configuration): one batch per integration grid (the
    speed band of the configuration's operating point), body model and number of housing
    modes, so that a record does not depend on its batch; each record a dict of the config's
    channels (noise-free)."""
    record = int(round(cfg.record_duration * cfg.sample_rate))
    edges = speed_bands(cfg)
    groups = {}
    for j, (it, c) in enumerate(cases):
        groups.setdefault(batch_key(cfg, edges, it, c["operating"]), []).append(j)
    out = [None] * len(cases)
    for (band, body, *_), members in groups.items():
        res = simulate_batch(
            pair, [_with_contact_law(*cases[j]) for j in members],
            duration=record / cfg.sample_rate, sample_rate=cfg.sample_rate,
            transient=cfg.transient, body=body,
            grid_speed_range=band, outputs=cfg.channels,
            **integrator_options(cfg, pair, body, band))
        for row, j in enumerate(members):
            out[j] = {name: res[name][row] for name in cfg.channels}
    return out


def _with_contact_law(inst, configuration) -> dict:
    """The configuration with the instance's Hertz law (its ``hertz``, drawn by
    ``datagen.parts.draw_physics``) where that is not the constant law (the dynamics' default,
    the key then left out)."""
    law = inst.get("hertz", "constant")
    if law == "constant" or "hertz" in configuration:
        return configuration
    return {**configuration, "hertz": law}


def stiffness_law(pair, inst, operating=None) -> dict:
    """The instance's Hertz law as ``gearsim.mesh_stiffness`` takes it: ``{}`` for the
    constant law, else ``hertz`` and the pinion ``torque`` (N·m) of the mean load of
    ``operating`` (default the instance's), as the dynamics evaluates it."""
    law = inst.get("hertz", "constant")
    if law == "constant":
        return {}
    op = operating or inst["operating"]
    return {"hertz": law,
            "torque": float(op.load_torque * pair.pinion.base_radius / pair.gear.base_radius)}


def _windows(cfg, it, rec, noise_seed, starts, dest, sigma=None, speed_ratio=1.0):
    """Cut the windows at ``starts`` of one record into ``dest`` (windows, channels,
    samples), through the measurement chain (noise at the instance's SNR, or of
    standard deviation ``sigma``; the ADC); returns the noise's standard deviation."""
    rng = np.random.default_rng(noise_seed)
    S = cfg.window_samples
    used = 0.0
    for c, name in enumerate(cfg.channels):
        x = rec[name]
        if name == "housing_acceleration":
            noise = it.get("noise")
            if noise is not None and speed_ratio != 1.0:
                noise = noise_at_speed(noise, speed_ratio)
            if it["snr_db"] is not None:
                x, used = acquire(x, it["snr_db"], noise, cfg.sample_rate, rng, sigma=sigma)
            if cfg.domain.adc_bits is not None:
                from .generate import _quantise
                x = _quantise(x, int(cfg.domain.adc_bits), it["adc_headroom"])
        elif name == "pinion_angle":  # an absolute shaft encoder: the angle in [0, 2 pi)
            x = np.mod(x, 2 * np.pi)
        for w, start in enumerate(starts):
            dest[w, c] = x[start:start + S]
    return used


def reference_table(insts, indices) -> dict:
    """The reference records' columns: instance_id, their operating point and window start."""
    out = {"instance_id": np.array(indices, dtype=np.int64),
           "initial_angle": np.array([it["reference"]["initial_angle"] for it in insts]),
           "window_start": np.array([it["reference"]["window_start"] for it in insts],
                                    dtype=np.int64)}
    for key in insts[0]["reference"]["table"]:
        out[key] = np.array([it["reference"]["table"][key] for it in insts], dtype=float)
    return out


def write_reference_records(f, data) -> None:
    """The reference records of :func:`compute_shard`'s ``data`` into an open shard or final
    file: ``/twin/signals`` (row by row the windows of ``/signals``: the healthy twin) and
    ``/reference/signals`` with its columns (one window per instance); nothing without them."""
    if "reference_signals" not in data:
        return
    from .assemble import _signals_dataset
    from .schema import create_dataset
    _signals_dataset(f, data["twin_signals"].shape, data["twin_signals"], name="twin/signals")
    _signals_dataset(f, data["reference_signals"].shape, data["reference_signals"],
                     name="reference/signals")
    for key, v in data["reference"].items():
        create_dataset(f, f"reference/{key}", v)


def _assemble_reference_records(f, cfg, parts: Path, n_shards: int) -> None:
    """Copy the shards' reference records into the final file ``f`` (after /signals)."""
    import h5py

    from .assemble import _same_storage, _signals_dataset
    from .schema import DatasetError, create_dataset

    if not cfg.reference.record:
        return
    W, S, C = cfg.windows_per_instance, cfg.window_samples, len(cfg.channels)
    twin = _signals_dataset(f, (cfg.n_instances * W, C, S), name="twin/signals")
    ref = _signals_dataset(f, (cfg.n_instances, C, S), name="reference/signals")
    rows = {"twin/signals": 0, "reference/signals": 0}
    columns = {}
    for shard in range(n_shards):
        with h5py.File(parts / f"shard_{shard:05d}.h5", "r") as p:
            if "reference" not in p or "twin" not in p:
                raise DatasetError(f"{parts}/shard_{shard:05d}.h5 has no reference records")
            for name, dest in (("twin/signals", twin), ("reference/signals", ref)):
                part = p[name]
                row = rows[name]
                if part.shape[1:] != (C, S) or row + part.shape[0] > dest.shape[0]:
                    raise DatasetError(f"{parts}/shard_{shard:05d}.h5 holds /{name} of shape "
                                       f"{part.shape}, expected (..., {C}, {S})")
                if _same_storage(part, dest):
                    for i in range(part.shape[0]):
                        mask, chunk = part.id.read_direct_chunk((i, 0, 0))
                        dest.id.write_direct_chunk((row + i, 0, 0), chunk, mask)
                else:
                    dest[row:row + part.shape[0]] = part[()]
                rows[name] = row + part.shape[0]
            for key in p["reference"]:
                if key != "signals":
                    columns.setdefault(key, []).append(p[f"reference/{key}"][()])
    if rows["twin/signals"] != twin.shape[0] or rows["reference/signals"] != ref.shape[0]:
        raise DatasetError(f"assembled {rows} reference rows, expected {twin.shape[0]} and "
                           f"{ref.shape[0]}")
    for key, v in columns.items():
        create_dataset(f, f"reference/{key}", np.concatenate(v))
