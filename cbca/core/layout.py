"""Layouts: the columns of the core's parameter rows, statistics and event tables.

The core works on plain float64 arrays (one row per agent, per pair or per event) and
names their columns here, once. Above the core nobody reads a column by number: the event
tables and the agent statistics are handed out as numpy record arrays through
:func:`named`, zero-copy structured views of the same float64 rows, so that
``res.observations.T_k``, ``len(res.observations)`` and ``res.observations[mask]`` work.
Integer-valued fields (agent indices, region codes) are float64 holding whole numbers.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# Agent kinds.
KIND_STRATEGY = 0
KIND_BEHAVIOUR = 1

# Columns of a strategy parameter row (SP).
SP_MU = 0  # mu: ||ua|| <= mu, ||ud|| <= mu, ||u|| <= 2 mu (4.2)
SP_ETA_X = 1  # eta_x (m/s)
SP_KAPPA = 2  # kappa = mu/eta_x (4.3)
SP_R = 3  # detection radius R (m)
SP_r = 4  # avoidance radius r (m)
SP_H = 5  # h (4.6)
SP_KAPPA_A = 6  # kappa_a = 4 Gamma (R^2 - r^2) (4.7)
SP_KAPPA_G = 7  # kappa_g (4.4)
SP_MU_G = 8  # mu_g (4.4)
SP_EPSILON = 9  # epsilon (4.24)
SP_SIGMA = 10  # sigma (4.24)
SP_DEADLOCK = 11  # 1: use (4.24), 0: plain (4.4)
SP_DELAY = 12  # time of the first sample (s)
SP_HELD = 13  # 1: a sample beyond R is held; 0: it gives nothing
SP_R_BAR = 14  # r_bar (m)
SP_ETA_Y = 15  # eta_y: the speed assumed of every other agent (m/s)
SP_COMBINE = 16  # how several held samples combine: cbca.core.law.COMBINE_*
N_SP = 18

# Columns of the per-agent statistics (AS).
AS_MAX_SPEED = 0
AS_T_MAX_SPEED = 1
AS_T_SPEED_EXCEED = 2  # first time speed > speed_limit; -1 if never
AS_MAX_U = 3
AS_T_MAX_U = 4
AS_MAX_45 = 5  # sup ||xdd_d + kappa xd_d|| seen (4.5)
AS_T_45_EXCEED = 6  # first time (4.5) was broken; -1 if never
AS_MAX_UA = 7
AS_MAX_SPEED_EXCESS = 8  # max(speed - speed_limit, 0)
N_AS = 10

# Event tables: their columns (a row of each is written by cbca.core.record).
OBS_COLS = 9  # t, observer, observed, T_k, distance, seen (0/1), y (3)
SCAN_COLS = 3  # t, observer, T_far
GAMMA_COLS = 4  # t, agent, h_gamma, gamma
REGION_COLS = 5  # t, a, b, code (+1 enter W, -1 leave W, +2 enter Omega, -2 leave Omega), d
COINC_COLS = 3  # t, observer, observed
#: the tables in the order the core takes and counts them
TABLE_COLS = (OBS_COLS, SCAN_COLS, GAMMA_COLS, REGION_COLS, COINC_COLS)
N_TABLES = len(TABLE_COLS)

# Columns of the per-pair rows (PR) inside the core.
PR_D = 0  # minimum distance so far
PR_T = 1  # its time
PR_R = 2  # r of the pair (0: no regions)
PR_RBAR = 3  # r_bar of the pair
PR_REG = 4  # region now: 0 outside W, 1 in W, 2 in Omega
N_PR = 5

STATUS_OK = 0
STATUS_NONFINITE = 1  # the state stopped being finite
STATUS_INTERRUPTED = 2  # the caller asked the core to stop (control array)
STATUS_BEHAVIOUR = 3  # a behaviour kernel raised
STATUS_CAPACITY = 4  # scan sampling: an observer held more samples than its capacity


def _record(fields, itemsize):
    """A structured dtype of float64 fields ``(name, column, shape)`` over rows of
    ``itemsize // 8`` float64 columns (unnamed columns are padding)."""
    return np.dtype(
        {
            "names": [f[0] for f in fields],
            "formats": [(np.float64, f[2]) if f[2] else np.float64 for f in fields],
            "offsets": [8 * f[1] for f in fields],
            "itemsize": itemsize,
        }
    )


#: One row per sample: ``t`` (s), ``observer``, ``observed`` (agent indices), ``T_k`` (s,
#: the step to the next sample (4.9)), ``distance`` (m, ||x - y|| at t), ``seen`` (1 when
#: within R), ``y`` (3,) the sampled position.
OBSERVATION = _record(
    [
        ("t", 0, None),
        ("observer", 1, None),
        ("observed", 2, None),
        ("T_k", 3, None),
        ("distance", 4, None),
        ("seen", 5, None),
        ("y", 6, (3,)),
    ],
    8 * OBS_COLS,
)
#: One row per far tick: ``t``, ``observer``, ``T`` (the far-field period T(R)).
FAR_TICK = _record([("t", 0, None), ("observer", 1, None), ("T", 2, None)], 8 * SCAN_COLS)
#: One row per switch of gamma (4.24): ``t``, ``agent``, ``h_gamma``, ``gamma`` (new value).
GAMMA_SWITCH = _record(
    [("t", 0, None), ("agent", 1, None), ("h_gamma", 2, None), ("gamma", 3, None)],
    8 * GAMMA_COLS,
)
#: One row per entry into or exit from W or Omega: ``t``, pair ``a`` < ``b``, ``code``
#: (+1/-1 enter/leave W, +2/-2 enter/leave Omega), ``d`` (m, the step's closest distance).
REGION_EVENT = _record(
    [("t", 0, None), ("a", 1, None), ("b", 2, None), ("code", 3, None), ("d", 4, None)],
    8 * REGION_COLS,
)
#: One row per step at which an observer sits exactly at a held sample: ``t``,
#: ``observer``, ``observed``.
COINCIDENCE = _record(
    [("t", 0, None), ("observer", 1, None), ("observed", 2, None)], 8 * COINC_COLS
)
#: Per-agent statistics over the run (speeds in m/s, controls in m/s^2, times in s; a
#: first time is -1 when it never happened).
AGENT_STATS = _record(
    [
        ("max_speed", AS_MAX_SPEED, None),
        ("t_max_speed", AS_T_MAX_SPEED, None),
        ("t_speed_exceed", AS_T_SPEED_EXCEED, None),
        ("max_u", AS_MAX_U, None),
        ("t_max_u", AS_T_MAX_U, None),
        ("max_45", AS_MAX_45, None),
        ("t_45_exceed", AS_T_45_EXCEED, None),
        ("max_ua", AS_MAX_UA, None),
        ("max_speed_excess", AS_MAX_SPEED_EXCESS, None),
    ],
    8 * N_AS,
)
#: the record dtypes of the event tables, in the core's table order
TABLE_RECORDS = (OBSERVATION, FAR_TICK, GAMMA_SWITCH, REGION_EVENT, COINCIDENCE)


class Table(np.recarray):
    """A record array whose fields come before ndarray's own attributes (``far_ticks.T``
    is the field T, not the transpose). A single row (an ``np.record``) still gives
    ndarray's ``T`` first: read that field of a row as ``row["T"]``."""

    def __getattribute__(self, attr):
        names = np.ndarray.__getattribute__(self, "dtype").names
        if names and attr in names:
            return np.ndarray.__getitem__(self, attr).view(np.ndarray)
        return super().__getattribute__(attr)


def named(rows: np.ndarray, record: np.dtype) -> Table:
    """The float64 rows (M, k) as a record array (M,) of ``record`` (no copy)."""
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    if rows.ndim != 2 or 8 * rows.shape[1] != record.itemsize:
        raise ValueError(f"rows of shape {rows.shape} do not fit {record}")
    return rows.view(record).reshape(rows.shape[0]).view(Table)


def columns(table: np.ndarray) -> np.ndarray:
    """The plain float64 rows (M, k) behind a record array of :func:`named` (no copy)."""
    a = np.asarray(table)
    return a.view(np.float64).reshape(a.shape[0], a.dtype.itemsize // 8)


class Agents(NamedTuple):
    """What the core knows of the agents (one row each), packed by cbca.api."""

    kind: np.ndarray  # (N,) int64: KIND_STRATEGY or KIND_BEHAVIOUR
    beh_slot: np.ndarray  # (N,) int64: slot of the behaviour kernel
    BP: np.ndarray  # (N, k) behaviour parameter rows
    SP: np.ndarray  # (N, N_SP) strategy parameter rows (SP_* columns)
    LP: np.ndarray  # (N, N_LP) sampling-law parameter rows (cbca.core.sampling)
    law_slot: np.ndarray  # (N,) int64: slot of the sampling law
    TRJ: np.ndarray  # (N, k) desired trajectory rows (cbca.core.trajectory)
    speed_limit: np.ndarray  # (N,) speed the others assume of it (m/s)


class Records(NamedTuple):
    """The recorded state (every record_every-th step and the last), filled by the core."""

    t: np.ndarray  # (M,)
    x: np.ndarray  # (M, N, n) positions
    v: np.ndarray  # (M, N, n) velocities
    u: np.ndarray  # (M, N, n) controls (the state derivative's second half)
    s: np.ndarray  # (M, N, 3): ||ua||, gamma, tracking error ||x - x_d||


class Tables(NamedTuple):
    """The event tables (fixed capacity; rows past it are counted, not written)."""

    obs: np.ndarray  # (cap, OBS_COLS) samples
    scans: np.ndarray  # (cap, SCAN_COLS) far ticks
    gev: np.ndarray  # (cap, GAMMA_COLS) gamma switches
    rev: np.ndarray  # (cap, REGION_COLS) region events
    cev: np.ndarray  # (cap, COINC_COLS) coincidences


# Indices of Tables (and of the counts the core returns).
T_OBS = 0
T_SCAN = 1
T_GAMMA = 2
T_REGION = 3
T_COINC = 4


class Schedules(NamedTuple):
    """Every observer's observation schedules (cbca.core.observe)."""

    ntrk: np.ndarray  # (N,) int64: how many agents observer i tracks
    trk_j: np.ndarray  # (N, N - 1) int64: whom, in slots 0 .. ntrk[i] - 1
    trk_next: np.ndarray  # (N, N - 1): their next sample instants
    trk_y: np.ndarray  # (N, N - 1, 3): the held samples y_k
    is_trk: np.ndarray  # (N, N) int64: 1 where i tracks j
    far_next: np.ndarray  # (N,): i's next far tick
    nxt: np.ndarray  # (N,): i's next sample instant of either kind
    T_far: np.ndarray  # (N,): the far-field period T(R)
    scan_radius: np.ndarray  # (N,): "in range" (R, or R + eta_x T(R) when held)
    strat: np.ndarray  # (n_strat,) int64: the observers (strategy agents), in index order


class PairRows(NamedTuple):
    """Every pair's minimum, regions and settling (cbca.core.pairs), and the cell grid."""

    PR: np.ndarray  # (P, N_PR) minimum, its time, r, r_bar, region (PR_* columns)
    skip_to: np.ndarray  # (P,) int64: a settled pair's last step not looked at
    skip_v: np.ndarray  # (P,): the two largest speeds' sum it was settled with
    cij: np.ndarray  # (N, 3) int64: each agent's cell
    key: np.ndarray  # (N,) int64: its cell's hash
    count: np.ndarray  # (Hs,) int64
    start: np.ndarray  # (Hs + 1,) int64: the agents of hash h are order[start[h]:start[h+1]]
    order: np.ndarray  # (N,) int64
    cand: np.ndarray  # (N,) int64: the agents one agent's pair loop looks at
    p0: np.ndarray  # (n,) scratch: relative positions and velocities at the step's ends
    q0: np.ndarray
    p1: np.ndarray
    q1: np.ndarray


class NeighbourLists(NamedTuple):
    """Every agent's neighbours within a reach, built now and then (cbca.core.pairs)."""

    start: np.ndarray  # (N + 1,) int64: agent a's neighbours are nbr[start[a]:start[a+1]]
    nbr: np.ndarray  # (cap,) int64
    X_at: np.ndarray  # (N, n) the positions they were built at
    state: np.ndarray  # (4,): entries, reach (m), builds, valid (1: they fit)
