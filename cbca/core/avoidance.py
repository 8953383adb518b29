"""Avoidance function Va (4.6) and avoidance control ua (4.7)."""

from __future__ import annotations

import math

from cbca.core._jit import jit


@jit
def avoidance_function(d, mu, r, h, R, Gamma, C):
    """Va of (4.6) as a function of d = ||x - y_k|| (scalar, m).

    Va = Gamma * min(0, (d^2 - R^2)/(d^2 - r^2))^2 for d >= h, and -mu d + C for d < h.
    The min{0, .} makes Va = 0 for d >= R (NOTES.md).
    """
    if d >= h:
        d2 = d * d
        q = (d2 - R * R) / (d2 - r * r)
        q = min(0.0, q)
        return Gamma * q * q
    return -mu * d + C


@jit(_nrt=False)
def avoidance_gain(d, mu, r, h, R, kappa_a):
    """Scalar s with ua = s * (x - y_k) of (4.7); d = ||x - y_k|| > 0.

    ``kappa_a (R^2 - d^2)/(d^2 - r^2)^3`` on [h, R), ``mu/d`` below h, 0 from R on.
    """
    if d >= R:
        return 0.0
    if d >= h:
        d2 = d * d
        den = d2 - r * r
        return kappa_a * (R * R - d2) / (den * den * den)
    return mu / d


@jit
def avoidance_control(vk, mu, r, h, R, kappa_a, out):
    """ua of (4.7) for vk = x - y_k (n,), written into ``out`` (n,); returns ||ua||.

    At vk = 0, where (4.7) is not defined, ua = mu * e_1 (a fixed, deterministic escape
    direction) and -1.0 is returned so that the caller reports the coincidence.
    """
    n = vk.shape[0]
    d2 = 0.0
    for a in range(n):
        d2 += vk[a] * vk[a]
    d = math.sqrt(d2)
    if d == 0.0:
        for a in range(n):
            out[a] = 0.0
        out[0] = mu
        return -1.0
    s = avoidance_gain(d, mu, r, h, R, kappa_a)
    for a in range(n):
        out[a] = s * vk[a]
    return abs(s) * d
