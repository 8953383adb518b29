"""Pair minima: every pair's minimum distance over the continuous path, and its entries
into and exits from W and Omega.

A bound from the ends of each step settles most steps (:func:`_settled`), and a settled
pair is not looked at again for as many steps as the two agents' largest speeds so far
allow (until one of them grows); only a step whose minimum may lie inside it, or that may
reach W, gets the closest approach of the pair's cubic Hermite path (:func:`_pair_step`,
cbca.core.geometry). The minima are those of a closest approach at every step, bit for
bit (tests/test_pair_minima.py). Above ``CELL_MIN_AGENTS`` agents only pairs in the same
or adjacent cells of a grid of the largest scan radius are looked at, and of those only
the ones that can come within that radius: minima are exact below it, +inf for pairs that
never come that close.
"""

from __future__ import annotations

import math

import numpy as np

from cbca.core._jit import jit
from cbca.core.geometry import closest_approach, end_minimum, minimum_at_an_end
from cbca.core.layout import (
    AS_MAX_SPEED,
    N_PR,
    PR_D,
    PR_R,
    PR_RBAR,
    PR_REG,
    PR_T,
    NeighbourLists,
    PairRows,
)
from cbca.core.record import log_region

CELL_MIN_AGENTS = 64  # above this many agents, pair minima use a cell grid


@jit(_nrt=False)
def region(d, r, r_bar):
    """0 outside W, 1 in W (r <= d <= r_bar), 2 in Omega (d < r)."""
    if d < r:
        return 2
    if d <= r_bar:
        return 1
    return 0


@jit(_nrt=False)
def _cross(ta, da, tb, db, thr):
    """Instant in [ta, tb] where a distance going linearly from da to db crosses thr."""
    if da == db:
        return ta
    f = (da - thr) / (da - db)
    return ta + (tb - ta) * min(1.0, max(0.0, f))


@jit(_nrt=False)
def cell_hash(ix, iy, iz, Hs):
    """The slot of cell (ix, iy, iz) in a table of Hs (a power of 2) slots."""
    return ((ix * 73856093) ^ (iy * 19349663) ^ (iz * 83492791)) & (Hs - 1)


@jit(python=True)
def new_pairs(X, pair_r, pair_rbar, cut):
    """Every pair's row at the start (its distance now, its region) and the grid."""
    N = X.shape[0]
    n = X.shape[1]
    P = N * (N - 1) // 2
    Hs = 1
    while Hs < 2 * N:
        Hs *= 2
    # one row per pair (its minimum, r, r_bar and region side by side: a crowd's pair loop
    # touches one cache line per pair, not five arrays)
    pr = PairRows(
        np.zeros((P, N_PR)),
        np.full(P, -1, dtype=np.int64),
        np.zeros(P),
        np.zeros((N, 3), dtype=np.int64),
        np.zeros(N, dtype=np.int64),
        np.zeros(Hs, dtype=np.int64),
        np.zeros(Hs + 1, dtype=np.int64),
        np.zeros(N, dtype=np.int64),
        np.zeros(N, dtype=np.int64),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n),
    )
    PR = pr.PR
    p = 0
    for a_ in range(N):
        for b_ in range(a_ + 1, N):
            d2 = 0.0
            for c in range(n):
                dd = X[a_, c] - X[b_, c]
                d2 += dd * dd
            d = math.sqrt(d2)
            PR[p, PR_D] = d if (N <= CELL_MIN_AGENTS or d < cut) else np.inf
            PR[p, PR_T] = 0.0
            PR[p, PR_R] = pair_r[p]
            PR[p, PR_RBAR] = pair_rbar[p]
            if pair_r[p] > 0.0:
                PR[p, PR_REG] = region(d, pair_r[p], pair_rbar[p])
            p += 1
    return pr


@jit(_nrt=False)
def build_grid(X, n, cut, pr):
    """Bin the agents into cubic cells of side ``cut`` (a hashed counting sort)."""
    N = X.shape[0]
    Hs = pr.count.shape[0]
    for h in range(Hs):
        pr.count[h] = 0
    for i in range(N):
        ix = int(math.floor(X[i, 0] / cut))
        iy = int(math.floor(X[i, 1] / cut))
        iz = int(math.floor(X[i, 2] / cut)) if n == 3 else 0
        pr.cij[i, 0] = ix
        pr.cij[i, 1] = iy
        pr.cij[i, 2] = iz
        h = cell_hash(ix, iy, iz, Hs)
        pr.key[i] = h
        pr.count[h] += 1
    acc = 0
    for h in range(Hs):
        pr.start[h] = acc
        acc += pr.count[h]
    pr.start[Hs] = acc
    for h in range(Hs):
        pr.count[h] = 0
    for i in range(N):
        h = pr.key[i]
        pr.order[pr.start[h] + pr.count[h]] = i
        pr.count[h] += 1


@jit(_nrt=False)
def neighbours(a_, X, n, far2, pr, above=1):
    """The agents b_ > a_ (every b_ != a_ when ``above`` is not 1) in a_'s cell and the
    adjacent ones, within far of a_, into pr.cand; returns how many."""
    nc = 0
    Hs = pr.count.shape[0]
    zr = 1 if n == 3 else 0
    for dx in range(-1, 2):
        for dy in range(-1, 2):
            for dz in range(-zr, zr + 1):
                jx = pr.cij[a_, 0] + dx
                jy = pr.cij[a_, 1] + dy
                jz = pr.cij[a_, 2] + dz
                h = cell_hash(jx, jy, jz, Hs)
                for m2 in range(pr.start[h], pr.start[h + 1]):
                    b_ = pr.order[m2]
                    if (
                        (b_ <= a_ if above == 1 else b_ == a_)
                        or pr.cij[b_, 0] != jx
                        or pr.cij[b_, 1] != jy
                        or pr.cij[b_, 2] != jz
                    ):
                        continue
                    dd = (X[a_, 0] - X[b_, 0]) ** 2 + (X[a_, 1] - X[b_, 1]) ** 2
                    if n == 3:
                        dd += (X[a_, 2] - X[b_, 2]) ** 2
                    if dd <= far2:
                        pr.cand[nc] = b_
                        nc += 1
    return nc


@jit(_nrt=False)
def _far_reach(N, n, cut, dt, K1X, prevQ):
    """Squared distance beyond which a pair at the step's end stays beyond cut over the
    step: cut + 8 dt vmax (by the bound of :func:`_settled`)."""
    vm2 = 0.0
    for i in range(N):
        a2 = K1X[i, 0] * K1X[i, 0] + K1X[i, 1] * K1X[i, 1]
        b2 = prevQ[i, 0] * prevQ[i, 0] + prevQ[i, 1] * prevQ[i, 1]
        if n == 3:
            a2 += K1X[i, 2] * K1X[i, 2]
            b2 += prevQ[i, 2] * prevQ[i, 2]
        vm2 = max(vm2, max(a2, b2))
    far = cut + 8.0 * dt * math.sqrt(vm2)
    return far * far


@jit(_nrt=False, inline="always")
def pair_minima(s, tc, dt, n_steps, cut, X, prevX, K1X, prevQ, stats, pr, tables, counts, row):
    """The step that ended at tc, for every pair (or, in a crowd, the pairs that can come
    within ``cut``, the largest scan radius): minima, and entries into W and Omega."""
    N = X.shape[0]
    n = X.shape[1]
    far2 = np.inf
    if N > CELL_MIN_AGENTS:
        build_grid(X, n, cut, pr)
        far2 = _far_reach(N, n, cut, dt, K1X, prevQ)
    for a_ in range(N):
        # the agents b_ > a_ to look at: all, or those of the neighbouring cells
        nc = 0
        if N <= CELL_MIN_AGENTS:
            for b_ in range(a_ + 1, N):
                pr.cand[nc] = b_
                nc += 1
        else:
            nc = neighbours(a_, X, n, far2, pr)
        for mc in range(nc):
            _pair(s, tc, dt, n_steps, n, a_, pr.cand[mc], X, prevX, K1X, prevQ, stats, pr,
                  tables, counts, row)  # fmt: skip


@jit(_nrt=False, inline="always")
def _pair(s, tc, dt, n_steps, n, a_, b_, X, prevX, K1X, prevQ, stats, pr, tables, counts, row):
    """The step that ended at tc for the pair (a_, b_), a_ < b_: skipped while settled in
    advance, settled by the bound of :func:`_settled`, or its closest approach."""
    N = X.shape[0]
    p = a_ * N - a_ * (a_ + 1) // 2 + (b_ - a_ - 1)
    vsum = stats[a_, AS_MAX_SPEED] + stats[b_, AS_MAX_SPEED]
    if s <= pr.skip_to[p] and vsum == pr.skip_v[p]:
        return  # settled in advance (below), the speeds as then
    if _settled(s, tc, dt, n_steps, n, a_, b_, p, vsum, X, prevX, K1X, prevQ, pr):
        return
    _pair_step(p, a_, b_, tc, dt, n, prevX, prevQ, X, K1X, pr, tables, counts, row)


# ---- neighbour lists (scan sampling's step loop, cbca.core.scan) ----
#
# A crowd's step loop looks up every agent's neighbours twice a step (sweeps and pair
# minima). Instead of binning everyone into the cell grid each step, the lists of the
# agents within ``reach`` = cut + skin of each agent are built from the grid now and then
# (a Verlet list): while no agent has moved more than (skin - margin)/2 since, every pair
# within cut + margin is on them.


@jit(python=True)
def new_lists(N, n, cap):
    """Empty neighbour lists: ``start`` (N + 1) and ``nbr`` (cap) in CSR form, the
    positions at the last build ``X_at`` (N, n), and ``state``: [entries, reach, builds,
    valid (1/0)]."""
    return NeighbourLists(
        np.zeros(N + 1, dtype=np.int64),
        np.zeros(max(cap, 1), dtype=np.int64),
        np.zeros((N, n)),
        np.zeros(4),
    )


@jit(_nrt=False)
def build_lists(X, n, reach, pr, nl):
    """Every agent's neighbours within ``reach`` at X (from a grid of side ``reach``), in
    the grid's order; the lists become invalid when they do not fit (the caller looks
    agents up in the grid instead until the next build)."""
    N = X.shape[0]
    build_grid(X, n, reach, pr)
    cap = nl.nbr.shape[0]
    m = 0
    for a_ in range(N):
        nl.start[a_] = m
        nc = neighbours(a_, X, n, reach * reach, pr, -1)
        for k in range(nc):
            if m < cap:
                nl.nbr[m] = pr.cand[k]
            m += 1
        for c in range(n):
            nl.X_at[a_, c] = X[a_, c]
    nl.start[N] = m
    nl.state[0] = m
    nl.state[1] = reach
    nl.state[2] += 1
    nl.state[3] = 1.0 if m <= cap else 0.0


@jit(_nrt=False)
def moved_since_build(X, n, nl):
    """The largest distance any agent has moved since the lists were built."""
    N = X.shape[0]
    d2 = 0.0
    for i in range(N):
        e = 0.0
        for c in range(n):
            dd = X[i, c] - nl.X_at[i, c]
            e += dd * dd
        d2 = max(d2, e)
    return math.sqrt(d2)


@jit(_nrt=False, inline="always")
def pair_minima_listed(s, tc, dt, n_steps, cut, X, prevX, K1X, prevQ, stats, pr, nl, tables,
                       counts, row):  # fmt: skip
    """:func:`pair_minima` over the pairs on the neighbour lists (valid, and complete for
    the pairs within ``far`` of :func:`pair_minima`: reach - 2 * moved >= far), else the
    grid's :func:`pair_minima` itself."""
    N = X.shape[0]
    n = X.shape[1]
    far2 = _far_reach(N, n, cut, dt, K1X, prevQ)
    room = nl.state[1] - 2.0 * moved_since_build(X, n, nl)
    if nl.state[3] < 0.5 or room * room < far2:
        pair_minima(s, tc, dt, n_steps, cut, X, prevX, K1X, prevQ, stats, pr, tables, counts,
                    row)  # fmt: skip
        return
    for a_ in range(N):
        for m in range(nl.start[a_], nl.start[a_ + 1]):
            b_ = nl.nbr[m]
            if b_ <= a_:
                continue
            dd = (X[a_, 0] - X[b_, 0]) ** 2 + (X[a_, 1] - X[b_, 1]) ** 2
            if n == 3:
                dd += (X[a_, 2] - X[b_, 2]) ** 2
            if dd <= far2:
                _pair(s, tc, dt, n_steps, n, a_, b_, X, prevX, K1X, prevQ, stats, pr, tables,
                      counts, row)  # fmt: skip


@jit(_nrt=False, inline="always")
def _settled(s, tc, dt, n_steps, n, a_, b_, p, vsum, X, prevX, K1X, prevQ, pr):
    """Whether pair p's step needs no closest approach: a lower bound of its distance over
    the step, and whether the minimum is at an end (:func:`minimum_at_an_end`, the test
    closest_approach makes first). The path stays within 2 dt * its larger end speed of
    the nearer end; that speed is at most sqrt(2) times the sum of the two agents'
    largest speeds so far, so the bound needs no square root: a step is settled when
    min(d2, d2s) > (threshold + slack)^2. Updates the minimum when it is at an end."""
    PR = pr.PR
    e0 = X[a_, 0] - X[b_, 0]
    e1 = X[a_, 1] - X[b_, 1]
    f0 = prevX[a_, 0] - prevX[b_, 0]
    f1 = prevX[a_, 1] - prevX[b_, 1]
    d2 = e0 * e0 + e1 * e1
    d2s = f0 * f0 + f1 * f1
    e2 = 0.0
    f2 = 0.0
    if n == 3:
        e2 = X[a_, 2] - X[b_, 2]
        f2 = prevX[a_, 2] - prevX[b_, 2]
        d2 += e2 * e2
        d2s += f2 * f2
    m2 = min(d2, d2s)
    slack = (2.0 * 1.4142136 * dt) * vsum
    lr = PR[p, PR_RBAR] + slack
    if not (PR[p, PR_R] <= 0.0 or (PR[p, PR_REG] == 0.0 and m2 > lr * lr)):
        return False  # may reach W this step
    # cannot reach W this step: only the minimum may change
    ld = PR[p, PR_D] + slack
    if m2 > ld * ld:
        # Settled, and so are the next k steps while neither agent's largest speed grows:
        # each step moves the nearer-end distance by at most ``slack``, so steps
        # s + 1 .. s + k pass this same test while (k + 1) slack < sqrt(m2) - threshold.
        # The skipped steps would have changed nothing: the numbers are the same.
        thr = PR[p, PR_D]
        if PR[p, PR_R] > 0.0:
            thr = max(thr, PR[p, PR_RBAR])
        if slack > 0.0:
            ahead = (math.sqrt(m2) - thr) * (1.0 - 1e-9) / slack - 2.0
            if ahead >= 1.0:
                pr.skip_to[p] = s + int(min(ahead, float(n_steps)))
                pr.skip_v[p] = vsum
        elif slack == 0.0:  # neither agent has moved yet
            pr.skip_to[p] = n_steps
            pr.skip_v[p] = vsum
        return True
    g0 = prevQ[a_, 0] - prevQ[b_, 0]
    g1 = prevQ[a_, 1] - prevQ[b_, 1]
    h0 = K1X[a_, 0] - K1X[b_, 0]
    h1 = K1X[a_, 1] - K1X[b_, 1]
    c0 = e0 - f0
    c1 = e1 - f1
    cc = c0 * c0 + c1 * c1
    cp = c0 * f0 + c1 * f1
    gs_ = f0 * g0 + f1 * g1
    ge_ = e0 * h0 + e1 * h1
    if n == 3:
        g2 = prevQ[a_, 2] - prevQ[b_, 2]
        h2 = K1X[a_, 2] - K1X[b_, 2]
        c2 = e2 - f2
        cc += c2 * c2
        cp += c2 * f2
        gs_ += f2 * g2
        ge_ += e2 * h2
    if not minimum_at_an_end(cc, cp, gs_, ge_):
        return False
    dq, sq = end_minimum(d2s, d2)
    if dq < PR[p, PR_D]:
        PR[p, PR_D] = dq
        PR[p, PR_T] = tc - dt + sq * dt
    return True


@jit(_nrt=False)
def _pair_step(p, a_, b_, tc, dt, n, prevX, prevQ, X, K1X, pr, tables, counts, row):
    """Closest approach of pair p = (a_, b_) over the step that ended at tc, and its
    entries into and exits from W and Omega. Called for the steps that the bound of
    :func:`_settled` cannot settle."""
    PR = pr.PR
    p0, q0, p1, q1 = pr.p0, pr.q0, pr.p1, pr.q1
    d2 = 0.0
    for c in range(n):
        p0[c] = prevX[a_, c] - prevX[b_, c]
        q0[c] = prevQ[a_, c] - prevQ[b_, c]
        p1[c] = X[a_, c] - X[b_, c]
        q1[c] = K1X[a_, c] - K1X[b_, c]
        d2 += p1[c] * p1[c]
    rr = PR[p, PR_R]
    d_end = math.sqrt(d2)
    dm, sm = closest_approach(p0, q0, p1, q1, dt)
    tm = tc - dt + sm * dt
    if dm < PR[p, PR_D]:
        PR[p, PR_D] = dm
        PR[p, PR_T] = tm
    if rr > 0.0:
        rb = PR[p, PR_RBAR]
        new_reg = region(d_end, rr, rb)
        old = int(PR[p, PR_REG])
        deepest = max(old, max(new_reg, region(dm, rr, rb)))
        if deepest != old or new_reg != old:
            d_start = 0.0
            for c in range(n):
                d_start += p0[c] * p0[c]
            d_start = math.sqrt(d_start)
            for lvl in range(old + 1, deepest + 1):
                thr = rb if lvl == 1 else rr
                log_region(
                    tables, counts, row, _cross(tc - dt, d_start, tm, dm, thr), a_, b_, lvl, dm
                )
            for lvl in range(deepest, new_reg, -1):
                thr = rb if lvl == 1 else rr
                log_region(tables, counts, row, _cross(tm, dm, tc, d_end, thr), a_, b_, -lvl, d_end)
            PR[p, PR_REG] = new_reg
