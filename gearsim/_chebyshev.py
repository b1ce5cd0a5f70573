"""Chebyshev-Lobatto points and barycentric interpolation (shared by the stiffness model's
healthy interpolant, :mod:`gearsim.mesh`, and the dynamic model's fault tables,
:mod:`gearsim.dynamics`)."""

from __future__ import annotations

import functools

import numpy as np


@functools.lru_cache(maxsize=None)
def lobatto(n: int):
    """Chebyshev-Lobatto points on [0, 1] (n + 1 of them, increasing) and their barycentric
    weights (read-only arrays)."""
    i = np.arange(n + 1)
    x = 0.5 * (1.0 - np.cos(np.pi * i / n))
    w = np.where(i % 2 == 0, 1.0, -1.0)
    w[0] *= 0.5
    w[-1] *= 0.5
    x.flags.writeable = False
    w.flags.writeable = False
    return x, w


def barycentric_matrix(x_nodes, w, x):
    """The (points, nodes) matrix L with L @ values = the barycentric interpolant of ``values``
    at ``x_nodes`` (weights ``w``) evaluated at the points ``x``; a point on a node gets that
    node's value exactly."""
    d = x[:, None] - x_nodes[None, :]
    exact = d == 0.0
    c = w / np.where(exact, 1.0, d)
    c /= c.sum(axis=1, keepdims=True)
    hit = exact.any(axis=1)
    c[hit] = exact[hit]
    return c


def barycentric(x_nodes, w, values, x):
    """Barycentric interpolation of ``values`` at ``x_nodes`` (weights ``w``) to points x.

    ``values`` is (nodes,), or (points, nodes): one set of node values per point."""
    c = barycentric_matrix(x_nodes, w, x)
    rows = values if values.ndim == 2 else np.broadcast_to(values, c.shape)
    return np.einsum("ij,ij->i", c, rows)
