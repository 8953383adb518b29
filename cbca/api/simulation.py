"""``simulate``: validate agents, pack them for the numba core, run it, build a Result."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from types import ModuleType
from typing import NamedTuple

import numpy as np

from cbca.api.checks import check_agents as _check_agents
from cbca.api.guarantee import PairGuarantee, pair_guarantees
from cbca.api.model import SAMPLING_LAWS, Agent
from cbca.behaviours.base import PackContext, ParamError
from cbca.errors import BehaviourError, SimulationError


@dataclass
class Broken:
    """A broken assumption of the theorem seen during the run (does not stop it)."""

    kind: str  # "speed" (an agent faster than assumed), "tracking" ((4.5)), "lemma_4_1"
    agent: str
    time: float  # first time it was seen (s)
    excess: float  # by how much, at most (units of the quantity)
    message: str


@dataclass
class PairResult:
    a: str
    b: str
    min_distance: float
    min_distance_time: float
    r: float
    r_bar: float
    theorem: str
    chapter_conditions_hold: bool
    guaranteed: bool
    entered_omega: bool
    conditions: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    #: scan sampling with more than two agents: why the pair is guaranteed or not, in words
    #: ("crowd bound", "pair theorem 4.3, certificate held", or what failed; "" otherwise)
    reason: str = ""
    #: scan sampling: the run-time certificate's first failure for this pair, as
    #: (time, observer, another neighbour acting on it then), or None (docs/multi-agent.md 4a)
    certificate_failure: tuple[float, str, str] | None = None


@dataclass
class Result:
    """Everything one run produced.

    Arrays over records (every ``record_every``-th step and the last): ``times`` (M,),
    ``positions``, ``velocities``, ``controls`` (M, N, n), ``ua_norm``, ``gamma``,
    ``tracking_error`` (M, N). The event tables and ``agent_stats`` are numpy record arrays
    with named fields (``len()`` and mask indexing work; agent indices are float64 whole
    numbers); their fields are documented in :mod:`cbca.core.layout`:

    - ``observations``: ``t``, ``observer``, ``observed``, ``T_k``, ``distance``, ``seen``
      (1.0 when within R), ``y`` (M, 3);
    - ``far_ticks``: ``t``, ``observer``, ``T``;
    - ``gamma_switches``: ``t``, ``agent``, ``h_gamma``, ``gamma``;
    - ``region_events``: ``t``, ``a``, ``b``, ``code`` (+1/-1 enter/leave W, +2/-2
      enter/leave Omega), ``d``;
    - ``coincidences``: ``t``, ``observer``, ``observed``;
    - ``agent_stats`` (one row per agent): ``max_speed``, ``t_max_speed``,
      ``t_speed_exceed``, ``max_u``, ``t_max_u``, ``max_45``, ``t_45_exceed``, ``max_ua``,
      ``max_speed_excess`` (first times are -1 when it never happened).
    """

    names: tuple[str, ...]
    dim: int
    dt: float
    duration: float
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    controls: np.ndarray
    ua_norm: np.ndarray
    gamma: np.ndarray
    tracking_error: np.ndarray
    observations: np.recarray
    far_ticks: np.recarray
    gamma_switches: np.recarray
    region_events: np.recarray
    coincidences: np.recarray
    pairs: list[PairResult]
    agent_stats: np.recarray
    final_positions: np.ndarray
    final_velocities: np.ndarray
    broken: list[Broken]
    strategy_agents: tuple[int, ...]
    sampling: tuple[str, ...]

    @property
    def min_distance(self) -> float:
        ps = [p for p in self.pairs if p.r > 0] or self.pairs
        return min(p.min_distance for p in ps)

    @property
    def closest_pair(self) -> PairResult:
        ps = [p for p in self.pairs if p.r > 0] or self.pairs
        return min(ps, key=lambda p: p.min_distance - p.r)

    @property
    def entered_omega(self) -> bool:
        return any(p.entered_omega for p in self.pairs)

    @property
    def guaranteed(self) -> bool:
        ps = [p for p in self.pairs if p.r > 0]
        return bool(ps) and all(p.guaranteed for p in ps) and not self.broken

    @property
    def chapter_conditions_hold(self) -> bool:
        ps = [p for p in self.pairs if p.r > 0]
        return bool(ps) and all(p.chapter_conditions_hold for p in ps)

    def Tk(self, observer: int | None = None, observed: int | None = None) -> np.ndarray:
        o = self.observations
        m = np.ones(len(o), bool)
        if observer is not None:
            m &= o.observer == observer
        if observed is not None:
            m &= o.observed == observed
        return o.T_k[m]

    def speed(self, agent: int) -> np.ndarray:
        return np.linalg.norm(self.velocities[:, agent], axis=1)

    def control_norm(self, agent: int) -> np.ndarray:
        return np.linalg.norm(self.controls[:, agent], axis=1)

    def distance(self, a: int, b: int) -> np.ndarray:
        return np.linalg.norm(self.positions[:, a] - self.positions[:, b], axis=1)

    def index(self, name: str) -> int:
        return self.names.index(name)


class _Core(NamedTuple):
    """The core's modules, imported on first use (:func:`_load_core`)."""

    kernels: ModuleType  # cbca.behaviours.kernels
    sampling: ModuleType  # cbca.core.sampling
    simulate: ModuleType  # cbca.core.simulate
    layout: ModuleType  # cbca.core.layout
    n_behaviour_slots: int
    n_law_slots: int


def _load_core() -> _Core:
    # Imported here: the core compiles (or loads from the numba cache) on first use.
    from cbca.behaviours import kernels
    from cbca.core import layout, sampling, simulate
    from cbca.core._jit import N_BEHAVIOUR_SLOTS, N_LAW_SLOTS

    return _Core(kernels, sampling, simulate, layout, N_BEHAVIOUR_SLOTS, N_LAW_SLOTS)


#: Scan sampling: first capacity of held samples per observer (grown when a sweep holds
#: more, and the run repeated), and the number of strategy agents from which a run uses
#: every core by default (benchmarks/bench_crowd.py measured the crossover).
_SCAN_K0 = 32
SCAN_PARALLEL_MIN = 200


def _scan_core() -> ModuleType:
    """cbca.core.scan, imported (compiled or loaded from the cache) on first use only."""
    from cbca.core import scan

    return scan


def _auto_threads(agents: list[Agent]) -> int:
    import numba

    n_strat = sum(1 for a in agents if a.runs_strategy)
    return int(numba.config.NUMBA_NUM_THREADS) if n_strat >= SCAN_PARALLEL_MIN else 1


_LAW_REFS: dict[int, object] = {}


def _law_ref(law):
    """A sampling law (a function of cbca.core.sampling) as the core takes it: its compiled
    kernel as a FunctionRef, made once per law (the function itself without the JIT)."""
    from cbca.core._jit import DISABLE_JIT, LAW_SIG, FunctionRef, law_kernel

    if DISABLE_JIT:
        return law
    ref = _LAW_REFS.get(id(law))
    if ref is None or ref.law is not law:
        ref = _LAW_REFS[id(law)] = FunctionRef(law_kernel(law), LAW_SIG)
        ref.law = law
    return ref


@dataclass
class Packed:
    """The core's arrays for a list of agents (see cbca.core.simulate for the columns)."""

    n: int
    n_steps: int
    names: tuple[str, ...]
    core_args: tuple
    X0: np.ndarray
    V0: np.ndarray
    speed_limit: np.ndarray
    guarantees: list | None  # PairGuarantee per pair, or None when not asked for
    caps: list
    pair_a: np.ndarray  # (P,) first agent of each pair, in the core's pair order
    pair_b: np.ndarray  # (P,)
    pair_r: np.ndarray  # (P,) avoidance radius of each pair (0: no strategy agent)
    pair_rbar: np.ndarray  # (P,)


def pack(agents: list[Agent], duration: float, dt: float, *, guarantees: bool = True) -> Packed:
    """Validate the agents and build the core's arrays (shared by simulate and batches)."""
    n = _check_agents(agents, duration, dt)
    n_steps = int(round(duration / dt))
    if n_steps < 1 or abs(n_steps * dt - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(f"duration ({duration}) must be a whole number of steps dt ({dt})")
    lc = _load_core()
    core = lc.layout
    names = tuple(a.name for a in agents)

    behs, kind, beh_slot, BP = _pack_behaviours(agents, names, n, lc)
    laws, SP, LP, law_slot, speed_limit = _pack_strategies(agents, dt, lc)
    TRJ = _padded([a.desired.row(n) for a in agents])
    X0 = np.array([a.position for a in agents], dtype=float)
    V0 = np.array([a.velocity for a in agents], dtype=float)

    with np.errstate(over="ignore", invalid="ignore"):  # huge coordinates: conditions fail
        guarantees_list = pair_guarantees(agents, duration) if guarantees else None
    pa, pb, pair_r, pair_rbar = _pair_radii(agents)
    caps = _capacities(agents, duration, dt, n_steps)
    core_args = (behs, laws, core.Agents(kind, beh_slot, BP, SP, LP, law_slot, TRJ, speed_limit))
    return Packed(
        n,
        n_steps,
        names,
        core_args,
        X0,
        V0,
        speed_limit,
        guarantees_list,
        caps,
        pa.astype(np.int64),
        pb.astype(np.int64),
        pair_r,
        pair_rbar,
    )


def _padded(rows: list) -> np.ndarray:
    """The rows as one zero-padded (N, longest row) array."""
    out = np.zeros((len(rows), max(len(r) for r in rows)))
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def _pack_behaviours(agents: list[Agent], names: tuple[str, ...], n: int, lc: _Core) -> tuple:
    """The behaviour kernels, one slot per distinct kernel in order of first use, and each
    agent's kind, slot and parameter row: (behs, kind, beh_slot, BP)."""
    from cbca.behaviours.entry import entry_of
    from cbca.core._jit import FunctionSlots

    core, NB = lc.layout, lc.n_behaviour_slots
    N = len(agents)
    slots: list = []
    entries: list = []
    kind = np.zeros(N, np.int64)
    beh_slot = np.zeros(N, np.int64)
    rows = []
    for i, a in enumerate(agents):
        ctx = PackContext(names, n, a.name)
        if a.runs_strategy:
            kind[i] = core.KIND_STRATEGY
            rows.append(np.zeros(1))
            continue
        kind[i] = core.KIND_BEHAVIOUR
        a.behaviour.check(ctx, np.array(a.position))
        k = a.behaviour.kernel()
        if k not in slots:
            if len(slots) == NB:
                raise ValueError(f"a run can use at most {NB} distinct behaviour kernels")
            try:
                entries.append(entry_of(k))
            except TypeError as exc:
                raise ValueError(
                    f"agent {a.name!r}: the kernel of behaviour {a.behaviour.name!r}: {exc}"
                ) from None
            slots.append(k)
        beh_slot[i] = slots.index(k)
        rows.append(np.asarray(a.behaviour.pack(ctx), dtype=float))
    # unused slots are never called: they repeat a used entry (no kernel to compile for
    # them on a cold cache; the idle kernel only when no agent runs a behaviour)
    filler = entries[0] if entries else entry_of(lc.kernels.idle)
    behs = FunctionSlots(entries + [filler] * (NB - len(slots)))
    return behs, kind, beh_slot, _padded(rows)


def _pack_strategies(agents: list[Agent], dt: float, lc: _Core) -> tuple:
    """The sampling laws, one slot per distinct law of the run in order of first use, and
    each agent's strategy row (mu, kappa, h, kappa_a of (4.6)-(4.7), ...), law row and slot,
    and speed limit: (laws, SP, LP, law_slot, speed_limit)."""
    from cbca.core._jit import FunctionSlots

    core, sampling, NL = lc.layout, lc.sampling, lc.n_law_slots
    N = len(agents)
    law_names = list(dict.fromkeys(a.strategy.sampling for a in agents if a.runs_strategy))
    if len(law_names) > NL:
        raise ValueError(f"a run can use at most {NL} distinct sampling laws")
    laws = [_law_ref(sampling.LAWS[k].kernel) for k in law_names]
    filler = laws[0] if laws else _law_ref(sampling.continuous_law)  # (as for behaviours)
    laws = FunctionSlots(laws + [filler] * (NL - len(laws)))
    SP = np.zeros((N, core.N_SP))
    LP = np.zeros((N, sampling.N_LP))
    law_slot = np.zeros(N, np.int64)
    speed_limit = np.full(N, np.inf)
    # each strategy agent's speed limit: its eta_x and the eta_y the others assume of it
    # (the two smallest eta_y, so that a crowd costs O(N), not O(N^2))
    assumed = sorted((a.strategy.eta_y, k) for k, a in enumerate(agents) if a.runs_strategy)
    for i, a in enumerate(agents):
        if not a.runs_strategy:
            others = [b.strategy.eta_y for b in agents if b.runs_strategy and b is not a]
            speed_limit[i] = min(others) if others else np.inf
            continue
        s = a.strategy
        SP[i, core.SP_MU] = s.mu
        SP[i, core.SP_ETA_X] = s.eta_x
        SP[i, core.SP_KAPPA] = s.kappa
        SP[i, core.SP_R] = s.R
        SP[i, core.SP_r] = s.r
        SP[i, core.SP_H] = s.h
        SP[i, core.SP_KAPPA_A] = s.kappa_a
        SP[i, core.SP_KAPPA_G] = s.kappa_g
        SP[i, core.SP_MU_G] = s.mu_g
        SP[i, core.SP_EPSILON] = s.epsilon
        SP[i, core.SP_SIGMA] = s.sigma
        SP[i, core.SP_DEADLOCK] = 1.0 if s.deadlock else 0.0
        SP[i, core.SP_DELAY] = s.first_sample
        SP[i, core.SP_HELD] = 1.0 if s.beyond_R == "held" else 0.0
        SP[i, core.SP_R_BAR] = s.r_bar
        SP[i, core.SP_ETA_Y] = s.eta_y
        SP[i, core.SP_COMBINE] = 1.0 if s.combine == "guard" else 0.0
        LP[i] = sampling.law_row(
            T0=s.T0,
            rho=s.rho,
            eta_sum=s.eta_x + s.eta_y,
            r_bar=s.r_bar,
            R=s.R,
            period=s.period or 0.0,
            dt=dt,
        )
        law_slot[i] = law_names.index(s.sampling)
        others = [e for e, k in assumed[:2] if k != i][:1]
        speed_limit[i] = min([s.eta_x] + others)
    return laws, SP, LP, law_slot, speed_limit


def _pair_radii(agents: list[Agent]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The pairs (a, b) in the core's order and each pair's r and r_bar: those of its first
    strategy agent (the same design for 4.3), 0 for a pair with none."""
    N = len(agents)
    pa, pb = np.triu_indices(N, k=1)
    strat = np.array([a.runs_strategy for a in agents])
    r_of = np.array([a.strategy.r if a.runs_strategy else 0.0 for a in agents])
    rb_of = np.array([a.strategy.r_bar if a.runs_strategy else 0.0 for a in agents])
    first = np.where(strat[pa], pa, pb)
    pair_r = np.where(strat[pa] | strat[pb], r_of[first], 0.0)
    pair_rbar = np.where(strat[pa] | strat[pb], rb_of[first], 0.0)
    return pa, pb, pair_r, pair_rbar


def _capacities(agents: list[Agent], duration: float, dt: float, n_steps: int) -> list[int]:
    """First capacities of the event tables: the bound when it is small, else a size that
    rarely overflows (np.zeros memory is committed only where rows are written, so a large
    table costs what it holds; an overflow repeats the whole run) (and gamma switches only of
    agents with (4.24) on: a 4.8 MB table for none cost 0.4 ms per run, zeroed by calloc once
    malloc's mmap threshold has grown)."""
    N = len(agents)
    n_obs_pairs = sum(1 for a in agents if a.runs_strategy) * (N - 1)
    T_min = min([a.strategy.T0 for a in agents if a.runs_strategy] or [1.0])
    if any(SAMPLING_LAWS[a.strategy.sampling].every_step for a in agents if a.runs_strategy):
        T_min = dt
    n_strat = sum(1 for a in agents if a.runs_strategy)
    n_gamma = sum(1 for a in agents if a.runs_strategy and a.strategy.deadlock)
    return [
        min(int(n_obs_pairs * (duration / T_min + 2)) + 16, 1 << 22),
        min(int(n_strat * (duration / T_min + 2)) + 16, 1 << 20),
        min(int(n_gamma * (n_steps + 1)) + 16, 1 << 20),
        min(int(N * (N - 1) // 2 * 8) + 16, 1 << 18),
        64,
    ]


def simulate(
    agents: list[Agent],
    duration: float,
    dt: float,
    *,
    record_every: int = 1,
    progress: Callable[[float], object] | None = None,
    threads: int | None = None,
) -> Result:
    """Run the agents for ``duration`` seconds with step ``dt`` (RK4, see cbca.core).

    The core runs in a worker thread (it releases the GIL) while this thread waits: a
    KeyboardInterrupt (Ctrl-C) stops the core within about a second and is raised again
    here. ``progress(fraction)``, if given, is called from this thread about four times a
    second while the run goes on, with the fraction of steps done (and 1.0 at the end).

    Raises ``ValueError`` on inconsistent input, :class:`cbca.behaviours.base.ParamError`
    on bad behaviour parameters, :class:`cbca.errors.BehaviourError` when a behaviour
    kernel raises or returns non-finite values, and :class:`SimulationError` when the
    state of a strategy agent stops being finite (each with the agent and the time).
    Broken assumptions of the theorem do not raise: they are in ``Result.broken`` and make
    the run not guaranteed.

    ``threads``: with scan sampling (``Strategy.observation = "scan"``) a run is parallel
    over its strategy agents on this many threads (default: all cores from
    ``SCAN_PARALLEL_MIN`` strategy agents on, else 1); the numbers are bit-identical for any
    thread count. Runs with per-pair schedules use one thread.
    """
    lc = _load_core()
    core, lay = lc.simulate, lc.layout
    crowd = len(agents) > core.CELL_MIN_AGENTS
    # crowds: the theorem's conditions only for the pairs that meet (after the run)
    pk = pack(agents, duration, dt, guarantees=not crowd)
    record_every = max(1, int(record_every))
    n, n_steps, names, N = pk.n, pk.n_steps, pk.names, len(agents)
    X0, V0, speed_limit, guarantees = pk.X0, pk.V0, pk.speed_limit, pk.guarantees
    pair_r, pair_rbar = pk.pair_r, pk.pair_rbar
    M = n_steps // record_every + 1 + (1 if n_steps % record_every else 0)
    rec_t = np.zeros(M)
    rec_x = np.zeros((M, N, n))
    rec_v = np.zeros((M, N, n))
    rec_u = np.zeros((M, N, n))
    rec_s = np.zeros((M, N, 3))
    # Event tables have a fixed capacity inside the core; when one overflows, the core
    # says how many rows it needed and the run is repeated with that size (same numbers).
    caps = list(pk.caps)
    cols = lay.TABLE_COLS
    rec = lay.Records(rec_t, rec_x, rec_v, rec_u, rec_s)
    control = np.zeros(core.CONTROL_LEN, np.int64)
    scan = any(a.runs_strategy and a.strategy.observation == "scan" for a in agents)
    P = N * (N - 1) // 2
    cert = (np.full(P, -1.0), np.full(P, -1, np.int64), np.full(P, -1, np.int64))
    sweep_stats = None
    if scan:
        core = _scan_core()
        K = min(max(N - 1, 1), _SCAN_K0)
        n_threads = threads if threads is not None else _auto_threads(agents)
    while True:
        tables = lay.Tables(*(np.zeros((c, k)) for c, k in zip(caps, cols, strict=True)))
        args = (*pk.core_args, X0, V0, pair_r, pair_rbar, float(dt), int(n_steps))
        args += (int(record_every), rec, tables, control)
        if scan:
            for a_ in cert:
                a_.fill(-1)
            args += (int(K), *cert, int(n_threads))
            out = _run_core(core, args, control, n_steps, N, progress, n_threads)
            (status, status_t, status_agent, n_rec, counts, pmin, stats, XF, VF, sweep_stats) = out
            if status == lay.STATUS_CAPACITY:
                K = max(int(status_agent), 2 * K)
                continue
        else:
            out = _run_core(core, args, control, n_steps, N, progress)
            (status, status_t, status_agent, n_rec, counts, pmin, stats, XF, VF) = out
        if status != lay.STATUS_OK:
            break
        if all(int(n) <= c for n, c in zip(counts, caps, strict=True)):
            break
        caps = [max(int(n), c) for n, c in zip(counts, caps, strict=True)]
    _raise_for_status(agents, status, status_t, status_agent, lay)
    obs, scans, gev, rev, cev = (
        lay.named(t[: int(n)], rec)
        for t, n, rec in zip(tables, counts, lay.TABLE_RECORDS, strict=True)
    )
    stats = lay.named(stats, lay.AGENT_STATS)
    broken = _broken(agents, stats, speed_limit)
    if crowd:
        met = np.flatnonzero(np.isfinite(pmin[:, 0])).tolist()
        full = pair_guarantees(
            agents, duration, pairs=[(int(pk.pair_a[p]), int(pk.pair_b[p])) for p in met]
        )
        indexed = list(zip(met, full, strict=True))
    else:
        indexed = list(enumerate(guarantees))
    pairs = []
    for p, g in indexed:
        A, B = names[g.a], names[g.b]
        dmin, tmin = float(pmin[p, 0]), float(pmin[p, 1])
        involved = [x for x in broken if x.agent in (A, B) or (x.kind == "speed")]
        ok, reason, fail = g.sufficient and not involved, "", None
        if g.needs_certificate:
            ok, reason, fail = _crowd_verdict(g, p, cert, names, involved)
        pairs.append(
            PairResult(
                a=A,
                b=B,
                min_distance=dmin,
                min_distance_time=tmin,
                r=g.r,
                r_bar=g.r_bar,
                theorem=g.theorem,
                chapter_conditions_hold=g.chapter_conditions_hold,
                guaranteed=ok,
                entered_omega=g.r > 0 and dmin < g.r,
                conditions=g.chapter + g.extra + (g.crowd or []),
                notes=list(g.notes),
                reason=reason,
                certificate_failure=fail,
            )
        )
    return Result(
        names=names,
        dim=n,
        dt=float(dt),
        duration=float(duration),
        times=rec_t[:n_rec],
        positions=rec_x[:n_rec],
        velocities=rec_v[:n_rec],
        controls=rec_u[:n_rec],
        ua_norm=rec_s[:n_rec, :, 0],
        gamma=rec_s[:n_rec, :, 1],
        tracking_error=rec_s[:n_rec, :, 2],
        observations=obs,
        far_ticks=scans,
        gamma_switches=gev,
        region_events=rev,
        coincidences=cev,
        pairs=pairs,
        agent_stats=stats,
        final_positions=XF,
        final_velocities=VF,
        broken=broken,
        strategy_agents=tuple(i for i, a in enumerate(agents) if a.runs_strategy),
        sampling=tuple(sorted({a.strategy.sampling for a in agents if a.runs_strategy})),
    )


@dataclass(frozen=True)
class Estimate:
    """What a run will cost, before it runs (:func:`estimate`)."""

    steps: int  # integration steps
    samples: int  # upper bound of the sample instants (observations and far ticks)
    records: int  # recorded instants (every record_every-th step and the last)
    bytes: int  # upper bound of the memory the run's arrays take, bytes


def estimate(agents: list[Agent], duration: float, dt: float, record_every: int = 1) -> Estimate:
    """The steps, an upper bound of the sample instants, and an upper bound of the memory of
    ``simulate(agents, duration, dt, record_every=record_every)``, without running it, so
    that a caller can refuse or warn first. Raises ``ValueError`` as :func:`simulate` does.

    Each observer samples each other agent at most once per shortest step of its law (the
    law at distance 0: T0 for the chapter's and the corrected law, the period of a fixed
    one, one integration step for continuous observation), and ticks its far clock at most
    as often; memory counts the recorded state, the event tables at that bound, and the
    per-agent and per-pair arrays of the core.
    """
    from cbca.core import sampling

    n = _check_agents(agents, duration, dt, sizes=False)  # a run too large is what it tells
    steps = int(round(duration / dt))
    record_every = max(1, int(record_every))
    N = len(agents)
    samples = 0
    for a in agents:
        if not a.runs_strategy:
            continue
        s = a.strategy
        law = sampling.LAWS[s.sampling]
        row = sampling.law_row(
            T0=s.T0, rho=s.rho, eta_sum=s.eta_x + s.eta_y, r_bar=s.r_bar, R=s.R,
            period=s.period or 0.0, dt=dt,
        )  # fmt: skip
        T = float(law.kernel(0.0, True, row))
        T = dt if (law.every_step or T <= 0.0) else T
        per_clock = int(min(duration / T, 1e18)) + 2
        samples += N * per_clock  # N - 1 schedules and the far clock
    records = steps // record_every + 1 + (1 if steps % record_every else 0)
    row_bytes = 8 * (3 * N * n + 3 * N)  # positions, velocities, controls; ||ua||, gamma, error
    table_bytes = 8 * samples * 9 + 8 * (N * (N - 1) // 2) * 8 * 5
    core_bytes = 8 * (N * N + 40 * N * n + 10 * N * N)  # schedules, pairs, state, scratch
    return Estimate(steps, samples, records, records * row_bytes + table_bytes + core_bytes)


#: how often the waiting thread looks at the core (s), and calls ``progress``
_POLL_S = 0.05
_PROGRESS_S = 0.25
#: runs of at most this many agent-steps (about 0.1 s of core time or less, less than one
#: progress period) run in the calling thread: a worker thread costs ~0.2 ms per run, as
#: much as a short sweep sample's whole step loop; Ctrl-C then lands when the run returns
_THREAD_MIN_WORK = 500_000


def _run_core(core, args, control, n_steps, N, progress, threads=1):
    """core.simulate(*args) in a worker thread; waits in short joins so that a
    KeyboardInterrupt reaches this thread, then asks the core to stop (control array),
    waits for it and raises the interrupt again. A short run (n_steps * N agent-steps, see
    _THREAD_MIN_WORK) on one thread is called directly. ``threads`` > 1: the worker's
    numba thread count (a per-thread setting)."""
    if n_steps * N <= _THREAD_MIN_WORK and threads <= 1:
        out = core.simulate(*args)
        if progress is not None:
            progress(1.0)
        return out
    box: dict = {}

    def work():
        try:
            if threads > 1:
                import numba

                numba.set_num_threads(threads)  # (per thread: this worker's parallel loops)
            box["out"] = core.simulate(*args)
        except BaseException as exc:  # noqa: BLE001 (handed to the waiting thread)
            box["exc"] = exc

    worker = threading.Thread(target=work, name="cbca-core", daemon=True)
    worker.start()
    last = time.monotonic()
    try:
        while worker.is_alive():
            worker.join(_POLL_S)
            if progress is not None and time.monotonic() - last >= _PROGRESS_S:
                last = time.monotonic()
                progress(min(1.0, int(control[core.CTL_STEPS]) / max(1, n_steps)))
    except KeyboardInterrupt:
        control[core.CTL_STOP] = 1
        worker.join()
        raise
    if "exc" in box:
        raise box["exc"]
    if progress is not None:
        progress(1.0)
    return box["out"]


def _crowd_verdict(g, p: int, cert, names, involved) -> tuple[bool, str, tuple | None]:
    """A scan-sampling pair of a crowd: guaranteed by the crowd bound (conditions checked
    before the run), or by its pair theorem while the run-time certificate held, or not,
    with the reason in words (docs/multi-agent.md, section 4)."""
    t_fail = float(cert[0][p])
    fail = None
    if t_fail >= 0.0:
        fail = (t_fail, names[int(cert[1][p])], names[int(cert[2][p])])
    if involved:
        return False, "not guaranteed: " + involved[0].message, fail
    if g.crowd_bound_holds:
        return True, "crowd bound (docs/multi-agent.md 4b)", fail
    pair_ok = g.sufficient
    if pair_ok and fail is None:
        return True, f"Theorem {g.theorem}, one neighbour acting whenever in W", None
    if fail is not None and pair_ok:
        t, obs, other = fail
        peer = names[g.b] if obs == names[g.a] else names[g.a]
        return (
            False,
            f"not guaranteed: at t = {t:.4g} s {obs!r} held samples of {peer!r} and {other!r} "
            f"acting together while ({obs}, {peer}) could be in W",
            fail,
        )
    failed = [c for c in g.chapter + g.extra if not c.holds]
    if g.crowd is not None:
        failed = [c for c in g.crowd if not c.holds] or failed
    if failed:
        what = f"{failed[0].name.replace('_', '-')} fails ({failed[0].equation})"
    else:
        what = g.notes[0] if g.notes else "no theorem covers it"
    return False, f"not guaranteed: {what}", fail


def _raise_for_status(agents, status, status_t, status_agent, lay) -> None:
    """The error for a run the core ended early (nothing for STATUS_OK)."""
    if status == lay.STATUS_OK:
        return
    if status == lay.STATUS_INTERRUPTED:
        raise KeyboardInterrupt
    a = agents[status_agent]
    if status == lay.STATUS_BEHAVIOUR or not a.runs_strategy:
        what = (
            "raised an exception"
            if status == lay.STATUS_BEHAVIOUR
            else ("returned non-finite values (the state stopped being finite)")
        )
        raise BehaviourError(
            f"behaviour {a.behaviour.name!r} of agent {a.name!r} {what} at t = {status_t:.6g} s",
            behaviour=a.behaviour.name,
            agent=a.name,
            time=float(status_t),
        )
    raise SimulationError(
        f"the state of agent {a.name!r} stopped being finite at t = {status_t:.6g} s"
    )


def _broken(agents, stats, speed_limit) -> list[Broken]:
    out = []
    for i, a in enumerate(agents):
        st = stats[i]
        if st.t_speed_exceed >= 0:
            if a.runs_strategy and speed_limit[i] >= a.strategy.eta_x:
                kind, what = "lemma_4_1", f"eta_x = {a.strategy.eta_x:g}"
            else:
                kind, what = "speed", f"the eta_y = {speed_limit[i]:g} m/s assumed for it"
            out.append(
                Broken(
                    kind,
                    a.name,
                    float(st.t_speed_exceed),
                    float(st.max_speed_excess),
                    f"{a.name!r} moved faster than {what}: up to {st.max_speed:.6g} m/s "
                    f"(first at t = {st.t_speed_exceed:.4f} s)",
                )
            )
        if a.runs_strategy and st.t_45_exceed >= 0:
            lim = a.strategy.mu - a.strategy.mu_g
            out.append(
                Broken(
                    "tracking",
                    a.name,
                    float(st.t_45_exceed),
                    float(st.max_45 - lim),
                    f"{a.name!r}: (4.5) broken, ||xdd_d + kappa xd_d|| up to {st.max_45:.6g} "
                    f"> mu - mu_g = {lim:g} (first at t = {st.t_45_exceed:.4f} s)",
                )
            )
    return out


__all__ = [
    "Broken",
    "Estimate",
    "PairGuarantee",
    "PairResult",
    "ParamError",
    "Result",
    "estimate",
    "simulate",
]
