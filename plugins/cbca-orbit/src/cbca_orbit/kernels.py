"""The jitted kernels of cbca-orbit, of cbca's fixed behaviour signature.

``kernel(t, i, X, V, desired, params, out)``: ``t`` time (s), ``i`` this agent's index,
``X``, ``V`` (N, n) every agent's positions (m) and velocities (m/s), ``desired`` (3n,)
agent i's desired position, velocity and acceleration, ``params`` its packed float64 row
(see the behaviour's ``pack``); the kernel writes the velocity into ``out[:n]`` and the
acceleration into ``out[n:]``. Both behaviours here are kinematic: they command a velocity
and write zero acceleration.

The kernels keep no helpers in other modules (numba's cache does not notice a changed helper
inlined from another file) and never divide by zero (a kernel cannot raise inside the core).
"""

from __future__ import annotations

import math

import numba

from cbca.core import BEHAVIOUR_SIG

# Packed layout of orbit's parameter row.
ORBIT_CENTER = 0  # 3 entries, z = 0 in 2D (m)
ORBIT_AXIS = 3  # 3 entries, unit normal of the orbit's plane; (0, 0, 1) in 2D
ORBIT_RADIUS = 6  # m
ORBIT_SPEED = 7  # m/s
ORBIT_DIRECTION = 8  # +1 counter-clockwise about the axis, -1 clockwise
ORBIT_GAIN = 9  # radial correction per radius of error (dimensionless)
ORBIT_LEN = 10

# Packed layout of zigzag's parameter row.
ZIGZAG_HEADING = 0  # 3 entries, unit vector (m/m)
ZIGZAG_SIDE = 3  # 3 entries, unit vector normal to the heading
ZIGZAG_FORWARD = 6  # forward speed (m/s)
ZIGZAG_LATERAL = 7  # sideways speed 4 amplitude / period (m/s)
ZIGZAG_PERIOD = 8  # s
ZIGZAG_LEN = 9


@numba.njit(BEHAVIOUR_SIG, cache=True)
def orbit(t, i, X, V, desired, params, out):
    """Circle a centre: v = speed * unit(e_t + gain (radius - d)/radius e_r - gain h/radius a).

    ``e_r`` is the unit radial direction in the orbit's plane, ``d`` the in-plane distance to
    the centre, ``e_t = direction * (a x e_r)`` the tangent, ``h`` the height above the plane
    along its normal ``a``. The tangent has unit length and is orthogonal to the two
    corrections, so the direction's norm is >= 1 and ``||v|| = speed`` exactly: the speed
    bound holds at every point. On the circle the velocity is tangent; off it the in-plane
    distance obeys d' = -speed c / sqrt(1 + c^2), c = gain (d - radius)/radius, so it
    converges to the radius (time constant radius / (gain speed) near the circle).
    """
    n = X.shape[1]
    c0 = params[ORBIT_CENTER]
    c1 = params[ORBIT_CENTER + 1]
    c2 = params[ORBIT_CENTER + 2]
    ax = params[ORBIT_AXIS]
    ay = params[ORBIT_AXIS + 1]
    az = params[ORBIT_AXIS + 2]
    radius = params[ORBIT_RADIUS]
    speed = params[ORBIT_SPEED]
    direction = params[ORBIT_DIRECTION]
    gain = params[ORBIT_GAIN]
    rx = X[i, 0] - c0
    ry = X[i, 1] - c1
    rz = X[i, 2] - c2 if n == 3 else 0.0
    h = rx * ax + ry * ay + rz * az
    px = rx - h * ax
    py = ry - h * ay
    pz = rz - h * az
    d = math.sqrt(px * px + py * py + pz * pz)
    if d > 0.0:
        ex = px / d
        ey = py / d
        ez = pz / d
    else:
        # at the centre itself any in-plane direction will do: a x (1, 0, 0), or a x (0, 1, 0)
        # when the axis is along x
        if abs(ax) < 0.9:
            ex, ey, ez = 0.0, az, -ay
        else:
            ex, ey, ez = -az, 0.0, ax
        ne = math.sqrt(ex * ex + ey * ey + ez * ez)
        ex /= ne
        ey /= ne
        ez /= ne
    tx = direction * (ay * ez - az * ey)
    ty = direction * (az * ex - ax * ez)
    tz = direction * (ax * ey - ay * ex)
    cr = gain * (radius - d) / radius
    ch = -gain * h / radius
    wx = tx + cr * ex + ch * ax
    wy = ty + cr * ey + ch * ay
    wz = tz + cr * ez + ch * az
    f = speed / math.sqrt(wx * wx + wy * wy + wz * wz)
    out[0] = f * wx
    out[1] = f * wy
    if n == 3:
        out[2] = f * wz
    for a in range(n):
        out[n + a] = 0.0


@numba.njit(BEHAVIOUR_SIG, cache=True)
def zigzag(t, i, X, V, desired, params, out):
    """Move along a heading with a sideways triangle wave: v = forward u +/- lateral s.

    The sideways velocity is +lateral for the first and last quarter of each period and
    -lateral in between, so the sideways offset is a triangle wave of amplitude
    lateral * period / 4 starting at 0. ``forward = sqrt(speed^2 - lateral^2)`` (set by
    ``Zigzag.pack``) keeps ``||v|| = speed``.
    """
    n = X.shape[1]
    period = params[ZIGZAG_PERIOD]
    fwd = params[ZIGZAG_FORWARD]
    lat = params[ZIGZAG_LATERAL]
    phase = t / period - math.floor(t / period)
    s = lat if (phase < 0.25 or phase >= 0.75) else -lat
    for a in range(n):
        out[a] = fwd * params[ZIGZAG_HEADING + a] + s * params[ZIGZAG_SIDE + a]
        out[n + a] = 0.0
