"""Where samples are evaluated: in this process, in local processes, or on a Dask cluster.

Both executors take ``(index, values)`` samples and return :class:`~cbca.sweep.evaluate.Sample`
results sorted by index: on the same machine the three ways give the same numbers, sample for
sample. Work travels as plain data in chunks of samples (:func:`cbca.sweep.evaluate.
evaluate_chunk`); a worker that dies loses only its chunk, whose samples are reported as
errors.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
from collections.abc import Sequence

import cbca
from cbca.behaviours.registry import default_registry
from cbca.errors import CbcaError
from cbca.run import loops_in, pool_context, warm_up
from cbca.sweep import evaluate
from cbca.sweep.evaluate import Sample, one_line
from cbca.sweep.plan import Plan, Progress

__all__ = [
    "DaskExecutor",
    "LocalExecutor",
    "SchedulerError",
    "chunk_size",
    "default_jobs",
    "make_executor",
    "run_plan",
]


class SchedulerError(CbcaError):
    """The Dask scheduler cannot be reached or used (``--scheduler``)."""


def chunk_size(n: int, workers: int) -> int:
    """Samples per task: about 4 tasks per worker for load balance, at most 64 per task."""
    return max(1, min(64, math.ceil(n / (4 * max(1, workers)))))


def _chunks(items: list, size: int) -> list[list]:
    return [items[k : k + size] for k in range(0, len(items), size)]


def _failed(chunk: list, message: str) -> list[Sample]:
    return [Sample(index=i, values=tuple(v), status="error", error=message) for i, v in chunk]


def default_jobs() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class LocalExecutor:
    """Evaluates samples in this process (``jobs == 1``) or in a pool of forked processes.

    The numba cache is warmed in this process before the pool starts, so the workers load
    the compiled core instead of compiling it at the same time (concurrent first compiles
    into one cache have crashed numba: https://github.com/numba/numba/issues/4807 and
    https://github.com/numba/numba/issues/10128).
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
            # the processes fork at the first submit, after map() has warmed the core and
            # run one sample here
            self.pool = self._new_pool()
        return self

    def _new_pool(self):
        from concurrent.futures import ProcessPoolExecutor

        return ProcessPoolExecutor(
            max_workers=self.jobs, mp_context=pool_context(), initializer=_worker_signals
        )

    def _submit(self, task: dict):
        from concurrent.futures.process import BrokenProcessPool

        try:
            return self.pool.submit(evaluate.evaluate_chunk, task)
        except BrokenProcessPool:  # a worker died in an earlier map(): start a new pool
            self.pool.shutdown(wait=False, cancel_futures=True)
            self.pool = self._new_pool()
            return self.pool.submit(evaluate.evaluate_chunk, task)

    def __exit__(self, exc_type=None, *exc) -> None:
        if self.pool is None:
            return
        pool, self.pool = self.pool, None
        if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
            # Ctrl-C: the workers (which ignore SIGINT) are stopped, not waited for
            pool.shutdown(wait=False, cancel_futures=True)
            for p in multiprocessing.active_children():
                p.terminate()
            for p in multiprocessing.active_children():
                p.join(5.0)
            # let the pool's manager thread see the dead workers and close its wake-up pipe
            # now: at exit, concurrent.futures wakes every manager thread, and a pipe closed
            # by the manager at that very moment raised "Bad file descriptor" (a race in
            # CPython 3.11's concurrent.futures.process)
            manager = getattr(pool, "_executor_manager_thread", None)
            if manager is not None:
                manager.join(5.0)
            return
        pool.shutdown(wait=True, cancel_futures=True)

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
        warm_up(loops_in(raw))  # the step loop of the base (a no-op once warm)
        if self.pool is None or n <= 1:
            for k, (i, v) in enumerate(samples):
                out.append(evaluate.evaluate_sample(raw, keys, i, v, file))
                if progress:
                    progress(k + 1, n)
            return sorted(out, key=lambda s: s.index)
        from concurrent.futures import as_completed

        done = 0
        if not self._warmed:
            # the first sample runs here, compiling its behaviour kernels into the cache
            # before any worker exists (concurrent first compiles have crashed numba)
            i, v = samples[0]
            out.append(evaluate.evaluate_sample(raw, keys, i, v, file))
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
                out += _failed(c, f"worker failed: {type(e).__name__}: {one_line(e)}")
            done += len(c)
            if progress:
                progress(done, n)
        return sorted(out, key=lambda s: s.index)


def _worker_signals() -> None:
    """In a pool's worker: Ctrl-C is the parent's to handle (it stops the workers with
    SIGTERM, which ends a worker at once whatever handler the parent had)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _worker_info() -> dict:
    return {
        "cbca": getattr(cbca, "__version__", "?"),
        "behaviours": sorted(default_registry().names()),
    }


def _warm(raw: dict | None = None, keys: Sequence[str] = (), values: tuple = ()) -> bool:
    """Fill this machine's numba cache: the core (the step loop of the base, if given) and
    the kernels of one sample if given."""
    warm_up(loops_in(raw) if raw is not None else ("pair",))
    if raw is not None:
        evaluate.evaluate_sample(raw, keys, -1, values)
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
                f"--scheduler {self.scheduler}: cannot connect: {one_line(e)}"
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
                f"{one_line(e)}); install the same cbca and behaviour plugins on every worker"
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
        numba, see :class:`LocalExecutor`)."""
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
                evaluate.evaluate_chunk,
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
                out += _failed(c, f"task failed: {type(e).__name__}: {one_line(e)}")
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
