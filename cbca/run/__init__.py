"""Orchestration: scenario file -> validated Scenario -> simulation -> checks -> recording.

``cbca.run`` is everything that happens to files and processes; what the user sees is the
CLI's. :func:`run_file` never raises (but on Ctrl-C): every outcome (ran, invalid input, a
scenario that crashed, a behaviour that failed, a bug in cbca) is an :class:`Outcome`, so
one bad file never loses the results of the others. :func:`run_files` runs a batch and
returns a :class:`RunResult` (outcomes, ``interrupted``, ``exit_code``); :func:`write_reports`
writes its JSON report and JUnit XML atomically. Exit codes: :mod:`cbca.run.outcome`.

Modules: :mod:`~cbca.run.outcome` (options, outcomes, events, exit codes),
:mod:`~cbca.run.checks` (checks and report entries), :mod:`~cbca.run.budget` (size of a run
before it starts), :mod:`~cbca.run.files` (atomic outputs, leftovers, report, JUnit),
:mod:`~cbca.run.isolate` (plugin code in child processes), :mod:`~cbca.run.faults` (outcomes
of behaviour faults), :mod:`~cbca.run.batch` (batches, parallel jobs, interrupts),
:mod:`~cbca.run.warm` (the numba core compiled or loaded before the first run).
"""

from __future__ import annotations

import math
import sys
import time
import traceback
from pathlib import Path

from cbca.errors import (
    BehaviourError,
    CbcaError,
    RecordingError,
    ScenarioError,
    SimulationError,
)
from cbca.run import budget, faults, isolate
from cbca.run.checks import TOL_BOUND, Check, evaluate, report_entry, run_checks
from cbca.run.files import (
    clean_leftovers,
    junit_xml,
    report_json,
    write_atomic,
    write_reports,
)
from cbca.run.outcome import (
    EXIT_BUG,
    EXIT_EXPECTATION,
    EXIT_INTERRUPTED,
    EXIT_INVALID,
    EXIT_OK,
    EXIT_TERMINATED,
    STATUSES,
    Event,
    Outcome,
    PluginUse,
    RunOptions,
    RunResult,
    exit_code,
)
from cbca.run.warm import STEP_LOOPS, cache_cold, cold_loops, loops_in, loops_of, warm_up

__all__ = [
    "EXIT_BUG",
    "EXIT_EXPECTATION",
    "EXIT_INTERRUPTED",
    "EXIT_INVALID",
    "EXIT_OK",
    "EXIT_TERMINATED",
    "STATUSES",
    "STEP_LOOPS",
    "TOL_BOUND",
    "Check",
    "Event",
    "Outcome",
    "PluginUse",
    "RunOptions",
    "RunResult",
    "cache_cold",
    "clean_leftovers",
    "cold_loops",
    "evaluate",
    "exit_code",
    "junit_xml",
    "loops_in",
    "loops_of",
    "recording_stems",
    "report_entry",
    "report_json",
    "run_checks",
    "run_file",
    "run_files",
    "write_atomic",
    "warm_up",
    "write_reports",
]

#: Progress events start after a run has lasted this long (s), at most this often (s).
PROGRESS_AFTER = 2.0
PROGRESS_EVERY = 0.25


def _record_every(scn, options: RunOptions) -> int:
    if not (options.record or options.spawn or options.connect):
        # nothing reads the records but the last one (the report's final tracking error):
        # keep the first and the last only, whatever the run's length
        return max(1, scn.n_steps)
    rate = options.record_rate or scn.record_rate
    # steps per record, at most the whole run: rate * dt may underflow to 0 or its
    # inverse overflow for extreme (valid) values
    per_step = rate * scn.dt
    steps = 1.0 / per_step if per_step > 0.0 else math.inf
    return max(1, int(round(min(steps, scn.n_steps))))


def _progress_events(emit, file: str, index: int, total: int, clock=time.monotonic):
    """A ``progress(fraction)`` callback that emits "progress" events after PROGRESS_AFTER."""
    start = clock()
    last = [-math.inf]

    def progress(fraction: float) -> None:
        now = clock()
        if now - start >= PROGRESS_AFTER and now - last[0] >= PROGRESS_EVERY:
            last[0] = now
            emit(Event("progress", file, index, total, fraction=float(fraction)))

    return progress


def _simulate(scn, record_every: int, progress=None):
    from cbca.api import simulate

    kw = {"record_every": record_every}
    if progress is not None:
        import inspect  # here: importing it costs ~30 ms of every command's start-up

        try:
            if "progress" in inspect.signature(simulate).parameters:
                kw["progress"] = progress
        except (TypeError, ValueError):
            pass
    return simulate(scn.agents, scn.duration, scn.dt, **kw)


def _record(out: Outcome, path, scn, res, report, options: RunOptions, stem: str) -> None:
    from cbca.record import RunInfo, make_recorder

    try:
        rec = make_recorder(
            options.out_dir, spawn=options.spawn, connect=options.connect, enabled=options.record
        )
        info = RunInfo(
            name=scn.name,
            description=scn.description,
            stem=stem,
            dim=scn.dim,
            agents=scn.agents,
            summary=report,
        )
        p = rec.record(info, res)
    except (RecordingError, OSError) as e:
        # the run's results stand; the recording could not be written or streamed
        cause = getattr(e, "cause", None) or getattr(e, "strerror", None) or str(e)
        out.recording_error = f"{path}: recording missing: {cause}"
        return
    out.recording = str(p) if p else None
    report["recording"] = out.recording


def _prepare(path: str, options: RunOptions, emit, index: int, total: int):
    """Load, budget, simulate and check one file: ``(outcome, scenario, result)``, the last
    two None when it did not run."""
    from cbca.scenario import load

    try:
        scn = load(path)
    except ScenarioError as e:
        return Outcome(file=path, status="invalid", message=str(e)), None, None
    out = Outcome(
        file=path, status="ran", name=scn.name, expected=scn.expect, warnings=list(scn.warnings)
    )
    plugins = isolate.plugins_of(scn)
    if isolate.IN_CHILD:  # what the parent reports if this process dies
        loaded = {"name": out.name, "expected": out.expected, "plugins": plugins}
        emit(("loaded", {**loaded, "dirs": isolate.plugin_dirs(scn)}))
    record_every = _record_every(scn, options)
    try:
        from cbca.api import estimate

        est = estimate(scn.agents, scn.duration, scn.dt, record_every)
        note = budget.check(est, options.memory_limit, options.warn_bytes)
    except budget.BudgetRefused as e:
        out.status, out.message = "invalid", f"{path}: {e}"
        return out, None, None
    if note:
        emit(Event("warning", path, index, total, message=note))
    if "cbca.core.simulate" not in sys.modules:
        emit(Event("compiling", path, index, total, message="loading the numba core"))
    try:
        res = _simulate(scn, record_every, _progress_events(emit, path, index, total))
    except BehaviourError as e:
        return faults.behaviour_error(out, path, scn, plugins, e), None, None
    except SimulationError as e:
        out.status, out.message = "crashed", f"{path}: {e}"
        return out, None, None
    except SystemError as e:
        # a Ctrl-C that reached Python inside a jitted call surfaces as "returned a result
        # with an exception set": it is the interrupt
        if isinstance(e.__cause__ or e.__context__, KeyboardInterrupt):
            raise (e.__cause__ or e.__context__) from None
        raise
    except Exception as e:
        culprits = isolate.raised_by(e, scn, plugins) if plugins else []
        if not culprits:
            raise
        out.status, out.plugins = "behaviour_error", culprits
        who = "; ".join(str(p) for p in culprits)
        out.message = f"{path}: behaviour error in {who}: {type(e).__name__}: {e}"
        return out, None, None
    checks, met, report = evaluate(scn, res)
    out.passed = met
    out.report = report
    return out, scn, res


def _prepare_child(send, path: str, options: RunOptions, index: int, total: int, want: bool):
    """In a child process: :func:`_prepare`; the scenario and result only to record them."""
    out, scn, res = _prepare(path, options, send, index, total)
    return (out, scn, res) if want else (out, None, None)


def _prepare_isolated(path: str, options: RunOptions, emit, index: int, total: int, want: bool):
    """:func:`_prepare` in a child process: plugin code (loading, kernels) cannot take this
    process down. A dead child is a behaviour crash; kernels that raised, a behaviour error."""
    warm_up(loops_of([path]) or ("pair",))  # the core loaded here once, not in every child
    child = isolate.Child(_prepare_child, (path, options, index, total, want))
    loaded: dict = {}

    def on_message(m) -> None:
        if isinstance(m, Event):
            emit(m)
        elif isinstance(m, tuple) and m and m[0] == "loaded":
            loaded.update(m[1])

    t0 = time.perf_counter()
    try:
        try:
            out, scn, res = child.wait(on_message)
        finally:
            err = child.stderr_done()
    except isolate.ChildDied as e:
        return faults.died(path, loaded, e, time.perf_counter() - t0), None, None
    checked = faults.checked(out, loaded, err)
    return (out, scn, res) if checked is out else (checked, None, None)


def _run(path: str, options: RunOptions, stem: str, emit, index: int, total: int) -> Outcome:
    p = Path(path)
    if not p.exists():
        return Outcome(file=path, status="invalid", message=f"{path}: no such file")
    if p.is_dir():
        return Outcome(
            file=path, status="invalid", message=f"{path}: no *.toml files in this folder"
        )
    if not p.is_file():  # a FIFO or a device would block or never end
        return Outcome(file=path, status="invalid", message=f"{path}: not a regular file")
    want = bool(options.record or options.spawn or options.connect)
    if not isolate.IN_CHILD and isolate.names_plugins(path):
        out, scn, res = _prepare_isolated(path, options, emit, index, total, want)
    else:
        out, scn, res = _prepare(path, options, emit, index, total)
    if want and res is not None:
        _record(out, path, scn, res, out.report, options, stem)
    return out


def run_file(
    path: str,
    options: RunOptions | None = None,
    *,
    stem: str | None = None,
    on_event=None,
    index: int = -1,
    total: int = 0,
) -> Outcome:
    """Validate, run, check and record one scenario file. Never raises (Ctrl-C aside).

    ``stem`` names the recording (default: the file's stem; :func:`run_files` makes the
    stems of a batch distinct); ``on_event`` receives the file's :class:`Event` objects.
    """
    options = options or RunOptions()
    path = str(path)
    emit = on_event or (lambda ev: None)
    t0 = time.perf_counter()
    try:
        out = _run(path, options, stem or Path(path).stem, emit, index, total)
    except CbcaError as e:
        # an error cbca raises on purpose but that validation should have caught first
        out = Outcome(
            file=path,
            status="bug",
            message=f"{path}: {type(e).__name__}: {e}",
            traceback=traceback.format_exc(),
        )
    except isolate.ChildError as e:
        out = Outcome(
            file=path, status="bug", message=f"{path}: internal error: {e}", traceback=e.tb
        )
    except Exception as e:  # noqa: BLE001 - a bug in cbca: reported, never disguised
        out = Outcome(
            file=path,
            status="bug",
            message=f"{path}: internal error: {type(e).__name__}: {e}",
            traceback=traceback.format_exc(),
        )
    out.seconds = time.perf_counter() - t0
    return out


pool_context = isolate.context

from cbca.run.batch import recording_stems, run_files  # noqa: E402 - needs run_file above
