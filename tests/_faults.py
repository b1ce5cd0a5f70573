"""Faults for the reliability tests: a disk that fills up, a read-only folder, a small tmpfs.

* :func:`fill_disk` makes :func:`gearsim._io._raw_write` (where every byte the project writes
  reaches the operating system) raise ``ENOSPC`` once a budget of bytes is spent, optionally
  only for files whose name matches: a full disk without a filesystem.
* :func:`mounted_tmpfs` mounts a tmpfs of a given size (a real full disk, for the layers below
  Python: HDF5, torch); it skips the test where this machine does not let the test mount
  one (not root, no ``mount``, a container without the capability).
* :func:`read_only_folder` is a folder this process cannot write: ``chmod 555`` for a user
  that permissions bind, a read-only tmpfs for root (whom ``chmod`` does not stop); the test
  is skipped where neither works.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import subprocess
from pathlib import Path

import pytest


class DiskFull:
    """The state of :func:`fill_disk`: bytes written so far and the failures raised."""

    def __init__(self, budget: int, match: str | None):
        self.budget, self.match, self.written, self.failures = budget, match, 0, 0


def fill_disk(monkeypatch, budget: int = 0, match: str | None = None) -> DiskFull:
    """From now on, a write that would take the bytes written (to files whose name contains
    ``match``, or to any) beyond ``budget`` fails with ENOSPC, as on a full disk."""
    import gearsim._io as io

    state = DiskFull(budget, match)
    real = io._raw_write

    def write(fh, data):
        name = str(getattr(fh, "name", ""))
        if state.match is None or state.match in name:
            n = len(memoryview(data).cast("B"))
            if state.written + n > state.budget:
                state.failures += 1
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), name)
            state.written += n
        return real(fh, data)

    monkeypatch.setattr(io, "_raw_write", write)
    return state


def _mount(args) -> bool:
    if shutil.which("mount") is None:
        return False
    try:
        return subprocess.run(["mount", *args], capture_output=True, timeout=20).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


def _umount(folder: Path) -> None:
    for args in (["umount", str(folder)], ["umount", "-l", str(folder)]):
        try:
            if subprocess.run(args, capture_output=True, timeout=20).returncode == 0:
                return
        except (OSError, subprocess.SubprocessError):
            pass


@contextlib.contextmanager
def mounted_tmpfs(folder: Path, size: str = "2m", read_only: bool = False):
    """A tmpfs of ``size`` mounted at ``folder`` (made) for the block; skips the test where
    mounting is not allowed."""
    folder.mkdir(parents=True, exist_ok=True)
    options = f"size={size}" + (",ro" if read_only else "")
    if not _mount(["-t", "tmpfs", "-o", options, "tmpfs", str(folder)]):
        pytest.skip("this machine does not let the tests mount a tmpfs")
    try:
        yield folder
    finally:
        _umount(folder)


@contextlib.contextmanager
def read_only_folder(folder: Path):
    """``folder`` (made, empty) that this process cannot write into, for the block."""
    folder.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0:
        folder.chmod(0o555)
        try:
            probe = folder / ".probe"
            try:
                probe.write_text("x")
            except OSError:
                yield folder
                return
            probe.unlink()
            pytest.skip("chmod 555 does not stop this user's writes")
        finally:
            folder.chmod(0o755)
    with mounted_tmpfs(folder, "1m", read_only=True):
        yield folder
