"""Sweep engine: samples from the specifications, their evaluation, executors, table, summary.

A sample is a tuple of values, one per varied key (:class:`cbca.sweep.spec.Axis`). It is
evaluated by applying the values with :func:`cbca.scenario.set_key` to a deep copy of the
scenario's raw TOML, validating and building it with ``loads(dumps(raw))``, simulating it with
:func:`cbca.api.simulate` and checking it with :func:`cbca.run.evaluate`. A sample whose
values make the scenario invalid, or whose run fails, is recorded with its values and the
error; it never loses the others.

Samples travel to workers as plain data (the raw dict, the key paths and value tuples, several
samples per task), so behaviours are passed by name and the same function runs in-process,
in a local process pool and on a Dask cluster. Results are sorted by sample index: on the same
machine the three give the same numbers, sample for sample.
"""

from __future__ import annotations

import copy
import csv
import io
import itertools
import math
import os
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cbca.errors import CbcaError, ScenarioError, SimulationError
from cbca.sweep.spec import Axis

__all__ = [
    "DaskExecutor",
    "LocalExecutor",
    "Plan",
    "Sample",
    "SchedulerError",
    "SweepOptions",
    "SweepOutcome",
    "draw",
    "evaluate_chunk",
    "evaluate_sample",
    "exit_code_of",
    "format_summary",
    "make_executor",
    "make_plan",
    "run_plan",
    "run_sweep",
    "summarise",
    "table_columns",
    "write_table",
    "write_worst",
]

Progress = Callable[[int, int], None]


class SchedulerError(CbcaError):
    """The Dask scheduler cannot be reached or used (``--scheduler``)."""


# --- the plan and its samples -----------------------------------------------------------------


@dataclass
class Plan:
    """What a sweep varies and how.

    Attributes
    ----------
    file : str
        The base scenario file (for messages and the worst sample's description).
    raw : dict
        The base scenario as parsed TOML.
    grid, random : list of Axis
        The grid axes (a product, the last varying fastest) and the random axes.
    n_random : int
        Random draws per grid point (the same draws at every grid point, so that grid points
        are compared on the same initial conditions); 0 without random axes.
    seed : int
        Seed of :func:`numpy.random.default_rng` for the draws.
    """

    file: str
    raw: dict
    grid: list[Axis]
    random: list[Axis]
    n_random: int = 0
    seed: int = 0
    budget: int = 0  # falsifier: samples per grid point (0: sampling, not searching)

    @property
    def axes(self) -> list[Axis]:
        return self.grid + self.random

    @property
    def keys(self) -> list[str]:
        return [a.key for a in self.axes]

    @property
    def stem(self) -> str:
        return Path(self.file).stem

    def grid_points(self) -> list[tuple]:
        return list(itertools.product(*[a.values for a in self.grid]))

    def points(self) -> list[tuple]:
        """Every sample's values, in sample-index order (grid point, then draw)."""
        draws = draw(self.random, self.n_random, np.random.default_rng(self.seed))
        if not self.random:
            draws = [()]
        return [g + d for g in self.grid_points() for d in draws]

    def law_text(self) -> str:
        if self.budget:
            n = math.prod(len(a.values) for a in self.grid) if self.grid else 1
            return (
                f"falsifier, {self.budget} samples per grid point ({n} point"
                f"{'s' if n != 1 else ''})"
            )
        parts = []
        if self.grid:
            n = math.prod(len(a.values) for a in self.grid)
            parts.append(f"grid of {n} point{'s' if n != 1 else ''}")
        if self.random:
            parts.append(f"{self.n_random} uniform draw{'s' if self.n_random != 1 else ''}")
        return " x ".join(parts) or "the scenario as it is"


def draw(axes: Sequence[Axis], n: int, rng: np.random.Generator) -> list[tuple]:
    """``n`` uniform draws over random axes: a float in [low, high), an integer in [low, high].

    Parameters
    ----------
    axes : sequence of Axis
        The random axes.
    n : int
        Number of draws.
    rng : numpy.random.Generator
        Consumed in one call (``rng.random((n, len(axes)))``), so the same seed gives the same
        draws bit for bit.

    Returns
    -------
    list of tuple
        ``n`` tuples of Python numbers.
    """
    if not axes or n <= 0:
        return []
    u = rng.random((n, len(axes)))
    cols = []
    for j, a in enumerate(axes):
        if a.integer:
            lo, hi = int(round(a.low)), int(round(a.high))
            c = np.minimum(lo + np.floor(u[:, j] * (hi - lo + 1)), hi).astype(np.int64)
        else:
            c = a.low + (a.high - a.low) * u[:, j]
        cols.append(c.tolist())
    return [tuple(row) for row in zip(*cols, strict=True)]


# --- one sample -------------------------------------------------------------------------------


@dataclass
class Sample:
    """What one sample gave.

    ``status``: ``"ok"``; ``"invalid"`` (the values make the scenario invalid: ``error`` says
    which key and why); ``"crashed"`` (the simulation stopped, e.g. a non-finite state);
    ``"error"`` (cbca failed on it: a bug, with the exception in ``error``).

    The per-pair lists follow ``pairs`` (``"a-b"``); ``min_distance`` and its time, ``r`` and
    ``margin = min_distance - r`` are the closest pair's (smallest margin among the pairs with
    an avoidance radius), as in ``cbca run``'s report.
    """

    index: int
    values: tuple
    status: str = "ok"
    error: str = ""
    sampling: str = ""
    design: str = ""
    chapter_conditions_hold: bool | None = None
    guaranteed: bool | None = None
    entered_omega: bool | None = None
    checks_passed: bool | None = None
    min_distance: float | None = None
    min_distance_time: float | None = None
    r: float | None = None
    margin: float | None = None
    pair: str = ""
    pairs: list[str] = field(default_factory=list)
    pair_min_distance: list[float] = field(default_factory=list)
    pair_min_distance_time: list[float] = field(default_factory=list)
    phase: str = ""
    group: int = 0

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def violation(self) -> bool:
        """The sample entered Omega."""
        return bool(self.ok and self.entered_omega)

    @property
    def guaranteed_violation(self) -> bool:
        """A guaranteed sample entered Omega: the loudest possible result."""
        return bool(self.violation and self.guaranteed)


def _strategy_tables(raw: dict) -> list[dict]:
    agents = raw.get("agents")
    if not isinstance(agents, list):
        return []
    return [
        a["strategy"] for a in agents if isinstance(a, dict) and isinstance(a.get("strategy"), dict)
    ]


def _raw_laws(raw: dict) -> str:
    from cbca.scenario.schema import STRATEGY

    default = STRATEGY.key("sampling").default
    laws = sorted({str(s.get("sampling", default)) for s in _strategy_tables(raw)})
    return "+".join(laws)


def _raw_design(raw: dict) -> str:
    from cbca.scenario.schema import STRATEGY

    default = STRATEGY.key("design").default
    return "+".join(sorted({str(s.get("design", default)) for s in _strategy_tables(raw)}))


def _one_line(e: BaseException) -> str:
    if isinstance(e, ScenarioError) and e.errors:
        return "; ".join(f"{p}: {m}" if p else m for p, m in e.errors)
    return " ".join(str(e).split())


def apply(raw: dict, keys: Sequence[str], values: Sequence[Any]) -> dict:
    """A deep copy of ``raw`` with each key path set to its value."""
    from cbca.scenario import set_key

    out = copy.deepcopy(raw)
    for k, v in zip(keys, values, strict=True):
        set_key(out, k, v)
    return out


def evaluate_sample(
    raw: dict, keys: Sequence[str], index: int, values: tuple, file: str = "<sweep>"
) -> Sample:
    """Evaluate one sample; never raises (failures are in the returned Sample)."""
    s = Sample(index=index, values=tuple(values))
    try:
        r = apply(raw, keys, values)
        s.sampling = _raw_laws(r)
        s.design = _raw_design(r)
        from cbca.api import simulate
        from cbca.run import evaluate
        from cbca.scenario import dumps, loads

        scn = loads(dumps(r), file=file)
        # only the first and the last state are kept: the core tracks the minimum distances
        # at every step whatever the recording rate
        res = simulate(scn.agents, scn.duration, scn.dt, record_every=scn.n_steps)
        checks, _met, _report = evaluate(scn, res)
    except ScenarioError as e:
        s.status, s.error = "invalid", _one_line(e)
        return s
    except SimulationError as e:
        s.status, s.error = "crashed", _one_line(e)
        return s
    except Exception as e:  # noqa: BLE001 - a bug in cbca on this sample: keep the others
        tb = traceback.extract_tb(e.__traceback__)
        where = f" ({Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
        s.status, s.error = "error", f"{type(e).__name__}: {_one_line(e)}{where}"
        return s
    s.sampling = "+".join(res.sampling)
    s.chapter_conditions_hold = bool(res.chapter_conditions_hold)
    s.guaranteed = bool(res.guaranteed)
    s.entered_omega = bool(res.entered_omega)
    s.checks_passed = all(c.passed for c in checks)
    s.pairs = [f"{p.a}-{p.b}" for p in res.pairs]
    s.pair_min_distance = [float(p.min_distance) for p in res.pairs]
    s.pair_min_distance_time = [float(p.min_distance_time) for p in res.pairs]
    cp = res.closest_pair
    s.pair = f"{cp.a}-{cp.b}"
    s.min_distance = float(cp.min_distance)
    s.min_distance_time = float(cp.min_distance_time)
    s.r = float(cp.r)
    s.margin = float(cp.min_distance - cp.r)
    return s


def evaluate_chunk(task: dict) -> list[Sample]:
    """Evaluate a chunk of samples (the unit of work sent to a process or a Dask worker).

    Parameters
    ----------
    task : dict
        Plain data: ``raw`` (the base scenario), ``keys`` (key paths), ``samples`` (a list of
        ``(index, values)``) and ``file``.

    Returns
    -------
    list of Sample
    """
    raw, keys, file = task["raw"], task["keys"], task.get("file", "<sweep>")
    return [evaluate_sample(raw, keys, i, tuple(v), file) for i, v in task["samples"]]


def chunk_size(n: int, workers: int) -> int:
    """Samples per task: about 4 tasks per worker for load balance, at most 64 per task."""
    return max(1, min(64, math.ceil(n / (4 * max(1, workers)))))


def _chunks(items: list, size: int) -> list[list]:
    return [items[k : k + size] for k in range(0, len(items), size)]


def _failed(chunk: list, message: str) -> list[Sample]:
    return [Sample(index=i, values=tuple(v), status="error", error=message) for i, v in chunk]


# --- executors --------------------------------------------------------------------------------


def default_jobs() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class LocalExecutor:
    """Evaluates samples in this process (``jobs == 1``) or in a pool of forked processes.

    The numba cache is warmed in this process before the pool starts, so the workers load
    the compiled core instead of compiling it at the same time (numba issues 4807, 10128).
    """

    def __init__(self, jobs: int | None = None):
        self.jobs = max(1, jobs or default_jobs())
        self.pool = None
        self._warmed = False

    @property
    def workers(self) -> int:
        return self.jobs

    def describe(self) -> str:
        return f"local, {self.jobs} process{'es' if self.jobs != 1 else ''}"

    def __enter__(self) -> LocalExecutor:
        if self.jobs > 1:
            from cbca.run import _warm_up

            _warm_up()
            # the processes fork at the first submit, after map() has run one sample here
            self.pool = self._new_pool()
        return self

    def _new_pool(self):
        from concurrent.futures import ProcessPoolExecutor

        from cbca.run import _pool_context

        return ProcessPoolExecutor(max_workers=self.jobs, mp_context=_pool_context())

    def _submit(self, task: dict):
        from concurrent.futures.process import BrokenProcessPool

        try:
            return self.pool.submit(evaluate_chunk, task)
        except BrokenProcessPool:  # a worker died in an earlier map(): start a new pool
            self.pool.shutdown(wait=False, cancel_futures=True)
            self.pool = self._new_pool()
            return self.pool.submit(evaluate_chunk, task)

    def __exit__(self, *exc) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None

    def map(
        self,
        raw: dict,
        keys: Sequence[str],
        samples: list[tuple[int, tuple]],
        file: str = "<sweep>",
        progress: Progress | None = None,
    ) -> list[Sample]:
        """Evaluate ``(index, values)`` samples; results sorted by index."""
        n = len(samples)
        out: list[Sample] = []
        if self.pool is None or n <= 1:
            for k, (i, v) in enumerate(samples):
                out.append(evaluate_sample(raw, keys, i, v, file))
                if progress:
                    progress(k + 1, n)
            return sorted(out, key=lambda s: s.index)
        from concurrent.futures import as_completed

        done = 0
        if not self._warmed:
            # the first sample runs here, compiling its behaviour kernels into the cache
            # before any worker exists (concurrent first compiles have crashed numba)
            i, v = samples[0]
            out.append(evaluate_sample(raw, keys, i, v, file))
            samples = samples[1:]
            self._warmed = True
            done = 1
            if progress:
                progress(done, n)
        chunks = _chunks(samples, chunk_size(len(samples), self.jobs))
        futs = {
            self._submit({"raw": raw, "keys": list(keys), "samples": c, "file": file}): c
            for c in chunks
        }
        for f in as_completed(futs):
            c = futs[f]
            try:
                out += f.result()
            except Exception as e:  # noqa: BLE001 - a worker died: its samples are reported
                out += _failed(c, f"worker failed: {type(e).__name__}: {_one_line(e)}")
            done += len(c)
            if progress:
                progress(done, n)
        return sorted(out, key=lambda s: s.index)


def _worker_info() -> dict:
    import cbca
    from cbca.behaviours.registry import default_registry

    return {
        "cbca": getattr(cbca, "__version__", "?"),
        "behaviours": sorted(default_registry().names()),
    }


def _warm(raw: dict | None = None, keys: Sequence[str] = (), values: tuple = ()) -> bool:
    """Fill this machine's numba cache: the core, and the kernels of one sample if given."""
    from cbca.run import _warm_up

    _warm_up()
    if raw is not None:
        evaluate_sample(raw, keys, -1, values)
    return True


class DaskExecutor:
    """Evaluates samples on a Dask cluster: an existing scheduler, or a new LocalCluster.

    Parameters
    ----------
    scheduler : str
        ``tcp://HOST:PORT`` of a running ``dask scheduler``, or ``"local"`` to start a
        ``distributed.LocalCluster`` of ``jobs`` single-threaded worker processes.
    jobs : int, optional
        Workers of the LocalCluster (default: all cores).
    """

    def __init__(self, scheduler: str, jobs: int | None = None, timeout: float = 10.0):
        self.scheduler = scheduler
        self.jobs = max(1, jobs or default_jobs())
        self.timeout = timeout
        self.cluster = None
        self.client = None
        self._workers = 1
        self._all: list[str] = []
        self._warmed = False

    @property
    def workers(self) -> int:
        return self._workers

    def describe(self) -> str:
        where = "LocalCluster" if self.scheduler == "local" else self.scheduler
        return f"Dask {where}, {self._workers} worker{'s' if self._workers != 1 else ''}"

    def __enter__(self) -> DaskExecutor:
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise SchedulerError(
                "--scheduler needs dask.distributed: pip install 'cbca[dask]'"
            ) from None
        try:
            if self.scheduler == "local":
                self.cluster = LocalCluster(
                    n_workers=self.jobs,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                )
                self.client = Client(self.cluster)
            else:
                self.client = Client(self.scheduler, timeout=self.timeout)
        except (OSError, TimeoutError) as e:
            self.__exit__()
            raise SchedulerError(
                f"--scheduler {self.scheduler}: cannot connect: {_one_line(e)}"
            ) from None
        try:
            self._check_workers()
        except BaseException:
            self.__exit__()
            raise
        return self

    def _check_workers(self) -> None:
        client = self.client
        assert client is not None
        if self.scheduler != "local":
            client.wait_for_workers(1, timeout=self.timeout)
        workers = sorted(client.scheduler_info()["workers"])
        if not workers:
            raise SchedulerError(f"--scheduler {self.scheduler}: the cluster has no workers")
        self._workers = len(workers)
        mine = _worker_info()
        try:
            theirs = client.run(_worker_info)
        except Exception as e:  # noqa: BLE001 - cbca missing or broken on a worker
            raise SchedulerError(
                f"--scheduler {self.scheduler}: a worker cannot run cbca ({type(e).__name__}: "
                f"{_one_line(e)}); install the same cbca and behaviour plugins on every worker"
            ) from None
        for w, info in sorted(theirs.items()):
            if info != mine:
                raise SchedulerError(
                    f"--scheduler {self.scheduler}: worker {w} has cbca {info['cbca']} with "
                    f"behaviours {info['behaviours']}, this machine cbca {mine['cbca']} with "
                    f"{mine['behaviours']}: install the same versions everywhere"
                )
        self._all = workers

    def _warm_workers(self, raw: dict, keys: Sequence[str], values: tuple) -> None:
        """One worker per host compiles the sample's kernels into that host's numba cache,
        then the others load them (first compiles in several processes at once have crashed
        numba, issues 4807 and 10128)."""
        client = self.client
        assert client is not None
        first: dict[str, str] = {}
        for w in self._all:
            first.setdefault(_host(w), w)
        client.run(_warm, raw, list(keys), values, workers=list(first.values()))
        rest = [w for w in self._all if w not in first.values()]
        if rest:
            client.run(_warm, raw, list(keys), values, workers=rest)
        self._warmed = True

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            try:
                self.client.close()
            finally:
                self.client = None
        if self.cluster is not None:
            try:
                self.cluster.close()
            finally:
                self.cluster = None

    def map(
        self,
        raw: dict,
        keys: Sequence[str],
        samples: list[tuple[int, tuple]],
        file: str = "<sweep>",
        progress: Progress | None = None,
    ) -> list[Sample]:
        """Evaluate ``(index, values)`` samples on the cluster; results sorted by index."""
        from distributed import as_completed

        client = self.client
        assert client is not None
        n = len(samples)
        if n == 0:
            return []
        if not self._warmed:
            self._warm_workers(raw, keys, samples[0][1])
        chunks = _chunks(samples, chunk_size(n, self._workers))
        futs = [
            client.submit(
                evaluate_chunk,
                {"raw": raw, "keys": list(keys), "samples": c, "file": file},
                pure=False,
            )
            for c in chunks
        ]
        of = {f.key: c for f, c in zip(futs, chunks, strict=True)}
        out: list[Sample] = []
        done = 0
        for f in as_completed(futs):
            c = of[f.key]
            try:
                out += f.result()
            except Exception as e:  # noqa: BLE001 - a task failed: its samples are reported
                out += _failed(c, f"task failed: {type(e).__name__}: {_one_line(e)}")
            done += len(c)
            if progress:
                progress(done, n)
        return sorted(out, key=lambda s: s.index)


def _host(address: str) -> str:
    a = address.split("://", 1)[-1]
    return a.rsplit(":", 1)[0]


def make_executor(scheduler: str | None, jobs: int | None):
    """A :class:`LocalExecutor` (``scheduler`` None) or a :class:`DaskExecutor`."""
    if scheduler is None:
        return LocalExecutor(jobs)
    if scheduler != "local" and "://" not in scheduler:
        raise SchedulerError(
            f"--scheduler {scheduler!r}: give tcp://HOST:PORT of a running dask scheduler, or local"
        )
    return DaskExecutor(scheduler, jobs)


def run_plan(plan: Plan, executor, progress: Progress | None = None) -> list[Sample]:
    """Evaluate every sample of a plan (sorted by index)."""
    samples = list(enumerate(plan.points()))
    out = executor.map(plan.raw, plan.keys, samples, plan.file, progress)
    for s in out:
        s.phase = "sample"
    return out


# --- table ------------------------------------------------------------------------------------


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)  # round-trips exactly
    return str(v)


def _pair_names(samples: Sequence[Sample]) -> list[str]:
    names: list[str] = []
    for s in samples:
        for p in s.pairs:
            if p not in names:
                names.append(p)
    return names


def table_columns(
    keys: Sequence[str], samples: Sequence[Sample], falsify: bool = False
) -> list[str]:
    cols = ["index"]
    if falsify:
        cols += ["group", "phase"]
    cols += list(keys)
    cols += [
        "sampling",
        "design",
        "chapter_conditions_hold",
        "guaranteed",
        "entered_omega",
        "checks_passed",
        "min_distance",
        "min_distance_time",
        "r",
        "margin",
        "pair",
    ]
    for p in _pair_names(samples):
        cols += [f"min_distance[{p}]", f"min_distance_time[{p}]"]
    return cols + ["status", "error"]


def table_rows(
    keys: Sequence[str], samples: Sequence[Sample], falsify: bool = False
) -> list[list[str]]:
    cols = table_columns(keys, samples, falsify)
    pairs = _pair_names(samples)
    rows = [cols]
    for s in samples:
        by_pair = {
            p: (d, t)
            for p, d, t in zip(s.pairs, s.pair_min_distance, s.pair_min_distance_time, strict=True)
        }
        row: list[Any] = [s.index]
        if falsify:
            row += [s.group, s.phase]
        row += list(s.values)
        row += [
            s.sampling,
            s.design,
            s.chapter_conditions_hold,
            s.guaranteed,
            s.entered_omega,
            s.checks_passed,
            s.min_distance,
            s.min_distance_time,
            s.r,
            s.margin,
            s.pair,
        ]
        for p in pairs:
            row += list(by_pair.get(p, (None, None)))
        row += [s.status, s.error]
        rows.append([_cell(v) for v in row])
    return rows


def write_table(
    path: str | Path, keys: Sequence[str], samples: Sequence[Sample], falsify: bool = False
) -> Path:
    """Write the samples as CSV, one row per sample (atomically). Returns the path."""
    from cbca.run import write_atomic

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerows(table_rows(keys, samples, falsify))
    write_atomic(path, buf.getvalue())
    return Path(path)


# --- summary ----------------------------------------------------------------------------------


def _values_text(keys: Sequence[str], values: Sequence[Any]) -> str:
    def f(v):
        return f"{v:.6g}" if isinstance(v, float) else str(v)

    return ", ".join(f"{k} = {f(v)}" for k, v in zip(keys, values, strict=True)) or "(no values)"


def _sample_dict(keys: Sequence[str], s: Sample | None) -> dict | None:
    if s is None:
        return None
    return {
        "index": s.index,
        "values": dict(zip(keys, s.values, strict=True)),
        "status": s.status,
        "error": s.error or None,
        "sampling": s.sampling,
        "chapter_conditions_hold": s.chapter_conditions_hold,
        "guaranteed": s.guaranteed,
        "entered_omega": s.entered_omega,
        "pair": s.pair or None,
        "min_distance": s.min_distance,
        "min_distance_time": s.min_distance_time,
        "r": s.r,
        "margin": s.margin,
    }


def closest(samples: Sequence[Sample]) -> Sample | None:
    """The sample of smallest margin (min distance - r), lowest index first on ties."""
    ok = [s for s in samples if s.ok and s.margin is not None]
    return min(ok, key=lambda s: (s.margin, s.index)) if ok else None


def worst(samples: Sequence[Sample]) -> Sample | None:
    """The sample to write back: the worst violation of a guarantee, else the closest."""
    bad = [s for s in samples if s.guaranteed_violation]
    return closest(bad) if bad else closest(samples)


def _counts(samples: Sequence[Sample]) -> dict:
    ok = [s for s in samples if s.ok]
    g = [s for s in ok if s.guaranteed]
    o = [s for s in ok if not s.guaranteed]
    c = closest(samples)
    return {
        "samples": len(samples),
        "ok": len(ok),
        "invalid": sum(s.status == "invalid" for s in samples),
        "crashed": sum(s.status == "crashed" for s in samples),
        "errors": sum(s.status == "error" for s in samples),
        "chapter_conditions_hold": sum(bool(s.chapter_conditions_hold) for s in ok),
        "guaranteed": len(g),
        "violations_guaranteed": sum(s.entered_omega for s in g),
        "violations_others": sum(bool(s.entered_omega) for s in o),
        "closest_index": c.index if c else None,
        "min_distance": c.min_distance if c else None,
        "margin": c.margin if c else None,
    }


def design_lines(plan: Plan) -> list[str]:
    """Whether r and theta are the file's or recomputed per sample, per strategy agent."""
    from cbca.scenario.schema import STRATEGY

    default = STRATEGY.key("design").default
    out = []
    agents = plan.raw.get("agents") or []
    for i, a in enumerate(agents):
        if not isinstance(a, dict) or not isinstance(a.get("strategy"), dict):
            continue
        name = a.get("name", f"agents[{i}]")
        p = f"agents[{i}].strategy"
        if any(k in (f"{p}.design",) for k in plan.keys):
            out.append(f"{name}: design is swept; r and theta follow it in each sample")
        elif a["strategy"].get("design", default) == "optimal":
            out.append(
                f'{name}: design = "optimal": r and theta recomputed per sample (optimum (4.23))'
            )
        else:
            varied = [k for k in plan.keys if k in (f"{p}.r", f"{p}.theta")]
            tail = f" ({', '.join(varied)} swept)" if varied else ""
            out.append(f'{name}: design = "given": r and theta as the file gives them{tail}')
    return out


def summarise(
    plan: Plan,
    samples: Sequence[Sample],
    *,
    executor: str = "",
    seconds: float | None = None,
    falsify: bool = False,
) -> dict:
    """The sweep's summary as a JSON-ready dict."""
    keys = plan.keys
    c = closest(samples)
    w = worst(samples)
    loud = [s for s in samples if s.guaranteed_violation]
    failed = [s for s in samples if not s.ok]
    laws = sorted({s.sampling for s in samples if s.sampling})
    out = {
        "cbca_sweep": 1,
        "file": plan.file,
        "mode": "falsify" if falsify else "sample",
        "plan": plan.law_text(),
        "seed": plan.seed,
        "axes": [
            {
                "key": a.key,
                "kind": a.kind,
                "integer": a.integer,
                **(
                    {"values": list(a.values)}
                    if a.kind == "grid"
                    else {"low": a.low, "high": a.high}
                ),
            }
            for a in plan.axes
        ],
        "design": design_lines(plan),
        "executor": executor,
        "seconds": seconds,
        **_counts(samples),
        "by_law": {law: _counts([s for s in samples if s.sampling == law]) for law in laws}
        if len(laws) > 1
        else {},
        "closest": _sample_dict(keys, c),
        "worst": _sample_dict(keys, w),
        "guaranteed_violations": [_sample_dict(keys, s) for s in loud],
        "failed": [_sample_dict(keys, s) for s in failed[:20]],
    }
    return out


def _yn(v: bool | None) -> str:
    return "-" if v is None else ("yes" if v else "no")


def _f(v: float | None, fmt: str = ".4f") -> str:
    return "-" if v is None else format(v, fmt)


def sample_line(keys: Sequence[str], s: Sample) -> str:
    """One sample in words: its values and what it gave."""
    head = f"sample #{s.index}: {_values_text(keys, s.values)}"
    if not s.ok:
        return f"{head}: {s.status}: {s.error}"
    return (
        f"{head}: min distance {s.min_distance:.6g} m (pair {s.pair}, r = {s.r:.6g} m, margin "
        f"{s.margin:+.4g} m) at t = {s.min_distance_time:.4f} s; sampling {s.sampling}; "
        f"guaranteed {_yn(s.guaranteed)}; chapter's conditions "
        f"{'hold' if s.chapter_conditions_hold else 'fail'}"
    )


def loud_lines(keys: Sequence[str], samples: Sequence[Sample]) -> list[str]:
    """The violations of the guarantee, loudly (empty when there are none)."""
    loud = [s for s in samples if s.guaranteed_violation]
    if not loud:
        return []
    bar = "!" * 78
    out = [
        bar,
        f"VIOLATION OF THE GUARANTEE: {len(loud)} guaranteed sample"
        f"{'s' if len(loud) != 1 else ''} entered Omega",
    ]
    out += [sample_line(keys, s) for s in sorted(loud, key=lambda s: (s.margin, s.index))[:10]]
    if len(loud) > 10:
        out.append(f"... and {len(loud) - 10} more (see the table)")
    out.append(bar)
    return out


def _sample_table(keys: Sequence[str], samples: Sequence[Sample]) -> list[str]:
    head = [
        *keys,
        "law",
        "chapter cond",
        "guaranteed",
        "min dist (m)",
        "r (m)",
        "margin (m)",
        "Omega",
        "status",
    ]
    rows = [head]
    for s in samples:
        vals = [f"{v:.6g}" if isinstance(v, float) else str(v) for v in s.values]
        rows.append(
            vals
            + [
                s.sampling or "-",
                "-"
                if s.chapter_conditions_hold is None
                else ("hold" if s.chapter_conditions_hold else "fail"),
                _yn(s.guaranteed),
                _f(s.min_distance),
                _f(s.r, ".4g"),
                _f(s.margin, "+.4f"),
                "-" if s.entered_omega is None else ("ENTERED" if s.entered_omega else "out"),
                s.status if s.ok else f"{s.status}: {s.error[:60]}",
            ]
        )
    widths = [max(len(r[c]) for r in rows) for c in range(len(head))]
    lines = []
    for k, r in enumerate(rows):
        lines.append("  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)).rstrip())
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return lines


#: Up to this many samples, the summary lists every sample.
LIST_SAMPLES = 40


def format_summary(plan: Plan, samples: Sequence[Sample], summary: dict) -> str:
    """The printed summary (the loud block first when a guaranteed sample was violated)."""
    keys = plan.keys
    lines = loud_lines(keys, samples)
    if len(samples) <= LIST_SAMPLES and samples:
        lines += _sample_table(keys, samples) + [""]
    lines.append(f"sweep of {plan.file}: {plan.law_text()}, seed {plan.seed}")
    for a in plan.axes:
        if a.kind == "grid":
            vs = a.values
            if a.numeric and len(vs) > 4:
                rng = f"{len(vs)} values from {vs[0]:g} to {vs[-1]:g}"
            else:
                rng = ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in vs)
            lines.append(f"  {a.key}: grid {rng}")
        else:
            lines.append(f"  {a.key}: uniform in [{a.low:g}, {a.high:g}{']' if a.integer else ')'}")
    lines += [f"  {d}" for d in summary["design"]]
    if summary["executor"]:
        t = summary["seconds"]
        rate = f", {summary['samples'] / t:.1f} samples/s" if t else ""
        lines.append(f"  ran on {summary['executor']} in {_f(t, '.1f')} s{rate}")
    lines.append(_counts_line("samples", summary))
    for law, c in summary["by_law"].items():
        lines.append(_counts_line(f"  {law}", c))
    fails = [s for s in samples if not s.ok]
    if fails:
        lines.append(f"samples that did not run ({len(fails)}):")
        lines += [f"  {sample_line(keys, s)}" for s in fails[:5]]
        if len(fails) > 5:
            lines.append(f"  ... and {len(fails) - 5} more (see the table)")
    c = closest(samples)
    if c is not None:
        lines.append(f"closest approach: {sample_line(keys, c)}")
    if summary["violations_guaranteed"]:
        lines.append(
            f"RESULT: {summary['violations_guaranteed']} VIOLATION(S) AMONG GUARANTEED SAMPLES "
            "(exit code 1)"
        )
    return "\n".join(lines)


def _counts_line(label: str, c: dict) -> str:
    extra = []
    if c["invalid"]:
        extra.append(f"{c['invalid']} invalid")
    if c["crashed"]:
        extra.append(f"{c['crashed']} crashed")
    if c["errors"]:
        extra.append(f"{c['errors']} failed in cbca")
    ran = f"{c['samples']} ({c['ok']} ran{', ' + ', '.join(extra) if extra else ''})"
    closest_txt = (
        f"; closest {c['min_distance']:.6g} m (margin {c['margin']:+.4g} m, sample "
        f"#{c['closest_index']})"
        if c["min_distance"] is not None
        else ""
    )
    return (
        f"{label}: {ran}; chapter's conditions hold in {c['chapter_conditions_hold']}, "
        f"guaranteed {c['guaranteed']}; Omega entered by {c['violations_guaranteed']} of the "
        f"guaranteed, {c['violations_others']} of the others{closest_txt}"
    )


# --- the worst sample back as a scenario ----------------------------------------------------


def write_worst(
    plan: Plan,
    sample: Sample,
    out_dir: str | Path,
    *,
    stem: str = "worst",
    record: bool = True,
    what: str = "closest approach",
):
    """Write a sample back as ``<out_dir>/<stem>.toml`` and run it as ``cbca run`` would.

    The scenario is the base file with the sample's values set (its name gains ``-<stem>``
    and its description says where it came from). It is then run with
    :func:`cbca.run.run_file`, which writes ``<stem>.rrd`` when ``record``.

    Returns
    -------
    (Path, cbca.run.Outcome)
        The scenario file and the outcome of running it.
    """
    from cbca.run import RunOptions, run_file
    from cbca.scenario import dump

    raw = apply(plan.raw, plan.keys, sample.values)
    name = raw.get("name", plan.stem)
    raw["name"] = f"{name}-{stem}"
    found = (
        f"min distance {sample.min_distance:.6g} m (r = {sample.r:.6g} m) at t = "
        f"{sample.min_distance_time:.4f} s, guaranteed: {_yn(sample.guaranteed)}"
        if sample.ok
        else f"{sample.status}: {sample.error}"
    )
    raw["description"] = (
        f"{what.capitalize()} of `cbca sweep {plan.file}` (sample #{sample.index}: "
        f"{_values_text(plan.keys, sample.values)}): {found}.\n\n" + str(raw.get("description", ""))
    ).rstrip()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{stem}.toml"
    dump(raw, path)
    outcome = run_file(str(path), RunOptions(record=record, out_dir=str(out)))
    return path, outcome


# --- the whole sweep ----------------------------------------------------------------------------

#: Default number of random draws (sampling) and of samples per grid point (falsifier).
DEFAULT_SAMPLES = 100
DEFAULT_BUDGET = 200


@dataclass
class SweepOptions:
    """The options of ``cbca sweep`` (see the CLI's help for each)."""

    grid: list[str] = field(default_factory=list)
    random: list[str] = field(default_factory=list)
    samples: int | None = None
    seed: int = 0
    out_dir: str | None = None
    falsify: bool = False
    stop_on_violation: bool = False
    restarts: int = 4
    plot: str | None = None
    scheduler: str | None = None
    jobs: int | None = None
    record: bool = True


@dataclass
class SweepOutcome:
    """Everything a sweep produced; ``exit_code`` as documented for ``cbca sweep``."""

    plan: Plan
    samples: list[Sample]
    summary: dict
    text: str
    exit_code: int
    out_dir: Path
    table: Path | None = None
    summary_file: Path | None = None
    worst: Path | None = None
    recording: Path | None = None
    plot: Path | None = None
    findings: list = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def make_plan(path: str, options: SweepOptions) -> Plan:
    """Load the base scenario and check the specifications against it.

    Raises
    ------
    ScenarioError
        The base scenario is invalid.
    SpecError
        A specification or an option is wrong (the message names it and what to fix).
    """
    from cbca.scenario import load
    from cbca.sweep.spec import SpecError, parse_grid, parse_random, resolve

    scn = load(path)
    grids = [parse_grid(g) for g in options.grid]
    randoms = [parse_random(r) for r in options.random]
    g_axes, r_axes = resolve(scn.raw, grids, randoms)
    n = options.samples
    if n is not None and n < 1:
        raise SpecError(f"--samples: must be >= 1, got {n}")
    if options.falsify:
        if not r_axes:
            raise SpecError(
                "--falsify: give the box to search with --random KEY=LOW:HIGH (e.g. --random "
                "agents[1].position=-12:12); --grid values are searched one by one"
            )
        if options.restarts < 1:
            raise SpecError(f"--restarts: must be >= 1, got {options.restarts}")
    else:
        if options.stop_on_violation:
            raise SpecError("--stop-on-violation: only with --falsify")
        if r_axes and n is None:
            n = DEFAULT_SAMPLES
        if not r_axes and n is not None:
            raise SpecError(
                "--samples: counts random draws; give --random ranges, or leave it out (a --grid "
                "has its own COUNT)"
            )
    if not g_axes and not r_axes:
        raise SpecError("cbca sweep: nothing to vary: give --grid KEY=... or --random KEY=...")
    return Plan(
        file=str(path),
        raw=scn.raw,
        grid=g_axes,
        random=r_axes,
        n_random=(n or 0) if not options.falsify else 0,
        seed=options.seed,
        budget=(n or DEFAULT_BUDGET) if options.falsify else 0,
    )


def exit_code_of(samples: Sequence[Sample]) -> int:
    """1 a guaranteed sample entered Omega; 3 cbca failed on a sample; 2 no sample could run
    because every one was invalid; else 0."""
    if any(s.guaranteed_violation for s in samples):
        return 1
    if any(s.status == "error" for s in samples):
        return 3
    if samples and all(s.status == "invalid" for s in samples):
        return 2
    return 0


def run_sweep(path: str, options: SweepOptions, progress: Progress | None = None) -> SweepOutcome:
    """Run ``cbca sweep``: plan, evaluate (or falsify), table, summary, worst sample, plot.

    Raises
    ------
    ScenarioError, SpecError, SchedulerError, PlotError
        Bad input, before any sample runs (a plot that cannot be drawn afterwards is a line
        of the summary, not an error).
    """
    import json

    from cbca.run import write_atomic

    plan = make_plan(path, options)
    out = Path(options.out_dir) if options.out_dir else Path("sweeps") / plan.stem
    if options.plot is not None:
        from cbca.sweep.plot import _matplotlib

        _matplotlib()  # a missing extra is bad input: say so before running anything
    executor = make_executor(options.scheduler, options.jobs)
    findings: list = []
    t0 = time.perf_counter()
    with executor:
        if options.falsify:
            from cbca.sweep.falsify import falsify

            findings = falsify(
                plan,
                executor,
                budget=plan.budget,
                restarts=options.restarts,
                stop_on_violation=options.stop_on_violation,
                progress=progress,
            )
            samples = sorted((s for f in findings for s in f.samples), key=lambda s: s.index)
        else:
            samples = run_plan(plan, executor, progress)
    seconds = time.perf_counter() - t0
    summary = summarise(
        plan, samples, executor=executor.describe(), seconds=seconds, falsify=options.falsify
    )
    res = SweepOutcome(
        plan=plan,
        samples=samples,
        summary=summary,
        text="",
        exit_code=exit_code_of(samples),
        out_dir=out,
        findings=findings,
    )
    out.mkdir(parents=True, exist_ok=True)
    res.table = write_table(out / "samples.csv", plan.keys, samples, falsify=options.falsify)

    lines: list[str] = []
    w = worst(samples)
    if options.falsify and samples and (w is None or not w.guaranteed_violation):
        from cbca.sweep.falsify import objective

        w = min(samples, key=objective)  # the best counterexample candidate
        w = w if w.ok else None
    summary["worst"] = _sample_dict(plan.keys, w)
    if w is not None:
        if w.guaranteed_violation:
            what = "violation of the guarantee"
        elif options.falsify:
            what = "falsifier's finding"
        else:
            what = "closest approach"
        res.worst, o = write_worst(plan, w, out, record=options.record, what=what)
        res.recording = Path(o.recording) if o.recording else None
        summary["worst_file"] = str(res.worst)
        summary["worst_recording"] = str(res.recording) if res.recording else None
        rep = o.report or {}
        if o.status != "ran":
            res.notes.append(f"warning: cbca run {res.worst}: {o.status}: {o.message}")
        if rep and rep.get("min_distance") != w.min_distance:
            res.notes.append(
                f"warning: {res.worst} did not reproduce sample #{w.index} exactly: min "
                f"distance {rep.get('min_distance')} m instead of {w.min_distance} m (a bug in "
                "cbca)"
            )
        lines.append(
            f"worst sample ({what}): {res.worst} (reproduce: cbca run {res.worst})"
            + (f", recording {res.recording}" if res.recording else "")
        )
    if options.falsify and len(findings) > 1:
        for f in findings:
            b = f.best
            if b is None or not b.ok:
                continue
            p, o = write_worst(
                plan,
                b,
                out,
                stem=f"falsify-{f.group}",
                record=options.record,
                what="falsifier's finding",
            )
            summary.setdefault("falsify_files", []).append(str(p))
        lines.append(f"each grid point's finding: {', '.join(summary.get('falsify_files', []))}")
    if options.falsify:
        summary["findings"] = [_finding_dict(plan, f) for f in findings]
    text = format_summary(plan, samples, summary)
    if options.falsify:
        text += "\n" + "\n".join(_finding_lines(plan, f) for f in findings)
    text += "\n" + "\n".join([f"table: {res.table}", *lines, *res.notes])
    if options.plot is not None:
        from cbca.sweep.plot import PlotError, plot_sweep

        try:
            res.plot = plot_sweep(plan, samples, options.plot)
        except PlotError as e:
            text += f"\nno plot: {e}"
        else:
            text += f"\nplot: {res.plot}"
            summary["plot"] = str(res.plot)
    res.summary_file = out / "summary.json"
    summary["exit_code"] = res.exit_code
    write_atomic(res.summary_file, json.dumps(summary, indent=2, default=str) + "\n")
    res.text = text + f"\nsummary: {res.summary_file}"
    return res


def _finding_dict(plan: Plan, f) -> dict:
    keys = plan.keys
    return {
        "group": f.group,
        "fixed": dict(zip([a.key for a in plan.grid], f.fixed, strict=True)),
        "evaluations": f.evaluations,
        "stopped_on_violation": f.stopped,
        "best": _sample_dict(keys, f.best),
        "closest": _sample_dict(keys, f.closest),
        "violation": _sample_dict(keys, f.violation),
    }


def _finding_lines(plan: Plan, f) -> str:
    keys = plan.keys
    fixed = _values_text([a.key for a in plan.grid], f.fixed) if plan.grid else "the box"
    out = [
        f"falsifier, {fixed}: {f.evaluations} samples"
        + (" (stopped on a violation)" if f.stopped else "")
    ]
    b = f.best
    if b is not None and b.ok and b.chapter_conditions_hold:
        verdict = "ENTERED Omega" if b.entered_omega else "stayed out of Omega"
        out.append(
            f"  closest approach with the chapter's conditions holding: {verdict}, "
            f"{sample_line(keys, b)}"
        )
    else:
        out.append("  no sample with the chapter's conditions holding ran")
    c = f.closest
    if c is not None and c is not b:
        out.append(f"  closest approach overall: {sample_line(keys, c)}")
    return "\n".join(out)
