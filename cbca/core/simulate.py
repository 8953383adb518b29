"""The step loop: N agents, double-integrator strategy agents and behaviour kernels.

Everything here works on float64 arrays in SI units and never validates its input (the
wrapper in :mod:`cbca.api` does). One call runs a whole scenario. The phases of a step
live in their own modules: observation schedules (cbca.core.observe), the law
(cbca.core.law), RK4 (cbca.core.integrate), pair minima (cbca.core.pairs) and what is kept
(cbca.core.record); the layouts of the arrays are in cbca.core.layout.

Time stepping
    Fixed step ``dt`` with classic RK4, in two passes per step. Pass 1 takes one RK4 step
    of every agent with the samples held at the step's start; behaviour kernels see every
    agent's stage states. Pass 2 (:func:`_pass2`) redoes, alone, each strategy agent that
    has sample instants strictly inside the step: its step is split at those instants, so
    every sample instant t_k is honoured exactly and y_k is constant between them
    (zero-order hold (4.8)). A strategy agent's derivative depends only on its own state
    and its held samples, so nobody else needs the split. The position y(t_k) sampled
    inside a step is read from the observed agent's cubic Hermite path over that step
    (exact at both ends, O(dt^4) inside; agents are redone in index order and read the
    latest path). Samples at step boundaries read the state itself. The switch gamma of
    (4.24) is evaluated at the start of each (sub)step and held over it. With dt = 1e-3 s
    the schedule is the same as splitting every agent at every instant and the paths agree
    to ~1e-10 m.

    Pass 1 runs stage by stage over all agents (the agents' independent stages overlap in
    the processor). Desired states come from a two-slot cache: a whole step's midpoint and
    end are evaluated together, each harmonic term's sine turned on from the previous
    step's end by w dt and evaluated afresh every ``TRIG_EXACT_EVERY`` steps
    (:func:`cbca.core.trajectory.desired3_pair`; within ~1e-14 of direct evaluation).

Control
    ``control`` (int64, CONTROL_LEN) is shared with the caller while the core runs (it
    releases the GIL): every ``POLL_EVERY`` steps the core writes the steps done into
    ``control[CTL_STEPS]`` and stops with ``STATUS_INTERRUPTED`` when
    ``control[CTL_STOP]`` is not 0. A behaviour kernel that raises ends the run with
    ``STATUS_BEHAVIOUR`` (the agent and the stage time are returned).
"""

from __future__ import annotations

import math

import numpy as np

from cbca.core._jit import address, jit, renamed
from cbca.core.integrate import rk4_alone, rk4_stage, rk4_sum, stage_step, stage_time
from cbca.core.law import control as law_control
from cbca.core.law import feedforward_norm, gamma_of, h_gamma, terms
from cbca.core.layout import (
    KIND_STRATEGY,
    N_TABLES,
    SP_DEADLOCK,
    STATUS_BEHAVIOUR,
    STATUS_INTERRUPTED,
    STATUS_NONFINITE,
    STATUS_OK,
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
    with_planes,
)
from cbca.core.observe import EPS_T, earliest, new_schedules, observe, positions_inside
from cbca.core.pairs import CELL_MIN_AGENTS, new_pairs, pair_minima
from cbca.core.record import (
    AUX_45,
    AUX_COINC,
    AUX_UA,
    log_coincidences,
    log_gamma,
    record_state,
    update_stats,
)
from cbca.core.trajectory import desired_cached, desired_pairs

# (the control array's layout and TRIG_EXACT_EVERY are cbca.core.motion's, named here too
# for the callers of this loop)
__all__ = [
    "CELL_MIN_AGENTS",
    "CONTROL_LEN",
    "CTL_STEPS",
    "CTL_STOP",
    "TRIG_EXACT_EVERY",
    "simulate",
]


@jit(_nrt=False, inline="always")
def _strategy_stage(i, st, ts, tc, Xs, Vs, n, ag, mo, sch, tables, counts):
    """Agent i's law at stage st into KX, KV; at stage 1 also what the step keeps (||ua||,
    the (4.5) norm, coincidences) and the switch of (4.24): h_gamma does not depend on
    gamma, so gamma is decided first and k1 already uses it."""
    x2 = Xs[i, 2] if n == 3 else 0.0
    v2 = Vs[i, 2] if n == 3 else 0.0
    tm = terms(i, ts, Xs[i, 0], Xs[i, 1], x2, ag.SP, ag.TRJ, mo.DC, sch.ntrk, sch.trk_y)
    if st == 0:
        if ag.SP[i, SP_DEADLOCK] > 0.5:
            _switch_gamma(i, tc, h_gamma(tm), tm[3], ag.SP, mo, tables, counts)
        mo.aux[i, AUX_UA] = tm[3]
        mo.aux[i, AUX_45] = feedforward_norm(tm)
        mo.aux[i, AUX_COINC] = tm[4]
    u0, u1, u2 = law_control(i, tm, mo.gam[i], Vs[i, 0], Vs[i, 1], v2, ag.SP)
    mo.KX[st, i, 0] = Vs[i, 0]
    mo.KX[st, i, 1] = Vs[i, 1]
    mo.KV[st, i, 0] = u0
    mo.KV[st, i, 1] = u1
    if n == 3:
        mo.KX[st, i, 2] = v2
        mo.KV[st, i, 2] = u2


@jit(_nrt=False, inline="always")
def _switch_gamma(i, t, hg, nua, SP, mo, tables, counts):
    """(4.24): set gamma from h_gamma and ||ua||; a change is logged."""
    new_g = gamma_of(i, hg, nua, SP)
    if new_g != mo.gam[i]:
        mo.gam[i] = new_g
        log_gamma(tables, counts, mo.row, t, i, hg, new_g)


@jit(_nrt=False, inline="always")
def _stage_states(st, H, N, n, mo, Xs, Vs):
    """Everyone's state at RK4 stage st >= 1."""
    hp = stage_step(st, H)
    X, V, KX, KV = mo.X, mo.V, mo.KX, mo.KV
    for i in range(N):
        # components written out (a loop over a run-time n costs more than the arithmetic)
        Xs[i, 0] = rk4_stage(X[i, 0], hp, KX[st - 1, i, 0])
        Xs[i, 1] = rk4_stage(X[i, 1], hp, KX[st - 1, i, 1])
        Vs[i, 0] = rk4_stage(V[i, 0], hp, KV[st - 1, i, 0])
        Vs[i, 1] = rk4_stage(V[i, 1], hp, KV[st - 1, i, 1])
        if n == 3:
            Xs[i, 2] = rk4_stage(X[i, 2], hp, KX[st - 1, i, 2])
            Vs[i, 2] = rk4_stage(V[i, 2], hp, KV[st - 1, i, 2])


@jit(_nrt=False, inline="always")
def _observe_all(tc, t1, laws, ag, mo, sch, tables, counts, dt):
    """Samples due at the step's start, from the state itself (4.8), (4.9)."""
    N = mo.X.shape[0]
    n = mo.X.shape[1]
    for j in range(N):
        for c in range(n):
            mo.pos[j, c] = mo.X[j, c]
    for m in range(sch.strat.shape[0]):
        i = sch.strat[m]
        if sch.nxt[i] <= tc + EPS_T:
            observe(
                i,
                tc,
                t1,
                mo.pos,
                laws,
                ag.law_slot,
                ag.LP,
                ag.SP,
                sch,
                tables,
                counts,
                mo.row,
                mo.y3,
                dt,
            )


@jit(_nrt=False, inline="always")
def _update(H, N, n, kind, mo, into_state):
    """The RK4 update of everyone with the samples held at the step's start; the state and
    k1 are kept in prevX, prevQ for the next step's pair minima. ``into_state``: the
    common step (no sample inside it), the update goes straight into the state and the
    next step's first stage state, and a non-finite agent is returned (-1: none); else it
    goes into Xn, Vn (and Qn, the end velocities of the Hermite paths) for pass 2."""
    Xs = mo.XVs[0]
    Vs = mo.XVs[1]
    KX = mo.KX
    KV = mo.KV
    nf = 0.0  # stays 0 unless some component became inf or nan
    for i in range(N):
        for c in range(3):  # (a constant trip count: unrolled)
            if c >= n:
                continue
            mo.prevX[i, c] = mo.X[i, c]
            mo.prevQ[i, c] = KX[0, i, c]
            xv = rk4_sum(mo.X[i, c], H, KX[0, i, c], KX[1, i, c], KX[2, i, c], KX[3, i, c])
            vv = rk4_sum(mo.V[i, c], H, KV[0, i, c], KV[1, i, c], KV[2, i, c], KV[3, i, c])
            if into_state:
                mo.X[i, c] = xv
                mo.V[i, c] = vv
                Xs[i, c] = xv  # the next step's first stage state
                Vs[i, c] = vv
                nf += xv * 0.0 + vv * 0.0
            else:
                mo.Xn[i, c] = xv
                mo.Vn[i, c] = vv
                mo.Qn[i, c] = vv if kind[i] == KIND_STRATEGY else KX[3, i, c]
    return first_nonfinite(N, n, mo.X, mo.V) if nf != 0.0 else -1


@jit(_nrt=False)
def _step_speed(N, n, mo):
    """The largest speed at either end of the step (pass 2's reach of a far tick)."""
    vstep = 0.0
    for j in range(N):
        v1 = 0.0
        v2 = 0.0
        for c in range(n):
            v1 += mo.KX[0, j, c] * mo.KX[0, j, c]
            v2 += mo.Qn[j, c] * mo.Qn[j, c]
        vstep = max(vstep, math.sqrt(max(v1, v2)))
    return vstep


@jit(_nrt=False)
def _pass2(tc, t1, H, laws, ag, mo, sch, tables, counts, dt):
    """Strategy agents with sample instants inside the step, redone alone, split there;
    then the step's end becomes the state. Returns the first non-finite agent or -1."""
    N = mo.X.shape[0]
    n = mo.X.shape[1]
    vstep = -1.0  # the largest speed at either end of the step, once a redo needs it
    for m in range(sch.strat.shape[0]):
        i = sch.strat[m]
        if not (sch.nxt[i] < t1 - EPS_T):
            continue
        if vstep < 0.0:
            vstep = _step_speed(N, n, mo)
        for c in range(n):
            mo.Xn[i, c] = mo.X[i, c]
            mo.Vn[i, c] = mo.V[i, c]
        ts = tc
        gi = mo.gam[i]
        while True:
            te = min(sch.nxt[i], t1)
            if t1 - te <= EPS_T:
                te = t1
            if te - ts > EPS_T:
                rk4_alone(
                    i,
                    ts,
                    te - ts,
                    mo.Xn,
                    mo.Vn,
                    ag.SP,
                    ag.TRJ,
                    mo.DC,
                    sch.ntrk,
                    sch.trk_y,
                    gi,
                    n,
                    mo.kx,
                    mo.kv,
                )
            ts = te
            if te >= t1:
                break
            K1X = mo.KX[0]
            positions_inside(
                i, te, tc, H, mo.X, K1X, mo.Xn, mo.Qn, n, ag.SP, sch, mo.pos, mo.y3, vstep
            )
            observe(
                i,
                te,
                t1,
                mo.pos,
                laws,
                ag.law_slot,
                ag.LP,
                ag.SP,
                sch,
                tables,
                counts,
                mo.row,
                mo.y3,
                dt,
            )
            if ag.SP[i, SP_DEADLOCK] > 0.5:
                z = mo.Xn[i, 2] if n == 3 else 0.0
                tm = terms(
                    i, te, mo.Xn[i, 0], mo.Xn[i, 1], z, ag.SP, ag.TRJ, mo.DC, sch.ntrk, sch.trk_y
                )
                _switch_gamma(i, te, h_gamma(tm), tm[3], ag.SP, mo, tables, counts)
                gi = mo.gam[i]
        for c in range(n):
            mo.Qn[i, c] = mo.Vn[i, c]
    for i in range(N):
        for c in range(n):
            mo.X[i, c] = mo.Xn[i, c]
            mo.V[i, c] = mo.Vn[i, c]
    return first_nonfinite(N, n, mo.X, mo.V)


@jit(python=True)
def _scan_cut(kind, scan_radius):
    """Side of the pair grid's cells: the largest scan radius, + 1 m."""
    cut = 0.0
    for i in range(kind.shape[0]):
        if kind[i] == KIND_STRATEGY:
            cut = max(cut, scan_radius[i])
    return cut + 1.0 if cut > 0.0 else 1e300


@jit(python=True)
def _setup(laws, ag, X0, V0, pair_r, pair_rbar, dt):
    """The step loop's arrays at the start: (mo, sch, pr, stats, thr, counts, cut). One
    compiled function for the set-up steps, so that a warm run loads one overload from
    numba's cache instead of six (~5 ms each; benchmarks/README.md, start-up)."""
    mo = new_motion(X0, V0, ag.TRJ, dt, ag.BP.shape[1])
    sch = new_schedules(ag.kind, laws, ag.law_slot, ag.LP, ag.SP)
    cut = _scan_cut(ag.kind, sch.scan_radius)
    pr = new_pairs(mo.X, pair_r, pair_rbar, cut)
    counts = np.zeros(N_TABLES, dtype=np.int64)
    return mo, sch, pr, new_stats(X0.shape[0]), run_thresholds(ag), counts, cut


@jit(_nrt=False, python=True)
def _run(
    behs,
    laws,
    ag,
    mo,
    sch,
    pr,
    stats,
    thr,
    counts,
    cut,
    dt,
    n_steps,
    record_every,
    rec,
    tables,
    control,
):
    """The step loop (no allocation, no reference counting: every array is made by
    :func:`simulate`); returns (status, its time, its agent, records written)."""
    mo = with_planes(mo.B, mo)
    N = mo.X.shape[0]
    n = mo.X.shape[1]
    kind = ag.kind
    X = mo.X
    Xs = mo.XVs[0]
    Vs = mo.XVs[1]
    KX = mo.KX
    KV = mo.KV
    # a behaviour kernel gets its agent's parameter row copied into one scratch array,
    # refreshed when the agent changes (a view BP[i] per call would be reference-counted
    # on every call); kernels treat their parameters as read-only
    n_bp = ag.BP.shape[1]
    io = mo.io
    des = io[: 3 * n]
    out = io[3 * n : 5 * n]
    bprow = io[5 * n :]
    xvp = address(mo.XVs)
    iop = address(io)
    bp_of = -1

    status = STATUS_OK
    status_t = 0.0
    status_agent = -1
    n_rec = np.int64(0)  # not the literal 0: record_state would compile for it as well
    next_rec = 0  # the next recorded step (every record_every-th, and the last)
    next_poll = 0  # the next step at which the control array is read
    nxt_min = earliest(sch)  # the earliest next sample instant of all observers
    s = 0
    stage1_ready = False  # Xs, Vs already hold the state (written by the last update)
    while True:
        tc = s * dt
        t1 = (s + 1) * dt
        if s == next_poll:  # a countdown, not a modulo per step
            next_poll += POLL_EVERY
            control[CTL_STEPS] = s
            if control[CTL_STOP] != 0:
                status = STATUS_INTERRUPTED
                status_t = tc
                break
        if nxt_min <= tc + EPS_T:
            _observe_all(tc, t1, laws, ag, mo, sch, tables, counts, dt)
            nxt_min = earliest(sch)

        # ---- the four RK4 stages of pass 1, stage by stage over all agents ----
        # (behaviour kernels see every agent's stage state; written stage-major, the
        # agents' independent stages overlap in the processor)
        H = dt
        for st in range(4):
            ts = stage_time(st, tc, H, t1)
            if st > 0:
                _stage_states(st, H, N, n, mo, Xs, Vs)
            elif not stage1_ready:
                for i in range(N):
                    for c in range(n):
                        Xs[i, c] = X[i, c]
                        Vs[i, c] = mo.V[i, c]
            if st == 1:
                desired_pairs(N, ts, t1, ag.TRJ, mo.DC, mo.ROT, mo.TRIG, s % TRIG_EXACT_EVERY == 0)
            for i in range(N):
                if kind[i] == KIND_STRATEGY:
                    _strategy_stage(i, st, ts, tc, Xs, Vs, n, ag, mo, sch, tables, counts)
                    continue
                # behaviour kernels are called here, in the top-level function (from a
                # non-inlined helper a first-class call cost ~50 ns more), through their
                # pointer entries (cbca.behaviours.entry): the stage state XVs and the io
                # row (des, out, bprow) are each one pointer, all in registers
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
                if bp_of != i:
                    for c in range(n_bp):
                        bprow[c] = ag.BP[i, c]
                    bp_of = i
                if behs[ag.beh_slot[i]](ts, i, N, n, n_bp, xvp, iop) != 0:
                    status = STATUS_BEHAVIOUR
                    status_t = ts
                    status_agent = i
                KX[st, i, 0] = out[0]
                KX[st, i, 1] = out[1]
                KV[st, i, 0] = out[n]
                KV[st, i, 1] = out[n + 1]
                if n == 3:
                    KX[st, i, 2] = out[2]
                    KV[st, i, 2] = out[5]
            if status != STATUS_OK or st > 0:
                continue
            # ---- after k1: checks, closest approach, record ----
            # (here, not in an inlined helper: docs/architecture.md, "Compiling the core")
            log_coincidences(tc, N, n, X, kind, mo.aux, sch, tables, counts, mo.row)
            update_stats(
                tc, N, n, KX[0], KV[0], kind, mo.aux, stats, ag.speed_limit, thr[0], thr[1]
            )
            if s > 0:
                pair_minima(s, tc, dt, n_steps, cut, X, mo.prevX, KX[0], mo.prevQ, stats, pr,
                            tables, counts, mo.row)  # fmt: skip
            if s == next_rec or s == n_steps:
                next_rec += record_every
                record_state(n_rec, tc, N, n, X, KX[0], KV[0], mo.aux, mo.gam, ag.TRJ, mo.DC, rec)
                n_rec += 1
            if s == n_steps:
                break
        if status != STATUS_OK or s == n_steps:
            break

        # ---- pass 1 ends: the RK4 update of everyone with the samples held at tc ----
        if not (nxt_min < t1 - EPS_T):  # no observer has a sample instant inside the step
            bad = _update(H, N, n, kind, mo, True)
            stage1_ready = True
        else:
            _update(H, N, n, kind, mo, False)
            stage1_ready = False
            bad = _pass2(tc, t1, H, laws, ag, mo, sch, tables, counts, dt)
            nxt_min = earliest(sch)  # pass 2 scheduled new instants
        s += 1
        if bad >= 0:
            status = STATUS_NONFINITE
            status_t = s * dt
            status_agent = bad
            break
    control[CTL_STEPS] = s
    return status, status_t, status_agent, n_rec


def simulate(
    behs, laws, ag, X0, V0, pair_r, pair_rbar, dt, n_steps, record_every, rec, tables, control
):
    """Run one scenario; see the module docstring. Returns (status, its time, its agent,
    records written, rows wanted per event table (N_TABLES,), pair minima (P, 2: distance,
    time), agent statistics (N, N_AS), final positions, final velocities).

    The event tables are filled up to their capacity; the returned counts say how many rows
    each needed (a count above the capacity means: run again with that capacity).

    Called from Python, this runs as Python around two compiled functions, the set-up steps
    (``_setup``) and the step loop (``_run``), each loaded (or compiled) on its own; the
    step loop's is the only big one. A compiled twin of the whole
    function (``simulate_nested``) would compile, and link, the step loop a second time:
    about 2.5 s of a cold first run (benchmarks/README.md, start-up). It exists for
    cbca.core.batch's parallel loop, which compiles it on first use.
    """
    mo, sch, pr, stats, thr, counts, cut = _setup(laws, ag, X0, V0, pair_r, pair_rbar, dt)
    status, status_t, status_agent, n_rec = _run(
        behs,
        laws,
        ag,
        mo,
        sch,
        pr,
        stats,
        thr,
        counts,
        cut,
        dt,
        n_steps,
        record_every,
        rec,
        tables,
        control,
    )
    return (
        status,
        status_t,
        status_agent,
        n_rec,
        counts,
        pr.PR[:, 0:2].copy(),
        stats,
        mo.X.copy(),
        mo.V.copy(),
    )


#: simulate as one compiled function, for compiled callers (cbca.core.batch's parallel
#: loop, which compiles it on first use)
simulate_nested = jit(renamed(simulate, "simulate_nested"))
