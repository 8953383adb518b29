"""The cold compile shared with a helper process (cbca.core.precompile, cbca.run.warm): the
declared signatures are the ones a run uses, a shared compile gives the same numbers, and a
helper that fails or outlives an interrupt changes nothing."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from cbca.run import warm

ROOT = Path(__file__).resolve().parent.parent


def _fresh(code: str, tmp_path, **env) -> dict:
    """``code`` in a fresh process with an empty numba cache; its last line, as JSON."""
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), **env},
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


_RUNS = """
from cbca.api import simulate
from cbca.api.examples import circle_swap, example_461
res = simulate(example_461("corrected"), 20.0, 0.001)
crowd = simulate(circle_swap(70, observation="scan", combine="guard"), 0.5, 0.05)  # (a grid)
out = {"d": repr(res.closest_pair.min_distance), "d_scan": repr(crowd.closest_pair.min_distance)}
"""

_ONE_PROCESS = (
    """
import json, sys
from numba.core import types
from numba.core.dispatcher import Dispatcher
from cbca.core import precompile
"""
    + _RUNS
    + """
for loop, (fn, args, plan) in precompile.LOOPS.items():
    out[loop] = fn.signatures == [args]
    out[loop + " plan"] = {f.__name__: f.signatures == [a] for f, a in plan}

def literal_twin(sigs):  # two signatures the same but for a literal and its type
    return any(
        a != b and len(a) == len(b)
        and all(x == y or types.unliteral(x) == y for x, y in zip(a, b))
        for a in sigs for b in sigs
    )

out["twice"] = sorted(
    f"{name}.{fn.__name__}"
    for name, mod in list(sys.modules.items()) if name.startswith("cbca.core.")
    for fn in vars(mod).values()
    if isinstance(fn, Dispatcher) and literal_twin(fn.signatures)
)
print(json.dumps(out))
"""
)

_SHARED = (
    """
import json
from numba.core import event
from cbca.run import warm
started = []
start = warm._start_helper
warm._start_helper = lambda code: started.append(start(code)) or started[-1]
here, compiled = [], []  # compiled in this process: during the warm-up, after it
class Count(event.Listener):
    def on_start(self, ev): (compiled if warm._WARM else here).append(ev.data["dispatcher"])
    def on_end(self, ev): pass
event.register("numba:compile", Count())
assert warm.helper_wanted(("pair", "scan"))
warm.warm_up(("pair", "scan"))
"""
    + _RUNS
    + """
out.update(helper=started[0].returncode, compiled_after=len(compiled),
           cold_after=warm.cache_cold(("pair", "scan")),
           here=sorted({d.py_func.__name__ for d in here}))
print(json.dumps(out))
"""
)


def test_declared_signatures_and_a_shared_compile(tmp_path):
    """Compiled in one process (no helper), every declared signature is the one the run
    used: a wrong one would only make the shared compile slower, so this is its check; and
    neither step loop compiled a function for a literal and again for its type. Then,
    on another empty cache, the warm-up shares the compile with its helper: the helper
    succeeds and compiles the per-pair loop (this process the scan loop), a run afterwards
    compiles nothing, and its numbers are the same to the bit;
    and they are again in a third process that loads what the two cached."""
    one = _fresh(_ONE_PROCESS, tmp_path / "one", CBCA_COMPILE_HELPER="0")
    for loop in ("pair", "scan"):
        assert one[loop], f"the declared arguments of the {loop} loop are not the ones it takes"
        assert all(one[loop + " plan"].values()), one[loop + " plan"]
    # no function of the core compiled for a literal and again for its type (a helper
    # first called with the literal 0: docs/architecture.md, "Compiling the core"); f78713d
    # had seven, ~12 s of the scan loop's cold compile
    assert one["twice"] == []
    if warm._cores() < 2:
        pytest.skip("one core: the warm-up starts no helper")
    shared = _fresh(_SHARED, tmp_path / "shared")
    assert shared["helper"] == 0
    # the two loops divided (warm.split): the scan loop compiled here, the per-pair loop
    # and the scan loop's share in the helper, and loaded here from the cache
    assert "_run_scan" in shared["here"]
    assert not {"_run", "_strategy_steps"} & set(shared["here"]), shared["here"]
    assert shared["compiled_after"] == 0
    assert shared["cold_after"] is False
    assert (shared["d"], shared["d_scan"]) == (one["d"], one["d_scan"])
    # and what the two processes cached loads, links and runs in a third
    loaded = _fresh("import json\n" + _RUNS + "print(json.dumps(out))\n", tmp_path / "shared")
    assert (loaded["d"], loaded["d_scan"]) == (one["d"], one["d_scan"])


@pytest.fixture
def rewarm(monkeypatch):
    """warm_up as on a cold cache (the cache itself is warm: everything loads), with a
    helper that runs the code given to ``helper_runs``; the helpers started, in a list."""
    monkeypatch.setattr(warm, "_WARM", set())
    monkeypatch.setattr(warm, "helper_wanted", lambda loops: True)
    started = []
    real = warm._start_helper

    def helper_runs(code):
        monkeypatch.setattr(
            warm, "_start_helper", lambda _: started.append(real(code)) or started[-1]
        )

    return started, helper_runs


def test_a_helper_that_fails_changes_nothing(rewarm):
    started, helper_runs = rewarm
    helper_runs("raise SystemExit(3)")
    warm.warm_up()
    assert started[0].returncode == 3
    assert warm._WARM == {"pair"}


def test_both_loops_are_divided_and_a_failing_helper_changes_nothing(rewarm, monkeypatch):
    """With both step loops, this process compiles the scan loop while the helper is given
    the per-pair loop whole (warm.split); when the helper fails, the per-pair loop is
    compiled (here: loaded) in this process after it."""
    assert warm.split(("pair", "scan")) == (("scan",), ("pair",))
    assert warm.split(("pair",)) == (("pair",), ())
    assert warm.split(("scan",)) == (("scan",), ())
    assert "whole=('pair',)" in warm._helper_code(("pair", "scan"))
    started, helper_runs = rewarm
    helper_runs("raise SystemExit(3)")
    from cbca.core import precompile

    calls = []
    real = precompile.compile_step_loop
    monkeypatch.setattr(
        precompile, "compile_step_loop", lambda loop: calls.append(loop) or real(loop)
    )
    warm.warm_up(("pair", "scan"))
    assert started[0].returncode == 3
    assert calls == ["scan", "pair"]
    assert warm._WARM == {"pair", "scan"}


def test_an_interrupted_warm_up_leaves_no_helper_behind(rewarm, monkeypatch):
    started, helper_runs = rewarm
    helper_runs("import time; time.sleep(60)")
    from cbca.core import precompile

    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(precompile, "compile_step_loop", lambda loop: interrupted())
    with pytest.raises(KeyboardInterrupt):
        warm.warm_up()
    assert started[0].returncode is not None  # killed and reaped
    assert warm._WARM == set()


def test_no_helper_when_turned_off_or_warm(monkeypatch):
    monkeypatch.setattr(warm, "cache_cold", lambda loops: True)
    monkeypatch.setattr(warm, "_cores", lambda: 2)
    assert warm.helper_wanted()
    monkeypatch.setenv(warm.HELPER_ENV, "0")
    assert not warm.helper_wanted()
    monkeypatch.delenv(warm.HELPER_ENV)
    monkeypatch.setattr(warm, "_cores", lambda: 1)
    assert not warm.helper_wanted()
    monkeypatch.setattr(warm, "_cores", lambda: 2)
    monkeypatch.setattr(warm, "cache_cold", lambda loops: False)
    assert not warm.helper_wanted()


def test_the_step_loops_a_batch_runs(tmp_path):
    """Read from the files as plain TOML: the scan loop only for a file that asks for it;
    a file that does not parse, or is not a regular file, counts for nothing (its run
    reports it)."""
    pair = tmp_path / "pair.toml"
    pair.write_text('[[agents]]\nstrategy = { observation = "pair" }\n')
    scan = tmp_path / "scan.toml"
    scan.write_text('[[agents]]\nname = "a"\n[[agents]]\nstrategy = { observation = "scan" }\n')
    bad = tmp_path / "bad.toml"
    bad.write_text('observation = "scan"\n[[\n')
    assert warm.loops_of([pair]) == ("pair",)
    assert warm.loops_of([scan]) == ("scan",)
    assert warm.loops_of([scan, pair, bad, tmp_path / "missing.toml"]) == ("pair", "scan")
    assert warm.loops_of([bad]) == ()
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    assert warm.loops_of([fifo, scan]) == ("scan",)  # not read: it would block
    shipped = sorted(ROOT.glob("scenarios/*.toml"))
    assert set(warm.loops_of(shipped)) == {"pair", "scan"}


def test_a_sweep_warms_the_step_loop_of_its_base(monkeypatch):
    """Sweeps warm the loop their base scenario runs before the first sample (local
    executors, one process or several, and each Dask worker), not always the per-pair one:
    a cold sweep of a scan base compiled the per-pair loop it does not run, then the scan
    loop alone inside its first sample."""
    import tomllib

    from cbca.sweep import executors

    asked = []
    monkeypatch.setattr(executors, "warm_up", lambda loops: asked.append(loops))
    ring = tomllib.loads((ROOT / "scenarios" / "sweeps" / "crowd-ring.toml").read_text())
    pair = tomllib.loads((ROOT / "scenarios" / "paper-4.6.1-noncooperative.toml").read_text())
    assert warm.loops_in(ring) == ("scan",)
    assert warm.loops_in(pair) == ("pair",)
    for jobs in (1, 2):
        with executors.LocalExecutor(jobs=jobs) as ex:
            assert ex.map(ring, [], []) == []
    executors._warm(pair)
    executors._warm()
    assert asked == [("scan",), ("scan",), ("pair",), ("pair",)]


def test_a_cold_sweep_says_it_compiles_on_a_terminal(monkeypatch, capsys):
    import cbca.run
    from cbca.cli import sweep

    ring = ROOT / "scenarios" / "sweeps" / "crowd-ring.toml"
    asked = []
    monkeypatch.setattr(cbca.run, "cache_cold", lambda loops: asked.append(loops) or True)
    assert not sweep._say_compiling(ring, False)  # not a terminal: nothing, nothing read
    assert asked == []
    assert sweep._say_compiling(ring, True)
    assert asked == [("scan",)]
    assert "compiling the numba core" in capsys.readouterr().err
    monkeypatch.setattr(cbca.run, "cache_cold", lambda loops: False)
    assert not sweep._say_compiling(ring, True)
    assert capsys.readouterr().err == ""


def test_a_scan_only_cold_run_warms_the_scan_loop_only(tmp_path, monkeypatch):
    """What cbca run asks the warm-up for: the loops its files run, when one is cold."""
    from typer.testing import CliRunner

    import cbca.run
    from cbca.cli import app

    monkeypatch.setattr(warm, "cache_cold", lambda loops: True)
    asked = []
    monkeypatch.setattr(cbca.run, "warm_up", lambda loops: asked.append(loops))
    res = CliRunner().invoke(
        app, ["run", str(ROOT / "scenarios" / "mixed-crowd.toml"), "--no-record", "-q"]
    )
    assert res.exit_code in (0, 1), res.stderr
    assert asked == [("scan",)]
