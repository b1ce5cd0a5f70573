"""HDF5 files written whole or not at all, and a full disk as an error, never a crash.

HDF5 cannot recover from a write that fails: a full disk under h5py's own file driver prints
hundreds of lines of HDF5 errors and then crashes the process (a segmentation fault) when the
file is closed, and an exception raised from a Python file object into HDF5 does the same.
:class:`H5Output` therefore lets HDF5 write into a Python file object
(:func:`gearsim._io.atomic_write`) that never fails towards HDF5: the first ``OSError`` is
kept, later writes are dropped, HDF5 closes its file as usual, and the kept error is raised
afterwards as a one-line :class:`gearsim._io.WriteError`, with the temporary file removed and
nothing under the final name. A writer that copies much data calls :meth:`H5Output.check`
between blocks to stop at the first failure. ``expected_size`` (an estimate, bytes) is checked
against the free space first, so that a disk too small is refused before HDF5 writes.
"""

from __future__ import annotations

import errno
import os

from gearsim._io import atomic_write

from .schema import LIBVER

__all__ = ["H5Output"]


class _Sink:
    """A file object for h5py whose writes never raise (see the module)."""

    def __init__(self, fh):
        self._fh, self.error = fh, None

    def write(self, data):
        n = len(memoryview(data).cast("B"))
        if self.error is None:
            try:
                return self._fh.write(data)
            except OSError as exc:
                self.error = exc
        self._fh.seek(n, os.SEEK_CUR)  # HDF5 keeps its offsets: the position moves on
        return n

    def truncate(self, size=None):
        if self.error is None:
            try:
                return self._fh.truncate(size)
            except OSError as exc:
                self.error = exc
        return size

    def flush(self):
        return None

    def read(self, n=-1):
        return self._fh.read(n)

    def readinto(self, buffer):
        return self._fh.readinto(buffer)

    def seek(self, offset, whence=0):
        return self._fh.seek(offset, whence)

    def tell(self):
        return self._fh.tell()


class H5Output:
    """``with H5Output(path, what=..., expected_size=bytes) as out: out.file[...] = ...``: an HDF5
    file (``libver`` :data:`datagen.schema.LIBVER`) written to a temporary name and renamed to
    ``path`` when complete; :meth:`check` raises the first failed write."""

    def __init__(self, path, *, what: str = "output", expected_size: int = 0):
        self.path, self.what, self.expected_size = path, what, int(expected_size)
        self.file = None

    def __enter__(self):
        import h5py

        self._atomic = atomic_write(self.path, "w+b", what=self.what,
                                    expected_size=self.expected_size)
        fh = self._atomic.__enter__()
        self._sink = _Sink(fh)
        try:
            self.file = h5py.File(self._sink, "w", libver=LIBVER)
        except BaseException as exc:
            self._atomic.__exit__(type(exc), exc, exc.__traceback__)
            raise
        return self

    def check(self) -> None:
        """Raise the first failed write (an ``OSError``), if any."""
        if self._sink.error is not None:
            exc = self._sink.error
            raise OSError(exc.errno or errno.EIO, exc.strerror or str(exc), exc.filename)

    def __exit__(self, kind, value, tb):
        original = value
        try:
            self.file.close()  # HDF5 writes its last metadata here, into the sink
        except (OSError, RuntimeError, ValueError) as exc:
            if value is None:
                kind, value, tb = type(exc), exc, exc.__traceback__
        # a failed write is the cause of whatever error followed it (not an interruption)
        if self._sink.error is not None and (value is None or isinstance(value, Exception)):
            try:
                self.check()
            except OSError as exc:
                kind, value, tb = type(exc), exc, exc.__traceback__
        if value is None:
            return self._atomic.__exit__(None, None, None)
        # removes the temporary file; an OSError is raised as a WriteError from here
        self._atomic.__exit__(kind, value, tb)
        if value is original:
            return False
        raise value
