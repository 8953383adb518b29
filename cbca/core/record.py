"""What a run keeps: event rows, the per-agent statistics and the recorded state.

Event tables have a fixed capacity (cbca.core.layout.Tables); :func:`put` counts every row
and writes those that fit, so the caller learns the size it needs and runs again (the
tables are never reallocated inside the loop: an array variable rebound in the step loop
makes numba refcount it on every iteration, which cost 10x the step itself).
"""

from __future__ import annotations

import math

from cbca.core._jit import jit
from cbca.core.layout import (
    AS_MAX_45,
    AS_MAX_SPEED,
    AS_MAX_SPEED_EXCESS,
    AS_MAX_U,
    AS_MAX_UA,
    AS_T_45_EXCEED,
    AS_T_MAX_SPEED,
    AS_T_MAX_U,
    AS_T_SPEED_EXCEED,
    KIND_STRATEGY,
    T_COINC,
    T_GAMMA,
    T_OBS,
    T_REGION,
    T_SCAN,
)
from cbca.core.trajectory import desired_cached

# Columns of the per-step scratch ``aux`` (strategy agents, at k1).
AUX_UA = 0  # ||ua||
AUX_45 = 1  # ||xdd_d + kappa xd_d|| (4.5)
AUX_COINC = 2  # coincidences x = y_k


@jit(_nrt=False, inline="always")
def put(buf, counts, k, row):
    """Write ``row`` as the next row of table ``buf`` (number k) if it fits; count it.
    (Inlined: called with each table's number as a constant, it would otherwise compile
    once per table.)"""
    n = counts[k]
    if n < buf.shape[0]:
        for c in range(buf.shape[1]):
            buf[n, c] = row[c]
    counts[k] = n + 1


@jit(_nrt=False)
def log_sample(tables, counts, row, t, i, j, T, d, seen, y3, dt):
    """A sample of j by observer i at t; T <= 0 (every step) is logged as dt."""
    row[0] = t
    row[1] = i
    row[2] = j
    row[3] = T if T > 0.0 else dt
    row[4] = d
    row[5] = 1.0 if seen else 0.0
    row[6] = y3[0]
    row[7] = y3[1]
    row[8] = y3[2]
    put(tables.obs, counts, T_OBS, row)


@jit(_nrt=False)
def log_far_tick(tables, counts, row, t, i, T, dt):
    row[0] = t
    row[1] = i
    row[2] = T if T > 0.0 else dt
    put(tables.scans, counts, T_SCAN, row)


@jit(_nrt=False)
def log_gamma(tables, counts, row, t, i, hg, g):
    row[0] = t
    row[1] = i
    row[2] = hg
    row[3] = g
    put(tables.gev, counts, T_GAMMA, row)


@jit(_nrt=False)
def log_region(tables, counts, row, t, a, b, code, d):
    row[0] = t
    row[1] = a
    row[2] = b
    row[3] = code
    row[4] = d
    put(tables.rev, counts, T_REGION, row)


@jit(_nrt=False, inline="always")
def log_coincidences(tc, N, n, X, kind, aux, sch, tables, counts, row):
    """Rows for the observers that sit exactly on a held sample at tc (the law counted
    them in ``aux``)."""
    for i in range(N):
        if kind[i] == KIND_STRATEGY and aux[i, AUX_COINC] > 0.0:
            for k in range(sch.ntrk[i]):
                dd2 = 0.0
                for c in range(n):
                    dd = X[i, c] - sch.trk_y[i, k, c]
                    dd2 += dd * dd
                if dd2 == 0.0:
                    row[0] = tc
                    row[1] = i
                    row[2] = sch.trk_j[i, k]
                    put(tables.cev, counts, T_COINC, row)


@jit(_nrt=False, inline="always")
def update_stats(tc, N, n, K1X, K1V, kind, aux, stats, speed_limit, speed_thr2, lim45):
    """The per-agent maxima and first violations at tc from the stage-1 derivatives (speed
    and u) and the law's ``aux`` (||ua||, the (4.5) norm)."""
    for i in range(N):
        sp2 = K1X[i, 0] * K1X[i, 0] + K1X[i, 1] * K1X[i, 1]
        u2 = K1V[i, 0] * K1V[i, 0] + K1V[i, 1] * K1V[i, 1]
        if n == 3:
            sp2 += K1X[i, 2] * K1X[i, 2]
            u2 += K1V[i, 2] * K1V[i, 2]
        # square roots only when a maximum or a bound is passed (most steps pass none)
        if sp2 > stats[i, AS_MAX_SPEED] ** 2 or sp2 > speed_thr2[i]:
            sp = math.sqrt(sp2)
            if sp > stats[i, AS_MAX_SPEED]:
                stats[i, AS_MAX_SPEED] = sp
                stats[i, AS_T_MAX_SPEED] = tc
            excess = sp - speed_limit[i]
            if excess > 1e-9 * speed_limit[i] + 1e-12:
                if stats[i, AS_T_SPEED_EXCEED] < 0.0:
                    stats[i, AS_T_SPEED_EXCEED] = tc
                if excess > stats[i, AS_MAX_SPEED_EXCESS]:
                    stats[i, AS_MAX_SPEED_EXCESS] = excess
        if u2 > stats[i, AS_MAX_U] ** 2:
            un = math.sqrt(u2)
            if un > stats[i, AS_MAX_U]:
                stats[i, AS_MAX_U] = un
                stats[i, AS_T_MAX_U] = tc
        if kind[i] == KIND_STRATEGY:
            if aux[i, AUX_UA] > stats[i, AS_MAX_UA]:
                stats[i, AS_MAX_UA] = aux[i, AUX_UA]
            if aux[i, AUX_45] > stats[i, AS_MAX_45]:
                stats[i, AS_MAX_45] = aux[i, AUX_45]
            if aux[i, AUX_45] > lim45[i] and stats[i, AS_T_45_EXCEED] < 0.0:
                stats[i, AS_T_45_EXCEED] = tc


@jit(_nrt=False)
def record_state(m, tc, N, n, X, K1X, K1V, aux, gam, TRJ, DC, rec):
    """Record m: the state at tc, its derivative (velocity, u), ||ua||, gamma and the
    tracking error (every agent's stage 1 has put x_d(tc) in the cache DC)."""
    rec.t[m] = tc
    for i in range(N):
        for c in range(n):
            rec.x[m, i, c] = X[i, c]
            rec.v[m, i, c] = K1X[i, c]
            rec.u[m, i, c] = K1V[i, c]
        rec.s[m, i, 0] = aux[i, AUX_UA]
        rec.s[m, i, 1] = gam[i]
        q = desired_cached(i, tc, TRJ, DC)
        e2 = (X[i, 0] - q[0]) ** 2 + (X[i, 1] - q[1]) ** 2
        if n == 3:
            e2 += (X[i, 2] - q[2]) ** 2
        rec.s[m, i, 2] = math.sqrt(e2)
