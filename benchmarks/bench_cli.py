"""Wall time of the command line: `cbca --help`, and `cbca run` of the 4.6.1 scenario with
`--no-record`, cold (empty numba cache) and warm, each in a fresh process.

    python benchmarks/bench_cli.py            # the figures (the cold run compiles: ~1 min)
    python benchmarks/bench_cli.py --quick    # smoke run (CI): warm runs only
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "paper-4.6.1-noncooperative.toml"


def cbca() -> list[str]:
    exe = shutil.which("cbca", path=str(Path(sys.executable).parent)) or shutil.which("cbca")
    return [exe] if exe else [sys.executable, "-m", "cbca.cli"]


def wall(cmd, env, repeat=1):
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=ROOT)
        best = min(best, time.perf_counter() - t)
        if p.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)} exited {p.returncode}: {p.stderr[-2000:]}")
    return best


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    env = dict(os.environ)
    rows = [("cbca --help", wall(cbca() + ["--help"], env, 5), "<= 0.3 s")]
    run = cbca() + ["run", str(SCENARIO), "--no-record"]
    if not args.quick:
        with tempfile.TemporaryDirectory() as d:
            cold_env = dict(env, NUMBA_CACHE_DIR=d)
            rows.append(("cbca run 4.6.1 --no-record, cold cache", wall(run, cold_env), "reported"))
            rows.append(
                ("cbca run 4.6.1 --no-record, warm cache", wall(run, cold_env, 3), "<= 1.5 s")
            )
    else:
        wall(run, env)  # fill the cache
        rows.append(("cbca run 4.6.1 --no-record, warm cache", wall(run, env), "<= 1.5 s"))
    for name, t, target in rows:
        print(f"{name:<44}{t:8.3f} s   target {target}")
    if args.quick:
        print("(quick mode: smoke run, not a measurement)")


if __name__ == "__main__":
    main()
