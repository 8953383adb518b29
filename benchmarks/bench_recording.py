"""Cost of recording a run against the cost of simulating it, measured in the same process.

Example 4.6.1 (150 s, dt = 1e-3, 150 000 steps) is run once to warm up (numba compile or
cache load, the rerun import, the first file written), then simulated and recorded
``--repeat`` times at the default record rate (100 Hz of simulated time: every 10th step).
The figure is the ratio recording time / simulation time (target <= 1), each the best of
the repeats, because these machines are noisy.

    python benchmarks/bench_recording.py            # the full measurement
    python benchmarks/bench_recording.py --quick    # smoke run: 10 s, no timing claim
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from cbca.api import simulate
from cbca.api.examples import DURATION_461, example_461
from cbca.record import DEFAULT_RECORD_RATE, RunInfo, make_recorder

DT = 1e-3


def _run(duration: float, out: Path, stem: str) -> tuple[float, float, Path, int]:
    agents = example_461("chapter")
    every = max(1, round(1.0 / (DEFAULT_RECORD_RATE * DT)))
    t0 = time.perf_counter()
    result = simulate(agents, duration, DT, record_every=every)
    t1 = time.perf_counter()
    info = RunInfo("Example 4.6.1 (benchmark)", stem, 2, agents)
    path = make_recorder(out).record(info, result)
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, path, len(result.times)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke run: 10 s, no timing claim")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs after the warm-up")
    args = ap.parse_args(argv)
    duration = 10.0 if args.quick else DURATION_461
    repeat = 1 if args.quick else max(1, args.repeat)

    with tempfile.TemporaryDirectory(prefix="cbca-bench-") as tmp:
        out = Path(tmp)
        _run(duration, out, "warmup")
        sims, recs = [], []
        for k in range(repeat):
            sim, rec, path, rows = _run(duration, out, f"run{k}")
            sims.append(sim)
            recs.append(rec)
        size = path.stat().st_size

    steps = round(duration / DT)
    sim, rec = min(sims), min(recs)
    print(
        f"Example 4.6.1, {duration:g} s, dt = {DT:g} s ({steps} steps), recorded at "
        f"{DEFAULT_RECORD_RATE:g} Hz ({rows} rows), best of {repeat}"
    )
    print()
    print(f"| {'what':<22} | {'time (s)':>9} |")
    print(f"|{'-' * 24}|{'-' * 11}|")
    print(f"| {'simulation':<22} | {sim:9.3f} |")
    print(f"| {'recording':<22} | {rec:9.3f} |")
    print(f"| {'recording/simulation':<22} | {rec / sim:9.3f} |")
    print()
    print(f"file: {size / 1e6:.2f} MB")
    if args.quick:
        print("(--quick: smoke run, no timing claim)")
        return 0
    ok = rec / sim <= 1.0
    print("target recording/simulation <= 1:", "met" if ok else "NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
