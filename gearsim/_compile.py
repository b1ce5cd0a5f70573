"""A line on stderr before numba compiles a kernel its on-disk cache does not hold.

The dynamics kernel is compiled on its first call (about 30 to 60 s on a small machine) and
cached next to its module (``cache=True``); a run that finds the cache loads it in a second. A
user who starts a first simulation should not face that silence without a word.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys

__all__ = ["uncached_kernels", "announce_compile"]


def _dispatchers(module):
    import numba
    kind = numba.core.registry.CPUDispatcher
    # an inlined function is compiled into its callers and has no cache of its own
    return [obj for obj in vars(module).values() if isinstance(obj, kind)
            and obj.targetoptions.get("inline", "never") != "always"]


def uncached_kernels(package: str = "gearsim.dynamics") -> list:
    """Names of the numba kernels of ``package``'s kernel modules (``_*kernel*``) whose cache
    index is missing or stale (its source stamp or numba version differ), i.e. that the next
    call compiles. A cache that cannot be read counts as missing."""
    pkg = importlib.import_module(package)
    names = []
    for info in pkgutil.iter_modules(pkg.__path__):
        if not (info.name.startswith("_") and "kernel" in info.name):
            continue
        module = importlib.import_module(f"{package}.{info.name}")
        for d in _dispatchers(module):
            try:
                cached = bool(d._cache._cache_file._load_index())
            except Exception:  # numba's private cache API moved: say nothing rather than fail
                cached = True
            if not cached:
                names.append(f"{info.name}.{d.py_func.__name__}")
    return names


def announce_compile(what: str = "the dynamics kernel", package: str = "gearsim.dynamics",
                     stream=None) -> bool:
    """Print ``compiling <what> ...`` on ``stream`` (stderr) when a kernel of ``package`` is
    not in numba's cache; returns whether it printed."""
    if not uncached_kernels(package):
        return False
    print(f"compiling {what} with numba (once: 30-60 s; later runs load it from the cache)",
          file=stream or sys.stderr, flush=True)
    return True
