"""Desired trajectories x_d(t) with their first two derivatives, as packed float64 rows.

Two kinds cover the set point, circle, figure-eight and smooth waypoint paths of the API:

* harmonic (kind 0): ``x_d(t) = c + v0 t + sum_k a_k cos(w_k t) + b_k sin(w_k t)``;
  row ``[0, K, c(3), v0(3), (w, a(3), b(3)) * K]``;
* Hermite spline (kind 1): cubic Hermite pieces through knots ``(t_j, p_j, q_j)``, holding
  the first and last knot outside ``[t_0, t_last]``; row ``[1, M, (t, p(3), q(3)) * M]``.

Vectors always take 3 slots; only the first n are read.
"""

from __future__ import annotations

import math

from cbca.core._jit import jit
from cbca.core.geometry import hermite, hermite_basis, hermite_basis_ds, hermite_basis_ds2
from cbca.core.rows import (  # noqa: F401 (re-exported: the row format's constants)
    HARMONIC_HEAD,
    HARMONIC_TERM,
    KIND_HARMONIC,
    KIND_SPLINE,
    SPLINE_HEAD,
    SPLINE_KNOT,
)


@jit(_nrt=False)
def _add_term(row, base, c, s, p0, p1, p2, v0, v1, v2, a0, a1, a2):
    """x_d, xd_d, xdd_d plus the harmonic term at ``base`` whose angle w t has cosine c and
    sine s: a cos + b sin and its two derivatives."""
    w = row[base]
    c0 = row[base + 1] * c + row[base + 4] * s
    c1 = row[base + 2] * c + row[base + 5] * s
    c2 = row[base + 3] * c + row[base + 6] * s
    return (
        p0 + c0,
        p1 + c1,
        p2 + c2,
        v0 + w * (-row[base + 1] * s + row[base + 4] * c),
        v1 + w * (-row[base + 2] * s + row[base + 5] * c),
        v2 + w * (-row[base + 3] * s + row[base + 6] * c),
        a0 - w * w * c0,
        a1 - w * w * c1,
        a2 - w * w * c2,
    )


@jit(_nrt=False)
def desired3(row, t):
    """x_d, xdot_d, xddot_d at time t as nine scalars (3 components each; unused ones 0)."""
    kind = int(row[0])
    if kind == KIND_HARMONIC:
        K = int(row[1])
        p0 = row[2] + row[5] * t
        p1 = row[3] + row[6] * t
        p2 = row[4] + row[7] * t
        v0 = row[5]
        v1 = row[6]
        v2 = row[7]
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        for k in range(K):
            base = HARMONIC_HEAD + HARMONIC_TERM * k
            w = row[base]
            p0, p1, p2, v0, v1, v2, a0, a1, a2 = _add_term(
                row, base, math.cos(w * t), math.sin(w * t), p0, p1, p2, v0, v1, v2, a0, a1, a2
            )
        return p0, p1, p2, v0, v1, v2, a0, a1, a2
    # Hermite spline
    M = int(row[1])
    first = SPLINE_HEAD
    last = SPLINE_HEAD + SPLINE_KNOT * (M - 1)
    if M == 1 or t <= row[first]:
        return row[first + 1], row[first + 2], row[first + 3], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if t >= row[last]:
        return row[last + 1], row[last + 2], row[last + 3], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    j = 0
    while j < M - 2 and t >= row[SPLINE_HEAD + SPLINE_KNOT * (j + 1)]:
        j += 1
    b0 = SPLINE_HEAD + SPLINE_KNOT * j
    b1 = b0 + SPLINE_KNOT
    hseg = row[b1] - row[b0]
    s = (t - row[b0]) / hseg
    # the piece's cubic Hermite curve (cbca.core.geometry) in t: d/dt = d/ds / hseg
    h00, h10, h01, h11 = hermite_basis(s)
    h = (h00, h10 * hseg, h01, h11 * hseg)
    d00, d10, d01, d11 = hermite_basis_ds(s)
    d = (d00 / hseg, d10, d01 / hseg, d11)
    e00, e10, e01, e11 = hermite_basis_ds2(s)
    e = (e00 / (hseg * hseg), e10 / hseg, e01 / (hseg * hseg), e11 / hseg)
    P0 = hermite(h, row[b0 + 1], row[b0 + 4], row[b1 + 1], row[b1 + 4], 1.0)
    P1 = hermite(h, row[b0 + 2], row[b0 + 5], row[b1 + 2], row[b1 + 5], 1.0)
    P2 = hermite(h, row[b0 + 3], row[b0 + 6], row[b1 + 3], row[b1 + 6], 1.0)
    V0 = hermite(d, row[b0 + 1], row[b0 + 4], row[b1 + 1], row[b1 + 4], 1.0)
    V1 = hermite(d, row[b0 + 2], row[b0 + 5], row[b1 + 2], row[b1 + 5], 1.0)
    V2 = hermite(d, row[b0 + 3], row[b0 + 6], row[b1 + 3], row[b1 + 6], 1.0)
    A0 = hermite(e, row[b0 + 1], row[b0 + 4], row[b1 + 1], row[b1 + 4], 1.0)
    A1 = hermite(e, row[b0 + 2], row[b0 + 5], row[b1 + 2], row[b1 + 5], 1.0)
    A2 = hermite(e, row[b0 + 3], row[b0 + 6], row[b1 + 3], row[b1 + 6], 1.0)
    return P0, P1, P2, V0, V1, V2, A0, A1, A2


@jit(_nrt=False)
def harmonic_rotation(row, dt, out):
    """cos and sin of w_k dt/2 and of w_k dt for each term of a harmonic row into ``out``
    (4K,): the rotations :func:`desired3_pair` applies."""
    if int(row[0]) != KIND_HARMONIC:
        return
    for k in range(int(row[1])):
        w = row[HARMONIC_HEAD + HARMONIC_TERM * k]
        out[4 * k] = math.cos(w * (0.5 * dt))
        out[4 * k + 1] = math.sin(w * (0.5 * dt))
        out[4 * k + 2] = math.cos(w * dt)
        out[4 * k + 3] = math.sin(w * dt)


@jit(_nrt=False)
def desired3_pair(row, t_mid, t_end, rot, trig, exact, out):
    """desired3 at a step's midpoint t_mid and end t_end, into out[0:9] and out[10:19].

    For a harmonic row, steps of dt in sequence: each term's (cos, sin)(w t_end) is the one
    of the previous step's end, kept in ``trig`` (2K,), turned by w dt (angle addition),
    or evaluated afresh when ``exact``; the midpoint's is that turned back by w dt/2. The
    caller asks for ``exact`` every few steps, so the rounding of the turns cannot pile up
    (a few ulp per turn: within ~1e-14 of desired3 after 64 turns). ``rot`` is from
    :func:`harmonic_rotation`. A spline row is evaluated at both times.
    """
    if int(row[0]) != KIND_HARMONIC:
        q = desired3(row, t_mid)
        for c in range(9):
            out[c] = q[c]
        q = desired3(row, t_end)
        for c in range(9):
            out[10 + c] = q[c]
        return
    K = int(row[1])
    # linear part
    m0 = row[2] + row[5] * t_mid
    m1 = row[3] + row[6] * t_mid
    m2 = row[4] + row[7] * t_mid
    e0 = row[2] + row[5] * t_end
    e1 = row[3] + row[6] * t_end
    e2 = row[4] + row[7] * t_end
    mv0 = row[5]
    mv1 = row[6]
    mv2 = row[7]
    ev0 = row[5]
    ev1 = row[6]
    ev2 = row[7]
    ma0 = 0.0
    ma1 = 0.0
    ma2 = 0.0
    ea0 = 0.0
    ea1 = 0.0
    ea2 = 0.0
    for k in range(K):
        base = HARMONIC_HEAD + HARMONIC_TERM * k
        w = row[base]
        if exact:
            ce = math.cos(w * t_end)
            se = math.sin(w * t_end)
        else:
            cp = trig[2 * k]
            sp = trig[2 * k + 1]
            ce = cp * rot[4 * k + 2] - sp * rot[4 * k + 3]  # cos(w t_prev + w dt)
            se = sp * rot[4 * k + 2] + cp * rot[4 * k + 3]
        trig[2 * k] = ce
        trig[2 * k + 1] = se
        cd = rot[4 * k]
        sd = rot[4 * k + 1]
        cm = ce * cd + se * sd  # cos(w t_end - w hh)
        sm = se * cd - ce * sd  # sin(w t_end - w hh)
        e0, e1, e2, ev0, ev1, ev2, ea0, ea1, ea2 = _add_term(
            row, base, ce, se, e0, e1, e2, ev0, ev1, ev2, ea0, ea1, ea2
        )
        m0, m1, m2, mv0, mv1, mv2, ma0, ma1, ma2 = _add_term(
            row, base, cm, sm, m0, m1, m2, mv0, mv1, mv2, ma0, ma1, ma2
        )
    out[0] = m0
    out[1] = m1
    out[2] = m2
    out[3] = mv0
    out[4] = mv1
    out[5] = mv2
    out[6] = ma0
    out[7] = ma1
    out[8] = ma2
    out[10] = e0
    out[11] = e1
    out[12] = e2
    out[13] = ev0
    out[14] = ev1
    out[15] = ev2
    out[16] = ea0
    out[17] = ea1
    out[18] = ea2


@jit(_nrt=False, inline="always")
def desired_cached(i, t, TRJ, DC):
    """desired3 of agent i at t, remembered in DC[i]: two slots (values in columns 0-8 and
    10-18, their times in 9 and 19), filled by :func:`desired_pairs` with a step's midpoint
    and end (stages 2 and 3 of RK4 share their time, and a step's last stage is the next
    step's first); a miss is evaluated into the first slot."""
    if DC[i, 19] == t:
        return (
            DC[i, 10],
            DC[i, 11],
            DC[i, 12],
            DC[i, 13],
            DC[i, 14],
            DC[i, 15],
            DC[i, 16],
            DC[i, 17],
            DC[i, 18],
        )
    if DC[i, 9] == t:
        return (
            DC[i, 0],
            DC[i, 1],
            DC[i, 2],
            DC[i, 3],
            DC[i, 4],
            DC[i, 5],
            DC[i, 6],
            DC[i, 7],
            DC[i, 8],
        )
    q = desired3(TRJ[i], t)
    for c in range(9):
        DC[i, c] = q[c]
    DC[i, 9] = t
    return q


@jit(_nrt=False)
def desired_pairs(N, t_mid, t_end, TRJ, DC, ROT, TRIG, exact):
    """Every agent's desired states at a whole step's midpoint and end into both slots of
    DC[i] (:func:`desired3_pair`: harmonic terms turned on from the previous step's end,
    afresh when ``exact``). Called once per step, in step order."""
    for i in range(N):
        desired3_pair(TRJ[i], t_mid, t_end, ROT[i], TRIG[i], exact, DC[i])
        DC[i, 9] = t_mid
        DC[i, 19] = t_end
