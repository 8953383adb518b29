"""Many agents: the antipodal circle swap (RVO2's Circle example) run to completion,
cbca against RVO2/ORCA (`pyrvo`, the `bench` extra: `pip install -e ".[bench]"`).

The ring. N agents at rest on a circle swap to the antipodes. The arc spacing is
``SPACING`` = 7 m, more than cbca's R = 6.5 m (the crowd design, ``cbca.api.examples.
crowd_swap``): at the goals no agent has another within R, so (4.7) vanishes there and
(4.4) brings every agent to its goal (Theorem 4.1). With R = 15 m on RVO2's own ring (5.03
m) agents 5 m apart stay inside each other's R at their goals and keep pushing, and no cbca
agent can arrive (they settle 2-3 m off); R = 6.5 m is the smallest R the corrected
sampling law allows for this vehicle (its C3 needs R >= r_bar + (eta_x + eta_y) F, 6.14 m).
RVO2 runs on the same points.

cbca (``--law``): ``guard`` (default) every agent cooperative with the chapter's law
(4.3)-(4.9), (4.24), corrected sampling, scan sampling and the guard combination of
docs/multi-agent.md; ``sum`` the same with the chapter's summed (4.7); ``chapter`` the
summed law with per-pair schedules (cbca before scan sampling). mu = 20, eta = 2, r = 3 m.
One run uses every core from 200 agents on (``cbca.api.simulate``'s ``threads``). RVO2:
its Circle example's agent settings (neighbour distance 15 m, 10 neighbours, horizons 10 s,
radius 1.5 m, max speed 2 m/s), the preferred velocity towards the goal at the max speed
2 m/s (its example uses 1 m/s) and slowing within 2 m, set from Python every step as its
example does; one thread.

Completion: every agent within ``TOL`` = 1.5 m (one agent radius, RVO2's rule) of its goal
at the same instant. Time cap: 3 x (2 radius / 2 m/s) + 150 s; a run that has not
completed by then is reported "not completed" (with its worst distance to a goal, and
"frozen" when no agent moves faster than 1 cm/s at the end: a deadlock).

Phases. The dense phase is the interval from the first to the last instant at which some
agent is within ``DENSE`` = 30 m of the centre (all N cross that disc); the sparse phase is
the rest of the swap up to completion (or the cap). For pyrvo each step is timed and
assigned to its phase. cbca's `simulate` is one call: its progress callback (about four
times a second: wall time against steps done) gives the wall time at the phase boundaries
(to ~0.25 s). cbca's completion time and phase boundaries come from its records (1 s apart).

    python benchmarks/bench_crowd.py              # N = 10, 20, 50, 100 at dt = 0.01 and 0.1
    python benchmarks/bench_crowd.py --full       # also N = 250 and 1000 (hours with today's core)
    python benchmarks/bench_crowd.py --N 1000 --dt 0.1 --cap 20   # a smoke check of a size
    python benchmarks/bench_crowd.py --law chapter --R 15 --spacing 16   # before scan sampling
    python benchmarks/bench_crowd.py --curve      # agent-steps/s over the first 20 s (old table)
    python benchmarks/bench_crowd.py --quick      # smoke run (CI)
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from cbca.api import Agent, SetPoint, simulate
from cbca.api.examples import (
    CIRCLE_SPACING,
    CIRCLE_SPEED,
    CROWD_R,
    CROWD_SPACING,
    circle_swap_strategy,
)
from cbca.api.simulation import SCAN_PARALLEL_MIN
from cbca.behaviours.builtin import Cooperative

SPACING = CROWD_SPACING  # m of arc between ring neighbours (> R: a goal is reachable)
TOL = 1.5  # m: arrival tolerance (one agent radius)
DENSE = 30.0  # m: the dense phase is while some agent is within this of the centre
RVO_NEIGHBOUR_DIST = 15.0  # RVO2's Circle example
#: --law: (observation, combine) of every cbca agent
LAWS = {"guard": ("scan", "guard"), "sum": ("scan", "sum"), "chapter": ("pair", "sum")}


def ring(N: int, spacing: float) -> tuple[np.ndarray, float]:
    rad = N * spacing / (2 * math.pi)
    a = 2 * math.pi * np.arange(N) / N
    return np.stack([rad * np.cos(a), rad * np.sin(a)], axis=1), rad


def cap_of(rad: float) -> float:
    return 3.0 * 2 * rad / CIRCLE_SPEED + 150.0


def agents_of(X: np.ndarray, R: float = CROWD_R, law: str = "guard") -> list[Agent]:
    observation, combine = LAWS[law]
    s = circle_swap_strategy(R=R, observation=observation, combine=combine)
    return [
        Agent(
            f"a{k}",
            (float(p[0]), float(p[1])),
            desired=SetPoint((-float(p[0]), -float(p[1]))),
            strategy=s,
            behaviour=Cooperative(),
        )
        for k, p in enumerate(X)
    ]


def _omega_pairs(res) -> int:
    """Distinct pairs with an 'enter Omega' region event (code +2)."""
    ev = res.region_events
    if hasattr(ev, "code"):
        code, a, b = np.asarray(ev.code), np.asarray(ev.a), np.asarray(ev.b)
    else:
        ev = np.asarray(ev)
        if len(ev) == 0:
            return 0
        a, b, code = ev[:, 1], ev[:, 2], ev[:, 3]
    m = code == 2
    return len({(int(x), int(y)) for x, y in zip(a[m], b[m], strict=True)})


def _steps(t: float, dt: float) -> float:
    """t rounded up to a whole number of steps (a prefix run covers [0, t])."""
    return math.ceil(t / dt - 1e-9) * dt


def run_cbca(X: np.ndarray, dt: float, cap: float, R=CROWD_R, law: str = "guard") -> dict:
    """The swap to completion (or the cap); the phases' wall times from the progress
    callback (wall time against the fraction of steps done)."""
    agents = agents_of(X, R, law)
    G = -X
    nominal = 2 * np.linalg.norm(X, axis=1).max() / CIRCLE_SPEED
    out: dict = {}
    for T in dict.fromkeys((min(cap, 2.0 * nominal + 100.0), cap)):
        # records 1 s apart, sparser for big runs (at most ~1e6 agent-records, ~70 MB)
        rec = max(1, int(round(max(1.0, T * len(X) / 1e6) / dt)))
        marks: list[tuple[float, float]] = [(0.0, 0.0)]
        t0 = time.perf_counter()
        res = simulate(
            agents,
            _steps(T, dt),
            dt,
            record_every=rec,
            progress=lambda f, m=marks, t0=t0: m.append((f, time.perf_counter() - t0)),
        )
        wall = time.perf_counter() - t0
        err = np.linalg.norm(res.positions[:, :, :2] - G[None], axis=2).max(axis=1)
        done = np.nonzero(err <= TOL)[0]
        if len(done):
            break
    near = np.nonzero((np.linalg.norm(res.positions[:, :, :2], axis=2) < DENSE).any(axis=1))[0]
    t_end = float(res.times[done[0]]) if len(done) else float(res.times[-1])
    out.update(
        completed=bool(len(done)),
        t_end=t_end,
        worst=float(err[done[0]] if len(done) else err[-1]),
        min_d=float(res.min_distance),
        omega_pairs=_omega_pairs(res),
        frozen=bool(not len(done) and np.linalg.norm(res.final_velocities, axis=1).max() < 0.01),
        t_in=float(res.times[near[0]]) if len(near) else None,
        t_out=float(min(res.times[near[-1]], t_end)) if len(near) else None,
    )
    n_all = int(round(t_end / dt))
    n_dense = int(round((out["t_out"] - out["t_in"]) / dt)) if len(near) else 0
    out.update(steps_dense=n_dense, steps_sparse=n_all - n_dense)
    # the wall time at simulated time t, from the progress marks (the run went on to T)
    f = np.array([m[0] for m in marks] + [1.0])
    w = np.array([m[1] for m in marks] + [wall])

    def wall_at(t: float) -> float:
        return float(np.interp(t / _steps(T, dt), f, w))

    w_end = wall_at(t_end)
    if out["t_in"] is None:
        out.update(wall=w_end, wall_sparse=w_end, wall_dense=0.0)
        return out
    w_in, w_out = wall_at(out["t_in"]), wall_at(out["t_out"])
    out.update(wall=w_end, wall_dense=w_out - w_in, wall_sparse=w_in + w_end - w_out)
    return out


def _nearest(pos: np.ndarray) -> float:
    try:
        from scipy.spatial import cKDTree

        d, _ = cKDTree(pos).query(pos, k=2)
        return float(d[:, 1].min())
    except ImportError:
        diff = pos[:, None, :] - pos[None, :, :]
        d = np.hypot(diff[..., 0], diff[..., 1]) + np.eye(len(pos)) * 1e300
        return float(d.min())


def run_rvo(X: np.ndarray, dt: float, cap: float, R: float = RVO_NEIGHBOUR_DIST) -> dict:
    """pyrvo on the same ring; every step timed and assigned to its phase."""
    import pyrvo

    N = len(X)
    G = -X
    sim = pyrvo.RVOSimulator()
    sim.set_time_step(dt)
    sim.set_agent_defaults(R, 10, 10.0, 10.0, 1.5, CIRCLE_SPEED)
    for p in X:
        sim.add_agent((float(p[0]), float(p[1])))
    pos = X.copy()
    every = max(1, int(round(0.1 / dt)))  # min distance checked every 0.1 s (untimed)
    dmin = _nearest(pos)
    wall_sparse = wall_dense = 0.0
    n_sparse = n_dense = 0
    t_in = t_out = None
    n_steps = int(round(cap / dt))
    s = 0
    completed = False
    for s in range(n_steps + 1):
        t = s * dt
        err = np.hypot(pos[:, 0] - G[:, 0], pos[:, 1] - G[:, 1]).max()
        if err <= TOL:
            completed = True
            break
        if s == n_steps:
            break
        dense = bool(((pos * pos).sum(axis=1) < DENSE * DENSE).any())
        if dense:
            t_in = t if t_in is None else t_in
            t_out = t
        t0 = time.perf_counter()
        for i in range(N):
            p = sim.get_agent_position(i)
            pos[i, 0] = p.x
            pos[i, 1] = p.y
            gx, gy = G[i, 0] - p.x, G[i, 1] - p.y
            d = math.hypot(gx, gy)
            k = CIRCLE_SPEED / d if d > CIRCLE_SPEED else 1.0
            sim.set_agent_pref_velocity(i, (k * gx, k * gy))
        sim.do_step()
        w = time.perf_counter() - t0
        if dense:
            wall_dense += w
            n_dense += 1
        else:
            wall_sparse += w
            n_sparse += 1
        if s % every == 0:
            dmin = min(dmin, _nearest(pos))
    for i in range(N):
        p = sim.get_agent_position(i)
        pos[i] = (p.x, p.y)
    dmin = min(dmin, _nearest(pos))
    vmax = max(math.hypot(v.x, v.y) for v in (sim.get_agent_velocity(i) for i in range(N)))
    return dict(
        completed=completed,
        t_end=s * dt,
        worst=float(np.hypot(*(pos - G).T).max()),
        min_d=dmin,
        omega_pairs=None,
        frozen=bool(not completed and vmax < 0.01),
        t_in=t_in,
        t_out=t_out,
        wall=wall_sparse + wall_dense,
        wall_sparse=wall_sparse,
        wall_dense=wall_dense,
        steps_sparse=n_sparse,
        steps_dense=n_dense,
    )


def _us(wall: float | None, agent_steps: float) -> str:
    return f"{wall / agent_steps * 1e6:.2f}" if wall is not None and agent_steps > 0 else "-"


def report(lib: str, N: int, dt: float, o: dict) -> str:
    end = f"{o['t_end']:.0f}" if o["completed"] else f"no ({o['t_end']:.0f})"
    if not o["completed"] and o["frozen"]:
        end = f"frozen ({o['t_end']:.0f})"
    t_dense = "-" if o["t_in"] is None else f"{o['t_in']:.0f}-{o['t_out']:.0f}"
    n_dense = N * o["steps_dense"]
    n_sparse = N * o["steps_sparse"]
    om = "-" if o["omega_pairs"] is None else str(o["omega_pairs"])
    return (
        f"{N:>6}{dt:>6}{lib:>7}{end:>14}{o['worst']:>8.2f}{o['min_d']:>8.3f}{om:>7}"
        f"{t_dense:>11}{o['wall']:>9.2f}{_us(o.get('wall_sparse'), n_sparse):>9}"
        f"{_us(o.get('wall_dense'), n_dense):>9}"
    )


HEADER = (
    f"{'N':>6}{'dt':>6}{'lib':>7}{'completed at':>14}{'worst':>8}{'min d':>8}{'Omega':>7}"
    f"{'dense s':>11}{'wall s':>9}{'us/as sp':>9}{'us/as de':>9}"
)


def swaps(Ns, dts, spacing, cap, have_rvo: bool, R: float = CROWD_R, law: str = "guard") -> None:
    print(
        f"circle swap to completion: cbca law {law!r}, R = {R:g} m, ring spacing {spacing:g} m, "
        f"arrival within {TOL} m of "
        f"every goal, dense phase = some agent within {DENSE:g} m of the centre; "
        f"cbca min distance against r = 3 m, RVO2's against 2 radii = 3 m"
    )
    print("(us/as: microseconds of wall time per agent-step in the sparse and dense phases)")
    print(HEADER)
    for dt in dts:
        for N in Ns:
            X, rad = ring(N, spacing)
            c = cap if cap is not None else cap_of(rad)
            print(report("cbca", N, dt, run_cbca(X, dt, c, R, law)), flush=True)
            if have_rvo:
                print(report("pyrvo", N, dt, run_rvo(X, dt, c, R)), flush=True)


def curve(horizon: float, repeat: int, have_rvo: bool) -> None:
    """Agent-steps per second over the first ``horizon`` s on RVO2's ring (5.03 m)."""
    dt = 0.01
    print(
        f"circle swap on RVO2's ring (5.03 m), dt = {dt} s, first {horizon:g} s (best of {repeat})"
    )
    print(f"{'N':>6}{'cbca':>14}{'pyrvo':>14}{'cbca/pyrvo':>12}{'cbca us/agent-step':>20}")
    for N in (10, 25, 50, 100, 250, 500, 1000):
        X, _ = ring(N, CIRCLE_SPACING)
        agents = agents_of(X, 15.0, "chapter")
        steps = N * int(round(horizon / dt))
        wc = float("inf")
        for _ in range(repeat):
            t0 = time.perf_counter()
            simulate(agents, horizon, dt, record_every=int(round(horizon / dt)))
            wc = min(wc, time.perf_counter() - t0)
        line = f"{N:>6}{steps / wc:>14,.0f}"
        if have_rvo:
            wr = min(run_rvo(X, dt, horizon)["wall"] for _ in range(repeat))
            line += f"{steps / wr:>14,.0f}{wr / wc:>12.2f}"
        else:
            line += f"{'-':>14}{'-':>12}"
        print(line + f"{wc / steps * 1e6:>20.3f}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--N", type=int, nargs="+", help="crowd sizes (default 10 20 50 100)")
    ap.add_argument("--dt", type=float, nargs="+", default=[0.01, 0.1])
    ap.add_argument("--full", action="store_true", help="also N = 250 and 1000")
    ap.add_argument("--spacing", type=float, default=SPACING, help="ring arc spacing (m)")
    ap.add_argument("--R", type=float, default=CROWD_R, help="cbca's detection radius (m)")
    ap.add_argument("--law", choices=tuple(LAWS), default="guard", help="cbca's combination")
    ap.add_argument("--cap", type=float, help="time cap (s); default 3 x 2 radius/speed + 150")
    ap.add_argument("--curve", action="store_true", help="the first-20-s cost curve instead")
    ap.add_argument("--horizon", type=float, default=20.0, help="--curve: simulated seconds")
    ap.add_argument("--repeat", type=int, default=3, help="--curve: best of this many")
    ap.add_argument("--quick", action="store_true", help="smoke run (CI)")
    args = ap.parse_args()
    try:
        import pyrvo  # noqa: F401

        have_rvo = True
    except ImportError:
        have_rvo = False
        print("pyrvo not installed (pip install -e '.[bench]'): cbca only")
    for law in LAWS:
        simulate(agents_of(ring(2, 40.0)[0], law=law), 0.02, 0.01)  # compile / load the cache
    # and the parallel variant of the scan loop (crowds from SCAN_PARALLEL_MIN agents on)
    simulate(agents_of(ring(SCAN_PARALLEL_MIN, SPACING)[0]), 0.02, 0.01)
    if args.quick:
        swaps([10], [0.1], args.spacing, 10.0, have_rvo, args.R, args.law)
        print("(quick mode: smoke run, not a measurement; no swap completes in 10 s)")
        return
    if args.curve:
        curve(args.horizon, max(1, args.repeat), have_rvo)
        return
    Ns = args.N or ([10, 20, 50, 100, 250, 1000] if args.full else [10, 20, 50, 100])
    swaps(Ns, args.dt, args.spacing, args.cap, have_rvo, args.R, args.law)


if __name__ == "__main__":
    main()
