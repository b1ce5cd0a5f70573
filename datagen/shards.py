"""The shard folder ``<out>.parts/`` of a generation run: what is in it, and proof of it.

The folder is the project's only if it carries the marker :data:`MARKER` (or, from earlier
versions, a ``config_hash`` file of 16 hex digits); the run refuses any other folder, a file
or a symbolic link at that name, and never removes a file it did not write: clearing the
folder removes only the names of :data:`OWN_NAMES` and leaves the folder where anything else
is in it.

A shard proves what it holds: ``shard_NNNNN.h5`` carries its shard number, the config hash,
and the instance ids (``/instances/instance_id``, ``/labels/instance_id``), which
:func:`shard_problem` compares with what the run expects under that name, after the SHA-256
sidecar ``shard_NNNNN.sha256`` (written after the shard, so a shard without one is
incomplete). A shard copied over another, or left by another config, is then a reason to
regenerate it, named in the run's output.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import numpy as np

from gearsim import ParameterError
from gearsim._io import atomic_write
from gearsim._validation import excerpt

__all__ = ["MARKER", "OWN_NAMES", "parts_folder", "check_parts_folder", "mark_parts",
           "clear_parts", "shard_path", "sidecar_path", "shard_problem", "write_sidecar",
           "sha256", "marked_hash", "expected_ids", "stale_temporaries"]

MARKER = ".gearsim-parts"
SHARD_FORMAT = "gearsim-shard"
#: the names the generator writes in the folder: shards, sidecars, the markers, and their
#: temporary files (``.NAME.tmpHOST-PID``)
OWN_NAMES = re.compile(r"(shard_\d{5}\.(h5|sha256)|config_hash|\.gearsim-parts"
                       r"|\.(shard_\d{5}\.(h5|sha256)|config_hash|\.gearsim-parts)\.tmp.*)")
_TEMPORARY = re.compile(r"\.(shard_\d{5}\.(h5|sha256)|config_hash|\.gearsim-parts)\.tmp.*")


def parts_folder(out: Path) -> Path:
    """``<out>.parts`` beside ``out``."""
    return out.with_name(out.name + ".parts")


def shard_path(parts: Path, shard: int) -> Path:
    return parts / f"shard_{shard:05d}.h5"


def sidecar_path(parts: Path, shard: int) -> Path:
    return parts / f"shard_{shard:05d}.sha256"


def sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def marked_hash(parts: Path):
    """The config hash the folder was made for (its marker, or the ``config_hash`` file of
    earlier versions), or None where the folder carries neither (not the project's)."""
    marker = parts / MARKER
    try:
        if marker.is_file():
            data = json.loads(marker.read_text(encoding="utf-8")[:4096])
            if isinstance(data, dict) and data.get("format") == "gearsim-dataset-parts":
                return str(data.get("config_hash"))
        legacy = parts / "config_hash"
        if legacy.is_file():
            text = legacy.read_text(encoding="ascii", errors="replace")[:64].strip()
            if re.fullmatch(r"[0-9a-f]{16}", text):
                return text
    except (OSError, ValueError):
        return None
    return None


def _foreign(parts: Path) -> list:
    return sorted(p.name for p in parts.iterdir() if not OWN_NAMES.fullmatch(p.name))


def check_parts_folder(parts: Path) -> str | None:
    """The config hash of an existing shard folder of the project (None where there is no
    folder); :class:`ParameterError` for a file, a link or a folder the project did not
    write."""
    if parts.is_symlink():
        raise ParameterError(f"{parts} is a symbolic link; the shard folder of a run must be a "
                             "folder of its own: remove the link or choose another out")
    if not parts.exists():
        return None
    if not parts.is_dir():
        raise ParameterError(f"{parts} is a file, where the run keeps its shards: move it or "
                             "choose another out")
    h = marked_hash(parts)
    if h is None:
        try:
            names = _foreign(parts)
        except OSError as exc:
            raise ParameterError(f"{parts}: cannot list it ({exc.strerror or exc})") from None
        raise ParameterError(f"{parts} exists and was not written by gearsim (no {MARKER} "
                             f"marker; it holds {excerpt(names, 120) if names else 'nothing'})"
                             ": it is left as it is; move it or choose another out")
    return h


def mark_parts(parts: Path, config_hash: str) -> None:
    """Make the folder (and its parents) and write its markers."""
    try:
        parts.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise ParameterError(f"{parts}: a file is in the way of the folder (or of one of its "
                             "parents)") from None
    except OSError as exc:
        from gearsim._io import WriteError, describe_os_error
        raise WriteError(f"cannot make the shard folder {describe_os_error(exc, parts)}") \
            from None
    with atomic_write(parts / MARKER, "w", what="the shard folder's marker") as fh:
        fh.write(json.dumps({"format": "gearsim-dataset-parts", "config_hash": config_hash}))
    with atomic_write(parts / "config_hash", "w", what="the shard folder's config hash") as fh:
        fh.write(config_hash)


def stale_temporaries(parts: Path) -> list:
    """Temporary files that the generator left in ``parts`` (a writer that was killed)."""
    return [p for p in parts.iterdir() if _TEMPORARY.fullmatch(p.name)]


def clear_parts(parts: Path, keep_folder: bool = False) -> list:
    """Remove what the generator wrote in ``parts`` (and the folder, when nothing else is in
    it and not ``keep_folder``); return the names of the files it did not write, left there."""
    if marked_hash(parts) is None:
        return _foreign(parts)
    foreign = []
    markers = []
    for p in parts.iterdir():
        if not OWN_NAMES.fullmatch(p.name):
            foreign.append(p.name)
        elif p.name in (MARKER, "config_hash"):
            markers.append(p)  # last: a folder stopped half-way is still recognised
        elif p.is_file() and not p.is_symlink():
            p.unlink(missing_ok=True)
        else:
            foreign.append(p.name)
    if foreign or keep_folder:
        return sorted(foreign)
    for p in markers:
        p.unlink(missing_ok=True)
    try:
        parts.rmdir()
    except OSError:
        pass
    return []


def write_sidecar(parts: Path, shard: int) -> None:
    """The SHA-256 of a complete shard, written (atomically) after it: its proof of
    completeness."""
    digest = sha256(shard_path(parts, shard))
    with atomic_write(sidecar_path(parts, shard), "w", what=f"the checksum of shard {shard}",
                      expected_size=64) as fh:
        fh.write(digest)


def expected_ids(n_instances: int, shard_size: int, shard: int) -> np.ndarray:
    """The instance ids of shard ``shard``."""
    first = shard * shard_size
    return np.arange(first, min(first + shard_size, n_instances), dtype=np.int64)


def shard_problem(parts: Path, shard: int, config_hash: str, ids: np.ndarray,
                  windows_per_instance: int) -> str | None:
    """Why ``shard_NNNNN.h5`` in ``parts`` is not shard ``shard`` of the config
    ``config_hash``, complete (None when it is): missing, without or against its checksum,
    unreadable, or holding another shard, another config's data or other instances."""
    import h5py

    path, side = shard_path(parts, shard), sidecar_path(parts, shard)
    if not path.exists():
        return "missing"
    if path.is_symlink() or not path.is_file():
        return "not a regular file"
    if not side.exists():
        return "no checksum (an incomplete write)"
    try:
        if side.read_text(encoding="ascii", errors="replace")[:128].strip() != sha256(path):
            return "its checksum does not match (a damaged file)"
        with h5py.File(path, "r") as f:
            number = f.attrs.get("shard")
            held_hash = f.attrs.get("config_hash")
            if isinstance(held_hash, bytes):
                held_hash = held_hash.decode(errors="replace")
            if number is None or int(number) != shard:
                return f"it holds shard {number} (a file copied or renamed)"
            if held_hash != config_hash:
                return f"it holds data of another config ({excerpt(held_hash, 40)})"
            table = f["instances/instance_id"][()]
            windows = f["labels/instance_id"][()]
    except (OSError, KeyError, ValueError, TypeError, RuntimeError) as exc:
        return f"unreadable ({excerpt(str(exc), 120)})"
    if not np.array_equal(table, ids):
        return (f"it holds instances {excerpt(table.tolist(), 60)}, not "
                f"{int(ids[0])} to {int(ids[-1])}")
    if not np.array_equal(windows, np.repeat(ids, windows_per_instance)):
        return (f"its windows belong to instances {excerpt(windows.tolist(), 60)}, not "
                f"{windows_per_instance} of each of {int(ids[0])} to {int(ids[-1])}")
    return None
