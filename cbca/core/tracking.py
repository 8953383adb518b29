"""Bounded tracking control: the saturated g and ud of (4.4), v_perp and (4.24)."""

from __future__ import annotations

import math

from cbca.core._jit import jit


@jit
def saturated_g(e, kappa_g, mu_g, out):
    """g(x - x_d) of (4.4) for e = x - x_d (n,) into ``out``; returns ||g||.

    kappa_g e while ||e|| <= mu_g/kappa_g, else mu_g e/||e||, so ||g|| <= mu_g.
    """
    n = e.shape[0]
    ne2 = 0.0
    for a in range(n):
        ne2 += e[a] * e[a]
    ne = math.sqrt(ne2)
    if ne * kappa_g <= mu_g:
        for a in range(n):
            out[a] = kappa_g * e[a]
        return kappa_g * ne
    s = mu_g / ne
    for a in range(n):
        out[a] = s * e[a]
    return mu_g


@jit(_nrt=False)
def perpendicular3(v0, v1, v2):
    """The unit vector of :func:`perpendicular_unit` for (v0, v1, v2) as three scalars.

    (0, 0, 0) when v = 0. With v2 = 0 (a 2D vector) it is the 2D rule (-v1, v0)/||v||.
    """
    nxy = math.sqrt(v0 * v0 + v1 * v1)
    nv = math.sqrt(nxy * nxy + v2 * v2) if v2 != 0.0 else nxy
    if nv == 0.0:
        return 0.0, 0.0, 0.0
    if nxy > 1e-9 * nv:
        return -v1 / nxy, v0 / nxy, 0.0  # e_z x v
    nyz = math.sqrt(v1 * v1 + v2 * v2)
    return 0.0, -v2 / nyz, v1 / nyz  # e_x x v


@jit
def perpendicular_unit(v, out):
    """A unit vector perpendicular to v (n = 2 or 3) into ``out``; returns False if v = 0.

    The chapter's v_perp (4.24) is the +90 degree rotation [-a2, a1]/||v|| in 2D (its i = 1
    choice, NOTES.md); we use that for every v, so the side an agent swerves to never flips
    when a component of v crosses zero. The printed formula is not a unit vector (nor even
    perpendicular) for n > 2, so in 3D we take e_z x v normalised, the same horizontal
    left turn as in 2D; only when v is vertical (|v_xy| <= 1e-9 ||v||) we take e_x x v.
    """
    n = v.shape[0]
    v2 = v[2] if n == 3 else 0.0
    p0, p1, p2 = perpendicular3(v[0], v[1], v2)
    out[0] = p0
    out[1] = p1
    if n == 3:
        out[2] = p2
    return not (p0 == 0.0 and p1 == 0.0 and p2 == 0.0)
