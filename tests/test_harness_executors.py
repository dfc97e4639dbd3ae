"""Serial, local pool and Dask executors give identical rows for the same seeds."""
import pytest

from eval.harness import (DaskExecutor, LocalExecutor, SweepSettings, all_cells, comparable_rows,
                          run_sweep)

CELLS = all_cells(["detection", "focus", "avoid-wall", "cage"]) + all_cells(["cage"], policy="mpc")
SWEEP = SweepSettings(runs=6, chunk_size=5, progress=False)


@pytest.fixture(scope="module")
def serial_rows(tmp_path_factory):
    res = run_sweep(CELLS, "toy", tmp_path_factory.mktemp("serial"), SWEEP, executor="serial")
    return comparable_rows(res.table)


def test_local_pool_matches_serial(tmp_path, serial_rows):
    with LocalExecutor(max_workers=2) as ex:
        res = run_sweep(CELLS, "toy", tmp_path, SWEEP, executor=ex)
    assert res.computed == len(serial_rows) and comparable_rows(res.table) == serial_rows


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
