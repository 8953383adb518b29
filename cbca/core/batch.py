"""Many independent runs of one scenario at once, in parallel over the runs (prange).

Each run differs only in its initial state; every other array is shared. A run keeps
only what a report needs: the pair minima, the per-agent statistics and the number of
rows each event table needed (the tables themselves are per-run scratch).
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types

from cbca.core._jit import (
    ENTRY_T,
    LAW_T,
    N_BEHAVIOUR_SLOTS,
    N_LAW_SLOTS,
    f8,
    f8_1d,
    f8_3d,
    i8,
    i8_1d,
    jit_sig,
)
from cbca.core.layout import N_AS, N_TABLES, TABLE_COLS, Records, Tables
from cbca.core.motion import AGENTS_T, CONTROL_LEN
from cbca.core.simulate import simulate_nested as simulate

f8_4d = types.float64[:, :, :, ::1]
i8_2d = types.int64[:, ::1]

_SIGNATURE = types.void(
    types.UniTuple(ENTRY_T, N_BEHAVIOUR_SLOTS),
    types.UniTuple(LAW_T, N_LAW_SLOTS),
    AGENTS_T,
    f8_3d,  # X0s (B, N, n)
    f8_3d,  # V0s (B, N, n)
    f8_1d,  # pair r
    f8_1d,  # pair r_bar
    f8,  # dt
    i8,  # n_steps
    i8_1d,  # capacities of the event tables (N_TABLES,)
    f8_3d,  # out: pair minima (B, P, 2)
    f8_3d,  # out: agent statistics (B, N, N_AS)
    i8_2d,  # out: rows each event table needed (B, N_TABLES)
    i8_1d,  # out: status (B,)
    f8_3d,  # out: final positions (B, N, n)
)


@jit_sig(_SIGNATURE, parallel=True)
def simulate_batch(
    behs,
    laws,
    ag,
    X0s,
    V0s,
    pair_r,
    pair_rbar,
    dt,
    n_steps,
    caps,
    out_pmin,
    out_stats,
    out_counts,
    out_status,
    out_final,
):
    """Run ``simulate`` for each initial state (X0s[b], V0s[b]), the runs in parallel."""
    B = X0s.shape[0]
    N = X0s.shape[1]
    n = X0s.shape[2]
    for b in numba.prange(B):
        rec = Records(
            np.zeros(2),
            np.zeros((2, N, n)),
            np.zeros((2, N, n)),
            np.zeros((2, N, n)),
            np.zeros((2, N, 3)),
        )
        tables = Tables(
            np.zeros((caps[0], TABLE_COLS[0])),
            np.zeros((caps[1], TABLE_COLS[1])),
            np.zeros((caps[2], TABLE_COLS[2])),
            np.zeros((caps[3], TABLE_COLS[3])),
            np.zeros((caps[4], TABLE_COLS[4])),
        )
        control = np.zeros(CONTROL_LEN, dtype=np.int64)
        res = simulate(
            behs,
            laws,
            ag,
            X0s[b].copy(),
            V0s[b].copy(),
            pair_r,
            pair_rbar,
            dt,
            n_steps,
            n_steps,
            rec,
            tables,
            control,
        )
        out_status[b] = res[0]
        for c in range(N_TABLES):
            out_counts[b, c] = res[4][c]
        out_pmin[b] = res[5]
        for i in range(N):
            for k in range(N_AS):
                out_stats[b, i, k] = res[6][i, k]
            for c in range(n):
                out_final[b, i, c] = res[7][i, c]
