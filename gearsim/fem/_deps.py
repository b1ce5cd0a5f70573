"""Lazy imports of the optional finite-element dependencies (the ``[fem]`` extra).

``import gearsim`` and ``import gearsim.fem`` work without them; the functions that mesh or solve
call :func:`require` and get a clear :class:`ImportError` when the extra is missing.
"""

from __future__ import annotations

import importlib

__all__ = ["require"]

_HINT = "the FEM cross-check needs the optional extra: pip install gearsim[fem] (scikit-fem, gmsh)"


def require(name: str):
    """Import and return the module ``name`` ("skfem" or "gmsh"), or raise a helpful ImportError."""
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        raise ImportError(f"{name} could not be imported ({exc}); {_HINT}") from exc
    except OSError as exc:  # gmsh's shared library missing a system dependency (libGLU, libX)
        raise ImportError(f"{name} could not be loaded ({exc}); {_HINT}") from exc
