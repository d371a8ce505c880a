"""
The compiled limit (not a test, not part of the package): the arm under SMC written out in numba.

The scenario of ``bench/kernel.py`` (arm, SMC with a saturation boundary
layer, 1 kHz, one RK4 step a period), hand-written as one numba function
with the arm's equations and the law inlined: what a compiled loop of this
scenario costs at best on this machine.  A single run logs every period
(state, command, effort, s); the batch keeps the metric sums of
``simulate_batch`` per member, its members spread over numba's threads.
Only the benchmark uses it: the package's compiled loop calls the models'
own equations instead (``smc_control.loop.compiled``).
"""

import math

import numba
import numpy as np


@numba.njit(inline='always', error_model='numpy')
def _derivative(t, x, u, p, g, out):
    p1, p2, p3, p4, p5 = p[0], p[1], p[2], p[3], p[4]
    c2, s2 = math.cos(x[1]), math.sin(x[1])
    g12 = g * p5 * math.cos(x[0] + x[1])
    rhs1 = u[0] + p3 * s2 * (2.0 * x[2] + x[3]) * x[3] - p4 * g * math.cos(x[0]) - g12
    rhs2 = u[1] - p3 * s2 * x[2] * x[2] - g12
    h11 = p1 + p2 + 2.0 * p3 * c2
    h12 = p2 + p3 * c2
    det = h11 * p2 - h12 * h12
    out[0], out[1] = x[2], x[3]
    out[2] = (p2 * rhs1 - h12 * rhs2) / det
    out[3] = (h11 * rhs2 - h12 * rhs1) / det


@numba.njit(inline='always', error_model='numpy')
def _period(t, x, rp, rv, ra, p, nominal, g, lam, k, layer, dt, limit, u, s, work):
    p1, p2, p3, p4, p5 = nominal[0], nominal[1], nominal[2], nominal[3], nominal[4]
    a = work[5]
    for i in range(2):
        e, de = rp[i] - x[i], rv[i] - x[2 + i]
        s[i] = lam[i] * e + de
        a[i] = ra[i] + lam[i] * de + k[i] * min(max(s[i] / layer, -1.0), 1.0)
    c2, s2 = math.cos(x[1]), math.sin(x[1])
    g12 = g * p5 * math.cos(x[0] + x[1])
    h12 = p2 + p3 * c2
    u[0] = ((p1 + p2 + 2.0 * p3 * c2) * a[0] + h12 * a[1] - p3 * s2 * x[3] * (2.0 * x[2] + x[3])
            + p4 * g * math.cos(x[0]) + g12)
    u[1] = h12 * a[0] + p2 * a[1] + p3 * s2 * x[2] * x[2] + g12
    for i in range(2):
        u[i] = min(max(u[i], -limit), limit)
    k1, k2, k3, k4, stage = work[0], work[1], work[2], work[3], work[4]
    h = dt
    _derivative(t, x, u, p, g, k1)
    for i in range(4):
        stage[i] = x[i] + 0.5 * h * k1[i]
    _derivative(t + 0.5 * h, stage, u, p, g, k2)
    for i in range(4):
        stage[i] = x[i] + 0.5 * h * k2[i]
    _derivative(t + 0.5 * h, stage, u, p, g, k3)
    for i in range(4):
        stage[i] = x[i] + h * k3[i]
    _derivative(t + h, stage, u, p, g, k4)
    for i in range(4):
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@numba.njit(error_model='numpy')
def single(x0, rp, rv, ra, p, nominal, g, lam, k, layer, dt, limit, states, efforts, slog):
    """Run one closed loop, logging every period."""
    x = x0.copy()
    u, s = np.empty(2), np.empty(2)
    work = np.empty((6, 4))
    for step in range(rp.shape[0]):
        states[step] = x
        _period(step * dt, x, rp[step], rv[step], ra[step], p, nominal, g, lam, k, layer, dt,
                limit, u, s, work)
        efforts[step] = u
        slog[step] = s
    return x


@numba.njit(parallel=True, error_model='numpy')
def batch(x0, rp, rv, ra, plants, nominal, g, lam, k, layer, dt, limit, sums):
    """Run every member (one row of ``plants`` each), keeping squared error, peak and variation."""
    for b in numba.prange(plants.shape[0]):
        x = x0.copy()
        u, s, previous = np.empty(2), np.empty(2), np.zeros(2)
        work = np.empty((6, 4))
        for step in range(rp.shape[0]):
            for i in range(2):
                e = rp[step, i] - x[i]
                sums[b, 0, i] += e * e
            _period(step * dt, x, rp[step], rv[step], ra[step], plants[b], nominal, g, lam, k,
                    layer, dt, limit, u, s, work)
            for i in range(2):
                sums[b, 1, i] = max(sums[b, 1, i], abs(u[i]))
                sums[b, 2, i] += abs(u[i] - previous[i])
                previous[i] = u[i]
