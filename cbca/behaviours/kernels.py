"""Built-in behaviour kernels, each of the core's fixed signature ``BEHAVIOUR_SIG``.

``kernel(t, i, X, V, desired, params, out)`` writes agent i's velocity into ``out[:n]`` and
its acceleration into ``out[n:]``. A kinematic behaviour (a velocity command) writes zero
acceleration: the core reports the velocity it returns. Each kernel keeps its helpers in
this module (a cached caller does not notice changes in helpers inlined from elsewhere).

Each kernel becomes a numba function the first time it is looked up here (``kernels.idle``),
compiled on its first call. The core calls it through its entry (cbca.behaviours.entry),
compiled with the kernel inlined for exactly ``BEHAVIOUR_SIG``'s argument types: a warm run
loads the entries of the kernels it uses from numba's cache and no kernel (each load costs a
warm start-up ~5-10 ms; benchmarks/README.md, start-up).
"""

from __future__ import annotations

import math
import threading

from cbca.core._jit import jit

_PLAIN: dict = {}
_LOCK = threading.Lock()


def _kernel(fn):
    """A kernel of BEHAVIOUR_SIG, made a numba function on first lookup (:func:`__getattr__`)."""
    _PLAIN[fn.__name__] = fn
    return fn


@_kernel
def idle(t, i, X, V, desired, params, out):
    """Stands still (also fills unused kernel slots)."""
    for a in range(out.shape[0]):
        out[a] = 0.0


@_kernel
def trajectory_kinematic(t, i, X, V, desired, params, out):
    """ydot = sat_speed(ydot_d + k (y_d - y)): tracks x_d and never exceeds ``speed``.

    params: [k (1/s), speed (m/s)]. The speed saturation keeps ||ydot|| <= eta_y, which the
    chapter's 4.6.1 obstacle needs (docs/chapter-notes.md: a double-integrator tracker overshoots).
    """
    n = X.shape[1]
    k = params[0]
    vmax = params[1]
    # written out for n = 2 and 3 (a loop over a run-time n costs more than the arithmetic)
    q0 = desired[n] + k * (desired[0] - X[i, 0])
    q1 = desired[n + 1] + k * (desired[1] - X[i, 1])
    q2 = desired[5] + k * (desired[2] - X[i, 2]) if n == 3 else 0.0
    sp = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
    if sp > vmax:
        f = vmax / sp
        q0 *= f
        q1 *= f
        q2 *= f
    out[0] = q0
    out[1] = q1
    out[n] = 0.0
    out[n + 1] = 0.0
    if n == 3:
        out[2] = q2
        out[5] = 0.0


@_kernel
def trajectory_double_integrator(t, i, X, V, desired, params, out):
    """ydd = ydd_d + kappa yd_d - g(y - y_d) - kappa ydot: (4.3)-(4.4) without avoidance.

    params: [kappa (1/s), kappa_g (1/s^2), mu_g (m/s^2)].
    """
    n = X.shape[1]
    kappa = params[0]
    kg = params[1]
    mug = params[2]
    e2 = 0.0
    for a in range(n):
        ea = X[i, a] - desired[a]
        e2 += ea * ea
    ne = math.sqrt(e2)
    sc = kg
    if ne * kg > mug:
        sc = mug / ne
    for a in range(n):
        out[a] = V[i, a]
        g = sc * (X[i, a] - desired[a])
        out[n + a] = desired[2 * n + a] + kappa * desired[n + a] - g - kappa * V[i, a]


@_kernel
def pursuing_kinematic(t, i, X, V, desired, params, out):
    """Heads straight at agent ``target`` at ``speed``: the kinematic worst case.

    params: [target index, speed (m/s)]. At the target itself it stops.
    """
    n = X.shape[1]
    j = int(params[0])
    vmax = params[1]
    d2 = 0.0
    for a in range(n):
        da = X[j, a] - X[i, a]
        d2 += da * da
    d = math.sqrt(d2)
    for a in range(n):
        out[a] = 0.0 if d == 0.0 else vmax * (X[j, a] - X[i, a]) / d
        out[n + a] = 0.0


@_kernel
def pursuing_accel(t, i, X, V, desired, params, out):
    """Pursuer with bounded acceleration: ydd = sat_a_max(k (v* - ydot)), v* = speed * dir.

    params: [target index, speed (m/s), a_max (m/s^2), k (1/s)]. The ball ||ydot|| <= speed
    is invariant (ydd points from ydot towards a point of the ball), so the speed bound holds
    whenever it holds at the start.
    """
    n = X.shape[1]
    j = int(params[0])
    vmax = params[1]
    amax = params[2]
    k = params[3]
    d2 = 0.0
    for a in range(n):
        da = X[j, a] - X[i, a]
        d2 += da * da
    d = math.sqrt(d2)
    e2 = 0.0
    for a in range(n):
        vs = 0.0 if d == 0.0 else vmax * (X[j, a] - X[i, a]) / d
        ea = k * (vs - V[i, a])
        out[n + a] = ea
        e2 += ea * ea
    ne = math.sqrt(e2)
    if ne > amax:
        f = amax / ne
        for a in range(n):
            out[n + a] *= f
    for a in range(n):
        out[a] = V[i, a]


@_kernel
def scripted(t, i, X, V, desired, params, out):
    """Piecewise-linear motion through time-stamped waypoints (a velocity command).

    params: [m, (t_j, p_j(3)) * m]; before t_0 and after t_(m-1) the agent stands still,
    between waypoints it moves at the segment's constant velocity.
    """
    n = X.shape[1]
    m = int(params[0])
    for a in range(2 * n):
        out[a] = 0.0
    if m < 2:
        return
    for j in range(m - 1):
        b0 = 1 + 4 * j
        b1 = b0 + 4
        t0 = params[b0]
        t1 = params[b1]
        if t0 <= t < t1:
            for a in range(n):
                out[a] = (params[b1 + 1 + a] - params[b0 + 1 + a]) / (t1 - t0)
            return


# The plain functions leave the namespace: looking a kernel up compiles it.
for _name in _PLAIN:
    del globals()[_name]
del _name


def __getattr__(name):
    fn = _PLAIN.get(name)
    if fn is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    with _LOCK:
        kernel = globals().get(name)
        if kernel is None:
            kernel = globals()[name] = jit(fn, python=True)
    return kernel


def __dir__():
    return sorted(set(globals()) | set(_PLAIN))
