"""A batch of 1000 runs of 4.6.1 (150 s, dt = 1e-3 s) with randomised initial positions,
on 1 and on 2 cores (numba threads), in one run: wall times, speed-up, the per-core rate
against a single run's rate, and the peak resident memory.

The obstacle's initial position is drawn uniformly in a 10 m x 10 m box around (-10, 0),
the vehicle's in a 2 m box around (10, 0) (numpy default_rng(seed)). Each run keeps only
what a report needs (cbca.api.simulate_batch).

Both sides take the best of several tries, because these machines are noisy: the single-run
rate is that of 20 of the batch's initial positions, each run alone on one thread (best of 3
per position; their dynamics differ, so one position's best would flatter the baseline), and
each batch is timed ``--repeat`` times, 1 and 2 threads in turns.

    python benchmarks/bench_batch.py            # 1000 runs (a few minutes)
    python benchmarks/bench_batch.py --runs 200
    python benchmarks/bench_batch.py --quick    # smoke run (CI), no claims
"""

from __future__ import annotations

import argparse
import os
import resource
import time

import numba
import numpy as np

from cbca.api import simulate, simulate_batch
from cbca.api.examples import DURATION_461, example_461

DT = 1e-3


def positions(runs: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pos = np.zeros((runs, 2, 2))
    pos[:, 0] = np.array([10.0, 0.0]) + rng.uniform(-1.0, 1.0, size=(runs, 2))
    pos[:, 1] = np.array([-10.0, 0.0]) + rng.uniform(-5.0, 5.0, size=(runs, 2))
    return pos


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--quick", action="store_true", help="smoke run for CI")
    ap.add_argument("--repeat", type=int, default=3, help="timings of each batch (best of)")
    args = ap.parse_args()
    runs = 4 if args.quick else args.runs
    T = 2.0 if args.quick else DURATION_461
    agents = example_461("chapter")
    pos = positions(runs, args.seed)
    simulate_batch(agents, pos[:2], duration=0.01, dt=DT)  # compile / load the cache

    # a single run's rate through the same kernel: one thread, one run at a time, over a
    # sample of the batch's positions (best of 3 each)
    numba.set_num_threads(1)
    sample = 1 if args.quick else min(20, runs)
    single_total = 0.0
    for k in range(sample):
        best = float("inf")
        for _ in range(1 if args.quick else 3):
            t = time.perf_counter()
            simulate_batch(agents, pos[k : k + 1], duration=T, dt=DT)
            best = min(best, time.perf_counter() - t)
        single_total += best
    single = single_total / sample
    walls = {}
    results = {}
    for _ in range(1 if args.quick else args.repeat):
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(threads)
            t = time.perf_counter()
            results[threads] = simulate_batch(agents, pos, duration=T, dt=DT)
            walls[threads] = min(walls.get(threads, float("inf")), time.perf_counter() - t)
    same = all(np.array_equal(results[1].min_distance, r.min_distance) for r in results.values())
    steps = runs * int(round(T / DT))
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"cores: {os.cpu_count()}, runs: {runs} x {T:g} s of 4.6.1 at dt = {DT:g} s")
    print(
        f"single run (mean of {sample} positions, each alone): {single:.3f} s "
        f"({int(T / DT) / single:,.0f} pair-steps/s)"
    )
    for k, w in walls.items():
        per_core = steps / w / k
        print(
            f"{k} core(s): wall {w:7.2f} s, {steps / w:12,.0f} pair-steps/s, per core "
            f"{per_core / (int(T / DT) / single):.0%} of the single-run rate"
        )
    if 2 in walls:
        print(f"speed-up 2 cores / 1 core: {walls[1] / walls[2]:.2f}x (target >= 1.8x)")
    print(f"same numbers on 1 and 2 cores: {same}")
    print(
        f"entries into Omega: {int(results[1].entered_omega.sum())} of {runs} runs; closest "
        f"approach {results[1].min_distance.min():.4f} m"
    )
    print(f"peak resident memory: {rss:.0f} MiB")
    # a full report of one run, for comparison of the per-run Python cost
    t = time.perf_counter()
    simulate(agents, T, DT, record_every=1000)
    print(f"one full simulate() with its report: {time.perf_counter() - t:.3f} s")
    if args.quick:
        print("(quick mode: smoke run, not a measurement)")


if __name__ == "__main__":
    main()
