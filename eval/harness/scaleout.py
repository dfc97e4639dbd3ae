"""One sweep on several executors: identical rows, throughput per worker.

:func:`compare_executors` runs the same cells and seeds on each executor it is
given (the local pool first, as the reference) into its own fresh results
folder and reports, per executor, its throughput
(:func:`catchme.eval.harness.runner.throughput`) and whether its rows equal
the reference's, timing columns aside (:func:`catchme.eval.harness.store.comparable_rows`).
``catchme bench executors`` is its command line.
"""
from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Callable

from .protocols import Cell
from .runner import SweepSettings, run_sweep
from .store import comparable_rows


def compare_executors(cells: list[Cell], sweep: SweepSettings, executors: dict, episode: str = "sim",
                      out_dir: Path | None = None, progress: Callable[[str], None] | None = print) -> dict:
    """Run ``cells`` under ``sweep`` on each executor and compare the rows.

    Parameters
    ----------
    cells : list of Cell
    sweep : SweepSettings
        The same master seed and runs for every executor (``progress`` is turned off).
    executors : dict
        Name -> executor spec (see :func:`catchme.eval.harness.executors.make_executor`,
        or a zero-argument callable returning a context manager that yields one,
        e.g. a ``LocalCluster``'s). The first is the reference.
    out_dir : path, optional
        Parent of the per-executor results folders (default: a temporary folder, removed).

    Returns
    -------
    dict
        ``rows`` (the reference's count), ``identical`` (every executor gave the
        reference's rows) and ``executors``: per name, its throughput and ``same_rows``.
    """
    from dataclasses import replace

    sweep = replace(sweep, progress=False)
    tmp = tempfile.TemporaryDirectory(prefix="catchme-executors-") if out_dir is None else None
    base = Path(tmp.name if tmp is not None else out_dir)
    try:
        ref, out = None, {}
        for name, spec in executors.items():
            if callable(spec):
                with spec() as ex:
                    res = run_sweep(cells, episode, base / name, sweep, executor=ex)
            else:
                res = run_sweep(cells, episode, base / name, sweep, executor=spec)
            rows = comparable_rows(res.table)
            ref = rows if ref is None else ref
            out[name] = {**(res.throughput or {}), "same_rows": rows == ref, "errors": sum(r["outcome"] == "error"
                                                                                             for r in rows)}
            if progress is not None:
                t = out[name]
                progress(f"{name}: {t['runs']} runs in {t['wall_s']:.1f} s on {t['workers']} worker(s), "
                         f"{t['runs_per_s_per_worker']:.3g} runs/s and {t['simulated_s_per_s_per_worker']:.3g} "
                         f"simulated s/s per worker; rows {'identical to' if t['same_rows'] else 'DIFFER from'} "
                         f"{next(iter(executors))}'s")
        return {"rows": len(ref or []), "identical": all(v["same_rows"] for v in out.values()), "executors": out}
    finally:
        if tmp is not None:
            tmp.cleanup()


class local_cluster:
    """A Dask ``LocalCluster`` of ``workers`` single-threaded worker processes,
    as a context manager yielding a :class:`catchme.eval.harness.executors.DaskExecutor`."""

    def __init__(self, workers: int):
        self.workers = workers

    def __enter__(self):
        import distributed

        from .executors import DaskExecutor

        self._cluster = distributed.LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                                 dashboard_address=None)
        self._ex = DaskExecutor(self._cluster)
        return self._ex

    def __exit__(self, *exc):
        self._ex.close()
        self._cluster.close()
