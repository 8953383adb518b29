"""Bounded tracking: the saturation of g in (4.4) and the direction v_perp of (4.24)."""

from __future__ import annotations

import math

from cbca.core._jit import jit, likely


@jit(_nrt=False)
def saturation_gain(ne, kappa_g, mu_g):
    """Scalar s with g(e) = s e of (4.4), for ne = ||e||: kappa_g while ||e|| <= mu_g/kappa_g,
    else mu_g/||e||, so that ||g|| <= mu_g. (The division only where it is needed: see
    cbca.core._jit.likely.)"""
    return kappa_g if likely(ne * kappa_g <= mu_g) else mu_g / ne


@jit(_nrt=False)
def perpendicular3(v0, v1, v2):
    """A unit vector perpendicular to v = (v0, v1, v2): the chapter's v_perp of (4.24).

    (0, 0, 0) when v = 0. In 2D (v2 = 0) it is the +90 degree rotation (-v1, v0)/||v|| (the
    chapter's i = 1 choice, docs/chapter-notes.md), for every v, so the side an agent swerves
    to never flips when a component of v crosses zero. The printed formula is not a unit
    vector (nor even perpendicular) for n > 2, so in 3D it is e_z x v normalised, the same
    horizontal left turn as in 2D; only when v is vertical (|v_xy| <= 1e-9 ||v||) e_x x v.
    """
    nxy = math.sqrt(v0 * v0 + v1 * v1)
    nv = math.sqrt(nxy * nxy + v2 * v2) if v2 != 0.0 else nxy
    if nv == 0.0:
        return 0.0, 0.0, 0.0
    if nxy > 1e-9 * nv:
        return -v1 / nxy, v0 / nxy, 0.0  # e_z x v
    nyz = math.sqrt(v1 * v1 + v2 * v2)
    return 0.0, -v2 / nyz, v1 / nyz  # e_x x v
