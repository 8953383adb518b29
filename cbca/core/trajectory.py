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

KIND_HARMONIC = 0
KIND_SPLINE = 1
HARMONIC_HEAD = 8  # kind, K, c(3), v0(3)
HARMONIC_TERM = 7  # w, a(3), b(3)
SPLINE_HEAD = 2
SPLINE_KNOT = 7  # t, p(3), q(3)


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
    s2 = s * s
    s3 = s2 * s
    h00 = 2 * s3 - 3 * s2 + 1
    h10 = (s3 - 2 * s2 + s) * hseg
    h01 = -2 * s3 + 3 * s2
    h11 = (s3 - s2) * hseg
    d00 = (6 * s2 - 6 * s) / hseg
    d10 = 3 * s2 - 4 * s + 1
    d01 = (-6 * s2 + 6 * s) / hseg
    d11 = 3 * s2 - 2 * s
    e00 = (12 * s - 6) / (hseg * hseg)
    e10 = (6 * s - 4) / hseg
    e01 = (-12 * s + 6) / (hseg * hseg)
    e11 = (6 * s - 2) / hseg
    P0 = h00 * row[b0 + 1] + h10 * row[b0 + 4] + h01 * row[b1 + 1] + h11 * row[b1 + 4]
    P1 = h00 * row[b0 + 2] + h10 * row[b0 + 5] + h01 * row[b1 + 2] + h11 * row[b1 + 5]
    P2 = h00 * row[b0 + 3] + h10 * row[b0 + 6] + h01 * row[b1 + 3] + h11 * row[b1 + 6]
    V0 = d00 * row[b0 + 1] + d10 * row[b0 + 4] + d01 * row[b1 + 1] + d11 * row[b1 + 4]
    V1 = d00 * row[b0 + 2] + d10 * row[b0 + 5] + d01 * row[b1 + 2] + d11 * row[b1 + 5]
    V2 = d00 * row[b0 + 3] + d10 * row[b0 + 6] + d01 * row[b1 + 3] + d11 * row[b1 + 6]
    A0 = e00 * row[b0 + 1] + e10 * row[b0 + 4] + e01 * row[b1 + 1] + e11 * row[b1 + 4]
    A1 = e00 * row[b0 + 2] + e10 * row[b0 + 5] + e01 * row[b1 + 2] + e11 * row[b1 + 5]
    A2 = e00 * row[b0 + 3] + e10 * row[b0 + 6] + e01 * row[b1 + 3] + e11 * row[b1 + 6]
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


@jit
def eval_desired(row, t, n, out):
    """Write x_d, xdot_d, xddot_d (each n) at time t into ``out`` (3n,)."""
    p0, p1, p2, v0, v1, v2, a0, a1, a2 = desired3(row, t)
    out[0] = p0
    out[1] = p1
    out[n] = v0
    out[n + 1] = v1
    out[2 * n] = a0
    out[2 * n + 1] = a1
    if n == 3:
        out[2] = p2
        out[5] = v2
        out[8] = a2
