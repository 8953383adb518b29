"""The step loop of scan sampling: every observer samples all its neighbours at once.

Scan sampling (docs/multi-agent.md, section 5) is the observation model of crowds: an
observer takes every agent within R at the same instants (a sensor sweep, (4.8)) and its
next sweep comes after the T_k of its sampling law (4.9) evaluated at the nearest observed
distance (R when it saw nobody). One schedule per observer instead of one per ordered
pair, so an agent-step costs O(k) for k neighbours. The per-pair schedules of the chapter
stay in cbca.core.simulate.

Sweeps lie on the integration grid: a hold is T_k rounded down to whole steps (at least
one), never longer than the law allows, which keeps the sampling claim of
docs/multi-agent.md (section 5); the API refuses dt > T0, where one step would be longer.
So no step is ever split, and each strategy agent's RK4 step needs only its own state and
its held samples: the strategy agents of a step are independent of each other and run in
parallel over agents (``threads`` > 1), each agent's arithmetic the same whatever the
thread count, so the numbers are bit-identical for any number of threads. Everything
that writes a shared table (observations, gamma switches, pair minima, records) runs
serially, in agent order.

How an agent combines its samples is its ``SP_COMBINE`` (cbca.core.law: the chapter's
sum, or "guard"); with at most one held sample both are the chapter's law. The law,
RK4, pair minima and what is kept are the same functions as cbca.core.simulate's.

The run-time certificate (docs/multi-agent.md, section 4a): at each step's start, an
observer whose law does not reduce to the two-agent law with one neighbour (guard: two
or more held samples within h, widened by what it can move in a step; sum: two or more
within R) fails the certificate of every pair it forms with those neighbours that may be
in W during the step. The first such instant per pair, the observer and one of the other
neighbours are returned (``cert``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from cbca.core._jit import (
    address,
    jit,
)
from cbca.core.integrate import rk4_stage, rk4_sum, stage_step, stage_time
from cbca.core.law import (
    COMBINE_GUARD,
    control,
    feedforward_norm,
    gamma_of,
    h_gamma,
    terms_combined,
)
from cbca.core.layout import (
    KIND_STRATEGY,
    N_TABLES,
    SP_COMBINE,
    SP_DEADLOCK,
    SP_DELAY,
    SP_ETA_X,
    SP_H,
    SP_R,
    STATUS_BEHAVIOUR,
    STATUS_CAPACITY,
    STATUS_INTERRUPTED,
    STATUS_NONFINITE,
    STATUS_OK,
    T_OBS,
)
from cbca.core.motion import (
    CONTROL_LEN,
    CTL_STEPS,
    CTL_STOP,
    POLL_EVERY,
    TRIG_EXACT_EVERY,
    first_nonfinite,
    new_motion,
    new_stats,
    run_thresholds,
)
from cbca.core.pairs import (
    CELL_MIN_AGENTS,
    build_lists,
    moved_since_build,
    neighbours,
    new_lists,
    new_pairs,
    pair_minima,
    pair_minima_listed,
)
from cbca.core.record import (
    AUX_45,
    AUX_COINC,
    AUX_UA,
    log_coincidences,
    log_gamma,
    put,
    record_state,
    update_stats,
)
from cbca.core.trajectory import desired3_pair, desired_cached

__all__ = ["CONTROL_LEN", "simulate_scan"]

#: Columns of the per-agent sweep statistics (SS).
SS_KMAX = 0  # the most samples one sweep held
SS_BRAKE = 1  # RK4 stages at which the guard's cone was empty (braking)
SS_CONE = 2  # RK4 stages that used the cone (several samples within h)
SS_SWEEPS = 3  # sweeps taken
N_SS = 4
CERT_CAP = 4  # certificate failures one observer keeps per step (more: found again)


class Sweeps(NamedTuple):
    """Every observer's held samples under scan sampling (one sweep schedule each)."""

    ntrk: np.ndarray  # (N,) int64: how many samples observer i holds
    trk_j: np.ndarray  # (N, K) int64: of whom, in slots 0 .. ntrk[i] - 1
    trk_y: np.ndarray  # (N, K, 3): the held samples y_k (4.8)
    t_k: np.ndarray  # (N,): the instant of i's last sweep (all its samples' age origin)
    nxt: np.ndarray  # (N,) int64: the step of i's next sweep
    none: np.ndarray  # (N,) int64 zeros: "no samples", for the tracking part of the law
    XS: np.ndarray  # (4, N, n) the strategy agents' stage positions (behaviour kernels)
    VS: np.ndarray  # (4, N, n) ... and velocities
    gnew: np.ndarray  # (N,) gamma decided at a step's start (logged serially)
    hg: np.ndarray  # (N,) h_gamma then
    stats: np.ndarray  # (N, N_SS)
    cand: np.ndarray  # (N,) int64 scratch: one sweep's candidates
    cert_n: np.ndarray  # (N,) int64: pairs of observer i failing the certificate this step
    cert_j: np.ndarray  # (N, CERT_CAP) int64: ... their other agent
    cert_o: np.ndarray  # (N, CERT_CAP) int64: ... and another neighbour acting then


@jit(python=True)
def new_sweeps(N, n, K, SP, kind, dt):
    """Empty sweeps; each observer's first at the first step at or after its first-sample
    time."""
    sw = Sweeps(
        np.zeros(N, dtype=np.int64),
        np.full((N, K), -1, dtype=np.int64),
        np.zeros((N, K, 3)),
        np.zeros(N),
        np.full(N, -1, dtype=np.int64),
        np.zeros(N, dtype=np.int64),
        np.zeros((4, N, n)),
        np.zeros((4, N, n)),
        np.zeros(N),
        np.zeros(N),
        np.zeros((N, N_SS)),
        np.zeros(N, dtype=np.int64),
        np.zeros(N, dtype=np.int64),
        np.zeros((N, CERT_CAP), dtype=np.int64),
        np.zeros((N, CERT_CAP), dtype=np.int64),
    )
    for i in range(N):
        if kind[i] == KIND_STRATEGY:
            sw.nxt[i] = int(math.ceil(SP[i, SP_DELAY] / dt - 1e-9))
    return sw


@jit(python=True)
def _sweep_cut(kind, SP):
    """Reach of the sweeps (the neighbour lists hold at least it): the largest R, + 1 m."""
    cut = 0.0
    for i in range(kind.shape[0]):
        if kind[i] == KIND_STRATEGY:
            cut = max(cut, SP[i, SP_R])
    return cut + 1.0 if cut > 0.0 else 1e300


@jit(python=True)
def _pair_cut(kind, SP):
    """Reach of the pair minima in a crowd: the largest h (where (4.7) saturates), + 1 m. A
    pair's minimum is exact while it comes closer than this, +inf if it never does
    (cbca.core.pairs)."""
    cut = 0.0
    for i in range(kind.shape[0]):
        if kind[i] == KIND_STRATEGY:
            cut = max(cut, SP[i, SP_H])
    return cut + 1.0 if cut > 0.0 else 1e300


@jit(_nrt=False, python=True)
def _fastest(speed_limit):
    """The largest finite speed limit of the run (10 m/s if none is finite)."""
    v = 0.0
    for i in range(speed_limit.shape[0]):
        if speed_limit[i] < np.inf:
            v = max(v, speed_limit[i])
    return v if v > 0.0 else 10.0


@jit(_nrt=False)
def hold_steps(T, dt):
    """A hold of T seconds on the integration grid: rounded down to whole steps, at least
    one (T <= 0, "every step", is one)."""
    if T <= 0.0:
        return 1
    return max(1, int(math.floor(T / dt + 1e-9)))


@jit(_nrt=False)
def _candidates(i, X, n, R2, pr, sw, grid, nl):
    """The agents j != i within sqrt(R2) of agent i at the state X, into sw.cand: from the
    neighbour lists when ``grid`` is 2 (they are complete for R), else from the cell grid
    (built at X) when ``grid`` is 1, else all in index order; returns how many."""
    N = X.shape[0]
    nc = 0
    if grid == 2:
        for m in range(nl.start[i], nl.start[i + 1]):
            j = nl.nbr[m]
            dd = (X[i, 0] - X[j, 0]) ** 2 + (X[i, 1] - X[j, 1]) ** 2
            if n == 3:
                dd += (X[i, 2] - X[j, 2]) ** 2
            if dd <= R2:
                sw.cand[nc] = j
                nc += 1
        return nc
    if grid == 0:
        for j in range(N):
            if j == i:
                continue
            dd = (X[i, 0] - X[j, 0]) ** 2 + (X[i, 1] - X[j, 1]) ** 2
            if n == 3:
                dd += (X[i, 2] - X[j, 2]) ** 2
            if dd <= R2:
                sw.cand[nc] = j
                nc += 1
        return nc
    nc = neighbours(i, X, n, R2, pr, 0)  # the grid's cells around i (cbca.core.pairs)
    for k in range(nc):
        sw.cand[k] = pr.cand[k]
    return nc


@jit(_nrt=False)
def sweep(i, s, tc, X, n, laws, law_slot, LP, SP, sw, pr, grid, nl, tables, counts, row, dt):
    """Observer i's sweep at step s (time tc, positions X): it holds every agent within R
    (4.8) and its next sweep comes after T_k of its law at the nearest distance (4.9),
    rounded down to whole steps. Logs one observation row (the nearest neighbour, whose
    distance set T_k, or observed = -1). Returns how many agents were within R (more
    than the capacity K means: run again with a larger one)."""
    R_i = SP[i, SP_R]
    K = sw.trk_j.shape[1]
    nc = _candidates(i, X, n, R_i * R_i, pr, sw, grid, nl)
    dn = R_i
    jn = -1
    k = 0
    for m in range(nc):
        j = sw.cand[m]
        d2 = 0.0
        for c in range(n):
            dd = X[i, c] - X[j, c]
            d2 += dd * dd
        d = math.sqrt(d2)
        if k < K:
            sw.trk_j[i, k] = j
            for c in range(3):
                sw.trk_y[i, k, c] = X[j, c] if c < n else 0.0
        k += 1
        if d < dn or jn < 0:
            if d < dn:
                dn = d
            jn = j
    sw.ntrk[i] = min(k, K)
    sw.t_k[i] = tc
    T = laws[law_slot[i]](min(dn, R_i), jn >= 0, LP[i])  # (4.9) at the nearest neighbour
    steps = hold_steps(T, dt)
    sw.nxt[i] = s + steps
    if k > sw.stats[i, SS_KMAX]:
        sw.stats[i, SS_KMAX] = k
    sw.stats[i, SS_SWEEPS] += 1
    row[0] = tc
    row[1] = i
    row[2] = jn
    row[3] = steps * dt  # the hold actually used
    row[4] = dn
    row[5] = 1.0 if jn >= 0 else 0.0
    for c in range(3):
        row[6 + c] = X[jn, c] if (jn >= 0 and c < n) else 0.0
    put(tables.obs, counts, T_OBS, row)
    return k


@jit(_nrt=False)
def _certify(i, tc, dt, X, n, ag, sw, cert_t, cert_obs, cert_oth, pair_rbar, direct):
    """The certificate's test at the step's start for observer i (module docstring): if it
    holds several samples that may act on it during the step (within h, or R for the
    summed law, plus what it moves in a step), the pairs with those neighbours that may be
    in W during the step fail; they go to ``sw.cert_j`` with another acting neighbour in
    ``sw.cert_o`` (the first CERT_CAP; ``sw.cert_n`` counts them all). Reads ``cert_t``
    only (pairs failed already are skipped), so observers can run in parallel;
    :func:`_certify_record` writes the failures. ``direct`` (serial only): write them into
    the certificate arrays at once instead."""
    N = X.shape[0]
    sw.cert_n[i] = 0
    k = sw.ntrk[i]
    if k < 2:
        return
    SP = ag.SP
    guard = int(SP[i, SP_COMBINE]) == COMBINE_GUARD
    reach = (SP[i, SP_H] if guard else SP[i, SP_R]) + SP[i, SP_ETA_X] * dt * (1.0 + 1e-9)
    first = -1
    second = -1
    for q in range(k):
        d2 = 0.0
        for c in range(n):
            dd = X[i, c] - sw.trk_y[i, q, c]
            d2 += dd * dd
        if math.sqrt(d2) <= reach:
            if first < 0:
                first = q
            elif second < 0:
                second = q
                break
    if second < 0:
        return  # at most one sample acts: the two-agent law with it
    m = 0
    for q in range(k):
        d2 = 0.0
        for c in range(n):
            dd = X[i, c] - sw.trk_y[i, q, c]
            d2 += dd * dd
        if math.sqrt(d2) > reach:
            continue
        j = sw.trk_j[i, q]
        a_ = min(i, j)
        b_ = max(i, j)
        p = a_ * N - a_ * (a_ + 1) // 2 + (b_ - a_ - 1)
        if cert_t[p] >= 0.0 or pair_rbar[p] <= 0.0:
            continue
        dij = 0.0
        for c in range(n):
            dd = X[i, c] - X[j, c]
            dij += dd * dd
        near = pair_rbar[p] + (ag.speed_limit[i] + ag.speed_limit[j]) * dt * (1.0 + 1e-9)
        if math.sqrt(dij) <= near + 1e-12:
            other = sw.trk_j[i, second if q == first else first]
            if direct:
                cert_t[p] = tc
                cert_obs[p] = i
                cert_oth[p] = other
            elif m < CERT_CAP:
                sw.cert_j[i, m] = j
                sw.cert_o[i, m] = other
            m += 1
    sw.cert_n[i] = 0 if direct else m


@jit(_nrt=False)
def _certify_record(tc, dt, X, n, ag, sw, strat, cert_t, cert_obs, cert_oth, pair_rbar):
    """The failures :func:`_certify` found, written in observer order: each pair's first
    failing instant, its observer and another acting neighbour."""
    N = X.shape[0]
    cap = sw.cert_j.shape[1]
    for m in range(strat.shape[0]):
        i = strat[m]
        if sw.cert_n[i] == 0:
            continue
        if sw.cert_n[i] > cap:  # (rare) more than the buffer held: again, all of them
            _certify(i, tc, dt, X, n, ag, sw, cert_t, cert_obs, cert_oth, pair_rbar, True)
            continue
        for c in range(sw.cert_n[i]):
            j = sw.cert_j[i, c]
            a_ = min(i, j)
            b_ = max(i, j)
            p = a_ * N - a_ * (a_ + 1) // 2 + (b_ - a_ - 1)
            if cert_t[p] < 0.0:
                cert_t[p] = tc
                cert_obs[p] = i
                cert_oth[p] = sw.cert_o[i, c]


@jit(_nrt=False)
def _strategy_steps(lo, hi, strat, s, tc, t1, dt, ag, mo, sw, cert, pair_rbar):
    """The whole RK4 step of the strategy agents strat[lo:hi], agent by agent (a strategy
    agent's derivative needs only its own state and its held samples): stage 1 at the
    step's start with the switch of (4.24) decided first (h_gamma does not depend on
    gamma; the old gamma is kept in ``sw.gnew`` for the log) and what the step keeps,
    then its desired states at the step's midpoint and end, stages 2-4 and the update
    into Xn, Vn."""
    n = mo.X.shape[1]
    exact = s % TRIG_EXACT_EVERY == 0
    for m in range(lo, hi):
        i = strat[m]
        _certify(i, tc, dt, mo.X, n, ag, sw, cert[0], cert[1], cert[2], pair_rbar, False)
        combine = int(ag.SP[i, SP_COMBINE])
        x2 = mo.X[i, 2] if n == 3 else 0.0
        v2 = mo.V[i, 2] if n == 3 else 0.0
        tm, act, nS, br = terms_combined(
            i,
            tc,
            tc - sw.t_k[i],
            mo.X[i, 0],
            mo.X[i, 1],
            x2,
            ag.SP,
            ag.TRJ,
            mo.DC,
            sw.ntrk,
            sw.trk_y,
            sw.none,
            combine,
            n,
        )
        sw.gnew[i] = mo.gam[i]
        if ag.SP[i, SP_DEADLOCK] > 0.5:
            hg = h_gamma(tm)
            mo.gam[i] = gamma_of(i, hg, act, ag.SP)
            sw.hg[i] = hg
        mo.aux[i, AUX_UA] = tm[3]
        mo.aux[i, AUX_45] = feedforward_norm(tm)
        mo.aux[i, AUX_COINC] = tm[4]
        if nS >= 2:
            sw.stats[i, SS_CONE] += 1
            sw.stats[i, SS_BRAKE] += br
        u0, u1, u2 = control(i, tm, mo.gam[i], mo.V[i, 0], mo.V[i, 1], v2, ag.SP)
        for c in range(n):
            mo.KX[0, i, c] = mo.V[i, c]
            sw.XS[0, i, c] = mo.X[i, c]
            sw.VS[0, i, c] = mo.V[i, c]
        mo.KV[0, i, 0] = u0
        mo.KV[0, i, 1] = u1
        if n == 3:
            mo.KV[0, i, 2] = u2
        # x_d at the step's midpoint and end (cbca.core.trajectory.desired_pairs, per agent)
        desired3_pair(ag.TRJ[i], tc + 0.5 * dt, t1, mo.ROT[i], mo.TRIG[i], exact, mo.DC[i])
        mo.DC[i, 9] = tc + 0.5 * dt
        mo.DC[i, 19] = t1
        for st in range(1, 4):
            hp = stage_step(st, dt)
            ts = stage_time(st, tc, dt, t1)
            x0 = rk4_stage(mo.X[i, 0], hp, mo.KX[st - 1, i, 0])
            x1 = rk4_stage(mo.X[i, 1], hp, mo.KX[st - 1, i, 1])
            v0 = rk4_stage(mo.V[i, 0], hp, mo.KV[st - 1, i, 0])
            v1 = rk4_stage(mo.V[i, 1], hp, mo.KV[st - 1, i, 1])
            x2 = rk4_stage(mo.X[i, 2], hp, mo.KX[st - 1, i, 2]) if n == 3 else 0.0
            v2 = rk4_stage(mo.V[i, 2], hp, mo.KV[st - 1, i, 2]) if n == 3 else 0.0
            tm, act, nS, br = terms_combined(
                i,
                ts,
                ts - sw.t_k[i],
                x0,
                x1,
                x2,
                ag.SP,
                ag.TRJ,
                mo.DC,
                sw.ntrk,
                sw.trk_y,
                sw.none,
                combine,
                n,
            )
            if nS >= 2:
                sw.stats[i, SS_CONE] += 1
                sw.stats[i, SS_BRAKE] += br
            u0, u1, u2 = control(i, tm, mo.gam[i], v0, v1, v2, ag.SP)
            sw.XS[st, i, 0] = x0
            sw.XS[st, i, 1] = x1
            sw.VS[st, i, 0] = v0
            sw.VS[st, i, 1] = v1
            mo.KX[st, i, 0] = v0
            mo.KX[st, i, 1] = v1
            mo.KV[st, i, 0] = u0
            mo.KV[st, i, 1] = u1
            if n == 3:
                sw.XS[st, i, 2] = x2
                sw.VS[st, i, 2] = v2
                mo.KX[st, i, 2] = v2
                mo.KV[st, i, 2] = u2
        K = mo.KX
        Q = mo.KV
        for c in range(n):
            mo.Xn[i, c] = rk4_sum(mo.X[i, c], dt, K[0, i, c], K[1, i, c], K[2, i, c], K[3, i, c])
            mo.Vn[i, c] = rk4_sum(mo.V[i, c], dt, Q[0, i, c], Q[1, i, c], Q[2, i, c], Q[3, i, c])


# Every strategy agent's step, in index order or in chunks over the processor's threads:
# the same per-agent code either way, so the arithmetic does not depend on the thread count.
@jit(parallel=True)
def _strategy_steps_parallel(n_chunks, strat, s, tc, t1, dt, ag, mo, sw, cert, pair_rbar):
    n_str = strat.shape[0]
    for c in numba.prange(n_chunks):
        lo = c * n_str // n_chunks
        hi = (c + 1) * n_str // n_chunks
        _strategy_steps(lo, hi, strat, s, tc, t1, dt, ag, mo, sw, cert, pair_rbar)


@jit(_nrt=False, inline="always")
def _behaviour_stage(behs, st, ts, i, N, n, n_bp, xvp, iop, ag, mo, des, out):
    """Behaviour agent i's derivative at stage st into KX, KV (the kernel through its
    pointer entry, cbca.behaviours.entry); returns the kernel's status."""
    yd0, yd1, yd2, yd3, yd4, yd5, yd6, yd7, yd8 = desired_cached(i, ts, ag.TRJ, mo.DC)
    des[0] = yd0
    des[1] = yd1
    des[n] = yd3
    des[n + 1] = yd4
    des[2 * n] = yd6
    des[2 * n + 1] = yd7
    if n == 3:
        des[2] = yd2
        des[5] = yd5
        des[8] = yd8
    st_ = behs[ag.beh_slot[i]](ts, i, N, n, n_bp, xvp, iop)
    mo.KX[st, i, 0] = out[0]
    mo.KX[st, i, 1] = out[1]
    mo.KV[st, i, 0] = out[n]
    mo.KV[st, i, 1] = out[n + 1]
    if n == 3:
        mo.KX[st, i, 2] = out[2]
        mo.KV[st, i, 2] = out[5]
    return st_


@jit(_nrt=False, inline="always")
def _behaviours(behs, st0, st1, s, tc, t1, dt, ag, mo, sw, xvp, iop, bp_of):
    """The behaviour kernels' stages st0..st1 (0: the step's start, over everyone's state;
    1-3: over everyone's stage states, the strategy agents' from ``sw.XS``/``sw.VS``, after
    the behaviour agents' desired states at the step's midpoint and end), and after stage 4
    their RK4 update into Xn, Vn. Returns (agent whose kernel raised or -1, its stage time,
    the agent whose parameter row the io scratch holds)."""
    N = mo.X.shape[0]
    n = mo.X.shape[1]
    kind = ag.kind
    X, V, KX, KV = mo.X, mo.V, mo.KX, mo.KV
    Xs = mo.XVs[0]
    Vs = mo.XVs[1]
    n_bp = ag.BP.shape[1]
    io = mo.io
    des = io[: 3 * n]
    out = io[3 * n : 5 * n]
    bprow = io[5 * n :]
    if st0 == 1:
        for i in range(N):
            if kind[i] != KIND_STRATEGY:
                desired3_pair(ag.TRJ[i], tc + 0.5 * dt, t1, mo.ROT[i], mo.TRIG[i],
                              s % TRIG_EXACT_EVERY == 0, mo.DC[i])  # fmt: skip
                mo.DC[i, 9] = tc + 0.5 * dt
                mo.DC[i, 19] = t1
    for st in range(st0, st1 + 1):
        ts = stage_time(st, tc, dt, t1)
        hp = stage_step(st, dt) if st > 0 else 0.0
        for i in range(N):
            for c in range(n):
                if st == 0:
                    Xs[i, c] = X[i, c]
                    Vs[i, c] = V[i, c]
                elif kind[i] == KIND_STRATEGY:
                    Xs[i, c] = sw.XS[st, i, c]
                    Vs[i, c] = sw.VS[st, i, c]
                else:
                    Xs[i, c] = rk4_stage(X[i, c], hp, KX[st - 1, i, c])
                    Vs[i, c] = rk4_stage(V[i, c], hp, KV[st - 1, i, c])
        for i in range(N):
            if kind[i] == KIND_STRATEGY:
                continue
            if bp_of != i:
                for c in range(n_bp):
                    bprow[c] = ag.BP[i, c]
                bp_of = i
            if _behaviour_stage(behs, st, ts, i, N, n, n_bp, xvp, iop, ag, mo, des, out):
                return i, ts, bp_of
    if st1 == 3:
        for i in range(N):
            if kind[i] == KIND_STRATEGY:
                continue
            for c in range(n):
                mo.Xn[i, c] = rk4_sum(X[i, c], dt, KX[0, i, c], KX[1, i, c], KX[2, i, c],
                                      KX[3, i, c])  # fmt: skip
                mo.Vn[i, c] = rk4_sum(V[i, c], dt, KV[0, i, c], KV[1, i, c], KV[2, i, c],
                                      KV[3, i, c])  # fmt: skip
    return -1, 0.0, bp_of


@jit(_nrt=False)
def _sweeps(s, tc, dt, X, n, laws, ag, sw, pr, nl, grid, cut, skin, margin, strat, tables,
            counts, row):  # fmt: skip
    """The neighbour lists, rebuilt when someone may have come from beyond them, then the
    sweeps due at step s (4.8), (4.9). Returns the most agents one sweep found within R."""
    lookup = 0  # how sweeps find neighbours: 0 all agents, 1 the grid, 2 the lists
    if grid:
        moved = moved_since_build(X, n, nl)
        if nl.state[2] == 0.0 or nl.state[3] < 0.5 or 2.0 * moved > skin - margin:
            build_lists(X, n, cut + skin, pr, nl)  # (also the grid, side cut + skin)
        lookup = 2 if nl.state[3] > 0.5 else 1
    k_most = 0
    for m in range(strat.shape[0]):
        i = strat[m]
        if sw.nxt[i] == s:
            k = sweep(i, s, tc, X, n, laws, ag.law_slot, ag.LP, ag.SP, sw, pr, lookup, nl,
                      tables, counts, row, dt)  # fmt: skip
            k_most = max(k_most, k)
    return k_most


@jit(_nrt=False, python=True)
def _run_scan(
    behs,
    laws,
    ag,
    mo,
    sw,
    pr,
    stats,
    thr,
    counts,
    cut,
    pcut,
    dt,
    n_steps,
    record_every,
    rec,
    tables,
    control_,
    cert_t,
    cert_obs,
    cert_oth,
    pair_rbar,
    threads,
    strat,
    nl,
    skin,
):
    """The step loop of scan sampling (no allocation: every array is made by
    :func:`simulate_scan`); returns (status, its time, its agent, records written)."""
    N = mo.X.shape[0]
    n = mo.X.shape[1]
    kind = ag.kind
    X = mo.X
    V = mo.V
    xvp = address(mo.XVs)  # behaviour entries: the stage states and the io row
    iop = address(mo.io)
    bp_of = -1
    n_str = strat.shape[0]
    n_beh = N - n_str
    grid = N > CELL_MIN_AGENTS
    # lists rebuilt once someone moved (skin - margin)/2: then every pair within the pair
    # minima's reach (cut + 8 dt v) is on them while v <= 1.25 x the fastest speed limit
    margin = 10.0 * dt * _fastest(ag.speed_limit)
    cert = (cert_t, cert_obs, cert_oth)

    status = STATUS_OK
    status_t = 0.0
    status_agent = -1
    # not the literal 0 (docs/architecture.md, "Compiling the core"): every helper called
    # with s or n_rec would compile for the literal as well (~12 s of a cold first run)
    n_rec = np.int64(0)
    next_rec = 0
    next_poll = 0
    s = np.int64(0)
    while True:
        tc = s * dt
        t1 = (s + 1) * dt
        if s == next_poll:
            next_poll += POLL_EVERY
            control_[CTL_STEPS] = s
            if control_[CTL_STOP] != 0:
                status = STATUS_INTERRUPTED
                status_t = tc
                break
        # ---- the sweeps due now (4.8), (4.9) ----
        k_most = _sweeps(s, tc, dt, X, n, laws, ag, sw, pr, nl, grid, cut, skin, margin,
                         strat, tables, counts, mo.row)  # fmt: skip
        if k_most > sw.trk_j.shape[1]:
            status = STATUS_CAPACITY
            status_t = tc
            status_agent = k_most
            break

        # ---- every strategy agent's whole step (in parallel over threads if asked) ----
        if threads > 1:
            _strategy_steps_parallel(threads, strat, s, tc, t1, dt, ag, mo, sw, cert, pair_rbar)
        else:
            _strategy_steps(np.int64(0), n_str, strat, s, tc, t1, dt, ag, mo, sw, cert, pair_rbar)
        _certify_record(tc, dt, X, n, ag, sw, strat, cert_t, cert_obs, cert_oth, pair_rbar)
        for m in range(n_str):  # the switches of (4.24), logged in agent order
            i = strat[m]
            if sw.gnew[i] != mo.gam[i]:
                log_gamma(tables, counts, mo.row, tc, i, sw.hg[i], mo.gam[i])
        # ---- the behaviour kernels' stage 1 over everyone's state ----
        if n_beh > 0:
            bad, bad_t, bp_of = _behaviours(behs, 0, 0, s, tc, t1, dt, ag, mo, sw, xvp, iop, bp_of)
            if bad >= 0:
                status, status_t, status_agent = STATUS_BEHAVIOUR, bad_t, bad
                break
        # ---- after k1: statistics, the pair minima of the step that ended at tc, records
        # (the statistics first: the pair minima's settling uses the largest speeds) ----
        log_coincidences(tc, N, n, X, kind, mo.aux, sw, tables, counts, mo.row)
        update_stats(tc, N, n, mo.KX[0], mo.KV[0], kind, mo.aux, stats, ag.speed_limit,
                     thr[0], thr[1])  # fmt: skip
        if s > 0 and grid:
            pair_minima_listed(s, tc, dt, n_steps, pcut, X, mo.prevX, mo.KX[0], mo.prevQ,
                               stats, pr, nl, tables, counts, mo.row)  # fmt: skip
        elif s > 0:
            pair_minima(s, tc, dt, n_steps, pcut, X, mo.prevX, mo.KX[0], mo.prevQ, stats, pr,
                        tables, counts, mo.row)  # fmt: skip
        if s == next_rec or s == n_steps:
            next_rec += record_every
            record_state(n_rec, tc, N, n, X, mo.KX[0], mo.KV[0], mo.aux, mo.gam, ag.TRJ,
                         mo.DC, rec)  # fmt: skip
            n_rec += 1
        if s == n_steps:
            break

        # ---- the behaviour kernels' stages 2-4 over everyone's stage states ----
        if n_beh > 0:
            bad, bad_t, bp_of = _behaviours(behs, 1, 3, s, tc, t1, dt, ag, mo, sw, xvp, iop, bp_of)
            if bad >= 0:
                status, status_t, status_agent = STATUS_BEHAVIOUR, bad_t, bad
                break
        for i in range(N):
            for c in range(n):
                mo.prevX[i, c] = X[i, c]
                mo.prevQ[i, c] = mo.KX[0, i, c]
                X[i, c] = mo.Xn[i, c]
                V[i, c] = mo.Vn[i, c]
        s += 1
        bad = first_nonfinite(N, n, X, V)
        if bad >= 0:
            status = STATUS_NONFINITE
            status_t = s * dt
            status_agent = bad
            break
    control_[CTL_STEPS] = s
    return status, status_t, status_agent, n_rec


@jit(python=True)
def _setup_scan(ag, X0, V0, pair_r, pair_rbar, dt, K):
    """The scan loop's arrays at the start: (mo, sw, pr, stats, thr, counts, cut, pcut,
    neighbour lists, their skin). One compiled function for the set-up steps, as
    cbca.core.simulate._setup: a warm run loads one overload instead of nine."""
    N = X0.shape[0]
    n = X0.shape[1]
    mo = new_motion(X0, V0, ag.TRJ, dt, ag.BP.shape[1])
    sw = new_sweeps(N, n, K, ag.SP, ag.kind, dt)
    cut = _sweep_cut(ag.kind, ag.SP)
    pcut = min(cut, _pair_cut(ag.kind, ag.SP)) if N > CELL_MIN_AGENTS else cut
    pr = new_pairs(mo.X, pair_r, pair_rbar, pcut)
    counts = np.zeros(N_TABLES, dtype=np.int64)
    nl = new_lists(N, n, min(N * (N - 1), 64 * N) if N > CELL_MIN_AGENTS else 1)
    skin = 2.0 + 2.0 * 10.0 * dt * _fastest(ag.speed_limit)
    return mo, sw, pr, new_stats(N), run_thresholds(ag), counts, cut, pcut, nl, skin


def simulate_scan(
    behs,
    laws,
    ag,
    X0,
    V0,
    pair_r,
    pair_rbar,
    dt,
    n_steps,
    record_every,
    rec,
    tables,
    control_,
    K,
    cert_t,
    cert_obs,
    cert_oth,
    threads,
):
    """Run one scenario with scan sampling; see the module docstring.

    The event tables are filled up to their capacity, as in cbca.core.simulate; a status
    STATUS_CAPACITY means an observer held more than K samples (the status agent is how
    many): run again with that capacity. Returns what cbca.core.simulate.simulate does, then
    the sweep statistics (N, N_SS).

    Like cbca.core.simulate.simulate this runs as Python around the compiled set-up steps
    and step loop (docs/architecture.md, "Compiling the core"); nothing compiled calls it.
    """
    mo, sw, pr, stats, thr, counts, cut, pcut, nl, skin = _setup_scan(
        ag, X0, V0, pair_r, pair_rbar, dt, K
    )
    status, status_t, status_agent, n_rec = _run_scan(
        behs,
        laws,
        ag,
        mo,
        sw,
        pr,
        stats,
        thr,
        counts,
        cut,
        pcut,
        dt,
        n_steps,
        record_every,
        rec,
        tables,
        control_,
        cert_t,
        cert_obs,
        cert_oth,
        pair_rbar,
        threads,
        np.flatnonzero(ag.kind == KIND_STRATEGY),
        nl,
        skin,
    )
    return (
        status,
        status_t,
        status_agent,
        n_rec,
        counts,
        pr.PR[:, 0:2].copy(),
        stats,
        mo.X,
        mo.V,
        sw.stats,
    )


#: the entry under the name cbca.api calls (as cbca.core.simulate.simulate)
simulate = simulate_scan
