"""Evaluation harness: the thesis's eight protocols as a Monte-Carlo sweep.

Simulator-agnostic: a sweep calls an *episode function*
``episode_fn(cell, seed) -> dict`` (see :mod:`catchme.eval.harness.episode`); the
simulator plugs in through :mod:`catchme.eval.harness.simhook`, tests use
:func:`catchme.eval.harness.episode.toy_episode`.

Modules: ``protocols`` (cells and thesis numbers), ``seeds`` (common random
numbers), ``episode`` (hook and row), ``executors`` (local pool / Dask),
``store`` (Parquet + manifest), ``runner`` (the sweep), ``stats``.
"""
from .episode import ERROR, OUTCOME_FIELDS, toy_episode
from .executors import DaskExecutor, LocalExecutor, SerialExecutor, make_executor
from .policies import POLICIES, PolicyEntry, register_policy
from .protocols import PROTOCOLS, Cell, Metric, Protocol, all_cells, register_protocol, scenario_protocol
from .runner import SweepResult, SweepSettings, run_sweep
from .seeds import run_seed
from .store import TIMING_COLUMNS, ResultStore, comparable_rows, open_results

__all__ = [
    "ERROR", "OUTCOME_FIELDS", "toy_episode", "DaskExecutor", "LocalExecutor", "SerialExecutor",
    "make_executor", "PROTOCOLS", "Cell", "Metric", "Protocol", "all_cells", "register_protocol",
    "scenario_protocol", "POLICIES", "PolicyEntry", "register_policy", "SweepResult", "SweepSettings",
    "run_sweep", "run_seed", "TIMING_COLUMNS", "ResultStore", "comparable_rows", "open_results",
]
