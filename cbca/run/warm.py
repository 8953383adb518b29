"""The warm-up: the numba core compiled, or loaded from numba's cache, once per process
before the first scenario runs (the CLI, batches, sweeps and the pytest plugin call it).

On a cold cache (:func:`cache_cold`) and a machine with two cores or more, the compile is
shared with a helper process (docs/architecture.md, "Compiling the core"), a Python
process that runs :func:`helper_share` into the same cache. For a batch of one step loop
(cbca.core.precompile: the per-pair one or the scan one), this process compiles the loop
while the helper compiles the heaviest of its callees and its set-up steps; for a batch
of both (:func:`split`), this process compiles the scan loop, the longer one, and the
helper its callees first, then the whole per-pair loop. The helper then compiles every
built-in sampling law, the entry of runs without behaviours and the one of the 4.6.1
example. This process then loads what the helper compiled; when a step loop's typing here
needs one of the helper's callees first, it waits for the helper's copy instead of
compiling it twice. A helper that cannot start or fails costs nothing but the time it
would have saved: whatever is not in the cache is compiled here, as without it.
``CBCA_COMPILE_HELPER=0`` turns it off.
"""

from __future__ import annotations

import contextlib
import glob
import os
import stat
import subprocess
import sys
import threading
from pathlib import Path

#: Set to "0" to compile on a cold cache in this process only.
HELPER_ENV = "CBCA_COMPILE_HELPER"
#: How long the warm-up waits for the helper once its own loops are compiled (s): the
#: helper's share is the smaller one, or about as long (a loop whole, with both loops);
#: it is stopped after this, and what it has not cached is compiled here.
HELPER_WAIT_S = 60.0

_WARM: set = set()  # the step loops warmed in this process

#: The step loops (cbca.core.precompile.LOOPS, by the same names): the source of each and
#: the name of its cache index in numba's cache folders, known here without importing numba
STEP_LOOPS = {"pair": ("simulate.py", "simulate._run"), "scan": ("scan.py", "scan._run_scan")}


def _loop_cold(loop: str) -> bool:
    import cbca

    source, name = STEP_LOOPS[loop]
    src = Path(cbca.__file__).parent / "core" / source
    try:
        src_mtime = src.stat().st_mtime
    except OSError:
        return False
    if os.environ.get("NUMBA_CACHE_DIR"):
        dirs = [os.path.join(os.environ["NUMBA_CACHE_DIR"], "*")]
    else:
        dirs = [str(src.parent / "__pycache__"), os.path.expanduser("~/.cache/numba/*")]
    for d in dirs:
        for idx in glob.glob(os.path.join(d, f"{name}-*.nbi")):
            try:
                if os.stat(idx).st_mtime >= src_mtime:
                    return False
            except OSError:
                continue
    return True


def cache_cold(loops=("pair",)) -> bool:
    """Whether one of the step loops ``loops`` ("pair", "scan") has no cached compilation
    yet, so that the first run compiles it (~13-25 s each on two cores). A guess from file
    names and times, without importing numba: the index of the loop's function (``_run``,
    ``_run_scan``) older than its source (or absent) in numba's cache folders."""
    return any(_loop_cold(loop) for loop in loops)


def _scans(node) -> bool:
    if isinstance(node, dict):
        return node.get("observation") == "scan" or any(_scans(v) for v in node.values())
    return isinstance(node, list) and any(_scans(v) for v in node)


def loops_in(doc) -> tuple[str, ...]:
    """The step loop that a parsed scenario table (not validated) runs: ("scan",) with an
    ``observation = "scan"`` anywhere in it, else ("pair",)."""
    return ("scan",) if _scans(doc) else ("pair",)


def loops_of(paths) -> tuple[str, ...]:
    """The step loops that these scenario files run (:func:`loops_in`; read as plain TOML,
    not validated: a file that is not a regular file or does not parse counts for nothing
    here, and its run reports it)."""
    import tomllib

    found = set()
    for p in paths:
        try:
            if not stat.S_ISREG(os.stat(p).st_mode):  # a FIFO would block here
                continue
            with open(p, "rb") as f:
                found.update(loops_in(tomllib.load(f)))
        except (OSError, ValueError):
            continue
    return tuple(loop for loop in STEP_LOOPS if loop in found)


def cold_loops(paths) -> tuple[str, ...]:
    """What a warm-up before these scenario files compiles: the step loops they run
    (:func:`loops_of`) when one of them is not compiled yet, else () (the files are read
    only when some loop is cold, so a warm start reads nothing more)."""
    if not cache_cold(STEP_LOOPS):
        return ()
    loops = loops_of(paths)
    return loops if loops and cache_cold(loops) else ()


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def helper_wanted(loops=("pair",)) -> bool:
    """Whether a warm-up of ``loops`` now would share its compile with a helper process."""
    from cbca.core._jit import DISABLE_JIT

    if DISABLE_JIT or os.environ.get(HELPER_ENV, "") == "0" or _cores() < 2:
        return False
    return cache_cold(loops)


def split(loops) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """How a shared cold compile of ``loops`` divides the step loops: (those compiled
    here, those the helper compiles whole). With both, the helper takes the per-pair loop
    (~18 s alone on the project's 2-core machine) while this process compiles the scan loop
    (~34 s alone, ~25 s with the helper's share of it): one after the other here, they had
    taken ~36 s with the helper idle for the last 19 (benchmarks/README.md, "fifth pass")."""
    loops = tuple(loops)
    if "pair" in loops and "scan" in loops:
        return tuple(loop for loop in loops if loop != "pair"), ("pair",)
    return loops, ()


def _helper_code(loops) -> str:
    """What the helper runs (after ``python -c``)."""
    whole = split(loops)[1]
    return (
        f"from cbca.run.warm import helper_share; helper_share({tuple(loops)!r}, whole={whole!r})"
    )


def _start_helper(code: str) -> subprocess.Popen | None:
    """A Python process running ``code`` (:func:`helper_share`), its output a pipe; None if
    it cannot start. It imports cbca as this process did: same interpreter, environment and
    working folder. (Were it another cbca, its work would land in another cache and be
    lost, nothing worse: this process compiles what it does not find.)"""
    try:
        return subprocess.Popen(
            [sys.executable, "-c", code],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
    except OSError:
        return None


class _Done:
    """What the helper has compiled so far: it prints ``loop:k`` after the k-th function
    of that step loop's share (cbca.core.precompile.LOOPS)."""

    def __init__(self, proc: subprocess.Popen):
        self.done: set[str] = set()
        self.ended = False
        self._cv = threading.Condition()
        threading.Thread(target=self._read, args=(proc.stdout,), daemon=True).start()

    def _read(self, stream) -> None:
        for line in stream:
            with self._cv:
                self.done.add(line.strip())
                self._cv.notify_all()
        with self._cv:
            self.ended = True
            self._cv.notify_all()

    def wait_for(self, key: str) -> None:
        with self._cv:
            self._cv.wait_for(lambda: key in self.done or self.ended, HELPER_WAIT_S)


@contextlib.contextmanager
def _waiting_for(done: _Done, loop: str, plan):
    """While the step loop compiles here: a PLAN function that its typing needs for the
    planned signature waits for the helper's copy (then loads it from the cache) instead of
    compiling it a second time; it compiles here if the helper ends without it."""
    hooked = []
    for k, (fn, args) in enumerate(plan):
        numba_compile = fn.compile

        def compile(sig, numba_compile=numba_compile, args=args, key=f"{loop}:{k}"):
            if tuple(sig) == args:
                done.wait_for(key)
            return numba_compile(sig)

        fn.compile = compile  # (an instance attribute: numba's typing calls self.compile)
        hooked.append(fn)
    try:
        yield
    finally:
        for fn in hooked:
            del fn.compile


def warm_up(loops=("pair",)) -> None:
    """Compile or load the numba core's step loops ``loops`` ("pair", "scan"; see
    :func:`loops_of`) once per process, before any worker process starts; the per-pair loop
    with a run of the 4.6.1 example, which loads its set-up steps and entry too."""
    loops = tuple(loop for loop in STEP_LOOPS if loop in loops and loop not in _WARM)
    if not loops:
        return
    from cbca.core import precompile

    helper = _start_helper(_helper_code(loops)) if helper_wanted(loops) else None
    here, whole = split(loops) if helper is not None else (loops, ())
    try:
        done = _Done(helper) if helper is not None else None
        for loop in here:
            plan = precompile.LOOPS[loop][2]
            with _waiting_for(done, loop, plan) if done else contextlib.nullcontext():
                precompile.compile_step_loop(loop)
        if helper is not None:
            try:
                helper.wait(HELPER_WAIT_S)
            except subprocess.TimeoutExpired:
                pass
        for loop in whole:  # loaded from the helper's compile (compiled here if it failed)
            precompile.compile_step_loop(loop)
        if "pair" in loops:
            from cbca.api import simulate
            from cbca.api.examples import example_461

            simulate(example_461("corrected"), 0.01, 0.001)
    finally:
        if helper is not None:
            if helper.poll() is None:
                helper.kill()
            helper.wait()
            helper.stdout.close()
    _WARM.update(loops)


def helper_share(loops=("pair",), whole=()) -> None:
    """The helper's share of a cold compile of ``loops`` (see the module docstring): the
    shares of the loops compiled in the warm-up's process first (its typing may wait for
    them), then those of the loops in ``whole`` and those loops themselves."""
    from cbca.core import precompile

    for loop in sorted(loops, key=lambda loop: loop in whole):
        precompile.compile_plan(loop, lambda k, loop=loop: print(f"{loop}:{k}", flush=True))
    for loop in whole:
        precompile.compile_step_loop(loop)
    precompile.compile_laws()
    from cbca.behaviours import kernels
    from cbca.behaviours.entry import entry_of

    entry_of(kernels.idle)  # the entry of runs without behaviours (cbca.api's slot filler)
    if "pair" in loops:
        from cbca.api.examples import example_461
        from cbca.api.simulation import pack

        pack(example_461("corrected"), 0.01, 0.001, guarantees=False)  # its behaviour entry
