"""Start-up of the command line, each command in a fresh process (median of 5):
`cbca --help`, `cbca validate` and `cbca run --no-record` of the 4.6.1 scenario, warm and
(without --quick) cold (an empty numba cache), with the simulation's own time beside them and
where a warm run's time goes (imports, numba's cache loads, counts of overloads loaded).

    python benchmarks/bench_cli.py            # the figures (the cold run compiles: ~20 s)
    python benchmarks/bench_cli.py --quick    # smoke run (CI): warm runs, one repetition
    python benchmarks/bench_cli.py --against ../old   # also: that checkout's warm and cold run
    python benchmarks/bench_cli.py --against ../old --cold-run all  # cold: every scenario

``--against PATH`` runs another checkout of cbca too (on PYTHONPATH), in turns with this
tree's: the warm run 10 times each, and the cold first run ``--cold N`` times each (default
2; each with an empty numba cache of its own); it prints the ratios of the medians: the
machine's speed swings by a quarter over a day, the ratio much less. ``--cold-run all``
makes the cold run the README's main job without recordings (``cbca run scenarios/*.toml
--no-record``), which compiles both step loops and the behaviours' kernels, instead of the
4.6.1 scenario.

On a loaded machine trust the shares of the breakdown (and the counts) more than wall times.

Warm means every cache a normal install fills: numba's and Python's bytecode (``__pycache__``).
The commands run without PYTHONDONTWRITEBYTECODE (which some shells and containers set:
with it, every start compiles cbca's ~60 modules from source again, ~0.1 s).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "paper-4.6.1-noncooperative.toml"

#: Run in a fresh interpreter: where a warm `cbca run` spends its time, step by step.
BREAKDOWN = r"""
import json, sys, time
t0 = time.perf_counter()
laps = {}
def lap(name, t=[t0]):
    now = time.perf_counter(); laps[name] = now - t[0]; t[0] = now
import typer, cbca.cli; lap("typer + cbca.cli")
cbca.cli.lean_numba_import()  # as the cbca command does
import numba; lap("import numba (the command's way)")
import cbca.core._jit; lap("import cbca.core._jit")
from numba.core import caching
loads = []
orig = caching.Cache.load_overload
def timed(self, sig, ctx):
    t = time.perf_counter(); r = orig(self, sig, ctx)
    loads.append((self._name.split(" at ")[0].removeprefix("<function "), time.perf_counter() - t))
    return r
caching.Cache.load_overload = timed
from cbca.scenario import load; lap("import cbca.scenario (cbca.api)")
scn = load(sys.argv[1]); lap("validate the file")
from cbca import run as runner, output; lap("import cbca.run, cbca.output")
from cbca.api import simulate
res = simulate(scn.agents, scn.duration, scn.dt, record_every=10); lap("first simulate (loads the core)")
t = time.perf_counter(); simulate(scn.agents, scn.duration, scn.dt, record_every=10)
sim = time.perf_counter() - t
runner.evaluate(scn, res); lap("second simulate + checks")
print(json.dumps({"laps": laps, "loads": loads, "sim": sim}))
"""


#: The floor of any warm start that runs numba code: import numba and load one trivial
#: cache=True function from numba's cache. Run from a scratch folder, which holds it;
#: argv[1] "light": numba imported as the cbca command imports it (cbca.cli, so typer too)
#: and the function loaded the way cbca loads its own (cbca.core._jit.light_load).
FLOOR = r"""
import sys
if sys.argv[1:] == ["light"]:
    import cbca.cli
    cbca.cli.lean_numba_import()
import numba
if sys.argv[1:] == ["light"]:
    from cbca.core._jit import light_load
else:
    light_load = lambda f: f
@numba.njit("f8(f8)", cache=True)
@light_load
def f(x):
    return x + 1.0
f(1.0)
"""


def cbca() -> list[str]:
    exe = shutil.which("cbca", path=str(Path(sys.executable).parent)) or shutil.which("cbca")
    return [exe] if exe else [sys.executable, "-m", "cbca.cli"]


def wall(cmd, env, repeat=5, ok=(0,), cwd=ROOT):
    """Median wall time and median CPU time (user + system) of `repeat` fresh processes. On a
    loaded machine the CPU time is the steadier figure."""
    times, cpus = [], []
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.perf_counter()
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=cwd)
        times.append(time.perf_counter() - t)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        if p.returncode not in ok:
            raise SystemExit(f"{' '.join(cmd)} exited {p.returncode}: {p.stderr[-2000:]}")
    return statistics.median(times), statistics.median(cpus)


def simulation_time(repeat=5) -> float:
    """The 4.6.1 simulation alone, in this (warm) process: median of `repeat`."""
    from cbca.api import simulate
    from cbca.scenario import load

    scn = load(SCENARIO)
    simulate(scn.agents, scn.duration, scn.dt, record_every=10)
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        simulate(scn.agents, scn.duration, scn.dt, record_every=10)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def warm_in_turns(there: Path, env, k):
    """The warm 4.6.1 run of this tree and of the checkout ``there``, ``k`` times each in
    turns, both as ``python -m cbca.cli`` with their folder on PYTHONPATH (each its own
    numba cache, in its tree): (wall, cpu) medians of each."""
    turns = []
    for root in (ROOT, there):
        cmd = [sys.executable, "-m", "cbca.cli", "run", str(root / SCENARIO.relative_to(ROOT))]
        turns.append((cmd + ["--no-record"], dict(env, PYTHONPATH=str(root)), root))
    for cmd, e, cwd in turns:
        wall(cmd, e, 1, cwd=cwd)  # fill the caches
    times = ([], [])
    for i in range(k):
        for j in (0, 1) if i % 2 == 0 else (1, 0):
            cmd, e, cwd = turns[j]
            times[j].append(wall(cmd, e, 1, cwd=cwd))
    return tuple(
        (statistics.median(t for t, _ in ts), statistics.median(c for _, c in ts)) for ts in times
    )


def breakdown(env) -> dict:
    p = subprocess.run(
        [sys.executable, "-c", BREAKDOWN, str(SCENARIO)],
        env=env,
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=True,
    )
    return json.loads(p.stdout.splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true")
    ap.add_argument(
        "--against", metavar="PATH", help="also the warm and cold runs of this checkout"
    )
    ap.add_argument("--cold", type=int, default=0, metavar="N", help="cold runs of each")
    ap.add_argument(
        "--cold-run",
        choices=("4.6.1", "all"),
        default="4.6.1",
        help="what the cold run runs: the 4.6.1 scenario, or every shipped scenario",
    )
    args = ap.parse_args()
    n = 1 if args.quick else 5
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    run = cbca() + ["run", str(SCENARIO), "--no-record"]
    validate = cbca() + ["validate", str(SCENARIO)]
    for cmd in (run, validate, cbca() + ["--help"]):
        wall(cmd, env, 1)  # fill numba's cache and the bytecode caches
    sim = simulation_time(n)
    rows = [
        ("cbca --help", *wall(cbca() + ["--help"], env, n), "<= 0.3 s"),
        ("cbca validate 4.6.1", *wall(validate, env, n), "<= 0.4 s"),
        ("cbca run 4.6.1 --no-record, warm cache", *wall(run, env, n), "<= 0.6 s"),
        ("  of which the simulation", sim, sim, "reported"),
    ]
    warm_ratio = None
    if args.against:
        mine, theirs = warm_in_turns(Path(args.against).resolve(), env, 2 * n)
        rows.append(("  in turns: this tree (python -m cbca.cli)", *mine, "reported"))
        rows.append((f"  in turns: {args.against}", *theirs, "baseline"))
        warm_ratio = mine[0] / theirs[0]
    with tempfile.TemporaryDirectory() as d:
        script = Path(d) / "floor.py"
        script.write_text(FLOOR)
        floor_env = dict(env, NUMBA_CACHE_DIR=str(Path(d) / "cache"))
        for how, label in (
            ("numba", "floor: numba + 1 cached fn, numba's load"),
            ("light", "floor: typer, lean numba, 1 fn, cbca's load"),
        ):
            cmd = [sys.executable, str(script), how]
            wall(cmd, floor_env, 1)  # fill the cache
            rows.append((label, *wall(cmd, floor_env, n), "reported"))
    ratio = None
    if not args.quick:
        k = args.cold or (2 if args.against else 1)
        files = [str(SCENARIO)]
        if args.cold_run == "all":
            files = sorted(str(p) for p in (ROOT / "scenarios").glob("*.toml"))
        cold_run = cbca() + ["run", *files, "--no-record"]
        mine, theirs = [], []
        for i in range(k):
            turn = [(mine, cold_run, env, ROOT)]
            if args.against:
                there = Path(args.against).resolve()  # (its folder first on sys.path too)
                other = dict(env, PYTHONPATH=str(there))
                other_run = [sys.executable, "-m", "cbca.cli", "run", *files, "--no-record"]
                turn.append((theirs, other_run, other, there))
            for out, cmd, e, cwd in turn if i % 2 == 0 else turn[::-1]:
                with tempfile.TemporaryDirectory() as d:
                    out.append(wall(cmd, dict(e, NUMBA_CACHE_DIR=d), 1, cwd=cwd))
        med = lambda xs, j: statistics.median(x[j] for x in xs)  # noqa: E731
        what, target = ("4.6.1", "<= 20 s") if args.cold_run == "4.6.1" else ("all", "reported")
        rows.append(
            (f"cbca run {what} --no-record, cold cache ({k}x)", med(mine, 0), med(mine, 1),
             target)
        )  # fmt: skip
        if theirs:
            rows.append((f"  the same, {args.against}", med(theirs, 0), med(theirs, 1), "baseline"))
            ratio = med(mine, 0) / med(theirs, 0)
    print(f"{'':<44}{'wall':>8}    {'cpu':>8}")
    for name, t, cpu, target in rows:
        print(f"{name:<44}{t:8.3f} s  {cpu:8.3f} s   target {target}")
    if warm_ratio is not None:
        print(f"warm run, this tree / {args.against}: {warm_ratio:.3f} (medians, in turns)")
    if ratio is not None:
        print(f"cold run, this tree / {args.against}: {ratio:.3f} (medians, in turns)")
    b = breakdown(env)
    print("\nwhere a warm `cbca run` goes (one fresh process):")
    for name, t in b["laps"].items():
        print(f"  {name:<40}{t:8.3f} s")
    loads = b["loads"]
    if loads:
        first, rest = loads[0], loads[1:]
        print(
            f"  numba cache loads: {len(loads)} overloads; the first ({first[0]}) "
            f"{first[1]:.3f} s (numba sets up its CPU target and NRT then), the other "
            f"{len(rest)} {sum(t for _, t in rest):.3f} s"
        )
        print("    " + ", ".join(name for name, _ in loads))
    if args.quick:
        print("(quick mode: smoke run, not a measurement)")


if __name__ == "__main__":
    main()
