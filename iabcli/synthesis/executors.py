"""Executors that run independent synthesis chunks: in-process, local processes, or Dask.

Every executor runs ``fn(context, task)`` for a list of tasks and returns the results *in task
order*; a callback sees each result as it completes (for progress). Chunks are defined by the
core independently of the executor and of the number of workers, and results are merged in task
order, so the outcome is identical whatever runs the chunks (docs/synthesis.md, "Scale-out").

``fn`` must be a module-level function (picklable); ``context`` is shipped with every task to
local processes and scattered once to a Dask cluster.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


class SerialExecutor:
    """Runs every task in this process, in order."""

    workers = 1
    description = "in-process"

    def map(
        self, fn: Callable, context, tasks: Sequence, on_result: Callable | None = None
    ) -> list:
        out = []
        for i, task in enumerate(tasks):
            r = fn(context, task)
            out.append(r)
            if on_result is not None:
                on_result(i, r)
        return out

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class ProcessExecutor(SerialExecutor):
    """Runs tasks on ``workers`` local processes (a :class:`~concurrent.futures.ProcessPoolExecutor`).

    A single-task map runs in this process (no pickling round trip for tiny jobs).
    """

    def __init__(self, workers: int | None = None):
        self.workers = int(workers or default_workers())
        self.description = f"{self.workers} local process{'es' if self.workers != 1 else ''}"
        self._pool: ProcessPoolExecutor | None = None

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers)
        return self._pool

    def map(self, fn, context, tasks, on_result=None):
        if self.workers <= 1 or len(tasks) <= 1:
            return super().map(fn, context, tasks, on_result)
        pool = self._get_pool()
        futures = {pool.submit(fn, context, t): i for i, t in enumerate(tasks)}
        out: list = [None] * len(tasks)
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                i = futures[f]
                out[i] = f.result()
                if on_result is not None:
                    on_result(i, out[i])
        return out

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor(SerialExecutor):
    """Runs tasks on a Dask cluster (``dask.distributed``, an optional dependency).

    Parameters
    ----------
    address : str, optional
        Scheduler address (``tcp://10.0.0.5:8786``); ignored when ``client`` is given.
    client : distributed.Client, optional
        An existing client (tests pass one on a LocalCluster).
    """

    def __init__(self, address: str | None = None, client=None):
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise RuntimeError(
                "--dask needs the optional dependency dask[distributed] "
                "(pip install 'dask[distributed]')"
            ) from exc
        self._own = client is None
        self.client = client if client is not None else Client(address, timeout="20s")
        info = self.client.scheduler_info()
        self.workers = max(1, len(info.get("workers", {})))
        self.description = (
            f"Dask cluster at {self.client.scheduler.address} ({self.workers} workers)"
        )
        self._scattered: tuple | None = None

    def map(self, fn, context, tasks, on_result=None):
        from distributed import as_completed

        if not tasks:
            return []
        if self._scattered is None or self._scattered[0] is not context:
            # broadcast once: every task refers to the same context on every worker
            self._scattered = (context, self.client.scatter(context, broadcast=True, hash=False))
        ctx = self._scattered[1]
        futures = [self.client.submit(fn, ctx, t, pure=False) for t in tasks]
        index = {f.key: i for i, f in enumerate(futures)}
        out: list = [None] * len(tasks)
        for f in as_completed(futures):
            i = index[f.key]
            out[i] = f.result()
            if on_result is not None:
                on_result(i, out[i])
        return out

    def close(self) -> None:
        if self._own:
            self.client.close()


def make_executor(workers: int | None = None, dask_address: str | None = None, client=None):
    """The executor the options ask for: Dask if an address or client is given, else processes
    (``workers`` default: all cores; 1 = in-process)."""
    if dask_address is not None or client is not None:
        return DaskExecutor(dask_address, client)
    w = default_workers() if workers is None else int(workers)
    return SerialExecutor() if w <= 1 else ProcessExecutor(w)
