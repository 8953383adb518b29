"""The layers above the numba core at crowd sizes: loading a scenario file, the guarantee's
warnings, the checks and the report entry, the terminal text, the JSON report and JUnit XML,
and the Rerun recording, for `cbca.api.examples.circle_swap(N)` written as a scenario file.

The run is short (``--duration``, default 2 s at dt = 0.05), so that the core's share is
small; ``--packed`` halves the ring (neighbours 2.5 m apart, inside r = 3 m), so that every
neighbouring pair starts inside Omega and the failure reports are exercised at size.

    python benchmarks/bench_reports.py                    # N = 100, 250, 1000
    python benchmarks/bench_reports.py --N 1000 --packed  # the failure text at N = 1000
    python benchmarks/bench_reports.py --no-record        # without the recording
    python benchmarks/bench_reports.py --cli              # also `cbca run` in a subprocess:
                                                          # wall time, stdout/stderr bytes
    python benchmarks/bench_reports.py --quick            # smoke run (CI): N = 20

Figures: seconds per layer (the core's apart); with ``--memory`` (slower: tracemalloc) the
peaks of Python's allocations (numpy included) while loading and after the core.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tracemalloc
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def crowd_raw(N: int, duration: float, dt: float, packed: bool = False) -> dict:
    """`circle_swap(N)` as a scenario table (every agent cooperative, the summed law)."""
    from cbca.api.examples import circle_swap

    agents = circle_swap(N)
    scale = 0.65 if packed else 1.0
    s = agents[0].strategy
    strategy = {
        k: getattr(s, k)
        for k in ("mu", "eta_x", "R", "T0", "rho", "eta_y", "kappa_g", "mu_g", "sampling")
    }
    strategy |= {"design": "given", "r": s.r, "theta": s.theta}
    rows = []
    for a in agents:
        p = [scale * v for v in a.position]
        rows.append(
            {
                "name": a.name,
                "position": p,
                "behaviour": "cooperative",
                "desired": {"type": "set_point", "position": [-v for v in p]},
                "strategy": strategy,
            }
        )
    return {
        "schema": 1,
        "name": f"circle-swap-{N}" + ("-packed" if packed else ""),
        "description": f"cbca.api.examples.circle_swap({N}), {duration:g} s",
        "duration": duration,
        "dt": dt,
        "seed": 0,
        "dim": 2,
        "expect": "pass",
        "deadlock": {"enabled": True, "epsilon": s.epsilon, "sigma": s.sigma},
        "checks": {"omega": True},
        "agents": rows,
    }


def write_crowd(folder: Path, N: int, duration: float, dt: float, packed: bool = False) -> Path:
    from cbca.scenario.write import dump

    raw = crowd_raw(N, duration, dt, packed)
    path = folder / f"{raw['name']}.toml"
    dump(raw, path)
    return path


class Laps:
    def __init__(self) -> None:
        self.t = time.perf_counter()
        self.laps: dict[str, float] = {}

    def __call__(self, name: str) -> None:
        now = time.perf_counter()
        self.laps[name] = self.laps.get(name, 0.0) + now - self.t
        self.t = now


def layers(path: Path, record: bool, out_dir: Path, memory: bool = False) -> dict:
    """Each layer of `cbca run FILE --report --junit` in this process, timed (with
    ``memory``, under tracemalloc: the peaks of Python's allocations, slower)."""
    from cbca import output
    from cbca.api import simulate
    from cbca.run import Outcome, RunOptions, _record_every, evaluate, junit_xml, report_json
    from cbca.scenario import load

    if memory:
        tracemalloc.start()
    lap = Laps()
    scn = load(str(path))
    lap("load + validate + warnings")
    peak_load = tracemalloc.get_traced_memory()[1] if memory else 0
    tracemalloc.stop()
    lap.t = time.perf_counter()
    every = _record_every(scn, RunOptions(record=record))
    res = simulate(scn.agents, scn.duration, scn.dt, record_every=every)
    lap("core (simulate)")
    if memory:
        tracemalloc.start()
    checks, met, report = evaluate(scn, res)
    lap("checks + report entry")
    o = Outcome(file=str(path), status="ran", name=scn.name, expected=scn.expect)
    o.warnings, o.passed, o.report = list(scn.warnings), met, report
    buf = io.StringIO()
    with redirect_stdout(buf), redirect_stderr(buf):
        con = output.console()
        output.emit(con, output.table(output.summary_rows([o], wide=False)))
        output.print_explanations(con, [o])
    text = buf.getvalue()
    lap("terminal text")
    plugin_text = output.explanation_text(o)
    lap("pytest plugin text")
    rep = report_json([o])
    js = json.dumps(rep)
    lap("JSON report")
    xml = junit_xml([o])
    lap("JUnit XML")
    rec_bytes = 0
    if record:
        from cbca.record import RunInfo, make_recorder

        rec = make_recorder(str(out_dir), spawn=False, connect=None, enabled=True)
        info = RunInfo(
            name=scn.name,
            description=scn.description,
            stem=path.stem,
            dim=scn.dim,
            agents=scn.agents,
            summary=report,
        )
        p = rec.record(info, res)
        lap("recording (.rrd)")
        rec_bytes = os.path.getsize(p) if p else 0
    peak = tracemalloc.get_traced_memory()[1] if memory else 0
    tracemalloc.stop()
    longest = max((len(x) for x in (text + plugin_text).splitlines()), default=0)
    return {
        "laps": lap.laps,
        "terminal_bytes": len(text),
        "plugin_bytes": len(plugin_text),
        "longest_line": longest,
        "json_bytes": len(js),
        "junit_bytes": len(xml),
        "rrd_bytes": rec_bytes,
        "pairs_in_report": len(report["pairs"]),
        "peak_mb_load": peak_load / 1e6,
        "peak_mb_after_core": peak / 1e6,
    }


def cli(path: Path, folder: Path, record: bool) -> dict:
    exe = shutil.which("cbca", path=str(Path(sys.executable).parent)) or "cbca"
    cmd = [exe, "run", str(path), "--report", str(folder / "r.json")]
    cmd += ["--junit", str(folder / "r.xml")]
    cmd += ["--out", str(folder / "rec")] if record else ["--no-record"]
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, cwd=ROOT)
    wall = time.perf_counter() - t
    t = time.perf_counter()
    v = subprocess.run([exe, "validate", str(path)], capture_output=True, cwd=ROOT)
    return {
        "cli_wall": wall,
        "rc": p.returncode,
        "stdout_bytes": len(p.stdout),
        "stderr_bytes": len(p.stderr),
        "validate_wall": time.perf_counter() - t,
        "validate_bytes": len(v.stdout) + len(v.stderr),
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--N", type=int, nargs="*", default=[100, 250, 1000])
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--dt", type=float, default=0.05)
    ap.add_argument("--packed", action="store_true")
    ap.add_argument("--no-record", action="store_true")
    ap.add_argument("--cli", action="store_true")
    ap.add_argument("--memory", action="store_true", help="peaks of Python's allocations")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    Ns = [20] if args.quick else args.N
    from cbca.api import simulate
    from cbca.api.examples import circle_swap

    simulate(circle_swap(3), 0.1, 0.05)  # load the core
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for N in Ns:
            path = write_crowd(folder, N, args.duration, args.dt, args.packed)
            r = layers(path, not args.no_record, folder / "rec", args.memory)
            if args.cli:
                r |= cli(path, folder, not args.no_record)
            above = sum(v for k, v in r["laps"].items() if not k.startswith("core"))
            r["above_core"] = above
            rows[N] = r
            laps = "  ".join(f"{k} {v:.2f}" for k, v in r["laps"].items())
            print(f"N = {N}: above the core {above:.2f} s ({laps})")
            info = {k: v for k, v in r.items() if k not in ("laps", "above_core")}
            print(
                "   ",
                ", ".join(
                    f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in info.items()
                ),
            )
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    if not all(math.isfinite(r["above_core"]) for r in rows.values()):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
