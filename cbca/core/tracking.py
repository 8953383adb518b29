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
    if n == 2:
        nv = math.sqrt(v[0] * v[0] + v[1] * v[1])
        if nv == 0.0:
            out[0] = 0.0
            out[1] = 0.0
            return False
        out[0] = -v[1] / nv
        out[1] = v[0] / nv
        return True
    nv = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if nv == 0.0:
        out[0] = 0.0
        out[1] = 0.0
        out[2] = 0.0
        return False
    nxy = math.sqrt(v[0] * v[0] + v[1] * v[1])
    if nxy > 1e-9 * nv:
        # e_z x v = (-v1, v0, 0)
        out[0] = -v[1] / nxy
        out[1] = v[0] / nxy
        out[2] = 0.0
    else:
        # e_x x v = (0, -v2, v1)
        nyz = math.sqrt(v[1] * v[1] + v[2] * v[2])
        out[0] = 0.0
        out[1] = -v[2] / nyz
        out[2] = v[1] / nyz
    return True
