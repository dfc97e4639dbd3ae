"""Evaluation harness: the thesis's eight protocols as a Monte-Carlo sweep.

Simulator-agnostic: a sweep calls an *episode function*
``episode_fn(cell, seed) -> dict`` (see :mod:`eval.harness.episode`); the
simulator plugs in through :mod:`eval.harness.simhook`, tests use
:func:`eval.harness.episode.toy_episode`.

Modules: ``protocols`` (cells and thesis numbers), ``seeds`` (common random
numbers), ``episode`` (hook and row), ``executors`` (local pool / Dask),
``store`` (Parquet + manifest), ``runner`` (the sweep), ``stats``.
"""
from .episode import ERROR, OUTCOME_FIELDS, toy_episode
from .executors import DaskExecutor, LocalExecutor, SerialExecutor, make_executor
from .protocols import PROTOCOLS, Cell, Metric, all_cells
from .runner import SweepResult, SweepSettings, run_sweep
from .seeds import run_seed
from .store import TIMING_COLUMNS, ResultStore, comparable_rows, open_results

__all__ = [
    "ERROR", "OUTCOME_FIELDS", "toy_episode", "DaskExecutor", "LocalExecutor", "SerialExecutor",
    "make_executor", "PROTOCOLS", "Cell", "Metric", "all_cells", "SweepResult", "SweepSettings",
    "run_sweep", "run_seed", "TIMING_COLUMNS", "ResultStore", "comparable_rows", "open_results",
]
