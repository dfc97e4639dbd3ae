"""Serial, local pool and Dask executors give identical rows for the same seeds."""
import pytest

from catchme.eval.harness import DaskExecutor, LocalExecutor, SweepSettings, all_cells, comparable_rows, run_sweep

CELLS = all_cells(["detection", "focus", "avoid-wall", "cage"]) + all_cells(["cage"], policy="mpc")
SWEEP = SweepSettings(runs=6, chunk_size=5, progress=False)


@pytest.fixture(scope="module")
def serial_rows(tmp_path_factory):
    res = run_sweep(CELLS, "toy", tmp_path_factory.mktemp("serial"), SWEEP, executor="serial")
    return comparable_rows(res.table)


@pytest.mark.slow
def test_local_pool_matches_serial(tmp_path, serial_rows):
    with LocalExecutor(max_workers=2) as ex:
        res = run_sweep(CELLS, "toy", tmp_path, SWEEP, executor=ex)
    assert res.computed == len(serial_rows) and comparable_rows(res.table) == serial_rows


@pytest.mark.slow
def test_dask_local_cluster_matches_serial(tmp_path, serial_rows):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with DaskExecutor(cluster) as ex:
            res = run_sweep(CELLS, "toy", tmp_path, SWEEP, executor=ex)
            assert "dask" in ex.describe()
        # and by scheduler address, as `--scheduler ADDR` does
        by_addr = run_sweep(CELLS, "toy", tmp_path / "addr", SWEEP, executor=cluster.scheduler_address)
    assert res.computed == len(serial_rows) and comparable_rows(res.table) == serial_rows
    assert comparable_rows(by_addr.table) == serial_rows
    # the same directory then resumes under another executor with nothing to do
    assert run_sweep(CELLS, "toy", tmp_path, SWEEP, executor="serial").computed == 0


# --- failure modes: unreachable scheduler, dead driver, abort -------------------------

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

from catchme.eval.errors import UserError
from catchme.eval.harness.executors import CONNECT_TIMEOUT, SchedulerUnreachable

linux_only = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
REPO = Path(__file__).resolve().parent.parent


def _stat(pid):
    """(ppid, state, start time) of a process from /proc, or None when gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return int(fields[1]), fields[0], int(fields[19])


def _descendants(root):
    """{pid: start time} of every process below ``root``."""
    kids = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and (st := _stat(int(d.name))):
            kids.setdefault(st[0], []).append((int(d.name), st[2]))
    out, todo = {}, [root]
    while todo:
        for pid, start in kids.get(todo.pop(), []):
            out[pid] = start
            todo.append(pid)
    return out


def _running(procs):
    """The pids of ``procs`` ({pid: start time}) that still run: not gone, not a zombie,
    and not a reused pid."""
    return sorted(p for p, start in procs.items()
                  if (st := _stat(p)) and st[1] not in "ZX" and st[2] == start)


def _wait_gone(procs, deadline=10.0):
    t_end = time.monotonic() + deadline
    while _running(procs) and time.monotonic() < t_end:
        time.sleep(0.2)
    return _running(procs)


DRIVER = textwrap.dedent("""
    import sys, time
    from catchme.eval.harness.executors import LocalExecutor
    ex = LocalExecutor(2)
    futures = [ex.submit(time.sleep, 120) for _ in range(4)]
    while len(ex._pool._processes) < 2 or not any(f.running() for f in futures):
        time.sleep(0.05)
    print("ready", flush=True)
    {after}
""")


@pytest.mark.slow
@linux_only
def test_killed_driver_leaves_no_worker(tmp_path):
    drv = subprocess.Popen([sys.executable, "-c", DRIVER.format(after="time.sleep(120)")], cwd=REPO,
                           stdout=subprocess.PIPE, stderr=(tmp_path / "stderr").open("w"), text=True)
    try:
        assert drv.stdout.readline().strip() == "ready"
        procs = _descendants(drv.pid)
        # two workers under the fork server, the fork server, the resource tracker
        assert len(procs) >= 3, procs
    finally:
        drv.send_signal(signal.SIGKILL)
        drv.wait()
    assert _wait_gone(procs) == []


@linux_only
def test_abort_stops_running_workers(tmp_path):
    after = "sys.stdin.readline(); ex.abort(futures); print('aborted', flush=True); time.sleep(120)"
    drv = subprocess.Popen([sys.executable, "-c", DRIVER.format(after=after)], cwd=REPO,
                           stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=(tmp_path / "stderr").open("w"), text=True)
    try:
        assert drv.stdout.readline().strip() == "ready"
        # the workers are the fork server's children, not the driver's
        workers = {p: s for p, s in _descendants(drv.pid).items() if _stat(p)[0] != drv.pid}
        assert len(workers) == 2, workers
        drv.stdin.write("go\n")
        drv.stdin.flush()
        assert drv.stdout.readline().strip() == "aborted"
        assert _wait_gone(workers) == []  # the driver still runs: abort, not its death, did it
        assert drv.poll() is None
    finally:
        drv.kill()
        drv.wait()


@pytest.mark.parametrize("bad", [0, -2])
def test_local_executor_refuses_no_workers(bad):
    with pytest.raises(ValueError, match="max_workers must be >= 1"):
        LocalExecutor(bad)


@pytest.mark.slow
def test_unreachable_scheduler_is_a_user_error_within_the_timeout():
    pytest.importorskip("distributed")
    t0 = time.monotonic()
    # port 1 on loopback: nothing listens there (tcpmux), the connection is refused
    with pytest.raises(SchedulerUnreachable, match=r"cannot reach the Dask scheduler at "
                       r"tcp://127\.0\.0\.1:1 within 5 s; start it with `dask scheduler`"):
        DaskExecutor("tcp://127.0.0.1:1")
    assert time.monotonic() - t0 < CONNECT_TIMEOUT + 1.0  # a deadline, not a speed goal
    assert issubclass(SchedulerUnreachable, UserError)


def _loaded(name):
    import sys

    return name in sys.modules


def test_preloaded_workers_start_at_once_with_their_modules():
    """``preload``: the workers start with the executor and import the modules
    (one that does not import is skipped: the task needing it says why)."""
    from catchme.eval.harness.executors import LocalExecutor

    ex = LocalExecutor(2, preload=("catchme.eval.sim.people_native", "no_such_module_here"))
    try:
        assert len(ex._pool._processes) == 2  # started before any task of ours
        futs = [ex.submit(_loaded, "catchme.eval.sim.people_native") for _ in range(4)]
        assert all(f.result() for f in futs)
    finally:
        ex.close()


def test_on_submitted_is_called_once_the_runs_are_out(tmp_path):
    calls = []
    cells = CELLS[:1]
    run_sweep(cells, "toy", tmp_path, SweepSettings(runs=4, progress=False), executor="serial",
              on_submitted=lambda: calls.append(1))
    assert calls == [1]
    run_sweep(cells, "toy", tmp_path, SweepSettings(runs=4, progress=False), executor="serial",
              on_submitted=lambda: calls.append(2))  # every run reused: nothing submitted
    assert calls == [1]
