"""The integrator: N agents, double-integrator strategy agents and behaviour kernels.

Everything here works on float64 arrays in SI units and never validates its input (the
wrapper in :mod:`cbca.api` does). One call runs a whole scenario.

Time stepping
    Fixed step ``dt`` with classic RK4. Every sample instant t_k of every observer is
    honoured exactly: when one falls inside a step, the step is split there, the sample is
    taken from the state at t_k, and the rest of the step follows (zero-order hold (4.8):
    y_k is constant between samples). The switch gamma of (4.24) and the set of held
    samples are evaluated at the start of each (sub)step and held over it.

Observation schedules (one per ordered pair, without O(N^2) work per step)
    An observer *tracks* the agents it has in range, each with its own schedule from the
    sampling law, and samples every agent it does not track at its *far ticks*, spaced by
    the law's far-field period T(R). A far tick that finds an agent within range starts a
    tracked schedule for it; a tracked sample that finds the agent out of range ends it and
    makes a far tick at once (the far clock re-anchors there). So an untracked agent is
    sampled at least as often as the law asks, and with two agents the schedule is exactly
    the per-pair law. "In range" is ||x - y|| <= R when samples beyond R give nothing
    (``held = 0``, the physical reading); with ``held = 1`` (y(t_k) is held even beyond R,
    the literal reading of (4.8)) it is R + eta_x T(R), beyond which a held sample cannot
    produce any ua before the next one. Per step the cost is O(N) plus the tracked pairs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types

from cbca.core._jit import (
    BEHAVIOUR_T,
    LAW_T,
    N_BEHAVIOUR_SLOTS,
    N_LAW_SLOTS,
    f8,
    f8_1d,
    f8_2d,
    f8_3d,
    i8,
    i8_1d,
    jit,
    jit_sig,
)
from cbca.core.avoidance import avoidance_gain
from cbca.core.geometry import closest_approach
from cbca.core.sampling import LP_DT, LP_R
from cbca.core.tracking import perpendicular_unit
from cbca.core.trajectory import eval_desired

# Agent kinds.
KIND_STRATEGY = 0
KIND_BEHAVIOUR = 1

# Columns of a strategy parameter row (SP).
SP_MU = 0  # mu: ||ua|| <= mu, ||ud|| <= mu, ||u|| <= 2 mu (4.2)
SP_ETA_X = 1  # eta_x (m/s)
SP_KAPPA = 2  # kappa = mu/eta_x (4.3)
SP_R = 3  # detection radius R (m)
SP_r = 4  # avoidance radius r (m)
SP_H = 5  # h (4.6)
SP_KAPPA_A = 6  # kappa_a = 4 Gamma (R^2 - r^2) (4.7)
SP_KAPPA_G = 7  # kappa_g (4.4)
SP_MU_G = 8  # mu_g (4.4)
SP_EPSILON = 9  # epsilon (4.24)
SP_SIGMA = 10  # sigma (4.24)
SP_DEADLOCK = 11  # 1: use (4.24), 0: plain (4.4)
SP_DELAY = 12  # time of the first sample (s)
SP_HELD = 13  # 1: a sample beyond R is held; 0: it gives nothing
SP_R_BAR = 14  # r_bar (m)
N_SP = 16

# Columns of the per-agent statistics returned.
AS_MAX_SPEED = 0
AS_T_MAX_SPEED = 1
AS_T_SPEED_EXCEED = 2  # first time speed > speed_limit; -1 if never
AS_MAX_U = 3
AS_T_MAX_U = 4
AS_MAX_45 = 5  # sup ||xdd_d + kappa xd_d|| seen (4.5)
AS_T_45_EXCEED = 6  # first time (4.5) was broken; -1 if never
AS_MAX_UA = 7
AS_MAX_SPEED_EXCESS = 8  # max(speed - speed_limit, 0)
N_AS = 10

# Event tables (rows, columns).
OBS_COLS = 9  # t, observer, observed, T_k, distance, observed(0/1), y(3)
SCAN_COLS = 3  # t, observer, T_far
GAMMA_COLS = 4  # t, agent, h_gamma, gamma
REGION_COLS = 5  # t, a, b, code (+1 enter W, -1 leave W, +2 enter Omega, -2 leave Omega), d
COINC_COLS = 3  # t, observer, observed

STATUS_OK = 0
STATUS_NONFINITE = 1

_EPS_T = 1e-12  # two instants closer than this (s) are the same instant


@jit
def _push(buf, n, row):
    """Append ``row`` to the growing table ``buf`` holding ``n`` rows; returns the table."""
    if n >= buf.shape[0]:
        new = np.empty((2 * buf.shape[0] + 16, buf.shape[1]))
        new[: buf.shape[0]] = buf
        buf = new
    for c in range(row.shape[0]):
        buf[n, c] = row[c]
    return buf


@jit
def _region(d, r, r_bar):
    """0 outside W, 1 in W (r <= d <= r_bar), 2 in Omega (d < r)."""
    if d < r:
        return 2
    if d <= r_bar:
        return 1
    return 0


@jit
def _cross(ta, da, tb, db, thr):
    """Instant in [ta, tb] where a distance going linearly from da to db crosses thr."""
    if da == db:
        return ta
    f = (da - thr) / (da - db)
    return ta + (tb - ta) * min(1.0, max(0.0, f))


@jit
def _strategy_deriv(i, t, Xs, Vs, SP, TRJ, ntrk, trk_y, gamma_i, n, des, ua, vp, out):
    """State derivative of strategy agent i, control law (4.3) with (4.4)/(4.24) and (4.7).

    Writes (xdot, u) into ``out`` (2n,) and ua into ``ua`` (n,); ``vp`` (n,) is scratch.
    Returns (||ua||, h_gamma, ||xdd_d + kappa xd_d||, coincidences). Written with scalar
    helpers only: array views passed to non-inlined helpers cost more than the arithmetic.
    """
    mu = SP[i, SP_MU]
    kappa = SP[i, SP_KAPPA]
    r = SP[i, SP_r]
    h = SP[i, SP_H]
    R = SP[i, SP_R]
    kappa_a = SP[i, SP_KAPPA_A]
    eval_desired(TRJ[i], t, n, des)
    # ua (4.7): summed over the held samples, scaled so that ||ua|| <= mu
    for a in range(n):
        ua[a] = 0.0
    coinc = 0
    for k in range(ntrk[i]):
        d2 = 0.0
        for a in range(n):
            va = Xs[i, a] - trk_y[i, k, a]
            d2 += va * va
        d = math.sqrt(d2)
        if d == 0.0:
            # (4.7) is undefined at x = y_k: a fixed escape direction, reported
            coinc += 1
            ua[0] += mu
            continue
        sc = avoidance_gain(d, mu, r, h, R, kappa_a)
        if sc != 0.0:
            for a in range(n):
                ua[a] += sc * (Xs[i, a] - trk_y[i, k, a])
    nua2 = 0.0
    for a in range(n):
        nua2 += ua[a] * ua[a]
    nua = math.sqrt(nua2)
    if nua > mu:
        sc = mu / nua
        for a in range(n):
            ua[a] *= sc
        nua = mu
    # g of (4.4): kappa_g e inside mu_g/kappa_g, mu_g e/||e|| outside
    kg = SP[i, SP_KAPPA_G]
    mug = SP[i, SP_MU_G]
    e2 = 0.0
    for a in range(n):
        ea = Xs[i, a] - des[a]
        e2 += ea * ea
    ne = math.sqrt(e2)
    gs = kg if ne * kg <= mug else mug / ne
    w = 1.0 - nua / mu
    ff2 = 0.0
    hg2 = 0.0
    for a in range(n):
        ff = des[2 * n + a] + kappa * des[n + a]
        ff2 += ff * ff
        hv = w * (ff - gs * (Xs[i, a] - des[a])) + ua[a]  # h_gamma: unperturbed ud (NOTES.md)
        hg2 += hv * hv
    if gamma_i > 0.0:
        perpendicular_unit(ua, vp)
    for a in range(n):
        ud = des[2 * n + a] + kappa * des[n + a] - gs * (Xs[i, a] - des[a])  # (4.4)
        if gamma_i > 0.0:
            # (4.24): ud = xdd_d + kappa xd_d - (1 - gamma) g + gamma mu_g v_perp
            ud += gamma_i * (gs * (Xs[i, a] - des[a]) + mug * vp[a])
        out[a] = Vs[i, a]
        out[n + a] = w * ud + ua[a] - kappa * Vs[i, a]  # (4.3)
    return nua, math.sqrt(hg2), math.sqrt(ff2), coinc


@jit
def _derivs(
    t,
    Xs,
    Vs,
    kind,
    behs,
    beh_slot,
    BP,
    SP,
    TRJ,
    ntrk,
    trk_y,
    gam,
    n,
    KX,
    KV,
    UA,
    aux,
    des,
    ua,
    tmp,
    out,
):
    """Derivatives of every agent at (t, Xs, Vs) into KX, KV (N, n).

    ``aux`` (N, 4) receives ||ua||, h_gamma, ||xdd_d + kappa xd_d|| and the number of
    coincidences of each strategy agent; ``UA`` (N, n) its ua.
    """
    N = Xs.shape[0]
    for i in range(N):
        if kind[i] == KIND_STRATEGY:
            nua, hg, ff, co = _strategy_deriv(
                i, t, Xs, Vs, SP, TRJ, ntrk, trk_y, gam[i], n, des, ua, tmp, out
            )
            aux[i, 0] = nua
            aux[i, 1] = hg
            aux[i, 2] = ff
            aux[i, 3] = co
            for a in range(n):
                UA[i, a] = ua[a]
        else:
            eval_desired(TRJ[i], t, n, des)
            behs[beh_slot[i]](t, i, Xs, Vs, des, BP[i], out)
            aux[i, 0] = 0.0
            aux[i, 1] = 0.0
            aux[i, 2] = 0.0
            aux[i, 3] = 0.0
        for a in range(n):
            KX[i, a] = out[a]
            KV[i, a] = out[n + a]


_RESULT_T = types.Tuple(
    (
        i8,  # status
        f8,  # status time
        i8,  # status agent
        i8,  # records written
        f8_2d,  # observations
        f8_2d,  # far ticks
        f8_2d,  # gamma switches
        f8_2d,  # region entries/exits
        f8_2d,  # coincidences
        f8_2d,  # pair minimum (P, 2): distance, time
        f8_2d,  # agent statistics (N, N_AS)
        f8_2d,  # final positions
        f8_2d,  # final velocities
    )
)

_SIGNATURE = _RESULT_T(
    types.UniTuple(BEHAVIOUR_T, N_BEHAVIOUR_SLOTS),
    types.UniTuple(LAW_T, N_LAW_SLOTS),
    i8_1d,  # kind
    i8_1d,  # behaviour slot
    f8_2d,  # BP behaviour params
    f8_2d,  # SP strategy params
    f8_2d,  # LP law params
    i8_1d,  # law slot
    f8_2d,  # TRJ desired trajectories
    f8_2d,  # X0
    f8_2d,  # V0
    f8_1d,  # pair r
    f8_1d,  # pair r_bar
    f8_1d,  # speed limit
    f8,  # dt
    i8,  # n_steps
    i8,  # record_every
    f8_1d,  # rec_t (M,)
    f8_3d,  # rec_x (M, N, n)
    f8_3d,  # rec_v
    f8_3d,  # rec_u
    f8_3d,  # rec_s (M, N, 3): ||ua||, gamma, tracking error
)


@jit_sig(_SIGNATURE)
def simulate(
    behs,
    laws,
    kind,
    beh_slot,
    BP,
    SP,
    LP,
    law_slot,
    TRJ,
    X0,
    V0,
    pair_r,
    pair_rbar,
    speed_limit,
    dt,
    n_steps,
    record_every,
    rec_t,
    rec_x,
    rec_v,
    rec_u,
    rec_s,
):
    """Run one scenario; see the module docstring. Returns ``_RESULT_T``."""
    N = X0.shape[0]
    n = X0.shape[1]
    P = N * (N - 1) // 2
    X = X0.copy()
    V = V0.copy()
    Xs = np.empty_like(X)
    Vs = np.empty_like(V)
    K1X = np.empty_like(X)
    K1V = np.empty_like(X)
    K2X = np.empty_like(X)
    K2V = np.empty_like(X)
    K3X = np.empty_like(X)
    K3V = np.empty_like(X)
    K4X = np.empty_like(X)
    K4V = np.empty_like(X)
    UA = np.zeros_like(X)
    aux = np.zeros((N, 4))
    des = np.empty(3 * n)
    ua = np.empty(n)
    tmp = np.empty(n)
    out = np.empty(2 * n)
    prevX = np.empty_like(X)
    prevQ = np.empty_like(X)
    p0 = np.empty(n)
    q0 = np.empty(n)
    p1 = np.empty(n)
    q1 = np.empty(n)

    # observation schedules
    cap = max(N - 1, 1)
    ntrk = np.zeros(N, dtype=np.int64)
    trk_j = np.full((N, cap), -1, dtype=np.int64)
    trk_next = np.zeros((N, cap))
    trk_y = np.zeros((N, cap, n))
    is_trk = np.zeros((N, N), dtype=np.int64)
    far_next = np.full(N, np.inf)
    T_far = np.zeros(N)
    scan_radius = np.zeros(N)
    for i in range(N):
        if kind[i] == KIND_STRATEGY:
            T_far[i] = laws[law_slot[i]](LP[i, LP_R], False, LP[i])
            far_next[i] = SP[i, SP_DELAY]
            scan_radius[i] = SP[i, SP_R]
            if SP[i, SP_HELD] > 0.5:
                scan_radius[i] = SP[i, SP_R] + SP[i, SP_ETA_X] * max(T_far[i], LP[i, LP_DT])
    gam = np.zeros(N)

    obs = np.empty((64, 9))
    n_obs = 0
    scans = np.empty((64, 3))
    n_scan = 0
    gev = np.empty((16, 4))
    n_gev = 0
    rev = np.empty((16, 5))
    n_rev = 0
    cev = np.empty((4, 3))
    n_cev = 0
    row9 = np.zeros(9)
    row5 = np.zeros(5)
    row4 = np.zeros(4)
    row3 = np.zeros(3)

    pmin = np.empty((P, 2))
    region = np.zeros(P, dtype=np.int64)
    stats = np.zeros((N, N_AS))
    for i in range(N):
        stats[i, AS_T_SPEED_EXCEED] = -1.0
        stats[i, AS_T_45_EXCEED] = -1.0

    # initial pair distances and regions
    p = 0
    for a_ in range(N):
        for b_ in range(a_ + 1, N):
            d2 = 0.0
            for c in range(n):
                dd = X[a_, c] - X[b_, c]
                d2 += dd * dd
            d = math.sqrt(d2)
            pmin[p, 0] = d
            pmin[p, 1] = 0.0
            if pair_r[p] > 0.0:
                if d < pair_r[p]:
                    region[p] = 2
                elif d <= pair_rbar[p]:
                    region[p] = 1
            p += 1

    status = STATUS_OK
    status_t = 0.0
    status_agent = -1
    n_rec = 0
    s = 0
    tc = 0.0
    have_prev = False
    H_prev = 0.0
    while True:
        t_step_end = (s + 1) * dt
        at_boundary = abs(tc - s * dt) <= _EPS_T
        # ---- observations due at tc (4.8), (4.9) ----
        for i in range(N):
            if kind[i] != KIND_STRATEGY:
                continue
            law = laws[law_slot[i]]
            R_i = SP[i, SP_R]
            held = SP[i, SP_HELD] > 0.5
            rescan = far_next[i] <= tc + _EPS_T
            k = 0
            while k < ntrk[i]:
                if trk_next[i, k] > tc + _EPS_T:
                    k += 1
                    continue
                j = trk_j[i, k]
                d2 = 0.0
                for c in range(n):
                    dd = X[i, c] - X[j, c]
                    d2 += dd * dd
                d = math.sqrt(d2)
                seen = d <= R_i
                if seen or (held and d < scan_radius[i]):
                    T = law(min(d, R_i), seen, LP[i])
                    trk_next[i, k] = t_step_end if T <= 0.0 else tc + T
                    for c in range(n):
                        trk_y[i, k, c] = X[j, c]
                    k += 1
                else:
                    T = T_far[i]
                    # out of range: the schedule ends and a far tick happens now
                    last = ntrk[i] - 1
                    trk_j[i, k] = trk_j[i, last]
                    trk_next[i, k] = trk_next[i, last]
                    for c in range(n):
                        trk_y[i, k, c] = trk_y[i, last, c]
                    ntrk[i] = last
                    is_trk[i, j] = 0
                    rescan = True
                row9[0] = tc
                row9[1] = i
                row9[2] = j
                row9[3] = T if T > 0.0 else dt
                row9[4] = d
                row9[5] = 1.0 if seen else 0.0
                for c in range(3):
                    row9[6 + c] = X[j, c] if c < n else 0.0
                obs = _push(obs, n_obs, row9)
                n_obs += 1
            if rescan:
                for j in range(N):
                    if j == i or is_trk[i, j] == 1:
                        continue
                    d2 = 0.0
                    for c in range(n):
                        dd = X[i, c] - X[j, c]
                        d2 += dd * dd
                    d = math.sqrt(d2)
                    if d < scan_radius[i] or d <= R_i:
                        seen = d <= R_i
                        T = law(min(d, R_i), seen, LP[i])
                        m = ntrk[i]
                        trk_j[i, m] = j
                        trk_next[i, m] = t_step_end if T <= 0.0 else tc + T
                        for c in range(n):
                            trk_y[i, m, c] = X[j, c]
                        ntrk[i] = m + 1
                        is_trk[i, j] = 1
                        row9[0] = tc
                        row9[1] = i
                        row9[2] = j
                        row9[3] = T if T > 0.0 else dt
                        row9[4] = d
                        row9[5] = 1.0 if seen else 0.0
                        for c in range(3):
                            row9[6 + c] = X[j, c] if c < n else 0.0
                        obs = _push(obs, n_obs, row9)
                        n_obs += 1
                far_next[i] = t_step_end if T_far[i] <= 0.0 else tc + T_far[i]
                if ntrk[i] == N - 1:
                    far_next[i] = np.inf  # all tracked: no far tick until one is dropped
                row3[0] = tc
                row3[1] = i
                row3[2] = T_far[i] if T_far[i] > 0.0 else dt
                scans = _push(scans, n_scan, row3)
                n_scan += 1

        # ---- k1 at tc: derivatives, gamma switch (4.24), checks ----
        _derivs(
            tc,
            X,
            V,
            kind,
            behs,
            beh_slot,
            BP,
            SP,
            TRJ,
            ntrk,
            trk_y,
            gam,
            n,
            K1X,
            K1V,
            UA,
            aux,
            des,
            ua,
            tmp,
            out,
        )
        regate = False
        for i in range(N):
            if kind[i] != KIND_STRATEGY or SP[i, SP_DEADLOCK] < 0.5:
                continue
            hg = aux[i, 1]
            new_g = SP[i, SP_EPSILON] if (hg <= SP[i, SP_SIGMA] and aux[i, 0] > 0.0) else 0.0
            if new_g != gam[i]:
                gam[i] = new_g
                regate = True
                row4[0] = tc
                row4[1] = i
                row4[2] = hg
                row4[3] = new_g
                gev = _push(gev, n_gev, row4)
                n_gev += 1
        if regate:
            _derivs(
                tc,
                X,
                V,
                kind,
                behs,
                beh_slot,
                BP,
                SP,
                TRJ,
                ntrk,
                trk_y,
                gam,
                n,
                K1X,
                K1V,
                UA,
                aux,
                des,
                ua,
                tmp,
                out,
            )
        for i in range(N):
            if kind[i] == KIND_STRATEGY and aux[i, 3] > 0.0:
                for k in range(ntrk[i]):
                    dd2 = 0.0
                    for c in range(n):
                        dd = X[i, c] - trk_y[i, k, c]
                        dd2 += dd * dd
                    if dd2 == 0.0:
                        row3[0] = tc
                        row3[1] = i
                        row3[2] = trk_j[i, k]
                        cev = _push(cev, n_cev, row3)
                        n_cev += 1
            sp2 = 0.0
            u2 = 0.0
            for c in range(n):
                sp2 += K1X[i, c] * K1X[i, c]
                u2 += K1V[i, c] * K1V[i, c]
            sp = math.sqrt(sp2)
            un = math.sqrt(u2)
            if sp > stats[i, AS_MAX_SPEED]:
                stats[i, AS_MAX_SPEED] = sp
                stats[i, AS_T_MAX_SPEED] = tc
            excess = sp - speed_limit[i]
            if excess > 1e-9 * speed_limit[i] + 1e-12:
                if stats[i, AS_T_SPEED_EXCEED] < 0.0:
                    stats[i, AS_T_SPEED_EXCEED] = tc
                if excess > stats[i, AS_MAX_SPEED_EXCESS]:
                    stats[i, AS_MAX_SPEED_EXCESS] = excess
            if un > stats[i, AS_MAX_U]:
                stats[i, AS_MAX_U] = un
                stats[i, AS_T_MAX_U] = tc
            if kind[i] == KIND_STRATEGY:
                if aux[i, 0] > stats[i, AS_MAX_UA]:
                    stats[i, AS_MAX_UA] = aux[i, 0]
                if aux[i, 2] > stats[i, AS_MAX_45]:
                    stats[i, AS_MAX_45] = aux[i, 2]
                lim = SP[i, SP_MU] - SP[i, SP_MU_G]
                if aux[i, 2] > lim * (1.0 + 1e-9) + 1e-12 and stats[i, AS_T_45_EXCEED] < 0.0:
                    stats[i, AS_T_45_EXCEED] = tc

        # ---- closest approach over the (sub)step that ended at tc ----
        if have_prev:
            p = 0
            for a_ in range(N):
                for b_ in range(a_ + 1, N):
                    d2 = 0.0
                    for c in range(n):
                        p0[c] = prevX[a_, c] - prevX[b_, c]
                        q0[c] = prevQ[a_, c] - prevQ[b_, c]
                        p1[c] = X[a_, c] - X[b_, c]
                        q1[c] = K1X[a_, c] - K1X[b_, c]
                        d2 += p1[c] * p1[c]
                    d_end = math.sqrt(d2)
                    dm, sm = closest_approach(p0, q0, p1, q1, H_prev)
                    tm = tc - H_prev + sm * H_prev
                    if dm < pmin[p, 0]:
                        pmin[p, 0] = dm
                        pmin[p, 1] = tm
                    rr = pair_r[p]
                    if rr > 0.0:
                        rb = pair_rbar[p]
                        new_reg = _region(d_end, rr, rb)
                        old = region[p]
                        deepest = max(old, max(new_reg, _region(dm, rr, rb)))
                        if deepest != old or new_reg != old:
                            d_start = 0.0
                            for c in range(n):
                                d_start += p0[c] * p0[c]
                            d_start = math.sqrt(d_start)
                            t_start = tc - H_prev
                            for lvl in range(old + 1, deepest + 1):
                                thr = rb if lvl == 1 else rr
                                row5[0] = _cross(t_start, d_start, tm, dm, thr)
                                row5[1] = a_
                                row5[2] = b_
                                row5[3] = lvl
                                row5[4] = dm
                                rev = _push(rev, n_rev, row5)
                                n_rev += 1
                            for lvl in range(deepest, new_reg, -1):
                                thr = rb if lvl == 1 else rr
                                row5[0] = _cross(tm, dm, tc, d_end, thr)
                                row5[1] = a_
                                row5[2] = b_
                                row5[3] = -lvl
                                row5[4] = d_end
                                rev = _push(rev, n_rev, row5)
                                n_rev += 1
                            region[p] = new_reg
                    p += 1

        # ---- record at step boundaries ----
        if at_boundary and (s % record_every == 0 or s == n_steps):
            rec_t[n_rec] = tc
            for i in range(N):
                for c in range(n):
                    rec_x[n_rec, i, c] = X[i, c]
                    rec_v[n_rec, i, c] = K1X[i, c]
                    rec_u[n_rec, i, c] = K1V[i, c]
                rec_s[n_rec, i, 0] = aux[i, 0]
                rec_s[n_rec, i, 1] = gam[i]
                eval_desired(TRJ[i], tc, n, des)
                e2 = 0.0
                for c in range(n):
                    e2 += (X[i, c] - des[c]) ** 2
                rec_s[n_rec, i, 2] = math.sqrt(e2)
            n_rec += 1
        if at_boundary and s == n_steps:
            break

        # ---- next (sub)step: to the next sample instant or the step end ----
        te = t_step_end
        for i in range(N):
            if kind[i] != KIND_STRATEGY:
                continue
            if far_next[i] < te:
                te = far_next[i]
            for k in range(ntrk[i]):
                if trk_next[i, k] < te:
                    te = trk_next[i, k]
        if te - tc <= _EPS_T:
            te = t_step_end
        if t_step_end - te <= _EPS_T:
            te = t_step_end
        H = te - tc
        for i in range(N):
            for c in range(n):
                prevX[i, c] = X[i, c]
                prevQ[i, c] = K1X[i, c]
        # RK4
        for i in range(N):
            for c in range(n):
                Xs[i, c] = X[i, c] + 0.5 * H * K1X[i, c]
                Vs[i, c] = V[i, c] + 0.5 * H * K1V[i, c]
        _derivs(
            tc + 0.5 * H,
            Xs,
            Vs,
            kind,
            behs,
            beh_slot,
            BP,
            SP,
            TRJ,
            ntrk,
            trk_y,
            gam,
            n,
            K2X,
            K2V,
            UA,
            aux,
            des,
            ua,
            tmp,
            out,
        )
        for i in range(N):
            for c in range(n):
                Xs[i, c] = X[i, c] + 0.5 * H * K2X[i, c]
                Vs[i, c] = V[i, c] + 0.5 * H * K2V[i, c]
        _derivs(
            tc + 0.5 * H,
            Xs,
            Vs,
            kind,
            behs,
            beh_slot,
            BP,
            SP,
            TRJ,
            ntrk,
            trk_y,
            gam,
            n,
            K3X,
            K3V,
            UA,
            aux,
            des,
            ua,
            tmp,
            out,
        )
        for i in range(N):
            for c in range(n):
                Xs[i, c] = X[i, c] + H * K3X[i, c]
                Vs[i, c] = V[i, c] + H * K3V[i, c]
        _derivs(
            te,
            Xs,
            Vs,
            kind,
            behs,
            beh_slot,
            BP,
            SP,
            TRJ,
            ntrk,
            trk_y,
            gam,
            n,
            K4X,
            K4V,
            UA,
            aux,
            des,
            ua,
            tmp,
            out,
        )
        bad = -1
        for i in range(N):
            for c in range(n):
                X[i, c] += H / 6.0 * (K1X[i, c] + 2.0 * K2X[i, c] + 2.0 * K3X[i, c] + K4X[i, c])
                V[i, c] += H / 6.0 * (K1V[i, c] + 2.0 * K2V[i, c] + 2.0 * K3V[i, c] + K4V[i, c])
                if bad < 0 and not (math.isfinite(X[i, c]) and math.isfinite(V[i, c])):
                    bad = i
        have_prev = True
        H_prev = H
        if te == t_step_end:
            s += 1
            tc = s * dt
        else:
            tc = te
        if bad >= 0:
            status = STATUS_NONFINITE
            status_t = tc
            status_agent = bad
            break

    return (
        status,
        status_t,
        status_agent,
        n_rec,
        obs[:n_obs].copy(),
        scans[:n_scan].copy(),
        gev[:n_gev].copy(),
        rev[:n_rev].copy(),
        cev[:n_cev].copy(),
        pmin,
        stats,
        X,
        V,
    )
