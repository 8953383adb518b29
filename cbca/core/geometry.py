"""Closest approach of a pair within one integration step (cubic Hermite path)."""

from __future__ import annotations

import math

from cbca.core._jit import jit


@jit(_nrt=False)
def _norm2_at(s, p0, q0, p1, q1, H, n):
    """||P(s)||^2 of the cubic Hermite relative path."""
    s2 = s * s
    s3 = s2 * s
    h00 = 2 * s3 - 3 * s2 + 1
    h10 = s3 - 2 * s2 + s
    h01 = -2 * s3 + 3 * s2
    h11 = s3 - s2
    dd = 0.0
    for a in range(n):
        P = h00 * p0[a] + h10 * H * q0[a] + h01 * p1[a] + h11 * H * q1[a]
        dd += P * P
    return dd


@jit(_nrt=False)
def closest_approach(p0, q0, p1, q1, H):
    """Minimum of ||P(s)|| over s in [0, 1] and the s where it is attained.

    P is the cubic Hermite curve with P(0) = p0, P(1) = p1, P'(0) = H q0, P'(1) = H q1:
    the relative position of two agents over a step of length H, from their relative
    positions p (n,) and velocities q (n,) at both ends. The start is the minimiser of the
    chord, refined by Newton steps on d/ds ||P||^2 / 2 and clamped to [0, 1]; the result
    is never above min(||p0||, ||p1||). Its error is O(H^4) in the path and so far below
    the integration error of the step.
    """
    n = p0.shape[0]
    d0 = 0.0
    d1 = 0.0
    cc = 0.0
    cp = 0.0
    for a in range(n):
        d0 += p0[a] * p0[a]
        d1 += p1[a] * p1[a]
        c = p1[a] - p0[a]
        cc += c * c
        cp += c * p0[a]
    best = math.sqrt(min(d0, d1))
    best_s = 0.0 if d0 <= d1 else 1.0
    if cc == 0.0:
        return best, best_s
    s = -cp / cc
    if s <= 0.0 or s >= 1.0:
        # The chord's closest point is an end; check the Hermite path's end slopes too.
        g0 = 0.0
        g1 = 0.0
        for a in range(n):
            g0 += p0[a] * q0[a]
            g1 += p1[a] * q1[a]
        if not (g0 < 0.0 and g1 > 0.0):
            return best, best_s
        s = 0.5
    # A coarse scan first: where the step's bend (|a| H^2 / 2) is comparable to the distance
    # itself, the chord's minimiser can sit where ||P||^2 is concave and Newton would stall.
    best_grid = 1e300
    for k in range(17):
        sk = k / 16.0
        v = _norm2_at(sk, p0, q0, p1, q1, H, n)
        if v < best_grid:
            best_grid = v
            s = sk
    v = _norm2_at(min(1.0, max(0.0, -cp / cc)), p0, q0, p1, q1, H, n)
    if v < best_grid:
        best_grid = v
        s = min(1.0, max(0.0, -cp / cc))
    # Golden-section search around the best point of the scan (a dip narrower than the
    # grid, e.g. a pair that starts almost together and at rest, lies between two of its
    # points), then Newton polishes.
    lo = max(0.0, s - 1.0 / 16.0)
    hi = min(1.0, s + 1.0 / 16.0)
    gr = 0.6180339887498949
    xa = hi - gr * (hi - lo)
    xb = lo + gr * (hi - lo)
    fa = _norm2_at(xa, p0, q0, p1, q1, H, n)
    fb = _norm2_at(xb, p0, q0, p1, q1, H, n)
    for _ in range(48):
        if fa <= fb:
            hi = xb
            xb = xa
            fb = fa
            xa = hi - gr * (hi - lo)
            fa = _norm2_at(xa, p0, q0, p1, q1, H, n)
        else:
            lo = xa
            xa = xb
            fa = fb
            xb = lo + gr * (hi - lo)
            fb = _norm2_at(xb, p0, q0, p1, q1, H, n)
    sg = xa if fa <= fb else xb
    if min(fa, fb) < best_grid:
        s = sg
    for _ in range(8):
        s2 = s * s
        d00 = 6 * s2 - 6 * s
        d10 = 3 * s2 - 4 * s + 1
        d01 = -6 * s2 + 6 * s
        d11 = 3 * s2 - 2 * s
        e00 = 12 * s - 6
        e10 = 6 * s - 4
        e01 = -12 * s + 6
        e11 = 6 * s - 2
        s3 = s2 * s
        h00 = 2 * s3 - 3 * s2 + 1
        h10 = s3 - 2 * s2 + s
        h01 = -2 * s3 + 3 * s2
        h11 = s3 - s2
        g = 0.0
        gp = 0.0
        for a in range(n):
            P = h00 * p0[a] + h10 * H * q0[a] + h01 * p1[a] + h11 * H * q1[a]
            Pd = d00 * p0[a] + d10 * H * q0[a] + d01 * p1[a] + d11 * H * q1[a]
            Pdd = e00 * p0[a] + e10 * H * q0[a] + e01 * p1[a] + e11 * H * q1[a]
            g += P * Pd
            gp += Pd * Pd + P * Pdd
        if gp <= 0.0:
            break
        s_new = min(1.0, max(0.0, s - g / gp))
        if abs(s_new - s) < 1e-12:
            s = s_new
            break
        s = s_new
    s2 = s * s
    s3 = s2 * s
    h00 = 2 * s3 - 3 * s2 + 1
    h10 = s3 - 2 * s2 + s
    h01 = -2 * s3 + 3 * s2
    h11 = s3 - s2
    dd = 0.0
    for a in range(n):
        P = h00 * p0[a] + h10 * H * q0[a] + h01 * p1[a] + h11 * H * q1[a]
        dd += P * P
    dm = math.sqrt(dd)
    if dm < best:
        return dm, s
    return best, best_s
