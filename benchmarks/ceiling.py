"""The ceiling: a minimal hand-fused numba loop doing the core's arithmetic on 4.6.1.

Same integrator (RK4, dt = 1e-3, steps split exactly at sample instants), same law
((4.3)-(4.7) with (4.9) for the vehicle, a speed-saturated kinematic tracker for the
obstacle), the core's trigonometry for the desired circles (one turned sine per step, see
cbca.core.trajectory.desired3_pair), and the outputs the report needs: the minimum distance
with its in-step closest approach, the observation count, the gamma switches ((4.24) is off
in 4.6.1, as in the core) and the maxima of the speeds, ||u|| and ||xdd_d + kappa xd_d||
(the run-time assumptions). Everything lives in local scalars, specialised to two agents in
2D, both circles sharing one angle: it is what the general core is measured against, not
something users would maintain.
"""

from __future__ import annotations

import math

import numba


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def _ua(dx, dy, mu, r, h, R, kappa_a):
    d = math.sqrt(dx * dx + dy * dy)
    if d >= R:
        return 0.0, 0.0
    if d >= h:
        d2 = d * d
        den = d2 - r * r
        s = kappa_a * (R * R - d2) / (den * den * den)
    else:
        s = mu / d
    return s * dx, s * dy


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def _deriv(x0, x1, v0, v1, y0, y1, k0, k1, have, c, s, p):
    """Both agents' derivatives at one stage; (c, s) = cos, sin of w t (the vehicle's
    circle; the obstacle's mirrored circle uses the same angle)."""
    mu, kappa, r, h, R, kappa_a, kg, mug, A, w, vmax, gain = p
    # vehicle: desired circle
    xd0 = A * c
    xd1 = A * s
    vd0 = -A * w * s
    vd1 = A * w * c
    ad0 = -w * w * xd0
    ad1 = -w * w * xd1
    ua0 = 0.0
    ua1 = 0.0
    if have:
        ua0, ua1 = _ua(x0 - k0, x1 - k1, mu, r, h, R, kappa_a)
    nua = math.sqrt(ua0 * ua0 + ua1 * ua1)
    e0 = x0 - xd0
    e1 = x1 - xd1
    ne = math.sqrt(e0 * e0 + e1 * e1)
    gs = kg if ne * kg <= mug else mug / ne
    wgt = 1.0 - nua / mu
    f0 = ad0 + kappa * vd0
    f1 = ad1 + kappa * vd1
    u0 = wgt * (f0 - gs * e0) + ua0 - kappa * v0
    u1 = wgt * (f1 - gs * e1) + ua1 - kappa * v1
    # obstacle: mirrored circle, kinematic speed-saturated tracker
    yd0 = -A * c
    yd1 = A * s
    wd0 = A * w * s
    wd1 = A * w * c
    q0 = wd0 + gain * (yd0 - y0)
    q1 = wd1 + gain * (yd1 - y1)
    sp = math.sqrt(q0 * q0 + q1 * q1)
    if sp > vmax:
        q0 *= vmax / sp
        q1 *= vmax / sp
    return v0, v1, u0, u1, q0, q1, nua, f0 * f0 + f1 * f1


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def ceiling_461(n_steps, dt):
    """Returns (min distance, its time, observations, gamma switches, max speed^2,
    max ||u||^2, max ||xdd_d + kappa xd_d||^2)."""
    mu, kappa, R, T0, rho, eta = 200.0, 50.0, 10.0, 0.5, 0.8, 6.0
    r, theta = 3.75, 0.1
    rbar = (1 + theta) * r
    h = rbar * (1 + rho * 2.0 / eta)
    Gamma = mu * (h * h - r * r) ** 3 / (4 * h * (R * R - h * h) * (R * R - r * r))
    kappa_a = 4 * Gamma * (R * R - r * r)
    w = 0.1
    p = (mu, kappa, r, h, R, kappa_a, 25.0, 60.0, 20.0, w, 2.0, 1.0)
    x0, x1, v0, v1 = 10.0, 0.0, 0.0, 0.0
    y0, y1 = -10.0, 0.0
    k0 = 0.0
    k1 = 0.0
    have = False
    t_next = 0.0
    n_obs = 0
    n_gam = 0
    dmin = 1e300
    tmin = 0.0
    max_v2 = 0.0
    max_u2 = 0.0
    max_f2 = 0.0
    # the core's trigonometry: cos, sin of w t at the step's end turned on from the last
    # end by w dt (afresh every 64 steps), the midpoint's turned back by w dt/2
    cd = math.cos(w * dt)
    sd = math.sin(w * dt)
    ch = math.cos(w * (0.5 * dt))
    sh = math.sin(w * (0.5 * dt))
    ca = 1.0  # at t = 0
    sa = 0.0
    tc = 0.0
    s = 0
    while s < n_steps:
        t_end = (s + 1) * dt
        if t_next <= tc + 1e-12:
            d = math.sqrt((x0 - y0) ** 2 + (x1 - y1) ** 2)
            have = d <= R
            if have:
                k0 = y0
                k1 = y1
                n_obs += 1
            t_next = tc + max(T0, rho * min(d, R) / eta)
        te = t_end if t_next >= t_end - 1e-12 else t_next
        H = te - tc
        if H == dt:
            if s % 64 == 0:
                ce = math.cos(w * t_end)
                se = math.sin(w * t_end)
            else:
                ce = ca * cd - sa * sd
                se = sa * cd + ca * sd
            cm = ce * ch + se * sh
            sm = se * ch - ce * sh
        else:  # a step split at a sample instant (the core's pass 2 evaluates directly)
            cm = math.cos(w * (tc + 0.5 * H))
            sm = math.sin(w * (tc + 0.5 * H))
            ce = math.cos(w * te)
            se = math.sin(w * te)
        a0, a1, b0, b1, c0, c1, nua, f2 = _deriv(x0, x1, v0, v1, y0, y1, k0, k1, have, ca, sa, p)
        # the report's checks at the step's start: speeds, ||u||, (4.5); (4.24) is off in
        # 4.6.1 (as in the core: no gamma switch is evaluated)
        max_v2 = max(max_v2, a0 * a0 + a1 * a1, c0 * c0 + c1 * c1)
        max_u2 = max(max_u2, b0 * b0 + b1 * b1)
        max_f2 = max(max_f2, f2)
        d0x = x0 - y0
        d0y = x1 - y1
        e0, e1, f0, f1, g0, g1, _, _ = _deriv(
            x0 + 0.5 * H * a0,
            x1 + 0.5 * H * a1,
            v0 + 0.5 * H * b0,
            v1 + 0.5 * H * b1,
            y0 + 0.5 * H * c0,
            y1 + 0.5 * H * c1,
            k0,
            k1,
            have,
            cm,
            sm,
            p,
        )
        i0, i1, j0, j1, l0, l1, _, _ = _deriv(
            x0 + 0.5 * H * e0,
            x1 + 0.5 * H * e1,
            v0 + 0.5 * H * f0,
            v1 + 0.5 * H * f1,
            y0 + 0.5 * H * g0,
            y1 + 0.5 * H * g1,
            k0,
            k1,
            have,
            cm,
            sm,
            p,
        )
        m0, m1, n0, n1, o0, o1, _, _ = _deriv(
            x0 + H * i0,
            x1 + H * i1,
            v0 + H * j0,
            v1 + H * j1,
            y0 + H * l0,
            y1 + H * l1,
            k0,
            k1,
            have,
            ce,
            se,
            p,
        )
        ca = ce
        sa = se
        x0 += H / 6 * (a0 + 2 * e0 + 2 * i0 + m0)
        x1 += H / 6 * (a1 + 2 * e1 + 2 * i1 + m1)
        v0 += H / 6 * (b0 + 2 * f0 + 2 * j0 + n0)
        v1 += H / 6 * (b1 + 2 * f1 + 2 * j1 + n1)
        y0 += H / 6 * (c0 + 2 * g0 + 2 * l0 + o0)
        y1 += H / 6 * (c1 + 2 * g1 + 2 * l1 + o1)
        # closest approach within the step: chord minimiser, then the end point
        d1x = x0 - y0
        d1y = x1 - y1
        cx = d1x - d0x
        cy = d1y - d0y
        cc = cx * cx + cy * cy
        dd = d1x * d1x + d1y * d1y
        if cc > 0.0:
            sm_ = -(d0x * cx + d0y * cy) / cc
            if 0.0 < sm_ < 1.0:
                px = d0x + sm_ * cx
                py = d0y + sm_ * cy
                dd = min(dd, px * px + py * py)
        dist = math.sqrt(dd)
        if dist < dmin:
            dmin = dist
            tmin = te
        if te >= t_end - 1e-12:
            s += 1
            tc = s * dt
        else:
            tc = te
    return dmin, tmin, n_obs, n_gam, max_v2, max_u2, max_f2
