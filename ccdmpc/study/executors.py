"""Where evaluations run: in this process, on local worker processes, or on Dask.

Every executor takes a list of tasks and yields results *as they finish* (the caller
commits each one to the store at once, then puts the batch back in population order).
Workers only compute; they never open the store.

* ``serial`` - in this process (``workers = 1``);
* ``processes`` - a ``concurrent.futures.ProcessPoolExecutor`` with the ``spawn`` start
  method (no forked solver or BLAS state), started at the first batch that needs it;
* ``dask`` - a ``dask.distributed`` client: to the scheduler given by ``scheduler``, or to
  a ``LocalCluster`` of ``workers`` single-threaded processes started for the run.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool

from ccdmpc.study.worker import EvaluationTask, run_evaluation

BACKENDS = ("processes", "dask")


#: BLAS/OpenMP thread variables a spawned worker reads at start-up.
BLAS_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def single_threaded_blas() -> None:
    """Make spawned workers use one BLAS thread each (unless the user set otherwise).

    Measured on this 2-core machine: two workers with the default BLAS threading ran at
    65 % parallel efficiency, with one thread each at 97 %; a single evaluation is no
    slower single-threaded (its matrices are small).
    """
    for name in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(name, "1")


class ExecutionError(RuntimeError):
    """The workers broke down (not a design's fault); the run can be resumed."""


class SerialExecutor:
    """Evaluate in this process, one task after the other."""

    name = "serial"

    def run(self, tasks: Sequence[EvaluationTask]) -> Iterator[dict]:
        for task in tasks:
            yield run_evaluation(task)

    def close(self) -> None:
        pass


class ProcessExecutor:
    """A pool of ``workers`` spawned local processes."""

    name = "processes"

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def run(self, tasks: Sequence[EvaluationTask]) -> Iterator[dict]:
        if self._pool is None:
            single_threaded_blas()
            self._pool = ProcessPoolExecutor(max_workers=self.workers,
                                             mp_context=multiprocessing.get_context("spawn"))
        futures = [self._pool.submit(run_evaluation, task) for task in tasks]
        try:
            for future in as_completed(futures):
                yield future.result()
        except BrokenProcessPool as exc:
            raise ExecutionError(f"a worker process died ({exc}); finished evaluations are "
                                 "stored: resume with --resume") from None
        finally:
            for future in futures:
                future.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor:
    """``dask.distributed``: an existing scheduler, or a LocalCluster of processes."""

    name = "dask"

    def __init__(self, workers: int, scheduler: str | None = None) -> None:
        self.workers = workers
        self.scheduler = scheduler
        self._client = None
        self._cluster = None

    def _connect(self):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - dask is a dependency
            raise ExecutionError(f"backend 'dask' needs dask[distributed] ({exc})") from None
        if self.scheduler:
            try:
                self._client = Client(self.scheduler, timeout="30s")
            except OSError as exc:
                raise ExecutionError(f"cannot reach the Dask scheduler {self.scheduler!r} "
                                     f"({exc})") from None
        else:
            self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                         processes=True, dashboard_address=None,
                                         silence_logs=logging.ERROR)
            self._client = Client(self._cluster)

    def run(self, tasks: Sequence[EvaluationTask]) -> Iterator[dict]:
        from dask.distributed import as_completed as dask_completed

        if self._client is None:
            self._connect()
        futures = self._client.map(run_evaluation, list(tasks), pure=False)
        try:
            for future in dask_completed(futures):
                try:
                    yield future.result()
                except Exception as exc:  # a lost worker, not the design's fault
                    raise ExecutionError(f"Dask task failed ({type(exc).__name__}: {exc}); "
                                         "finished evaluations are stored: resume with "
                                         "--resume") from None
        finally:
            for future in futures:
                future.cancel()

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None


def make_executor(backend: str, workers: int, scheduler: str | None = None):
    """The executor for ``backend`` with ``workers`` workers (1 local worker: serial)."""
    if backend == "dask":
        return DaskExecutor(workers, scheduler)
    if backend == "processes":
        return SerialExecutor() if workers == 1 else ProcessExecutor(workers)
    raise ValueError(f"unknown backend {backend!r}; expected one of {BACKENDS}")
