"""The exponential integrator's linear model and its tabulated propagators.

Between contact events the model is linear, s' = A(k, c) s + w F_r + b_q f_0, and its only
time-varying term is the mesh stiffness k (with the mesh damping c = 2 xi sqrt(k m_red)): a
rank-one term w (k v_x + c v_v)^T on the mesh deflection. For a step h the integrator freezes
A at a tabulated node k_j = (j ds)^2 (nodes uniform in sqrt(k), k = 0 included for contact
loss) and treats the rest of the mesh force as an input along w (:mod:`._exp_kernel`); the
table holds, per node, the propagator Phi_j = expm(A_j h), the responses Gamma of the
quadratic input basis over the step, and the response to a constant motor torque.

State: x_p, y_p, x_g, y_g, q and their rates (the RK4 kernel's order), or, where both gears'
bearings are isotropic (k_x = k_y and c_x = c_y), their projections on the line of action
u = x cos a + y sin a: the components across it are then free, decaying oscillators that the
mesh force never drives, and they stay at their static value 0. ``lift`` maps the state back.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from ..geometry import GearPair
from .linear import _bearings, equivalent_mass
from .parameters import DynamicParameters

TABLE_NODES = 512
"""Nodes of the propagator table, uniform in sqrt(k) from 0 to sqrt(TABLE_RANGE k_max).
Adjacent nodes differ by 0.5 % in k at the healthy mean stiffness of ``seed_dynamics``; the
difference to the actual stiffness is an input of the step, so the spacing sets how small that
input is, not the accuracy of the propagation."""

TABLE_RANGE = 1.5
"""The table covers 0 <= k <= 1.5 times the healthy peak stiffness (faults lower the stiffness;
a larger k, were it to occur, is taken on the last node with its difference as input)."""


@dataclasses.dataclass(frozen=True, eq=False)  # hashed by identity: one per cached model
class LinearModel:
    """The mechanical model in the integrator's (possibly reduced) coordinates, SI.

    ``A0`` (n, n): bearings and shaft dampers, no mesh; ``w`` (n,): acceleration per unit mesh
    force; ``vx``, ``vv`` (n,): the geometric mesh deflection and its rate, delta_x = vx . s,
    delta_x' = vv . s; ``bq`` (n,): acceleration per unit motor force f_0 (the q equation);
    ``lift`` (10, n): the full state (x_p, y_p, x_g, y_g, q and rates) of a reduced one;
    ``A0_full``, ``w_full``, ``bq_full`` the same in full coordinates (accelerations of the
    outputs).
    """

    A0: np.ndarray
    w: np.ndarray
    vx: np.ndarray
    vv: np.ndarray
    bq: np.ndarray
    lift: np.ndarray
    A0_full: np.ndarray
    w_full: np.ndarray
    bq_full: np.ndarray

    @property
    def n(self) -> int:
        return self.w.size


def _full_model(pair: GearPair, c_q: float, par=None):
    p, g = pair.pinion, pair.gear
    b = _bearings(pair, par)
    a = pair.working_pressure_angle
    ca, sa = math.cos(a), math.sin(a)
    m_e = equivalent_mass(pair)
    A = np.zeros((10, 10))
    A[:5, 5:] = np.eye(5)
    masses = (p.mass, p.mass, g.mass, g.mass)
    stiff = (b[0, 0], b[0, 1], b[1, 0], b[1, 1])
    damp = (b[0, 2], b[0, 3], b[1, 2], b[1, 3])
    for i in range(4):
        A[5 + i, i] = -stiff[i] / masses[i]
        A[5 + i, 5 + i] = -damp[i] / masses[i]
    A[9, 9] = -c_q / m_e
    w = np.zeros(10)
    w[5:] = [-ca / p.mass, -sa / p.mass, ca / g.mass, sa / g.mass, -1.0 / m_e]
    vx = np.zeros(10)
    vx[:5] = [ca, sa, -ca, -sa, 1.0]
    vv = np.zeros(10)
    vv[5:] = vx[:5]
    bq = np.zeros(10)
    bq[9] = 1.0 / m_e
    return A, w, vx, vv, bq


@functools.lru_cache(maxsize=256)
def linear_model(pair: GearPair, c_q: float, bearing_stiffness_scale: float = 1.0,
                 bearing_damping_scale: float = 1.0) -> LinearModel:
    """The model of ``pair`` with the reduced torsional damping ``c_q`` (N s/m) and its
    bearings' stiffness and damping times the given factors
    (``DynamicParameters.bearing_*_scale``), reduced to the line of action where both gears'
    bearings are isotropic."""
    par = DynamicParameters(bearing_stiffness_scale=bearing_stiffness_scale,
                            bearing_damping_scale=bearing_damping_scale)
    A, w, vx, vv, bq = _full_model(pair, c_q, par)
    b = _bearings(pair, par)
    isotropic = all(b[i, 0] == b[i, 1] and b[i, 2] == b[i, 3] for i in range(2))
    if isotropic:
        a = pair.working_pressure_angle
        ca, sa = math.cos(a), math.sin(a)
        T = np.zeros((10, 6))
        for half in range(2):  # displacements, then rates
            o, r = 5 * half, 3 * half
            T[o + 0, r + 0], T[o + 1, r + 0] = ca, sa   # u_p
            T[o + 2, r + 1], T[o + 3, r + 1] = ca, sa   # u_g
            T[o + 4, r + 2] = 1.0                       # q
        Ar = T.T @ A @ T
        assert np.allclose(A @ T, T @ Ar, rtol=0, atol=1e-9 * np.abs(A).max())
        model = LinearModel(A0=Ar, w=T.T @ w, vx=T.T @ vx, vv=T.T @ vv, bq=T.T @ bq, lift=T,
                            A0_full=A, w_full=w, bq_full=bq)
    else:
        model = LinearModel(A0=A, w=w, vx=vx, vv=vv, bq=bq, lift=np.eye(10), A0_full=A,
                            w_full=w, bq_full=bq)
    for arr in dataclasses.astuple(model):
        arr.flags.writeable = False
    return model


INPUT_DEGREE = 5
"""Degree of the input polynomial along the mesh direction over a step: the quadratic of the
stiffness's difference to the node plus the quintic Hermite polynomial of the node's part of
the transmission error (``_exp_kernel``)."""


def table_layout(n: int) -> dict:
    """Offsets of one node's data in a table row (step h): Phi (n x n, row-major), M_0 ..
    M_5 (the responses along w to the inputs u^m, u = t / h), M_q (a constant motor force along
    bq), and the scalars vx . M_m, vv . M_m, vx . M_q, vv . M_q (the deflection and its rate at
    the step's end per unit input)."""
    o = dense_layout(n)  # Phi, M_0 .. M_5, M_q, then the scalars
    off = o["size"]
    o["gx"] = off
    o["gv"] = off + INPUT_DEGREE + 2  # (degree + 1) input responses and M_q each
    o["size"] = off + 2 * (INPUT_DEGREE + 2)
    return o


def dense_layout(n: int) -> dict:
    """Offsets of one node's dense-output data at a fraction u of the step: Phi(u h) and the
    responses at u h to the step's inputs (as :func:`table_layout`, without the scalars)."""
    o = {"phi": 0}
    off = n * n
    for m in range(INPUT_DEGREE + 1):
        o[f"m{m}"] = off
        off += n
    o["mq"] = off
    o["size"] = off + n
    return o


TAYLOR_TOLERANCE = 1e-17
"""Bound on the Taylor remainder of :func:`_expm_stack`, relative (a tenth of double
precision's rounding)."""


def _expm_stack(M: np.ndarray) -> np.ndarray:
    """exp of each matrix of the stack ``M`` (..., n, n): scaling and squaring with a Taylor
    polynomial (Horner's rule) whose remainder bound ||X||^(m+1) / (m+1)! for the scaled
    1-norm ||X|| <= 1/2 is below :data:`TAYLOR_TOLERANCE` (Higham, *Functions of Matrices*,
    SIAM 2008, sec. 10.3), one scaling and degree for the stack (its largest 1-norm's), all
    in batched products (scipy's ``expm`` takes a stack one matrix at a time: 0.2 against
    0.01 s for a table of 512 nodes)."""
    norm = float(np.max(np.sum(np.abs(M), axis=-2))) if M.size else 0.0
    squarings = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    x = norm / 2.0 ** squarings
    degree, term = 1, x
    while degree < 30 and term * x / (degree + 1) > TAYLOR_TOLERANCE:
        degree += 1
        term *= x / degree
    X = M / 2.0 ** squarings
    eye = np.broadcast_to(np.eye(M.shape[-1]), M.shape)
    E = eye + X / degree
    for j in range(degree - 1, 0, -1):
        E = eye + (X @ E) / j
    for _ in range(squarings):
        E = E @ E
    return E


@functools.lru_cache(maxsize=1)
def _blas_controller():
    from threadpoolctl import ThreadpoolController
    return ThreadpoolController()


def _one_blas_thread():
    """One BLAS thread: products of 13 x 13 matrices are 40 times slower threaded (0.9 s
    against 0.02 s for a table on 2 cores). The controller is built once (its library scan
    costs 15 ms)."""
    return _blas_controller().limit(limits=1, user_api="blas")


@functools.lru_cache(maxsize=64)
def propagator_tables(model: LinearModel, damping_factor: float, k_top: float, h: float,
                      samples: int):
    """The tables of a step of ``samples`` small steps h (s) and of the small step itself:
    (big (TABLE_NODES, size), small (TABLE_NODES, size), ds, dense (samples - 1,
    TABLE_NODES, dense size)), read-only; nodes k_j = (j ds)^2, j = 0 .. TABLE_NODES - 1,
    ds = sqrt(k_top) / (TABLE_NODES - 1), mesh damping c = damping_factor sqrt(k).

    The responses come from the matrix exponential of the block matrix
    Z = [[A H, w H, 0 ..., bq H], [0, J, 0], [0, 0, 0]] (H = samples h, J the shift of the
    inputs' chain 1, u, u^2 / 2!, .., u^5 / 5!, u = t / H): expm(Z q / samples) at every
    small step q of the big step (its last columns are the responses at q h to those inputs
    along w and to a constant along bq), one exponential for the first and products of it for
    the others. The small step's own table is the first one with its inputs in t / h.
    """
    n = model.n
    N = TABLE_NODES
    D = INPUT_DEGREE + 1
    H = samples * h
    ds = math.sqrt(k_top) / (N - 1)
    s = ds * np.arange(N)
    k, c = s * s, damping_factor * s
    A = model.A0[None] + model.w[None, :, None] * (
        k[:, None, None] * model.vx[None, None, :] + c[:, None, None] * model.vv[None, None, :])
    size = n + D + 1
    Z = np.zeros((N, size, size))
    Z[:, :n, :n] = A * H
    Z[:, :n, n] = model.w * H
    Z[:, :n, n + D] = model.bq * H
    for m in range(D - 1):
        Z[:, n + m, n + m + 1] = 1.0
    fact = np.array([math.factorial(m) for m in range(D)], dtype=float)

    def fill(E, out, lay, scale=1.0):
        """Phi and the responses to u^m (times scale^m: the inputs in t / (H / scale))."""
        out[:, :n * n] = E[:, :n, :n].reshape(N, n * n)
        for m in range(D):
            out[:, lay[f"m{m}"]:lay[f"m{m}"] + n] = E[:, :n, n + m] * fact[m] * scale ** m
        out[:, lay["mq"]:lay["mq"] + n] = E[:, :n, n + D]

    def scalars(table, lay):
        for m in range(D):
            M = table[:, lay[f"m{m}"]:lay[f"m{m}"] + n]
            table[:, lay["gx"] + m] = M @ model.vx
            table[:, lay["gv"] + m] = M @ model.vv
        Mq = table[:, lay["mq"]:lay["mq"] + n]
        table[:, lay["gx"] + D] = Mq @ model.vx
        table[:, lay["gv"] + D] = Mq @ model.vv

    lay, dl = table_layout(n), dense_layout(n)
    # the exponential of the balanced matrix: velocities in units of a length per small step
    # (D = diag(1, h, 1)), so that its norm is (omega h)^2, not omega^2 h (few squarings)
    scale = np.ones(size)
    scale[n // 2:n] = h
    with _one_blas_thread():
        first = _expm_stack(scale[:, None] * (Z / samples) / scale[None, :])
        first = first / scale[:, None] * scale[None, :]
        powers = [first]
        for _ in range(samples - 1):
            powers.append(powers[-1] @ first)
    big = np.empty((N, lay["size"]))
    fill(powers[-1], big, lay)
    scalars(big, lay)
    small = np.empty((N, lay["size"]))
    fill(first, small, lay, float(samples))
    scalars(small, lay)
    dense = np.empty((samples - 1, N, dl["size"]))
    for q in range(samples - 1):
        fill(powers[q], dense[q], dl)
    for arr in (big, small, dense):
        arr.flags.writeable = False
    return big, small, ds, dense
