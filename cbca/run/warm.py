"""The warm-up: the numba core compiled, or loaded from numba's cache, once per process
before the first scenario runs (the CLI, batches, sweeps and the pytest plugin call it).

On a cold cache (:func:`cache_cold`) and a machine with two cores or more, the compile is
shared with a helper process (docs/architecture.md, "Compiling the core"): this process
compiles the step loop (cbca.core.precompile) while the helper, a Python process that runs
:func:`helper_share`, compiles two of the loop's callees, the set-up steps, every built-in
sampling law and the behaviour entry of the 4.6.1 example into the same cache. The example
run that ends the warm-up then loads what the helper compiled; when the step loop's typing
here needs one of the helper's callees first, it waits for the helper's copy instead of
compiling it twice. A helper that cannot start or fails costs nothing but the time it would
have saved: whatever is not in the cache is compiled here, as without it.
``CBCA_COMPILE_HELPER=0`` turns it off.
"""

from __future__ import annotations

import contextlib
import glob
import os
import subprocess
import sys
import threading
from pathlib import Path

#: Set to "0" to compile on a cold cache in this process only.
HELPER_ENV = "CBCA_COMPILE_HELPER"
#: How long the warm-up waits for the helper once its own share is compiled (s); the
#: helper's share is the smaller one, and it is stopped after this.
HELPER_WAIT_S = 60.0

_WARM: list = []


def cache_cold() -> bool:
    """Whether the numba core has no cached compilation yet, so that the first run compiles
    it (~15 s). A guess from file names and times, without importing numba: the index of the
    core's step loop (``_run``) older than its source (or absent) in numba's cache folders."""
    import cbca

    src = Path(cbca.__file__).parent / "core" / "simulate.py"
    try:
        src_mtime = src.stat().st_mtime
    except OSError:
        return False
    if os.environ.get("NUMBA_CACHE_DIR"):
        dirs = [os.path.join(os.environ["NUMBA_CACHE_DIR"], "*")]
    else:
        dirs = [str(src.parent / "__pycache__"), os.path.expanduser("~/.cache/numba/*")]
    for d in dirs:
        for idx in glob.glob(os.path.join(d, "simulate._run-*.nbi")):
            try:
                if os.stat(idx).st_mtime >= src_mtime:
                    return False
            except OSError:
                continue
    return True


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def helper_wanted() -> bool:
    """Whether a warm-up now would share its compile with a helper process."""
    from cbca.core._jit import DISABLE_JIT

    if DISABLE_JIT or os.environ.get(HELPER_ENV, "") == "0" or _cores() < 2:
        return False
    return cache_cold()


#: What the helper runs (after ``python -c``)
HELPER_CODE = "from cbca.run.warm import helper_share; helper_share()"


def _start_helper(code: str = HELPER_CODE) -> subprocess.Popen | None:
    """A Python process running ``code`` (:func:`helper_share`) on this cbca: its folder
    first on the helper's path, its output a pipe; None if it cannot start."""
    import cbca

    env = dict(os.environ)
    root = str(Path(cbca.__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH", "")) if p)
    try:
        return subprocess.Popen(
            [sys.executable, "-c", code],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env=env,
            text=True,
        )
    except OSError:
        return None


class _Done:
    """What the helper has compiled so far: it prints the index of each PLAN item done."""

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
def _waiting_for(done: _Done, plan):
    """While the step loop compiles here: a PLAN function that its typing needs for the
    planned signature waits for the helper's copy (then loads it from the cache) instead of
    compiling it a second time; it compiles here if the helper ends without it."""
    hooked = []
    for k, (fn, args) in enumerate(plan):
        numba_compile = fn.compile

        def compile(sig, numba_compile=numba_compile, args=args, key=str(k)):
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


def warm_up() -> None:
    """Compile or load the numba core once, before any worker process starts."""
    if _WARM:
        return
    from cbca.api import simulate
    from cbca.api.examples import example_461

    helper = _start_helper() if helper_wanted() else None
    try:
        if helper is not None:
            from cbca.core import precompile

            with _waiting_for(_Done(helper), precompile.PLAN):
                precompile.compile_step_loop()
            try:
                helper.wait(HELPER_WAIT_S)
            except subprocess.TimeoutExpired:
                pass
        simulate(example_461("corrected"), 0.01, 0.001)
    finally:
        if helper is not None:
            if helper.poll() is None:
                helper.kill()
            helper.wait()
            helper.stdout.close()
    _WARM.append(True)


def helper_share() -> None:
    """The helper's share of a cold compile (see the module docstring)."""
    from cbca.core import precompile

    precompile.compile_plan(lambda k: print(k, flush=True))  # (read by the warm-up's _Done)
    precompile.compile_laws()
    from cbca.api.examples import example_461
    from cbca.api.simulation import pack

    pack(example_461("corrected"), 0.01, 0.001, guarantees=False)  # its behaviour entry
