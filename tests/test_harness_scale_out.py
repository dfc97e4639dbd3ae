"""Scale-out (issue 22, point 5): the same simulator sweep gives identical rows
in this process, on the local pool, on a Dask LocalCluster and on a scheduler
address; every execution records its throughput per worker."""
import json

import pytest

from catchme.eval.harness import DaskExecutor, LocalExecutor, SweepSettings, all_cells, comparable_rows, run_sweep
from catchme.eval.harness.protocols import PROTOCOLS, Cell
from catchme.eval.harness.report import _throughput_md
from catchme.eval.harness.runner import throughput


def short(cell, duration):
    return Cell(cell.protocol, cell.cell, cell.policy, {**cell.params, "duration": duration})


# heuristic (as flown) in three protocols and the MPC in one: chases, the cage, focus
CELLS = ([short(c, 1.5) for c in all_cells(["avoid-stop"])[:2]] + [short(PROTOCOLS["focus"].make_cells()[1], 1.5)]
         + [short(c, 1.0) for c in all_cells(["cage"], policy="mpc")])
SWEEP = SweepSettings(runs=2, chunk_size=1, progress=False)


def test_throughput_per_worker():
    t = throughput("local process pool (2 workers)", 2, 10, 5.0, 100.0)
    assert (t["runs_per_s"], t["runs_per_s_per_worker"], t["simulated_s_per_s_per_worker"]) == (2.0, 1.0, 10.0)
    assert throughput("serial", 0, 1, 0.0, 1.0)["workers"] == 1  # never a division by zero
    line = " ".join(_throughput_md(t))
    assert "2 worker(s)" in line and "1 runs and 10 simulated seconds per second per worker" in line
    assert _throughput_md(None) == []


def test_serial_sweep_records_throughput(tmp_path):
    cells = all_cells(["cage"])
    res = run_sweep(cells, "toy", tmp_path, SweepSettings(runs=3, progress=False), executor="serial")
    t = json.loads((tmp_path / "manifest.json").read_text())["throughput"]
    assert res.throughput == t and t["workers"] == 1 and t["runs"] == res.computed == 3 * len(cells)
    again = run_sweep(cells, "toy", tmp_path, SweepSettings(runs=3, progress=False), executor="serial")
    assert again.computed == 0 and again.throughput is None  # nothing ran: the manifest keeps the last one
    assert json.loads((tmp_path / "manifest.json").read_text())["throughput"] == t


@pytest.mark.slow
def test_simulator_rows_identical_on_every_executor(tmp_path):
    distributed = pytest.importorskip("distributed")
    serial = run_sweep(CELLS, "sim", tmp_path / "serial", SWEEP, executor="serial")
    rows = comparable_rows(serial.table)
    assert len(rows) == 2 * len(CELLS) and all(r["outcome"] != "error" for r in rows)
    with LocalExecutor(max_workers=2) as ex:
        local = run_sweep(CELLS, "sim", tmp_path / "local", SWEEP, executor=ex)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with DaskExecutor(cluster) as ex:
            dask = run_sweep(CELLS, "sim", tmp_path / "dask", SWEEP, executor=ex)
        by_addr = run_sweep(CELLS, "sim", tmp_path / "addr", SWEEP, executor=cluster.scheduler_address)
    for res in (local, dask, by_addr):
        assert comparable_rows(res.table) == rows
    assert local.throughput["workers"] == dask.throughput["workers"] == by_addr.throughput["workers"] == 2
    assert "dask" in dask.throughput["executor"] and by_addr.throughput["runs"] == len(rows)


def test_simulator_rows_identical_on_a_threaded_local_cluster(tmp_path):
    """The cluster path in the fast tier: an in-process LocalCluster (threads), by
    object and by scheduler address, against this process."""
    distributed = pytest.importorskip("distributed")
    cells = [short(c, 0.5) for c in all_cells(["avoid-stop"])[:2]]
    sweep = SweepSettings(runs=2, chunk_size=1, progress=False)
    rows = comparable_rows(run_sweep(cells, "sim", tmp_path / "serial", sweep, executor="serial").table)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        with DaskExecutor(cluster) as ex:
            dask = run_sweep(cells, "sim", tmp_path / "dask", sweep, executor=ex)
        by_addr = run_sweep(cells, "sim", tmp_path / "addr", sweep, executor=cluster.scheduler_address)
    assert len(rows) == 4 and comparable_rows(dask.table) == rows == comparable_rows(by_addr.table)
    assert dask.throughput["workers"] == by_addr.throughput["workers"] == 2


def test_compare_executors_says_identical_and_per_worker(tmp_path):
    distributed = pytest.importorskip("distributed")
    from catchme.eval.harness.scaleout import compare_executors

    cells = [short(c, 0.5) for c in all_cells(["avoid-stop"])[:1]]

    def threads():
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None)

        class Own:
            def __enter__(self):
                self.ex = DaskExecutor(cluster)
                return self.ex

            def __exit__(self, *exc):
                self.ex.close()
                cluster.close()
        return Own()

    lines = []
    res = compare_executors(cells, SweepSettings(runs=2), {"serial": "serial", "threads": threads}, out_dir=tmp_path,
                            progress=lines.append)
    assert res["identical"] and res["rows"] == 2 and set(res["executors"]) == {"serial", "threads"}
    assert res["executors"]["threads"]["workers"] == 2 and res["executors"]["serial"]["workers"] == 1
    assert len(lines) == 2 and "per worker; rows identical to serial's" in lines[1]


def test_bench_executors_unknown_protocol_is_one_line(capsys):
    from catchme.eval import cli

    assert cli.main(["bench", "executors", "--protocol", "nope"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("catchme bench: --protocol nope: no such protocol") and len(err.splitlines()) == 1
