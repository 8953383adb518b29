"""The control law of a strategy agent: (4.3) with (4.4) or (4.24), and (4.7).

Written once and used wherever the core needs u: at every RK4 stage of pass 1, in the
split steps of pass 2 (cbca.core.integrate) and for the switch of (4.24). The law is split
where the step loop needs its parts: :func:`terms` evaluates the samples' ua and the
tracking part at a state, :func:`h_gamma` the quantity the switch of (4.24) tests, and
:func:`control` combines the terms into u with the agent's current gamma.

How an agent combines several neighbours is :func:`avoidance` (the sum of (4.7) over its
held samples, scaled to ||ua|| <= mu): the one place to change for another combination.
"""

from __future__ import annotations

import math

from cbca.core._jit import jit
from cbca.core.avoidance import avoidance_gain
from cbca.core.layout import (
    SP_EPSILON,
    SP_ETA_Y,
    SP_H,
    SP_KAPPA,
    SP_KAPPA_A,
    SP_KAPPA_G,
    SP_MU,
    SP_MU_G,
    SP_R,
    SP_SIGMA,
    SP_r,
)
from cbca.core.tracking import perpendicular3, saturation_gain
from cbca.core.trajectory import desired_cached


@jit(_nrt=False)
def avoidance(i, x0, x1, x2, SP, ntrk, trk_y):
    """ua of (4.7) summed over agent i's held samples y_k, scaled so that ||ua|| <= mu.

    Returns (ua0, ua1, ua2, ||ua||, coincidences): (4.7) is undefined at x = y_k, where a
    fixed escape direction mu e_1 is taken and counted.
    """
    return avoidance_range(i, x0, x1, x2, SP, trk_y, 0, ntrk[i])


@jit(_nrt=False, inline="always")
def avoidance_range(i, x0, x1, x2, SP, trk_y, k0, k1):
    """:func:`avoidance` over the held samples k0 .. k1 - 1 of agent i only: with one
    sample, the chapter's ua of (4.7) for that neighbour alone."""
    mu = SP[i, SP_MU]
    ua0 = 0.0
    ua1 = 0.0
    ua2 = 0.0
    co = 0
    for k in range(k0, k1):
        w0 = x0 - trk_y[i, k, 0]
        w1 = x1 - trk_y[i, k, 1]
        w2 = x2 - trk_y[i, k, 2]
        dk = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if dk == 0.0:
            co += 1  # (4.7) undefined at x = y_k: a fixed escape direction
            ua0 += mu
            continue
        sc = avoidance_gain(dk, mu, SP[i, SP_r], SP[i, SP_H], SP[i, SP_R], SP[i, SP_KAPPA_A])
        ua0 += sc * w0
        ua1 += sc * w1
        ua2 += sc * w2
    nua = 0.0
    if ua0 != 0.0 or ua1 != 0.0 or ua2 != 0.0:  # (most steps: no sample in range)
        nua = math.sqrt(ua0 * ua0 + ua1 * ua1 + ua2 * ua2)
        if nua > mu:
            sc = mu / nua
            ua0 *= sc
            ua1 *= sc
            ua2 *= sc
            nua = mu
    return ua0, ua1, ua2, nua, co


@jit(_nrt=False, inline="always")
def terms(i, t, x0, x1, x2, SP, TRJ, DC, ntrk, trk_y):
    """The parts of agent i's law at time t and position x (three components, the third 0
    in 2D): ``(ua (3), ||ua||, coincidences, w, s_g, e (3), ud (3), f (3))`` with ua of
    (4.7), w = 1 - ||ua||/mu, e = x - x_d, g = s_g e of (4.4), f = xdd_d + kappa xd_d and
    the unperturbed ud = f - g (4.4). ``DC`` caches the desired states."""
    kappa = SP[i, SP_KAPPA]
    p0, p1, p2, d0, d1, d2, a0, a1, a2 = desired_cached(i, t, TRJ, DC)
    ua0, ua1, ua2, nua, co = avoidance(i, x0, x1, x2, SP, ntrk, trk_y)
    # g of (4.4): kappa_g e inside mu_g/kappa_g, mu_g e/||e|| outside
    e0 = x0 - p0
    e1 = x1 - p1
    e2 = x2 - p2
    ne = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    gs = saturation_gain(ne, SP[i, SP_KAPPA_G], SP[i, SP_MU_G])
    f0 = a0 + kappa * d0
    f1 = a1 + kappa * d1
    f2 = a2 + kappa * d2
    ud0 = f0 - gs * e0  # (4.4)
    ud1 = f1 - gs * e1
    ud2 = f2 - gs * e2
    w = 1.0 - nua / SP[i, SP_MU] if nua > 0.0 else 1.0
    return ua0, ua1, ua2, nua, co, w, gs, e0, e1, e2, ud0, ud1, ud2, f0, f1, f2


@jit(_nrt=False)
def feedforward_norm(tm):
    """||xdd_d + kappa xd_d|| of the terms ``tm``, the quantity bounded by (4.5)."""
    return math.sqrt(tm[13] * tm[13] + tm[14] * tm[14] + tm[15] * tm[15])


@jit(_nrt=False)
def h_gamma(tm):
    """h_gamma of (4.24): ||w ud + ua|| with the unperturbed ud (docs/chapter-notes.md)."""
    h0 = tm[5] * tm[10] + tm[0]
    h1 = tm[5] * tm[11] + tm[1]
    h2 = tm[5] * tm[12] + tm[2]
    return math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)


@jit(_nrt=False)
def gamma_of(i, hg, nua, SP):
    """The switch of (4.24): gamma = epsilon if h_gamma <= sigma and ||ua|| > 0, else 0."""
    return SP[i, SP_EPSILON] if (hg <= SP[i, SP_SIGMA] and nua > 0.0) else 0.0


@jit(_nrt=False)
def control(i, tm, gamma_i, v0, v1, v2, SP):
    """u of (4.3) from the terms ``tm`` at velocity v, with ud of (4.24) when gamma > 0."""
    ua0, ua1, ua2 = tm[0], tm[1], tm[2]
    w, gs = tm[5], tm[6]
    ud0, ud1, ud2 = tm[10], tm[11], tm[12]
    if gamma_i > 0.0:
        # (4.24): ud = xdd_d + kappa xd_d - (1 - gamma) g + gamma mu_g v_perp
        mug = SP[i, SP_MU_G]
        q0, q1, q2 = perpendicular3(ua0, ua1, ua2)
        ud0 += gamma_i * (gs * tm[7] + mug * q0)
        ud1 += gamma_i * (gs * tm[8] + mug * q1)
        ud2 += gamma_i * (gs * tm[9] + mug * q2)
    kappa = SP[i, SP_KAPPA]
    u0 = w * ud0 + ua0 - kappa * v0  # (4.3)
    u1 = w * ud1 + ua1 - kappa * v1
    u2 = w * ud2 + ua2 - kappa * v2
    return u0, u1, u2


# ---- several neighbours: the guard combination (docs/multi-agent.md, section 3) ----
#
# With at most one held sample an agent runs the chapter's law above, unchanged (this is
# what keeps every two-agent run bit-identical). With several, "guard" combines them so
# that opposing neighbours cannot cancel into full tracking: no sample within h, the sum
# of (4.7) scaled to the largest single push m, and w = 1 - m/mu (max-suppression); one
# sample within h, the chapter's law with that sample alone (the pair branch); several,
# a direction of norm mu within pi/2 - phi_q of every one of them, or braking (the cone).

COMBINE_SUM = 0  # the sum of (4.7) over the held samples, scaled to ||ua|| <= mu
COMBINE_GUARD = 1  # docs/multi-agent.md, section 3


@jit(_nrt=False)
def staleness_sin(d, age, eta_y, r):
    """sin phi_q: a bound of the sine of the angle between x - y_q(t_k) (the held sample,
    at distance d) and x - y_q(t) at sample age ``age``, while ||x - y_q(t)|| >= r
    (docs/multi-agent.md, section 4b). 1 when nothing is known."""
    a = eta_y * age
    return min(1.0, a / max(r, d - a))


@jit(_nrt=False)
def _inside(px, py, lx, ly, hx, hy):
    """Whether the unit vector p lies on the arc from l counter-clockwise to h (at most a
    half circle)."""
    return lx * py - ly * px >= 0.0 and px * hy - py * hx >= 0.0


@jit(_nrt=False)
def _cone2(i, x0, x1, trk_y, k, h, r, eta_y, age, s0, s1):
    """2D: the unit direction nearest (s0, s1) within pi/2 - phi_q of e_q for every held
    sample q within h (an intersection of arcs, each at most a half circle: one arc, kept
    as its two end vectors, no angles); (0, 0, False) when the arcs do not meet."""
    first = True
    lx = 0.0
    ly = 0.0
    hx = 0.0
    hy = 0.0
    for q in range(k):
        w0 = x0 - trk_y[i, q, 0]
        w1 = x1 - trk_y[i, q, 1]
        d = math.sqrt(w0 * w0 + w1 * w1)
        if d > h or d == 0.0:
            continue
        e0 = w0 / d
        e1 = w1 / d
        ca = staleness_sin(d, age, eta_y, r)  # cos(pi/2 - phi) = sin(phi)
        sa = math.sqrt(max(0.0, 1.0 - ca * ca))
        # the arc's ends: e_q turned by -(pi/2 - phi) and +(pi/2 - phi)
        al = ca * e0 + sa * e1
        bl = ca * e1 - sa * e0
        ah = ca * e0 - sa * e1
        bh = ca * e1 + sa * e0
        if first:
            lx, ly, hx, hy = al, bl, ah, bh
            first = False
            continue
        if _inside(al, bl, lx, ly, hx, hy):
            nlx, nly = al, bl
        elif _inside(lx, ly, al, bl, ah, bh):
            nlx, nly = lx, ly
        else:
            return 0.0, 0.0, False
        if _inside(ah, bh, lx, ly, hx, hy):
            nhx, nhy = ah, bh
        elif _inside(hx, hy, al, bl, ah, bh):
            nhx, nhy = hx, hy
        else:
            return 0.0, 0.0, False
        if nlx * nhy - nly * nhx < 0.0:
            return 0.0, 0.0, False  # the ends crossed: the arcs met in two points at most
        lx, ly, hx, hy = nlx, nly, nhx, nhy
    if first:
        return 0.0, 0.0, False
    ns = math.sqrt(s0 * s0 + s1 * s1)
    if ns > 0.0:
        c0 = s0 / ns
        c1 = s1 / ns
        if _inside(c0, c1, lx, ly, hx, hy):
            return c0, c1, True
        # outside the arc: its nearer end
        if c0 * lx + c1 * ly >= c0 * hx + c1 * hy:
            return lx, ly, True
        return hx, hy, True
    mx = lx + hx
    my = ly + hy
    nm = math.sqrt(mx * mx + my * my)
    if nm == 0.0:
        return lx, ly, True
    return mx / nm, my / nm, True


@jit(_nrt=False)
def _admissible3(i, c0, c1, c2, x0, x1, x2, trk_y, k, h, r, eta_y, age):
    """Whether the unit direction c is within pi/2 - phi_q of e_q for every held sample q
    within h: c . e_q >= sin phi_q (cos(pi/2 - phi) = sin phi)."""
    for q in range(k):
        w0 = x0 - trk_y[i, q, 0]
        w1 = x1 - trk_y[i, q, 1]
        w2 = x2 - trk_y[i, q, 2]
        d = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if d > h or d == 0.0:
            continue
        if (c0 * w0 + c1 * w1 + c2 * w2) / d < staleness_sin(d, age, eta_y, r):
            return False
    return True


@jit(_nrt=False)
def _cone3(i, x0, x1, x2, trk_y, k, h, r, eta_y, age, s0, s1, s2):
    """3D: the direction of the summed push, else that of sum_q e_q over the samples
    within h, whichever is admissible first (:func:`_admissible3`); else (0, 0, 0, False).
    Admissible, not optimal (docs/multi-agent.md, section 8)."""
    ns = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    if ns > 0.0:
        c0, c1, c2 = s0 / ns, s1 / ns, s2 / ns
        if _admissible3(i, c0, c1, c2, x0, x1, x2, trk_y, k, h, r, eta_y, age):
            return c0, c1, c2, True
    e0 = 0.0
    e1 = 0.0
    e2 = 0.0
    for q in range(k):
        w0 = x0 - trk_y[i, q, 0]
        w1 = x1 - trk_y[i, q, 1]
        w2 = x2 - trk_y[i, q, 2]
        d = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if d > h or d == 0.0:
            continue
        e0 += w0 / d
        e1 += w1 / d
        e2 += w2 / d
    ne = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    if ne > 0.0:
        c0, c1, c2 = e0 / ne, e1 / ne, e2 / ne
        if _admissible3(i, c0, c1, c2, x0, x1, x2, trk_y, k, h, r, eta_y, age):
            return c0, c1, c2, True
    return 0.0, 0.0, 0.0, False


@jit(_nrt=False)
def guard(i, age, x0, x1, x2, SP, ntrk, trk_y, n):
    """ua of the guard combination of agent i's k >= 2 held samples, all taken ``age``
    seconds ago (docs/multi-agent.md, section 3).

    Returns ``(ua0, ua1, ua2, ||ua||, coincidences, m, n_S, braked)``: m is the suppression
    level (w = 1 - m/mu; mu in the pair branch and the cone, so w = 0 there), n_S the
    number of samples within h, braked 1 when the cone was empty (ua = 0, u = -kappa v).
    """
    mu = SP[i, SP_MU]
    h = SP[i, SP_H]
    k = ntrk[i]
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    m = 0.0
    co = 0
    nS = 0
    jS = -1
    for q in range(k):
        w0 = x0 - trk_y[i, q, 0]
        w1 = x1 - trk_y[i, q, 1]
        w2 = x2 - trk_y[i, q, 2]
        d = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if d == 0.0:
            co += 1  # (4.7) undefined at x = y_k: a fixed escape direction
            s0 += mu
            m = mu
            nS += 1
            jS = q
            continue
        sc = avoidance_gain(d, mu, SP[i, SP_r], h, SP[i, SP_R], SP[i, SP_KAPPA_A])
        s0 += sc * w0
        s1 += sc * w1
        s2 += sc * w2
        m = max(m, min(abs(sc) * d, mu))  # ||ua_q|| of (4.7)
        if d <= h:
            nS += 1
            jS = q
    if nS == 1:  # the pair branch: the chapter's (4.7) with that sample alone
        ua0, ua1, ua2, nua, co1 = avoidance_range(i, x0, x1, x2, SP, trk_y, jS, jS + 1)
        return ua0, ua1, ua2, nua, co1, nua, 1, 0
    if nS == 0:  # max-suppression: the sum, scaled to the largest single push
        ns = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        if ns > m:
            sc = m / ns
            s0 *= sc
            s1 *= sc
            s2 *= sc
            ns = m
        return s0, s1, s2, ns, co, m, 0, 0
    # the cone: a direction away from every neighbour within h, or braking
    r = SP[i, SP_r]
    eta_y = SP[i, SP_ETA_Y]
    if n == 2:
        c0, c1, ok = _cone2(i, x0, x1, trk_y, k, h, r, eta_y, age, s0, s1)
        c2 = 0.0
    else:
        c0, c1, c2, ok = _cone3(i, x0, x1, x2, trk_y, k, h, r, eta_y, age, s0, s1, s2)
    if not ok:
        return 0.0, 0.0, 0.0, 0.0, co, mu, nS, 1
    return mu * c0, mu * c1, mu * c2, mu, co, mu, nS, 0


@jit(_nrt=False, inline="always")
def terms_combined(i, t, age, x0, x1, x2, SP, TRJ, DC, ntrk, trk_y, none, combine, n):
    """:func:`terms` with agent i's samples combined by ``combine``; also returns the
    suppression level m (what (4.24)'s switch tests for activity), n_S and braked.

    With at most one held sample, or ``COMBINE_SUM``, it is :func:`terms` itself. ``none``
    is an (N,) int64 array of zeros: :func:`terms` with it gives the tracking part alone.
    """
    if combine == COMBINE_SUM or ntrk[i] <= 1:
        tm = terms(i, t, x0, x1, x2, SP, TRJ, DC, ntrk, trk_y)
        return tm, tm[3], 0, 0
    tr = terms(i, t, x0, x1, x2, SP, TRJ, DC, none, trk_y)  # ua = 0, w = 1
    ua0, ua1, ua2, nua, co, m, nS, br = guard(i, age, x0, x1, x2, SP, ntrk, trk_y, n)
    w = 1.0 - m / SP[i, SP_MU] if m > 0.0 else 1.0  # (4.3) with m for ||ua||
    tm = (
        ua0,
        ua1,
        ua2,
        nua,
        co,
        w,
        tr[6],
        tr[7],
        tr[8],
        tr[9],
        tr[10],
        tr[11],
        tr[12],
        tr[13],
        tr[14],
        tr[15],
    )
    return tm, m, nS, br
