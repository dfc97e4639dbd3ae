"""One code path for local and cluster execution.

An :class:`Executor` offers ``submit(fn, *args) -> future`` and
``as_completed(futures)``; the futures have ``result()``. Three kinds:

- :class:`SerialExecutor` - in this process, lazily, in submission order
  (debugging, tests that count calls);
- :class:`LocalExecutor` - ``concurrent.futures.ProcessPoolExecutor``,
  all cores by default;
- :class:`DaskExecutor` - a ``distributed.Client`` on a scheduler address
  (or an existing client / ``LocalCluster``).

Work must be picklable and importable by name on the workers.
"""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
from typing import Callable, Iterable, Iterator


class Executor:
    """Interface: submit work, iterate over futures as they finish."""

    kind = "abstract"

    def submit(self, fn: Callable, *args):
        raise NotImplementedError

    def as_completed(self, futures: Iterable) -> Iterator:
        raise NotImplementedError

    def cancel(self, futures: Iterable) -> None:
        for f in futures:
            f.cancel()

    def close(self) -> None:
        pass

    def describe(self) -> str:
        return self.kind

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class _LazyFuture:
    """A future that computes on first ``result()`` (serial execution)."""

    def __init__(self, fn, args):
        self._fn, self._args, self._done, self._value = fn, args, False, None

    def result(self):
        if not self._done:
            self._value, self._done = self._fn(*self._args), True
        return self._value

    def cancel(self) -> bool:
        self._done, self._value = True, None
        return True


class SerialExecutor(Executor):
    """Runs each submission in this process when its turn comes."""

    kind = "serial"

    def submit(self, fn, *args):
        return _LazyFuture(fn, args)

    def as_completed(self, futures):
        for f in list(futures):
            f.result()
            yield f


class LocalExecutor(Executor):
    """A process pool on this machine.

    Parameters
    ----------
    max_workers : int, optional
        Worker processes; default all cores (``os.cpu_count()``).
    """

    kind = "local"

    def __init__(self, max_workers: int | None = None):
        self.max_workers = max_workers or os.cpu_count() or 1
        # forkserver: no inherited threads/locks from the driver (tqdm, dask).
        ctx = multiprocessing.get_context("forkserver")
        self._pool = cf.ProcessPoolExecutor(self.max_workers, mp_context=ctx)

    def submit(self, fn, *args):
        return self._pool.submit(fn, *args)

    def as_completed(self, futures):
        return cf.as_completed(list(futures))

    def close(self):
        self._pool.shutdown(wait=True, cancel_futures=True)

    def describe(self):
        return f"local process pool ({self.max_workers} workers)"


class DaskExecutor(Executor):
    """A Dask distributed cluster.

    Parameters
    ----------
    target : str or distributed.Client or distributed.LocalCluster
        Scheduler address (``tcp://host:8786``), a client, or a cluster.
    """

    kind = "dask"

    def __init__(self, target):
        import distributed

        self._distributed = distributed
        self._own = not isinstance(target, distributed.Client)
        self.client = distributed.Client(target) if self._own else target

    def submit(self, fn, *args):
        # pure=False: identical args must still run (no result deduplication).
        return self.client.submit(fn, *args, pure=False)

    def as_completed(self, futures):
        return self._distributed.as_completed(list(futures))

    def close(self):
        if self._own:
            self.client.close()

    def describe(self):
        return f"dask ({self.client.scheduler.address})"


def make_executor(spec=None, max_workers: int | None = None) -> Executor:
    """An executor from a spec.

    Parameters
    ----------
    spec : None, str, Executor, distributed.Client or LocalCluster
        ``None`` or ``"local"``: process pool; ``"serial"``: in-process;
        any other string: Dask scheduler address; an executor is returned as is.
    max_workers : int, optional
        Pool size for the local executor.
    """
    if isinstance(spec, Executor):
        return spec
    if spec is None or spec == "local":
        return LocalExecutor(max_workers)
    if spec == "serial":
        return SerialExecutor()
    return DaskExecutor(spec)
