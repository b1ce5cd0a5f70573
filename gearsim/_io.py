"""Writing files safely: whole or not at all, with one-line errors (no physics here).

Every file the project writes goes through :func:`atomic_write` (a file object) or
:func:`atomic_path` (a path, for writers that want one): the data go to a temporary file
beside the destination, which is flushed to disk (``fsync``) and only then renamed over the
destination (atomic on one filesystem), and the folder is synced so that the rename itself
survives a crash. Any error, an interruption included, removes the temporary file, so the
destination is either what it was or the complete new file, never a part of one. An
``OSError`` (a full disk, a read-only folder, a quota) becomes a :class:`WriteError` that
names the file and the cause in one line.

:func:`check_free_space` and :func:`check_memory` refuse, before anything is computed or
written, a request whose estimated size exceeds the free space of the output's filesystem or
the memory available; the message gives both figures.

Tests inject faults at :func:`_raw_write`, the one place where :func:`atomic_write`'s bytes
reach the operating system.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import socket
from pathlib import Path

import numpy as np

from ._validation import ParameterError

__all__ = ["WriteError", "atomic_write", "atomic_path", "describe_os_error", "free_bytes",
           "check_free_space", "available_memory", "check_memory", "format_bytes",
           "temporary_name", "error_line", "json_text", "finite_or_none", "MANIFEST",
           "check_replaceable", "record_written", "written_here"]


class WriteError(ParameterError):
    """A file could not be written (a full disk, a read-only folder, no permission); nothing
    partial was left under its name."""


def format_bytes(n: float) -> str:
    """``n`` bytes as a short figure with a binary unit (``1.5 GiB``)."""
    n = float(n)
    if not math.isfinite(n):
        return "more than any disk or memory holds"
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"


def describe_os_error(exc: OSError, path=None) -> str:
    """``PATH: cause`` of an ``OSError`` in one line (its file name where it has one)."""
    name = exc.filename if exc.filename is not None else path
    cause = (exc.strerror or (str(exc.args[0]) if exc.args and exc.errno is None else "")
             or str(exc) or type(exc).__name__)
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        where = Path(name).parent if name is not None else None
        free = free_bytes(where) if where is not None else None
        if free is not None:
            cause += f", {format_bytes(free)} free there"
    return f"{name}: {cause}" if name is not None else cause


def error_line(exc: BaseException) -> str | None:
    """The one-line message of an error that an entry point reports without a traceback: a
    ParameterError, an ``OSError`` (a file that cannot be read or written: its path and
    cause), a ``MemoryError``; None for any other (a bug, shown with its traceback)."""
    if isinstance(exc, ParameterError):
        return str(exc)
    if isinstance(exc, OSError):
        return describe_os_error(exc)
    if isinstance(exc, MemoryError):
        return ("out of memory" + (f" ({exc})" if str(exc) else "") + "; ask for less (a "
                "shorter duration, a lower sample rate, fewer instances or workers)")
    return None


def temporary_name(path: Path) -> Path:
    """A hidden name beside ``path``, unique to this host and process, ending in ``path``'s
    suffix (writers that choose the format by the suffix, such as matplotlib's, see it)."""
    return path.with_name(f".{path.name}.tmp{socket.gethostname()}-{os.getpid()}"
                          f"{path.suffix}")


def _raw_write(fh, data) -> int:
    """Write ``data`` to the raw file ``fh`` (the seam where tests inject a full disk)."""
    return fh.write(data)


class _File:
    """The temporary file of :func:`atomic_write`: binary or text writes, seek and tell
    (HDF5 writes at offsets), reads of what was written; every byte passes
    :func:`_raw_write`."""

    def __init__(self, raw, encoding):
        self._raw, self._encoding = raw, encoding
        self.error = None  # the first OSError of a write: the cause of what follows it

    def write(self, data):
        given = len(data)
        if self._encoding is not None and isinstance(data, str):
            data = data.encode(self._encoding)
        data = memoryview(data).cast("B")
        done = 0
        while done < len(data):
            try:
                n = _raw_write(self._raw, data[done:])
            except OSError as exc:
                self.error = self.error or exc
                raise
            if n is None or n <= 0:
                raise OSError(errno.EIO, "a write made no progress")
            done += n
        return given

    def read(self, n=-1):
        return self._raw.read(n)

    def readinto(self, buffer):
        return self._raw.readinto(buffer)

    def seek(self, offset, whence=0):
        return self._raw.seek(offset, whence)

    def tell(self):
        return self._raw.tell()

    def truncate(self, size=None):
        return self._raw.truncate(self._raw.tell() if size is None else size)

    def flush(self):
        return None  # unbuffered: every write is already with the operating system

    def fileno(self):
        return self._raw.fileno()

    def seekable(self):
        return True

    def readable(self):
        return True

    def writable(self):
        return True

    @property
    def closed(self):
        return self._raw.closed


def _sync_folder(folder: Path) -> None:
    """fsync a folder, so that a rename in it is on disk (not possible everywhere)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _check_destination(path: Path, what: str) -> None:
    if str(path) in ("", "."):
        raise ParameterError(f"{what}: an empty path; give a file name")
    if path.is_dir():
        raise ParameterError(f"{what} {path} is a folder; give a file name")
    if not path.parent.is_dir():
        raise ParameterError(f"{what} {path}: no folder {path.parent}")


@contextlib.contextmanager
def atomic_path(path, *, what: str = "output"):
    """Yield a temporary path beside ``path`` for a writer that opens files by name; on
    success the file written there is synced and renamed to ``path`` (see the module). A
    writer that leaves no file there is an error."""
    path = Path(path)
    _check_destination(path, what)
    tmp = temporary_name(path)
    try:
        yield tmp
        if not tmp.exists():
            raise WriteError(f"{what} {path}: the writer wrote no file")
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        _sync_folder(path.parent)
    except OSError as exc:
        _remove(tmp)
        raise _write_error(exc, what, path, tmp) from None
    except BaseException:
        _remove(tmp)
        raise


#: the file in a folder that lists what the project wrote there (name -> SHA-256), so that a
#: later run replaces only those files (:func:`check_replaceable`)
MANIFEST = ".gearsim-written"


def _sha256(path: Path) -> str:
    import hashlib
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _manifest(folder: Path) -> dict:
    try:
        with open(folder / MANIFEST, "rb") as fh:
            data = json.loads(fh.read(1 << 20).decode("utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def written_here(path) -> bool:
    """Whether the file at ``path`` is one the project wrote there: listed in its folder's
    :data:`MANIFEST` with its current SHA-256 (a file changed since is not)."""
    path = Path(path)
    recorded = _manifest(path.parent).get(path.name)
    try:
        return (isinstance(recorded, str) and path.is_file() and not path.is_symlink()
                and _sha256(path) == recorded)
    except OSError:
        return False


def check_replaceable(path, what: str, recognise=None) -> None:
    """Refuse (:class:`~gearsim.ParameterError`) to replace a file at ``path`` that the
    project did not write: one neither in its folder's :data:`MANIFEST` with its SHA-256
    (:func:`written_here`) nor recognised by ``recognise(path)`` (e.g. a checkpoint by its
    format, from before the manifest). A folder or a link there is refused too."""
    path = Path(path)
    if not (path.exists() or path.is_symlink()):
        return
    if path.is_symlink() or not path.is_file():
        raise ParameterError(f"{what} {path}: a {'link' if path.is_symlink() else 'folder'} is "
                             "in the way; it is left as it is: move it or write elsewhere")
    if written_here(path):
        return
    try:
        known = recognise is not None and bool(recognise(path))
    except Exception:  # noqa: BLE001 - a recogniser that cannot read the file: not ours
        known = False
    if not known:
        raise ParameterError(f"{what} {path} exists and was not written by gearsim (it is not "
                             f"listed in {path.parent / MANIFEST}); it is left as it is: move "
                             "it, or write elsewhere")


def record_written(path) -> None:
    """List the file at ``path`` (just written) in its folder's :data:`MANIFEST`."""
    path = Path(path)
    entries = _manifest(path.parent)
    entries[path.name] = _sha256(path)
    with atomic_write(path.parent / MANIFEST, "w", what="the list of files gearsim wrote") as fh:
        fh.write(json.dumps(entries, indent=0, sort_keys=True))


@contextlib.contextmanager
def atomic_write(path, mode: str = "wb", *, what: str = "output", expected_size: int = 0,
                 encoding: str | None = None, own=None):
    """Yield a file object that writes ``path`` whole or not at all (see the module).

    ``mode`` is ``"wb"``, ``"w+b"`` (also read back, as HDF5 does) or ``"w"`` (text, UTF-8
    unless ``encoding``). ``expected_size`` (bytes, an estimate) is checked against the free
    space of the filesystem first (:func:`check_free_space`), so that a disk too small is an
    error before the writing starts. An ``OSError`` becomes a :class:`WriteError` naming
    ``what``, the path and the cause. ``own`` (True, or a recogniser ``own(path) -> bool``)
    guards a file of a folder the project writes into: an existing file there is replaced
    only if the project wrote it (:func:`check_replaceable`), and the new one is listed in
    the folder's :data:`MANIFEST`.
    """
    if mode not in ("wb", "w+b", "w"):
        raise ValueError(f"atomic_write: mode must be 'wb', 'w+b' or 'w', got {mode!r}")
    path = Path(path)
    _check_destination(path, what)
    if own is not None and own is not False:
        check_replaceable(path, what, None if own is True else own)
    if expected_size:
        check_free_space(path, expected_size, what)
    tmp = temporary_name(path)
    fh = None
    try:
        with open(tmp, "w+b", buffering=0) as raw:
            fh = _File(raw, (encoding or "utf-8") if mode == "w" else None)
            yield fh
            os.fsync(raw.fileno())
        os.replace(tmp, path)
        _sync_folder(path.parent)
        if own is not None and own is not False:
            record_written(path)
    except OSError as exc:
        _remove(tmp)
        raise _write_error(exc, what, path, tmp) from None
    except Exception:
        _remove(tmp)
        if fh is not None and fh.error is not None:
            # a writer that fails on its own after a failed write (torch's zip writer raises
            # "unexpected pos" as it closes): the failed write is the cause
            raise _write_error(fh.error, what, path, tmp) from None
        raise
    except BaseException:
        _remove(tmp)
        raise


def _write_error(exc: OSError, what: str, path: Path, tmp: Path) -> WriteError:
    """The WriteError of an OSError met writing ``path`` (through ``tmp``): the destination
    is named, not the temporary file."""
    named = exc.filename is not None and Path(str(exc.filename)).name != tmp.name
    where = describe_os_error(exc) if named else describe_os_error(_unnamed(exc), path)
    return WriteError(f"cannot write {what} ({where}); nothing partial was left under that "
                      "name")


def _unnamed(exc: OSError) -> OSError:
    """``exc`` without its file name (the temporary file's, which the message replaces by
    the destination's)."""
    if exc.errno is None:
        return OSError(*exc.args[:1]) if exc.args else OSError()
    return OSError(exc.errno, exc.strerror)


def _remove(path: Path) -> None:
    try:
        path.unlink(missing_ok=True)
    except OSError:  # a read-only folder: the temporary was never created there either
        pass


def free_bytes(folder) -> int | None:
    """Bytes free to this user on the filesystem of ``folder`` (its nearest existing
    ancestor), or None where that cannot be known."""
    folder = Path(folder) if str(folder) else Path(".")
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        st = os.statvfs(folder)
    except (OSError, AttributeError):
        return None
    return st.f_bavail * st.f_frsize


def check_free_space(path, nbytes: float, what: str, how: str = "",
                     reclaimable: int = 0) -> None:
    """Refuse (:class:`WriteError`) an output of about ``nbytes`` bytes at ``path`` when its
    filesystem has less free; ``how`` says how the estimate was made, ``reclaimable`` counts
    bytes that the writer removes before it writes (files it replaces)."""
    free = free_bytes(Path(path).parent)
    if free is not None:
        free += reclaimable
    if free is not None and nbytes > free:
        raise WriteError(f"{what} {path} needs about {format_bytes(nbytes)}"
                         f"{' (' + how + ')' if how else ''}, and its filesystem has "
                         f"{format_bytes(free)} free: free some space or write elsewhere")


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation without swapping (Linux
    ``MemAvailable``; elsewhere the physical memory), None where unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(what: str, nbytes: float, how: str = "") -> None:
    """Refuse (:class:`~gearsim.ParameterError`) a request estimated to need ``nbytes`` of
    memory when less is available, before anything is allocated; ``what`` names the inputs
    that set the size, ``how`` how the estimate was made."""
    have = available_memory()
    if have is not None and nbytes > have:
        raise ParameterError(f"{what} needs about {format_bytes(nbytes)} of memory"
                             f"{' (' + how + ')' if how else ''}, and "
                             f"{format_bytes(have)} is available: ask for less")


def finite_or_none(value):
    """``value`` with every float that is not finite replaced by None (JSON has no NaN)."""
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.ndarray):
        return finite_or_none(value.tolist())
    return value


def json_text(value, **kwargs) -> str:
    """``json.dumps`` of ``value`` with non-finite floats as null: valid JSON always."""
    return json.dumps(finite_or_none(value), allow_nan=False, **kwargs)
