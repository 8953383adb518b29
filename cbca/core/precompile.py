"""Compiling the per-pair step loop ahead of a first run, shared between two processes.

A cold first run is numba compiling, on one core: the step loop ``simulate._run`` and what
it calls take ~17 s of ~21 s, the set-up steps, the sampling laws and the behaviour entries
the rest (docs/architecture.md, "Compiling the core"). Each compiled function is cached on
disk on its own, and numba looks in that cache every time it needs a function for a
signature, also while it types a caller: what another process has compiled and cached is
loaded, not compiled again. cbca's warm-up (cbca.run.warm) uses this on a machine with two
cores or more:

- this process compiles ``_run`` for its declared signature (:func:`compile_step_loop`),
  at once, without running the set-up steps that make its arguments;
- a helper process compiles :data:`PLAN` (:func:`compile_plan`): first the two callees of
  ``_run`` it reaches late (the first process then loads them when its typing reaches
  them), then the set-up steps, and every sampling law (:func:`compile_laws`); cbca.run.warm
  adds the behaviour entry of the 4.6.1 example.

Nothing here changes what is compiled, only where: a declared type that does not match the
call only means that the function compiles twice. ``tests/test_precompile.py`` checks every
declared signature against the one a run uses.
"""

from __future__ import annotations

from numba import types

from cbca.core import scan, simulate, trajectory
from cbca.core._jit import (
    DISABLE_JIT,
    ENTRY_T,
    LAW_T,
    N_BEHAVIOUR_SLOTS,
    N_LAW_SLOTS,
    b1,
    f8,
    f8_1d,
    f8_2d,
    f8_3d,
    i8,
    i8_1d,
)
from cbca.core.layout import NeighbourLists, PairRows, Records, Schedules, Tables
from cbca.core.motion import AGENTS_T, Motion
from cbca.core.scan import Sweeps

__all__ = [
    "LOOPS",
    "PLAN",
    "RUN_ARGS",
    "SCAN_ARGS",
    "SCAN_PLAN",
    "compile_laws",
    "compile_plan",
    "compile_step_loop",
]

BEHS_T = types.UniTuple(ENTRY_T, N_BEHAVIOUR_SLOTS)
LAWS_T = types.UniTuple(LAW_T, N_LAW_SLOTS)
i8_2d = types.int64[:, ::1]

#: Motion (cbca.core.motion): the block, its planes, the desired-state cache, scratch
MOTION_T = types.NamedTuple(
    (f8_3d, f8_2d, f8_2d, f8_3d, f8_2d, f8_2d, f8_2d, f8_3d, f8_3d, f8_2d, f8_2d)
    + (f8_2d, f8_2d, f8_2d, f8_2d, f8_1d, f8_2d, f8_1d, f8_1d, f8_2d, f8_2d, f8_1d),
    Motion,
)
SCHEDULES_T = types.NamedTuple(
    (i8_1d, i8_2d, f8_2d, f8_3d, i8_2d, f8_1d, f8_1d, f8_1d, f8_1d, i8_1d), Schedules
)
PAIRS_T = types.NamedTuple((f8_2d, i8_1d, f8_1d, i8_2d) + (i8_1d,) * 5 + (f8_1d,) * 4, PairRows)
RECORDS_T = types.NamedTuple((f8_1d, f8_3d, f8_3d, f8_3d, f8_3d), Records)
TABLES_T = types.NamedUniTuple(f8_2d, len(Tables._fields), Tables)

#: The arguments both step loops begin and end with: (behs, laws, ag, mo), and (dt,
#: n_steps, record_every, rec, tables, control)
_HEAD = (BEHS_T, LAWS_T, AGENTS_T, MOTION_T)
_TAIL = (f8, i8, i8, RECORDS_T, TABLES_T, i8_1d)
THR_T = types.UniTuple(f8_1d, 2)  # run_thresholds: squared speed limits, (4.5) limits

#: ``simulate._run(behs, laws, ag, mo, sch, pr, stats, thr, counts, cut, dt, n_steps,
#: record_every, rec, tables, control)``, as ``simulate.simulate`` calls it
RUN_ARGS = _HEAD + (SCHEDULES_T, PAIRS_T, f8_2d, THR_T, i8_1d, f8) + _TAIL

#: What the helper process compiles, in this order: ``(function, argument types)``. First
#: the two callees of ``_run`` that its typing reaches after ~3 s and ~8 s (so that they
#: are cached by then), then the set-up steps of ``simulate.simulate`` (``_setup``), which
#: run before it but need not be compiled before it.
#: The order matters: a step loop that needs one of these waits until the helper has it.
PLAN = (
    # desired_pairs(N, ts, t1, TRJ, DC, ROT, TRIG, exact)
    (trajectory.desired_pairs, (i8, f8, f8, f8_2d, f8_2d, f8_2d, f8_2d, b1)),
    # _pass2(tc, t1, H, laws, ag, mo, sch, tables, counts, dt)
    (simulate._pass2, (f8, f8, f8, LAWS_T, AGENTS_T, MOTION_T, SCHEDULES_T, TABLES_T, i8_1d, f8)),
    # _setup(laws, ag, X0, V0, pair_r, pair_rbar, dt)
    (simulate._setup, (LAWS_T, AGENTS_T, f8_2d, f8_2d, f8_1d, f8_1d, f8)),
)


SWEEPS_T = types.NamedTuple(
    (i8_1d, i8_2d, f8_3d, f8_1d, i8_1d, i8_1d, f8_3d, f8_3d, f8_1d, f8_1d, f8_2d)
    + (i8_1d, i8_1d, i8_2d, i8_2d),
    Sweeps,
)
LISTS_T = types.NamedTuple((i8_1d, i8_1d, f8_2d, f8_1d), NeighbourLists)

#: ``scan._run_scan(behs, laws, ag, mo, sw, pr, stats, thr, counts, cut, pcut, dt, n_steps,
#: record_every, rec, tables, control_, cert_t, cert_obs, cert_oth, pair_rbar, threads,
#: strat, nl, skin)``, as ``scan.simulate_scan`` calls it
SCAN_ARGS = (
    _HEAD
    + (SWEEPS_T, PAIRS_T, f8_2d, THR_T, i8_1d, f8, f8)
    + _TAIL
    + (f8_1d, i8_1d, i8_1d, f8_1d, i8, i8_1d, LISTS_T, f8)
)

#: The helper's share of the scan loop, as PLAN's: its heaviest callee, every strategy
#: agent's step (~4 s, which ``_run_scan``'s typing reaches after ~5 s, through
#: ``_strategy_steps_parallel``; ``_sweeps`` before it compiles here meanwhile), then the
#: set-up steps of ``scan.simulate_scan`` (``_setup_scan``; of its callees only the small
#: ``_fastest`` is also one of ``_run_scan``, whose typing compiles it here, early). Not
#: ``_strategy_steps_parallel`` itself: a parallel function loaded from the cache links
#: into a caller that compiles, runs, and is cached, but that cached caller crashes the
#: next process that loads it (its parallel kernel's code is missing;
#: tests/test_precompile.py runs the cache in a fresh process).
SCAN_PLAN = (
    # _strategy_steps(lo, hi, strat, s, tc, t1, dt, ag, mo, sw, cert, pair_rbar)
    (
        scan._strategy_steps,
        (i8, i8, i8_1d, i8, f8, f8, f8, AGENTS_T, MOTION_T, SWEEPS_T)
        + (types.Tuple((f8_1d, i8_1d, i8_1d)), f8_1d),
    ),
    # _setup_scan(ag, X0, V0, pair_r, pair_rbar, dt, K)
    (scan._setup_scan, (AGENTS_T, f8_2d, f8_2d, f8_1d, f8_1d, f8, i8)),
)

#: Each step loop by the name cbca.run.warm gives it: (its function, its argument types,
#: the helper's share of its compile).
LOOPS = {
    "pair": (simulate._run, RUN_ARGS, PLAN),
    "scan": (scan._run_scan, SCAN_ARGS, SCAN_PLAN),
}


def compile_step_loop(loop: str = "pair") -> None:
    """Compile (or load) a step loop of :data:`LOOPS` for its declared argument types
    (nothing without the JIT)."""
    if DISABLE_JIT:
        return
    fn, args, _ = LOOPS[loop]
    fn.compile(args)


def compile_plan(loop: str = "pair", done=None) -> None:
    """Compile (or load) every function of a step loop's share of :data:`LOOPS` (PLAN,
    SCAN_PLAN) for its argument types, in order; ``done(k)``, if given, after the k-th."""
    for k, (fn, args) in enumerate(LOOPS[loop][2]):
        fn.compile(args)
        if done is not None:
            done(k)


def compile_laws() -> None:
    """Compile (or load) the kernel of every sampling law of cbca.core.sampling.LAWS."""
    from cbca.core._jit import law_kernel
    from cbca.core.sampling import LAWS

    for law in LAWS.values():
        law_kernel(law.kernel)
