"""Batches: files in input order, serially or in ``jobs`` child processes, and interrupts.

Ctrl-C (SIGINT) and SIGTERM stop a batch wherever it is: the running children are killed
and reaped, their temporaries removed, the file being run is marked ``interrupted`` and the
files not started ``not_run``; the result keeps every finished outcome and says which signal
stopped it (exit 130 for SIGINT, 143 for SIGTERM). SIGTERM is turned into the Ctrl-C path
(:class:`Terminated`, a KeyboardInterrupt) while :func:`run_files` runs.

With ``jobs > 1`` every file runs in its own child process (at most ``jobs`` at once), so a
process that dies loses its own file only: a behaviour crash when the file uses plugin
behaviours, a bug of cbca otherwise.
"""

from __future__ import annotations

import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from pathlib import Path

from cbca.run import faults, isolate
from cbca.run.files import clean_leftovers, remove_partials_of
from cbca.run.outcome import Event, OnEvent, Outcome, RunOptions, RunResult

Terminated = isolate.Terminated


def _raise_terminated(signum, frame):
    raise Terminated()


@contextmanager
def _signals():
    """SIGTERM -> :class:`Terminated` here (main thread only; elsewhere nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


@contextmanager
def _deferred():
    """While cleaning up after an interrupt, further SIGINT/SIGTERM are ignored."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def recording_stems(paths: Sequence[str]) -> list[str]:
    """Distinct recording stems for a batch, in input order: the file's stem, then
    ``<stem>-2``, ``<stem>-3``, ... for later files whose stem is taken (compared without
    case, for case-insensitive file systems)."""
    taken: set[str] = set()
    out = []
    for p in paths:
        base = Path(p).stem
        stem, k = base, 1
        while stem.casefold() in taken:
            k += 1
            stem = f"{base}-{k}"
        taken.add(stem.casefold())
        out.append(stem)
    return out


def _run_file_child(send, path: str, options: RunOptions, stem: str, index: int, total: int):
    """In a child process: one file, its events sent to the parent."""
    from cbca import run as pkg

    return pkg.run_file(path, options, stem=stem, on_event=send, index=index, total=total)


def _warm_child(send, paths: list[str]) -> None:
    from cbca.errors import CbcaError
    from cbca.scenario import load

    for p in paths:
        try:
            isolate.warm_plugins(load(p))
        except (CbcaError, OSError):
            continue


def _warm(paths: Sequence[str], emit) -> None:
    """Load the numba core here, and compile every plugin kernel of the batch (in a child:
    plugin code never runs in this process) before the children run them at once."""
    from cbca import run as pkg

    emit(Event("compiling", message="loading the numba core"))
    pkg.warm_up(pkg.loops_of(paths) or ("pair",))
    plugin_paths = [p for p in paths if isolate.names_plugins(p)]
    if plugin_paths:
        child = isolate.Child(_warm_child, (plugin_paths,))
        try:
            child.wait()
        except (isolate.ChildDied, Exception):  # noqa: BLE001 - each file's child reports it
            pass
        finally:
            child.stderr_done()


def _parallel(paths, options, stems, jobs, emit, outcomes, running_out: dict) -> None:
    from multiprocessing.connection import wait

    n = len(paths)
    _warm(paths, emit)
    pending = deque(range(n))
    running: dict = running_out  # conn -> [child, index, plugins, start]
    while pending or running:
        while pending and len(running) < jobs:
            k = pending.popleft()
            emit(Event("start", paths[k], k, n))
            child = isolate.Child(_run_file_child, (paths[k], options, stems[k], k, n))
            running[child.conn] = [child, k, {}, time.perf_counter()]
        for conn in wait(list(running), timeout=0.5):
            entry = running[conn]
            child, k, plugins, t0 = entry

            def on_message(m, entry=entry):
                if isinstance(m, Event):
                    emit(m)
                elif isinstance(m, tuple) and m and m[0] == "loaded":
                    entry[2] = m[1]

            if not child.handle(on_message):
                continue
            del running[conn]
            err = child.stderr_done()
            if isinstance(child.error, isolate.ChildDied):
                o = faults.died(paths[k], entry[2], child.error, time.perf_counter() - t0)
            elif child.error is not None:
                o = Outcome(
                    file=paths[k],
                    status="bug",
                    message=f"{paths[k]}: internal error: {type(child.error).__name__}: "
                    f"{child.error}",
                )
            else:
                o = faults.checked(child.value, entry[2], err)
            outcomes[k] = o
            emit(Event("done", paths[k], k, n, outcome=o))


def _emitter(on_event: OnEvent | None, progress, n: int) -> Callable[[Event], None]:
    done = [0]

    def emit(ev: Event) -> None:
        if on_event is not None:
            on_event(ev)
        if progress is not None and ev.kind == "done":
            done[0] += 1
            progress(done[0], n, ev.outcome)

    return emit


def run_files(
    paths: Sequence[str],
    options: RunOptions | None = None,
    *,
    jobs: int = 1,
    on_event: OnEvent | None = None,
    progress: Callable[[int, int, Outcome], None] | None = None,
) -> RunResult:
    """Run several files (``jobs > 1``: in child processes), outcomes in input order.

    ``on_event(Event)`` sees "compiling", "start", "warning", "progress", "done" and
    "interrupted"; ``progress(k, n, outcome)`` (older form) is called as each file ends. Never
    raises on Ctrl-C or SIGTERM: the result has ``interrupted`` set (see the module).
    Leftover temporaries of killed runs in the recordings folder are removed first.
    """
    from cbca import run as pkg

    options = options or RunOptions()
    paths = [str(p) for p in paths]
    n = len(paths)
    started = time.time()
    stems = recording_stems(paths)
    emit = _emitter(on_event, progress, n)
    outcomes: list[Outcome | None] = [None] * n
    running: dict = {}
    current = [-1]
    interrupted = 0
    with _signals():
        try:
            if options.record:
                clean_leftovers(options.out_dir, started)
            if jobs <= 1 or n <= 1:
                for k, p in enumerate(paths):
                    current[0] = k
                    emit(Event("start", p, k, n))
                    outcomes[k] = pkg.run_file(
                        p, options, stem=stems[k], on_event=emit, index=k, total=n
                    )
                    current[0] = -1
                    emit(Event("done", p, k, n, outcome=outcomes[k]))
            else:
                _parallel(paths, options, stems, jobs, emit, outcomes, running)
        except KeyboardInterrupt as e:
            interrupted = signal.SIGTERM if isinstance(e, Terminated) else signal.SIGINT
    if interrupted:
        with _deferred():
            _stop(paths, options, outcomes, running, current[0], interrupted)
        emit(Event("interrupted", message=signal.Signals(interrupted).name))
    return RunResult([o for o in outcomes if o is not None], interrupted=int(interrupted))


def _stop(paths, options, outcomes, running, current: int, signum: int) -> None:
    """After an interrupt: kill and reap the children, mark what did not finish."""
    pids = []
    stopped = {current} if current >= 0 else set()
    for child, k, _plugins, _t0 in list(running.values()):
        pids.append(child.pid)
        child.kill()
        stopped.add(k)
    running.clear()
    if options.record and pids:
        remove_partials_of(options.out_dir, pids)
    name = signal.Signals(signum).name
    for k, p in enumerate(paths):
        if outcomes[k] is not None:
            continue
        if k in stopped:
            outcomes[k] = Outcome(
                file=p, status="interrupted", message=f"{p}: interrupted ({name})"
            )
        else:
            outcomes[k] = Outcome(file=p, status="not_run", message=f"{p}: not run (interrupted)")
