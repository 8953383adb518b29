"""Many agents: the antipodal circle swap (RVO2's Circle example), cbca against RVO2/ORCA.

RVO2 runs through `pyrvo` (the `bench` extra: `pip install -e ".[bench]"`) with its Circle
example's agent settings (neighbour distance 15 m, 10 neighbours, time horizons 10 s,
radius 1.5 m, max speed 2 m/s), its preferred velocity set towards the goal every step, as
its example does; cbca runs `cbca.api.examples.circle_swap(N)`: every agent cooperative
with the chapter's full law (4.3)-(4.9), (4.24), corrected sampling, R = 15 m, r = 3 m.
Both at dt = 0.01 s, on the same ring: spacing 5.03 m (RVO2's 250 agents on radius 200 m),
so the radius grows with N. A single cbca run uses one core; pyrvo uses what its build
uses.

Prints agent-steps per second over the first `--horizon` seconds for N = 10 ... 1000 (the
cost curve), and the wall time of the whole swap at N = 100, 250, 1000 (`--full`).

    python benchmarks/bench_crowd.py               # the curve
    python benchmarks/bench_crowd.py --full        # also the whole swaps (minutes)
    python benchmarks/bench_crowd.py --quick       # smoke run (CI)
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from cbca.api import simulate
from cbca.api.examples import CIRCLE_SPEED, circle_radius, circle_swap

DT = 0.01


def run_cbca(N: int, duration: float):
    agents = circle_swap(N)
    t = time.perf_counter()
    res = simulate(agents, duration, DT, record_every=int(round(duration / DT)))
    wall = time.perf_counter() - t
    goals = -np.array([a.position for a in agents])
    arrived = np.linalg.norm(res.final_positions - goals, axis=1)
    return wall, res.min_distance, float(arrived.max())


def run_rvo(N: int, duration: float):
    import pyrvo

    sim = pyrvo.RVOSimulator()
    sim.set_time_step(DT)
    sim.set_agent_defaults(15.0, 10, 10.0, 10.0, 1.5, 2.0)
    rad = circle_radius(N)
    goals = []
    for k in range(N):
        a = 2 * math.pi * k / N
        p = (rad * math.cos(a), rad * math.sin(a))
        sim.add_agent(p)
        goals.append((-p[0], -p[1]))
    goals = np.array(goals)
    steps = int(round(duration / DT))
    dmin = float("inf")
    t = time.perf_counter()
    for _ in range(steps):
        for i in range(N):
            p = sim.get_agent_position(i)
            gx, gy = goals[i, 0] - p.x, goals[i, 1] - p.y
            d = math.hypot(gx, gy)
            v = (gx / d, gy / d) if d > 1.0 else (gx, gy)
            sim.set_agent_pref_velocity(i, v)
        sim.do_step()
    wall = time.perf_counter() - t
    pos = np.array([[sim.get_agent_position(i).x, sim.get_agent_position(i).y] for i in range(N)])
    diff = pos[:, None, :] - pos[None, :, :]
    d = np.linalg.norm(diff, axis=2) + np.eye(N) * 1e9
    dmin = float(d.min())
    return wall, dmin, float(np.linalg.norm(pos - goals, axis=1).max())


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--horizon", type=float, default=20.0, help="simulated seconds per point of the curve"
    )
    ap.add_argument("--full", action="store_true", help="also run the whole swaps")
    ap.add_argument(
        "--repeat", type=int, default=3, help="best of this many runs per point (noisy machines)"
    )
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    Ns = [10, 25] if args.quick else [10, 25, 50, 100, 250, 500, 1000]
    horizon = 1.0 if args.quick else args.horizon
    try:
        import pyrvo  # noqa: F401

        have_rvo = True
    except ImportError:
        have_rvo = False
        print("pyrvo not installed (pip install -e '.[bench]'): cbca only")
    run_cbca(2, 0.02)  # compile / load the cache
    print(
        f"circle swap, dt = {DT} s, first {horizon:g} s; agent-steps per second "
        f"(best of {1 if args.quick else max(1, args.repeat)}; one cbca run uses one core)"
    )
    print(f"{'N':>6}{'cbca':>14}{'pyrvo':>14}{'cbca/pyrvo':>12}{'cbca us/agent-step':>20}")
    repeat = 1 if args.quick else max(1, args.repeat)
    for N in Ns:
        steps = N * int(round(horizon / DT))
        wc = min(run_cbca(N, horizon)[0] for _ in range(repeat))
        line = f"{N:>6}{steps / wc:>14,.0f}"
        if have_rvo:
            wr = min(run_rvo(N, horizon)[0] for _ in range(repeat))
            line += f"{steps / wr:>14,.0f}{wr / wc:>12.2f}"
        else:
            line += f"{'-':>14}{'-':>12}"
        print(line + f"{wc / steps * 1e6:>20.3f}")
    if args.full and not args.quick:
        print("\nwhole swap (1.25 x 2 radius / speed of simulated time)")
        print(
            f"{'N':>6}{'sim s':>8}{'cbca wall':>11}{'min d':>8}{'worst end':>10}"
            f"{'pyrvo wall':>12}{'min d':>8}{'worst end':>10}"
        )
        for N in (100, 250, 1000):
            T = round(1.25 * 2 * circle_radius(N) / CIRCLE_SPEED)
            wc, dc, ec = run_cbca(N, T)
            line = f"{N:>6}{T:>8.0f}{wc:>11.2f}{dc:>8.2f}{ec:>10.2f}"
            if have_rvo:
                wr, dr, er = run_rvo(N, T)
                line += f"{wr:>12.2f}{dr:>8.2f}{er:>10.2f}"
            print(line)
    if args.quick:
        print("(quick mode: smoke run, not a measurement)")


if __name__ == "__main__":
    main()
