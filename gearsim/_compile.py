"""A line on stderr when numba compiles one of the project's kernels.

The dynamics kernels are compiled on their first call (30 to 60 s on a small machine) and cached
next to their modules (``cache=True``); a run that finds the cache loads them in about a second
and says nothing. numba announces a compilation (a cache miss) with its ``numba:compile`` event
(:mod:`numba.core.event`); :func:`announce_compiles` listens to it, so whichever kernel a run
needs, and only when it is compiled, the user reads why the run is silent.
"""

from __future__ import annotations

import sys
import time

__all__ = ["announce_compiles"]

_LISTENERS = {}


def _listener_class():
    from numba.core import event

    class CompileAnnouncer(event.Listener):
        """Prints one line before the first compilation of a function of the package (nested
        compilations of its callees are part of it) and one when that one ends."""

        def __init__(self, prefix, stream):
            self.prefix, self.stream = prefix, stream
            self.depth, self.t0, self.announced = 0, None, 0

        def _ours(self, ev):
            py_func = getattr(ev.data.get("dispatcher"), "py_func", None)
            return getattr(py_func, "__module__", "").startswith(self.prefix)

        def on_start(self, ev):
            if not self._ours(ev):
                return
            if self.depth == 0:
                self.t0 = time.perf_counter()
                name = ev.data["dispatcher"].py_func.__qualname__
                module = ev.data["dispatcher"].py_func.__module__
                print(f"compiling {module}.{name} with numba (once: up to a minute; later "
                      "runs load it from the cache)", file=self.stream or sys.stderr,
                      flush=True)
                self.announced += 1
            self.depth += 1

        def on_end(self, ev):
            if not self._ours(ev):
                return
            self.depth -= 1
            if self.depth == 0:
                print(f"compiled in {time.perf_counter() - self.t0:.0f} s",
                      file=self.stream or sys.stderr, flush=True)

    return CompileAnnouncer


def announce_compiles(prefix: str = "gearsim.", stream=None):
    """From now on, print a line on ``stream`` (stderr) when numba compiles a function of a
    module whose name starts with ``prefix`` (a cache miss), and one when it is done.

    Idempotent per ``prefix``; returns the listener (``.announced`` counts the lines)."""
    from numba.core import event

    if prefix not in _LISTENERS:
        listener = _listener_class()(prefix, stream)
        event.register("numba:compile", listener)
        _LISTENERS[prefix] = listener
    return _LISTENERS[prefix]
