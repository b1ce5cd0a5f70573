"""The exponential integrator's compiled building blocks: the stiffness rows' cells, the
Hermite and Chebyshev polynomials of a step's inputs, the shaft-angle terms and the per-
configuration state layout (:mod:`._exp_kernel` for the method)."""

import math

import numba as nb


# indices of the per-configuration constants (``prepare._P``; checked at import by
# ``exponential``)
I_M_E = 2
I_J_EQ = 20
I_OMEGA0 = 21
I_TORQUE_G = 22
I_E0 = 23
I_CONTACT_LOSS = 29
I_RATIO = 33
I_F0_P = 34
I_F0_G = 35
I_DAMPING = 36

MAX_PAIRS = 4
ANCHOR_STEPS = 1024  # the angle terms' phasors are recomputed exactly every so many steps
MAX_SPLITS = 64  # sub-steps of one step, at most (contact changes and breakpoints)
BREAK_TOLERANCE = 1e-12
"""A step whose end is this close to a breakpoint (relative to the mesh angle) ends on it:
the state there is the breakpoint's right limit, as at every other instant after it."""
BIG_MARGIN = 6.7
"""The contact test of a (multi-sample) table step: its cubic Hermite bound on a pair's
deflection, times this, must stay clear of 0 (the bound is the cubic's, and d(t) over four
samples is not a cubic where the contact is about to open); else the step is taken sample by
sample, each with the exact scan of its contact."""



# mutable per-configuration state: ist (int64) and fst (float64) entries
CYC, ROW, SOFF, CARRY, CCELL = 0, 1, 2, 3, 4
PSI_FLOOR, CKA, CCA, CE = 0, 1, 2, 3
# the quantities of the shaft angle at a point: EP[k] = phi, Omega, e, e', f_0
E_PHI, E_OM, E_E, E_ED, E_F0, E_EDD, E_E3 = 0, 1, 2, 3, 4, 5, 6
N_EP = 7
N_Q = 10  # angle functions (:func:`_angle_functions`)



@nb.njit(cache=True, error_model="numpy", inline="always")
def _cell(start, bins, first, row, psi, bin_scale, n_bins):
    """The cell of ``row`` that holds the local angle psi (its start <= psi)."""
    b = int(psi * bin_scale)
    if b < 0:
        b = 0
    elif b >= n_bins:
        b = n_bins - 1
    c = bins[row, b]
    end = first[row + 1]
    while c + 1 < end and start[c + 1] <= psi:
        c += 1
    while c > first[row] and start[c] > psi:
        c -= 1
    return c


@nb.njit(cache=True, error_model="numpy", inline="always")
def _cell_after(start, first, row, c, psi):
    """The cell of ``row`` that holds psi, searched forward from cell c (at or before it)."""
    end = first[row + 1]
    while c + 1 < end and start[c + 1] <= psi:
        c += 1
    return c


@nb.njit(cache=True, error_model="numpy", inline="always")
def _kval(start, inv_len, coef, c, ch, psi):
    u = (psi - start[c]) * inv_len[c]
    return coef[c, ch, 0] + u * (coef[c, ch, 1] + u * (coef[c, ch, 2] + u * coef[c, ch, 3]))


@nb.njit(cache=True, error_model="numpy", inline="always")
def _hermite(y0, d0, y1, d1, h, u):
    """Cubic Hermite value at u in [0, 1] (d0, d1: derivatives in time, step h)."""
    u2 = u * u
    u3 = u2 * u
    return ((2 * u3 - 3 * u2 + 1) * y0 + (u3 - 2 * u2 + u) * h * d0
            + (-2 * u3 + 3 * u2) * y1 + (u3 - u2) * h * d1)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _hermite_rate(y0, d0, y1, d1, h, u):
    """Time derivative of :func:`_hermite`."""
    u2 = u * u
    return ((6 * u2 - 6 * u) * y0 / h + (3 * u2 - 4 * u + 1) * d0
            + (-6 * u2 + 6 * u) * y1 / h + (3 * u2 - 2 * u) * d1)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _hermite_accel(y0, d0, y1, d1, h, u):
    """Second time derivative of :func:`_hermite`."""
    return ((12 * u - 6) * y0 / (h * h) + (6 * u - 4) * d0 / h
            + (-12 * u + 6) * y1 / (h * h) + (6 * u - 2) * d1 / h)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _quintic(y0, d0, a0, y1, d1, a1, h, c):
    """Monomial coefficients c[0..5] (in u = t / h) of the quintic Hermite polynomial with the
    values, rates and accelerations y, d, a at both ends of a step h."""
    hd0 = h * d0
    hd1 = h * d1
    ha0 = h * h * a0
    ha1 = h * h * a1
    c[0] = y0
    c[1] = hd0
    c[2] = 0.5 * ha0
    c[3] = -10.0 * y0 - 6.0 * hd0 - 1.5 * ha0 + 0.5 * ha1 - 4.0 * hd1 + 10.0 * y1
    c[4] = 15.0 * y0 + 8.0 * hd0 + 1.5 * ha0 - ha1 + 7.0 * hd1 - 15.0 * y1
    c[5] = -6.0 * y0 - 3.0 * hd0 - 0.5 * ha0 + 0.5 * ha1 - 3.0 * hd1 + 6.0 * y1


@nb.njit(cache=True, error_model="numpy", inline="always")
def _poly(c, m, u):
    """sum_k c[k] u^k, k < m (Horner)."""
    acc = c[m - 1]
    for k in range(m - 2, -1, -1):
        acc = acc * u + c[k]
    return acc


@nb.njit(cache=True, error_model="numpy", inline="always")
def _poly_d(c, m, u, order):
    """The ``order``-th derivative in u of sum_k c[k] u^k, k < m."""
    acc = 0.0
    for k in range(m - 1, order - 1, -1):
        f = 1.0
        for q in range(order):
            f *= k - q
        acc = acc * u + f * c[k]
    return acc


@nb.njit(cache=True, error_model="numpy", inline="always")
def _shift(c, m, t0, scale, out):
    """Coefficients of p(t0 + scale x) in x, p(t) = sum_k c[k] t^k, k < m (Taylor shift)."""
    for k in range(m):
        out[k] = c[k]
    for j in range(m - 1):  # repeated synthetic division by (t - t0)
        for k in range(m - 2, j - 1, -1):
            out[k] += t0 * out[k + 1]
    f = 1.0
    for k in range(m):
        out[k] *= f
        f *= scale


@nb.njit(cache=True, error_model="numpy", inline="always")
def _sincos_small(x):
    """cos x and sin x: a Taylor polynomial for |x| < 0.1 (error < 1e-20), else libm."""
    if abs(x) < 0.1:
        x2 = x * x
        c = 1.0 - x2 * 0.5 * (1.0 - x2 * (1.0 / 12) * (1.0 - x2 * (1.0 / 30) * (
            1.0 - x2 * (1.0 / 56) * (1.0 - x2 * (1.0 / 90)))))
        s = x * (1.0 - x2 * (1.0 / 6) * (1.0 - x2 * (1.0 / 20) * (1.0 - x2 * (1.0 / 42) * (
            1.0 - x2 * (1.0 / 72) * (1.0 - x2 * (1.0 / 110))))))
        return c, s
    return math.cos(x), math.sin(x)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _angle_functions(ZC, ZS, ORD, AMP, live, n_live, n_sp, n_ld, c, out):
    """From the terms' phasors (cos, sin of o phi + psi) of the terms ``live[:n_live]`` (the
    others have zero amplitude): out = Omega, dOmega/dphi, d2Omega/dphi2, d3Omega/dphi3, T_g,
    e, de/dphi, f_0 (the motor force of the q equation), d2e/dphi2, d3e/dphi3. Terms: speed [0, n_sp), load
    [n_sp, n_sp + n_ld), transmission error after."""
    om = 1.0
    o1 = 0.0
    o2 = 0.0
    o3 = 0.0
    tg = 1.0
    e = c[I_E0]
    ep = 0.0
    epp = 0.0
    eppp = 0.0
    for q in range(n_live):
        t = live[q]
        a, o = AMP[t], ORD[t]
        if t < n_sp:
            om += a * ZS[t]
            o1 += a * o * ZC[t]
            o2 -= a * o * o * ZS[t]
            o3 -= a * o * o * o * ZC[t]
        elif t < n_sp + n_ld:
            tg += a * ZS[t]
        else:
            e += a * ZS[t]
            ep += a * o * ZC[t]
            epp -= a * o * o * ZS[t]
            eppp -= a * o * o * o * ZC[t]
    w0 = c[I_OMEGA0]
    omega = w0 * om
    out[0] = omega
    out[1] = w0 * o1
    out[2] = w0 * o2
    out[3] = w0 * o3
    out[4] = c[I_TORQUE_G] * tg
    out[5] = e
    out[6] = ep
    t_p = c[I_J_EQ] * omega * out[1] + out[4] * c[I_RATIO]
    out[7] = t_p * c[I_F0_P] + out[4] * c[I_F0_G]
    out[8] = epp
    out[9] = eppp


@nb.njit(cache=True, error_model="numpy", inline="always")
def _dphi(q, dt):
    """Angle advance over dt from the speed and its angle derivatives q[0..3] (Taylor, 4th
    order in dt: phi' = Omega(phi))."""
    om, o1, o2, o3 = q[0], q[1], q[2], q[3]
    return (dt * om + dt * dt * 0.5 * om * o1 + dt ** 3 * (1.0 / 6) * om * (o1 * o1 + om * o2)
            + dt ** 4 * (1.0 / 24) * om * (o1 ** 3 + 4 * om * o1 * o2 + om * om * o3))


@nb.njit(cache=True, error_model="numpy", inline="always")
def _anchor(ZC, ZS, ORD, PH, phi, live, n_live):
    for q in range(n_live):
        t = live[q]
        x = ORD[t] * phi + PH[t]
        ZC[t] = math.cos(x)
        ZS[t] = math.sin(x)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _rotate(ZC, ZS, ORD, dphi, live, n_live, RC, RS, fixed):
    """Advance the phasors by dphi: by the rotors RC, RS (``fixed``: dphi is the constant
    speed's step), else by cos and sin of o dphi."""
    for q in range(n_live):
        t = live[q]
        if fixed:
            co = RC[t]
            si = RS[t]
        else:
            co, si = _sincos_small(ORD[t] * dphi)
        zc = ZC[t] * co - ZS[t] * si
        ZS[t] = ZS[t] * co + ZC[t] * si
        ZC[t] = zc


@nb.njit(cache=True, error_model="numpy", inline="always")
def _clenshaw(a, off, m, x):
    """Chebyshev series sum_k a[off + k] T_k(x), k < m."""
    b1 = 0.0
    b2 = 0.0
    for k in range(m - 1, 0, -1):
        b0 = 2.0 * x * b1 - b2 + a[off + k]
        b2 = b1
        b1 = b0
    return x * b1 - b2 + a[off]


@nb.njit(cache=True, error_model="numpy", inline="always")
def _separation(sep, soff, sdeg, slot, psi, psi_end, om, ev):
    """Separation e_i (m) and its rate (m/s) of pair slot ``slot`` at local angle psi, into
    ev[0], ev[1]: the interpolant over the slot's contact interval [0, psi_end], its end value
    beyond (where the slot's stiffness is 0; rounding at the interval's end must not drop
    the value there)."""
    if soff < 0:
        ev[0] = 0.0
        ev[1] = 0.0
        return
    L = psi_end[slot]
    x = min(max(2.0 * psi / L - 1.0, -1.0), 1.0)
    base = soff + slot * 2 * sdeg
    ev[0] = _clenshaw(sep, base, sdeg, x)
    ev[1] = _clenshaw(sep, base + sdeg, sdeg, x) * om


@nb.njit(cache=True, error_model="numpy", inline="always")
def _dot(a, b, n):
    acc = 0.0
    for i in range(n):
        acc += a[i] * b[i]
    return acc


@nb.njit(cache=True, error_model="numpy", inline="always")
def _enter_cycle(ist, cyc, CY, SP):
    """Make ``cyc`` the current mesh cycle: its stiffness row and its separations' offset."""
    row_of_cycle, rs, per = CY
    ist[CYC] = cyc
    row = row_of_cycle[rs + cyc % per] if per > 0 else 0
    ist[ROW] = row if row >= 0 else 0
    soff0, cyc0, stride = SP[3], SP[4], SP[5]
    ist[SOFF] = soff0 + (cyc - cyc0) * stride if soff0 >= 0 else -1


@nb.njit(cache=True, error_model="numpy", inline="always")
def _fill(EP, phi, Q):
    """The shaft-angle quantities at phi from the angle functions Q there."""
    EP[E_PHI] = phi
    EP[E_OM] = Q[0]
    EP[E_E] = Q[5]
    EP[E_ED] = Q[0] * Q[6]
    EP[E_F0] = Q[7]
    om, o1, o2 = Q[0], Q[1], Q[2]
    EP[E_EDD] = om * om * Q[8] + o1 * om * Q[6]
    EP[E_E3] = om ** 3 * Q[9] + 3.0 * om * om * o1 * Q[8] + om * (o1 * o1 + om * o2) * Q[6]


@nb.njit(cache=True, error_model="numpy", inline="always")
def _point(EP0, EP1, dt, u, out):
    """The shaft-angle quantities at u of a step from their values at its ends: cubic Hermite
    for the angle, quintic for the transmission error (with its rates to the third), linear
    for the motor force."""
    out[E_PHI] = _hermite(EP0[E_PHI], EP0[E_OM], EP1[E_PHI], EP1[E_OM], dt, u)
    out[E_OM] = _hermite_rate(EP0[E_PHI], EP0[E_OM], EP1[E_PHI], EP1[E_OM], dt, u)
    c0 = EP0[E_E]
    c1 = dt * EP0[E_ED]
    c2 = 0.5 * dt * dt * EP0[E_EDD]
    hd1 = dt * EP1[E_ED]
    ha0 = dt * dt * EP0[E_EDD]
    ha1 = dt * dt * EP1[E_EDD]
    y1 = EP1[E_E]
    c3 = -10.0 * c0 - 6.0 * c1 - 1.5 * ha0 + 0.5 * ha1 - 4.0 * hd1 + 10.0 * y1
    c4 = 15.0 * c0 + 8.0 * c1 + 1.5 * ha0 - ha1 + 7.0 * hd1 - 15.0 * y1
    c5 = -6.0 * c0 - 3.0 * c1 - 0.5 * ha0 + 0.5 * ha1 - 3.0 * hd1 + 6.0 * y1
    out[E_E] = c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5))))
    out[E_ED] = (c1 + u * (2 * c2 + u * (3 * c3 + u * (4 * c4 + u * 5 * c5)))) / dt
    out[E_EDD] = (2 * c2 + u * (6 * c3 + u * (12 * c4 + u * 20 * c5))) / (dt * dt)
    out[E_E3] = (6 * c3 + u * (24 * c4 + u * 60 * c5)) / (dt * dt * dt)
    out[E_F0] = EP0[E_F0] + (EP1[E_F0] - EP0[E_F0]) * u
