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


@jit
def eval_desired(row, t, n, out):
    """Write x_d, xdot_d, xddot_d (each n) at time t into ``out`` (3n,)."""
    kind = int(row[0])
    if kind == KIND_HARMONIC:
        K = int(row[1])
        for a in range(n):
            out[a] = row[2 + a] + row[5 + a] * t
            out[n + a] = row[5 + a]
            out[2 * n + a] = 0.0
        for k in range(K):
            base = HARMONIC_HEAD + HARMONIC_TERM * k
            w = row[base]
            cw = math.cos(w * t)
            sw = math.sin(w * t)
            for a in range(n):
                ca = row[base + 1 + a]
                sa = row[base + 4 + a]
                out[a] += ca * cw + sa * sw
                out[n + a] += w * (-ca * sw + sa * cw)
                out[2 * n + a] += -w * w * (ca * cw + sa * sw)
        return
    # Hermite spline
    M = int(row[1])
    first = SPLINE_HEAD
    last = SPLINE_HEAD + SPLINE_KNOT * (M - 1)
    if M == 1 or t <= row[first]:
        for a in range(n):
            out[a] = row[first + 1 + a]
            out[n + a] = 0.0
            out[2 * n + a] = 0.0
        return
    if t >= row[last]:
        for a in range(n):
            out[a] = row[last + 1 + a]
            out[n + a] = 0.0
            out[2 * n + a] = 0.0
        return
    j = 0
    while j < M - 2 and t >= row[SPLINE_HEAD + SPLINE_KNOT * (j + 1)]:
        j += 1
    b0 = SPLINE_HEAD + SPLINE_KNOT * j
    b1 = b0 + SPLINE_KNOT
    t0 = row[b0]
    hseg = row[b1] - t0
    s = (t - t0) / hseg
    s2 = s * s
    s3 = s2 * s
    h00 = 2 * s3 - 3 * s2 + 1
    h10 = s3 - 2 * s2 + s
    h01 = -2 * s3 + 3 * s2
    h11 = s3 - s2
    d00 = 6 * s2 - 6 * s
    d10 = 3 * s2 - 4 * s + 1
    d01 = -6 * s2 + 6 * s
    d11 = 3 * s2 - 2 * s
    e00 = 12 * s - 6
    e10 = 6 * s - 4
    e01 = -12 * s + 6
    e11 = 6 * s - 2
    for a in range(n):
        p0 = row[b0 + 1 + a]
        q0 = row[b0 + 4 + a] * hseg
        p1 = row[b1 + 1 + a]
        q1 = row[b1 + 4 + a] * hseg
        out[a] = h00 * p0 + h10 * q0 + h01 * p1 + h11 * q1
        out[n + a] = (d00 * p0 + d10 * q0 + d01 * p1 + d11 * q1) / hseg
        out[2 * n + a] = (e00 * p0 + e10 * q0 + e01 * p1 + e11 * q1) / (hseg * hseg)
