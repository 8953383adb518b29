"""The state of one run of a step loop, shared by both step loops (cbca.core.simulate,
cbca.core.scan): the block of state planes and the named tuple of its views (``Motion``),
its allocation, the run-time checks' thresholds and per-agent statistics, the control array
shared with the caller, and the numba types of the entry points' arguments.

Both loops import it; neither imports the other: importing (compiling) the scan loop
compiles no per-pair loop.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import types

from cbca.core._jit import (
    f8_1d,
    f8_2d,
    i8_1d,
    jit,
)
from cbca.core.layout import (
    AS_T_45_EXCEED,
    AS_T_SPEED_EXCEED,
    N_AS,
    SP_MU,
    SP_MU_G,
    Agents,
)
from cbca.core.trajectory import KIND_HARMONIC, harmonic_rotation

TRIG_EXACT_EVERY = 64  # desired trajectories' sines evaluated afresh every this many steps
POLL_EVERY = 4096  # steps between two looks at the control array

# The control array shared with the caller.
CTL_STOP = 0  # set to 1 by the caller: stop at the next poll
CTL_STEPS = 1  # written by the core: steps done
CONTROL_LEN = 2


# Planes of the step loop's state block (one (N_PLANES, N, n) array): the per-agent state
# and scratch arrays of one step are views of it, so that they share one shape and the
# compiled loops index all of them with one offset per agent and component (separate
# arrays give every one its own shape and stride: more live values, spilled in the loops).
PL_X = 0  # positions at the step's start
PL_V = 1  # velocities
PL_XVS = 2  # 2 planes: stage positions, then velocities (behaviour entries)
PL_XN = 4  # positions at the step's end (pass 2 writes its redone agents)
PL_VN = 5
PL_QN = 6  # velocity estimate at the step's end, for the Hermite paths
PL_KX = 7  # 4 planes: RK4 stage derivatives, velocities ...
PL_KV = 11  # 4 planes: ... and accelerations
PL_PREVX = 15  # the previous step's start and k1 (pair minima)
PL_PREVQ = 16
N_PLANES = 17


class Motion(NamedTuple):
    """The step loop's state and scratch arrays (allocated once per run)."""

    B: np.ndarray  # (N_PLANES, N, n) the block the following (N, n) planes are views of
    X: np.ndarray  # (N, n) positions at the step's start
    V: np.ndarray  # (N, n) velocities
    XVs: np.ndarray  # (2, N, n) stage positions, then velocities (behaviour entries)
    Xn: np.ndarray  # (N, n) positions at the step's end (pass 2 writes its redone agents)
    Vn: np.ndarray
    Qn: np.ndarray  # (N, n) velocity estimate at the step's end, for the Hermite paths
    KX: np.ndarray  # (4, N, n) RK4 stage derivatives: velocities ...
    KV: np.ndarray  # ... and accelerations
    prevX: np.ndarray  # (N, n) the previous step's start and k1 (pair minima)
    prevQ: np.ndarray
    DC: np.ndarray  # (N, 20) desired-state cache: two slots, times in columns 9, 19
    ROT: np.ndarray  # (N, 4K) cos, sin of w_k dt/2 and w_k dt (desired3_pair)
    TRIG: np.ndarray  # (N, 2K) cos, sin of w_k t at the last step's end
    aux: np.ndarray  # (N, 3) per strategy agent at k1: ||ua||, (4.5) norm, coincidences
    gam: np.ndarray  # (N,) gamma of (4.24), held over each (sub)step
    pos: np.ndarray  # (N, 3) everyone's positions at a sample instant
    y3: np.ndarray  # (3,) scratch
    row: np.ndarray  # (9,) scratch row of an event table
    kx: np.ndarray  # (4, 3) one agent's RK4 stages in pass 2
    kv: np.ndarray
    io: np.ndarray  # a behaviour entry's desired (3n), out (2n), params


@jit(_nrt=False, inline="always")
def with_planes(B, mo):
    """``mo`` with its state arrays as views of the block B, made where they are used: the
    views then share B's shape in the compiled code (see N_PLANES)."""
    return Motion(
        B,
        B[PL_X],
        B[PL_V],
        B[PL_XVS : PL_XVS + 2],
        B[PL_XN],
        B[PL_VN],
        B[PL_QN],
        B[PL_KX : PL_KX + 4],
        B[PL_KV : PL_KV + 4],
        B[PL_PREVX],
        B[PL_PREVQ],
        mo.DC,
        mo.ROT,
        mo.TRIG,
        mo.aux,
        mo.gam,
        mo.pos,
        mo.y3,
        mo.row,
        mo.kx,
        mo.kv,
        mo.io,
    )


@jit(python=True)
def new_motion(X0, V0, TRJ, dt, n_bp):
    N = X0.shape[0]
    n = X0.shape[1]
    kmax = 1
    for i in range(N):
        if int(TRJ[i, 0]) == KIND_HARMONIC:
            kmax = max(kmax, int(TRJ[i, 1]))
    B = np.empty((N_PLANES, N, n))
    # element loops, not B[PL_X] = X0: a slice assignment compiles numba's shape-mismatch
    # message (its string formatting): ~2.5 s of a cold run (benchmarks/README.md, start-up)
    for i in range(N):
        for c in range(n):
            B[PL_X, i, c] = X0[i, c]
            B[PL_V, i, c] = V0[i, c]
    mo = Motion(
        B,
        B[PL_X],
        B[PL_V],
        B[PL_XVS : PL_XVS + 2],
        B[PL_XN],
        B[PL_VN],
        B[PL_QN],
        B[PL_KX : PL_KX + 4],
        B[PL_KV : PL_KV + 4],
        B[PL_PREVX],
        B[PL_PREVQ],
        np.full((N, 20), np.nan),
        np.zeros((N, 4 * kmax)),
        np.zeros((N, 2 * kmax)),
        np.zeros((N, 3)),
        np.zeros(N),
        np.zeros((N, 3)),
        np.zeros(3),
        np.zeros(9),
        np.zeros((4, 3)),
        np.zeros((4, 3)),
        np.empty(5 * n + n_bp),
    )
    for i in range(N):
        harmonic_rotation(TRJ[i], dt, mo.ROT[i])
    return mo


@jit(python=True)
def run_thresholds(ag):
    """The run-time checks' thresholds: speed limit (squared) and mu - mu_g of (4.5), each
    with the same relative 1e-9 and absolute 1e-12 of slack."""
    N = ag.SP.shape[0]
    speed_thr2 = np.empty(N)
    lim45 = np.empty(N)
    for i in range(N):
        thr = ag.speed_limit[i] * (1.0 + 1e-9) + 1e-12
        speed_thr2[i] = thr * thr
        lim45[i] = (ag.SP[i, SP_MU] - ag.SP[i, SP_MU_G]) * (1.0 + 1e-9) + 1e-12
    return speed_thr2, lim45


@jit(python=True)
def new_stats(N):
    stats = np.zeros((N, N_AS))
    for i in range(N):
        stats[i, AS_T_SPEED_EXCEED] = -1.0
        stats[i, AS_T_45_EXCEED] = -1.0
    return stats


@jit(_nrt=False, inline="always")
def first_nonfinite(N, n, X, V):
    """The first agent whose state is not finite, or -1."""
    for i in range(N):
        for c in range(n):
            if X[i, c] * 0.0 + V[i, c] * 0.0 != 0.0:
                return i
    return -1


#: the numba type of the agents' arrays (Agents), for compiled signatures (cbca.core.batch)
AGENTS_T = types.NamedTuple((i8_1d, i8_1d, f8_2d, f8_2d, f8_2d, i8_1d, f8_2d, f8_1d), Agents)
