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

Failure modes are handled so that the user sees one line, not a hang: an
unreachable Dask scheduler raises :class:`SchedulerUnreachable` within
:data:`CONNECT_TIMEOUT` seconds, and local pool workers exit by themselves
when their driver dies (even by SIGKILL), ignoring Ctrl-C, which is the
driver's to handle (:meth:`Executor.abort` then stops them at once).
"""
from __future__ import annotations

import concurrent.futures as cf
import importlib
import multiprocessing
import os
import signal
import sys
import threading
import time
from typing import Callable, Iterable, Iterator

from catchme.eval.errors import UserError

#: Seconds to wait for a Dask scheduler before giving up.
CONNECT_TIMEOUT = 5.0
#: Seconds between a pool worker's checks that its driver is alive.
WATCH_INTERVAL = 0.5


class SchedulerUnreachable(UserError, OSError):
    """No Dask scheduler answered at the address within :data:`CONNECT_TIMEOUT`."""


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

    def abort(self, futures: Iterable) -> None:
        """Stop now (Ctrl-C, a failure): drop pending work and, where the kind
        allows, running work too; by default the same as :meth:`cancel`."""
        self.cancel(futures)

    def close(self) -> None:
        pass

    def describe(self) -> str:
        return self.kind

    def workers(self) -> int:
        """How many tasks can run at once (for throughput per worker)."""
        return 1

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
    preload : sequence of str
        Modules each worker imports as it starts. With any, the workers start
        now (one empty task each), so they import while the driver plans the
        sweep instead of after its first task arrives.
    """

    kind = "local"

    def __init__(self, max_workers: int | None = None, preload=()):
        if max_workers is not None and max_workers < 1:
            raise ValueError(f"max_workers must be >= 1 (or None: all cores), got {max_workers}")
        self.max_workers = max_workers or os.cpu_count() or 1
        # forkserver: no inherited threads/locks from the driver (tqdm, dask).
        ctx = multiprocessing.get_context("forkserver")
        self._pool = cf.ProcessPoolExecutor(self.max_workers, mp_context=ctx,
                                            initializer=_worker_init, initargs=(os.getpid(), tuple(preload)))
        if preload:
            for _ in range(self.max_workers):  # the pool starts a worker per waiting task, up to max_workers
                self._pool.submit(_nothing)

    def submit(self, fn, *args):
        return self._pool.submit(fn, *args)

    def as_completed(self, futures):
        return cf.as_completed(list(futures))

    def close(self):
        self._pool.shutdown(wait=True, cancel_futures=True)

    def abort(self, futures):
        """Terminate the workers now; pending and running tasks are lost.

        Futures are not cancelled first: the pool's manager thread then marks
        them all broken itself (cancelling them before makes Python 3.11's
        ``terminate_broken`` raise ``InvalidStateError`` in that thread).
        """
        manager = getattr(self._pool, "_executor_manager_thread", None)
        procs = list((getattr(self._pool, "_processes", None) or {}).values())
        self._pool.shutdown(wait=False, cancel_futures=False)
        for proc in procs:
            proc.terminate()
        if manager is not None:
            manager.join(timeout=10)

    def describe(self):
        return f"local process pool ({self.max_workers} workers)"

    def workers(self) -> int:
        return self.max_workers


def _nothing() -> None:
    """A task that only starts a worker."""


def _worker_init(driver_pid: int, preload=()) -> None:
    """Pool-worker initializer: ignore Ctrl-C and exit when the driver dies;
    import the ``preload`` modules (a module that fails to import here fails
    again, with its message, in the task that needs it).

    With the forkserver context the worker's parent is the fork server, and
    the fork server waits for its workers, so neither notices a SIGKILLed
    driver on its own; a daemon thread here polls the driver's pid. On Linux
    the worker also asks for SIGKILL when its parent (the fork server) dies.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1: PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    parent = os.getppid()
    threading.Thread(target=_watch, args=(driver_pid, parent), daemon=True,
                     name="catchme-driver-watch").start()
    for name in preload:
        try:
            importlib.import_module(name)
        except Exception:  # noqa: BLE001 - the task that needs it says why
            pass


def _watch(driver_pid: int, parent: int) -> None:
    while _alive(driver_pid) and os.getppid() == parent:
        time.sleep(WATCH_INTERVAL)
    os._exit(1)  # no cleanup: the results had nowhere to go


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, killed but not yet reaped, does not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, someone else's: the pid was reused
        return False
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except (OSError, IndexError):
        return True  # no /proc (macOS): kill(pid, 0) is all there is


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
        if not self._own:
            self.client = target
        elif isinstance(target, str):
            self.client = _connect(distributed, target)
        else:
            self.client = distributed.Client(target)

    def submit(self, fn, *args):
        # pure=False: identical args must still run (no result deduplication).
        return self.client.submit(fn, *args, pure=False)

    def as_completed(self, futures):
        return self._distributed.as_completed(list(futures))

    def abort(self, futures):
        self.client.cancel(list(futures))

    def close(self):
        if self._own:
            self.client.close()

    def describe(self):
        return f"dask ({self.client.scheduler.address})"

    def workers(self) -> int:
        """Worker threads of the cluster now (Dask runs one task per thread)."""
        try:
            info = self.client.scheduler_info()["workers"]
            return max(1, sum(int(w.get("nthreads", 1)) for w in info.values()))
        except Exception:  # a cluster that cannot say: count one
            return 1


def _connect(distributed, address: str):
    """A client on ``address``, or :class:`SchedulerUnreachable` within the timeout."""
    try:
        # Dask retries until its timeout; leave room for the client's own start and stop.
        return distributed.Client(address, timeout=CONNECT_TIMEOUT - 1.0)
    except (OSError, TimeoutError, ValueError) as e:
        why = f" ({e})" if isinstance(e, ValueError) else ""
        raise SchedulerUnreachable(
            f"cannot reach the Dask scheduler at {address} within {CONNECT_TIMEOUT:g} s{why}; "
            "start it with `dask scheduler` or drop --scheduler") from None


def make_executor(spec=None, max_workers: int | None = None, preload=()) -> Executor:
    """An executor from a spec.

    Parameters
    ----------
    spec : None, str, Executor, distributed.Client or LocalCluster
        ``None`` or ``"local"``: process pool; ``"serial"``: in-process;
        any other string: Dask scheduler address; an executor is returned as is.
    max_workers : int, optional
        Pool size for the local executor.
    preload : sequence of str
        Modules the local executor's workers import as they start (:class:`LocalExecutor`).
    """
    if isinstance(spec, Executor):
        return spec
    if spec is None or spec == "local":
        return LocalExecutor(max_workers, preload)
    if spec == "serial":
        return SerialExecutor()
    return DaskExecutor(spec)
