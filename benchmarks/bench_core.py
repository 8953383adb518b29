"""Pair-steps per second of the numba core on the chapter's 4.6.1 example, against the slow
pure-Python/NumPy reference (tests/naive.py) stepping the same law, measured in one run.

A pair-step is one integration step of a two-agent run. The core runs the whole 150 s
(150,000 steps at dt = 1e-3 s); the reference runs a shorter stretch of the same example,
and both rates are per step. JIT compilation (or loading from the cache) is done before
timing.

    python benchmarks/bench_core.py           # the figures
    python benchmarks/bench_core.py --quick   # smoke run (CI), no claims
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from naive import naive_simulate  # noqa: E402

from cbca.api import simulate  # noqa: E402
from cbca.api.examples import DURATION_461, example_461  # noqa: E402

DT = 1e-3


def best_of(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="short smoke run for CI")
    ap.add_argument("--sampling", default="chapter", choices=["chapter", "corrected"])
    args = ap.parse_args()
    core_T = 5.0 if args.quick else DURATION_461
    naive_T = 0.5 if args.quick else 5.0
    repeat = 1 if args.quick else 3

    simulate(example_461(args.sampling), 0.1, DT)  # compile / load the cache
    t_core = best_of(
        lambda: simulate(example_461(args.sampling), core_T, DT, record_every=10), repeat
    )
    t_naive = best_of(lambda: naive_simulate(example_461(args.sampling), naive_T, DT), 1)
    core_rate = core_T / DT / t_core
    naive_rate = naive_T / DT / t_naive
    print(
        f"machine: {platform.machine()}, {platform.python_implementation()} "
        f"{platform.python_version()}, {platform.system()}"
    )
    print(f"{'implementation':<34}{'steps':>10}{'wall (s)':>11}{'pair-steps/s':>15}")
    print(f"{'cbca core (numba, API)':<34}{int(core_T / DT):>10}{t_core:>11.3f}{core_rate:>15,.0f}")
    print(
        f"{'naive reference (Python+NumPy)':<34}{int(naive_T / DT):>10}{t_naive:>11.3f}{naive_rate:>15,.0f}"
    )
    print(
        f"ratio core/naive: {core_rate / naive_rate:,.0f}x"
        + ("  (quick mode: not a figure)" if args.quick else "")
    )


if __name__ == "__main__":
    main()
