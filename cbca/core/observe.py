"""Observation schedules: when each observer samples whom, (4.8)-(4.9).

One schedule per ordered pair without O(N^2) work per step: an observer *tracks* the
agents it has in range, each with its own schedule from its sampling law, and samples
every agent it does not track at its *far ticks*, spaced by the law's far-field period
T(R). A far tick that finds an agent within range starts a tracked schedule for it; a
tracked sample that finds the agent out of range ends it and makes a far tick at once (the
far clock re-anchors there). So an untracked agent is sampled at least as often as the law
asks, and with two agents the schedule is exactly the per-pair law. "In range" is
||x - y|| <= R when samples beyond R give nothing (``held = 0``, the physical reading);
with ``held = 1`` (y(t_k) held even beyond R, the literal reading of (4.8)) it is
R + eta_x T(R), beyond which a held sample cannot produce any ua before the next one. While
an observer tracks every other agent it has no far ticks.

How the schedules are organised lives here only (:class:`cbca.core.layout.Schedules`):
the step loop asks :func:`earliest` when the next sample is due and calls :func:`observe`.
"""

from __future__ import annotations

import math

import numpy as np

from cbca.core._jit import jit
from cbca.core.geometry import hermite, hermite_basis
from cbca.core.layout import KIND_STRATEGY, SP_DELAY, SP_ETA_X, SP_HELD, SP_R, Schedules
from cbca.core.record import log_far_tick, log_sample
from cbca.core.sampling import LP_DT, LP_R

EPS_T = 1e-12  # two instants closer than this (s) are the same instant


@jit(_nrt=False)
def _count_strategy(kind):
    # a loop, not np.sum: a cached np.sum makes every warm load import numba.np.arraymath
    # (and, through its BLAS check, scipy.linalg): benchmarks/README.md, start-up
    m = 0
    for i in range(kind.shape[0]):
        if kind[i] == KIND_STRATEGY:
            m += 1
    return m


@jit(python=True)
def new_schedules(kind, laws, law_slot, LP, SP):
    """Empty schedules; each observer's first far tick at its first-sample time."""
    N = kind.shape[0]
    cap = max(N - 1, 1)
    sch = Schedules(
        np.zeros(N, dtype=np.int64),
        np.full((N, cap), -1, dtype=np.int64),
        np.zeros((N, cap)),
        np.zeros((N, cap, 3)),
        np.zeros((N, N), dtype=np.int64),
        np.full(N, np.inf),
        np.full(N, np.inf),
        np.zeros(N),
        np.zeros(N),
        np.empty(_count_strategy(kind), dtype=np.int64),
    )
    m = 0
    for i in range(N):
        if kind[i] == KIND_STRATEGY:
            sch.strat[m] = i
            m += 1
            sch.T_far[i] = laws[law_slot[i]](LP[i, LP_R], False, LP[i])
            sch.far_next[i] = SP[i, SP_DELAY]
            sch.nxt[i] = sch.far_next[i]
            sch.scan_radius[i] = SP[i, SP_R]
            if SP[i, SP_HELD] > 0.5:
                sch.scan_radius[i] = SP[i, SP_R] + SP[i, SP_ETA_X] * max(sch.T_far[i], LP[i, LP_DT])
    return sch


@jit(_nrt=False)
def earliest(sch):
    """The earliest of the observers' next sample instants (inf without observers)."""
    t = np.inf
    for m in range(sch.strat.shape[0]):
        t = min(t, sch.nxt[sch.strat[m]])
    return t


@jit(_nrt=False)
def _next_event(i, sch):
    te = sch.far_next[i]
    for k in range(sch.ntrk[i]):
        if sch.trk_next[i, k] < te:
            te = sch.trk_next[i, k]
    return te


@jit(_nrt=False)
def still_tracked(d, R_i, held, scan_r):
    """A tracked agent sampled at distance d stays tracked: within R, or, when samples
    beyond R are held, within the scan radius (else its schedule ends and a far tick
    comes at once)."""
    return d <= R_i or (held and d < scan_r)


@jit(_nrt=False)
def _distance(pos, i, j):
    return math.sqrt(
        (pos[i, 0] - pos[j, 0]) ** 2 + (pos[i, 1] - pos[j, 1]) ** 2 + (pos[i, 2] - pos[j, 2]) ** 2
    )


@jit(_nrt=False)
def observe(i, tc, t_next_step, pos, laws, law_slot, LP, SP, sch, tables, counts, row, y3, dt):
    """Observer i's samples due at tc, (4.8)-(4.9); ``pos`` (N, 3) holds everyone at tc.

    Logs them and sets ``sch.nxt[i]`` to i's next sample instant.
    """
    law = laws[law_slot[i]]
    R_i = SP[i, SP_R]
    held = SP[i, SP_HELD] > 0.5
    rescan = sch.far_next[i] <= tc + EPS_T
    k = 0
    while k < sch.ntrk[i]:
        if sch.trk_next[i, k] > tc + EPS_T:
            k += 1
            continue
        j = sch.trk_j[i, k]
        d = _distance(pos, i, j)
        seen = d <= R_i
        for c in range(3):
            y3[c] = pos[j, c]
        if still_tracked(d, R_i, held, sch.scan_radius[i]):
            T = law(min(d, R_i), seen, LP[i])  # (4.9)
            sch.trk_next[i, k] = t_next_step if T <= 0.0 else tc + T
            for c in range(3):
                sch.trk_y[i, k, c] = pos[j, c]  # (4.8): y_k held until the next sample
            k += 1
        else:
            T = sch.T_far[i]
            # out of range: its schedule ends and a far tick happens now
            last = sch.ntrk[i] - 1
            sch.trk_j[i, k] = sch.trk_j[i, last]
            sch.trk_next[i, k] = sch.trk_next[i, last]
            for c in range(3):
                sch.trk_y[i, k, c] = sch.trk_y[i, last, c]
            sch.ntrk[i] = last
            sch.is_trk[i, j] = 0
            rescan = True
        log_sample(tables, counts, row, tc, i, j, T, d, seen, y3, dt)
    if rescan:
        _far_tick(i, tc, t_next_step, pos, law, LP, R_i, sch, tables, counts, row, y3, dt)
    sch.nxt[i] = _next_event(i, sch)


@jit(_nrt=False)
def _far_tick(i, tc, t_next_step, pos, law, LP, R_i, sch, tables, counts, row, y3, dt):
    """Observer i samples every agent it does not track; those in range get a schedule."""
    N = pos.shape[0]
    for j in range(N):
        if j == i or sch.is_trk[i, j] == 1:
            continue
        d = _distance(pos, i, j)
        if d < sch.scan_radius[i] or d <= R_i:
            seen = d <= R_i
            T = law(min(d, R_i), seen, LP[i])  # (4.9)
            m = sch.ntrk[i]
            sch.trk_j[i, m] = j
            sch.trk_next[i, m] = t_next_step if T <= 0.0 else tc + T
            for c in range(3):
                sch.trk_y[i, m, c] = pos[j, c]
                y3[c] = pos[j, c]
            sch.ntrk[i] = m + 1
            sch.is_trk[i, j] = 1
            log_sample(tables, counts, row, tc, i, j, T, d, seen, y3, dt)
    sch.far_next[i] = t_next_step if sch.T_far[i] <= 0.0 else tc + sch.T_far[i]
    if sch.ntrk[i] == N - 1:
        sch.far_next[i] = np.inf  # all tracked: no far tick until one is dropped
    log_far_tick(tables, counts, row, tc, i, sch.T_far[i], dt)


@jit(_nrt=False)
def position_at(j, s, X, KX, Xn, Qn, H, n, out3):
    """Agent j's position at fraction s of the current step (its Hermite path) into out3."""
    b = hermite_basis(s)
    for c in range(n):
        out3[c] = hermite(b, X[j, c], KX[j, c], Xn[j, c], Qn[j, c], H)
    for c in range(n, 3):
        out3[c] = 0.0


@jit(_nrt=False)
def positions_inside(i, te, tc, H, X, K1X, Xn, Qn, n, SP, sch, pos, y3, vstep):
    """The positions :func:`observe` reads at te inside the step from tc (pass 2): i's own
    from its split path (Xn[i]), the others' from their Hermite paths over the step; those
    of the agents due now, and everyone's only when a far tick comes (due, or because a
    due agent is out of range: the test :func:`observe` makes, made here first)."""
    N = X.shape[0]
    fr = (te - tc) / H
    for c in range(3):
        pos[i, c] = Xn[i, c] if c < n else 0.0
    R_i = SP[i, SP_R]
    held = SP[i, SP_HELD] > 0.5
    rescan = sch.far_next[i] <= te + EPS_T
    for k in range(sch.ntrk[i]):
        if sch.trk_next[i, k] <= te + EPS_T:
            j = sch.trk_j[i, k]
            position_at(j, fr, X, K1X, Xn, Qn, H, n, y3)
            for c in range(3):
                pos[j, c] = y3[c]
            if not still_tracked(_distance(pos, i, j), R_i, held, sch.scan_radius[i]):
                rescan = True
    if rescan:
        reach = sch.scan_radius[i] + 2.0 * vstep * H + 1e-9
        for j in range(N):
            if j == i or sch.is_trk[i, j] == 1:
                continue  # tracked ones: filled above if due
            # agents beyond reach at the step's start are beyond range at te too: their
            # start positions do (no Hermite path needed)
            dj = 0.0
            for c in range(n):
                dj += (X[i, c] - X[j, c]) ** 2
            if dj > reach * reach:
                for c in range(3):
                    pos[j, c] = X[j, c] if c < n else 0.0
                continue
            position_at(j, fr, X, K1X, Xn, Qn, H, n, y3)
            for c in range(3):
                pos[j, c] = y3[c]
