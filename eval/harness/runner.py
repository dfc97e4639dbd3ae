"""The Monte-Carlo runner: plan runs, skip finished ones, execute, store.

Runs are grouped into chunks (one task and one Parquet file each). Results
are written by this (driver) process only, so workers need no shared disk.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from typing import Callable

import pyarrow as pa
from tqdm.auto import tqdm

from . import episode as ep
from .executors import Executor, make_executor
from .protocols import PROTOCOLS, Cell
from .provenance import code_version, library_versions, settings_hash
from .seeds import run_seed
from .store import DirectoryLock, ResultStore


@dataclass(frozen=True)
class SweepSettings:
    """How a sweep is run.

    Attributes
    ----------
    master_seed : int
        Root of every run seed (see :mod:`eval.harness.seeds`).
    runs : int, dict or None
        Runs per cell; a dict maps protocol id to runs; ``None`` (or a protocol
        missing from the dict) uses the protocol's ``default_runs``.
    chunk_size : int
        Runs per task and per chunk file. Larger: less overhead; smaller: less
        work lost when a sweep is killed.
    settings : dict
        Simulator settings/calibration the outcomes depend on; part of each
        run's ``settings_hash`` so changed settings never reuse old rows.
    progress : bool
        Show a tqdm progress bar.
    """

    master_seed: int = 20230601
    runs: int | dict | None = None
    chunk_size: int = 10
    settings: dict = field(default_factory=dict)
    progress: bool = True


@dataclass
class SweepResult:
    """Outcome of :func:`run_sweep`.

    Attributes
    ----------
    table : pyarrow.Table
        Rows of the planned runs, canonical order.
    computed, reused : int
        Runs executed now, and runs found already finished.
    problems : list
        Chunks found bad and redone (:class:`eval.harness.store.Problem`).
    wall_time : float
        Seconds spent in :func:`run_sweep`.
    """

    table: pa.Table
    computed: int
    reused: int
    problems: list
    wall_time: float


def cell_settings_hash(cell: Cell, settings: dict, episode_name: str) -> str:
    """The hash of everything a run depends on except its seed."""
    return settings_hash(cell.protocol, cell.cell, cell.policy, cell.params, settings, episode_name)


def plan(cells: list[Cell], sweep: SweepSettings, episode_name: str, version: str) -> list[ep.RunSpec]:
    """Every run of the sweep, in canonical order."""
    specs = []
    for cell in sorted(cells, key=lambda c: c.key):
        n = sweep.runs.get(cell.protocol) if isinstance(sweep.runs, dict) else sweep.runs
        n = PROTOCOLS[cell.protocol].default_runs if n is None else n
        h = cell_settings_hash(cell, sweep.settings, episode_name)
        specs += [ep.RunSpec(cell, i, run_seed(sweep.master_seed, cell, i), h, version) for i in range(n)]
    return specs


def _chunks(specs: list[ep.RunSpec], size: int) -> list[list[ep.RunSpec]]:
    """Consecutive runs of one cell per chunk (never mixing cells)."""
    out: list[list[ep.RunSpec]] = []
    for s in specs:
        if out and out[-1][0].cell.key == s.cell.key and len(out[-1]) < size:
            out[-1].append(s)
        else:
            out.append([s])
    return out


def run_sweep(cells: list[Cell], episode: str | Callable, out_dir, sweep: SweepSettings = SweepSettings(),
              executor: Executor | str | None = None, command: list[str] | None = None) -> SweepResult:
    """Run (or finish) a sweep and return its rows.

    Parameters
    ----------
    cells : list of Cell
        What to run; each cell gets ``sweep.runs`` runs (or its protocol's default).
    episode : str or callable
        Episode function or its name (``"toy"``, ``"sim"``, ``"module:function"``);
        a name is resolved on the workers.
    out_dir : path-like
        Results directory; finished runs found there are not redone.
    sweep : SweepSettings
    executor : Executor, str or None
        See :func:`eval.harness.executors.make_executor` (default: local pool).
    command : list of str, optional
        Command line recorded in the manifest (default ``sys.argv``).

    Returns
    -------
    SweepResult
    """
    t0 = time.perf_counter()
    with DirectoryLock(out_dir):
        table, computed, total, problems = _sweep(cells, episode, out_dir, sweep, executor, command)
    return SweepResult(table, computed, total - computed, problems, time.perf_counter() - t0)


def _sweep(cells, episode, out_dir, sweep, executor, command):
    fn = ep.resolve(episode)
    name = ep.episode_name(fn)
    version = code_version()
    specs = plan(cells, sweep, name, version)
    store = ResultStore(out_dir, identity={"master_seed": sweep.master_seed}, meta={
        "episode": name, "code_version": version, "versions": library_versions(),
        "command": list(sys.argv if command is None else command), "settings": sweep.settings,
        "cells": [{"protocol": c.protocol, "cell": c.cell, "policy": c.policy, "params": c.params}
                  for c in sorted(cells, key=lambda c: c.key)],
    })
    problems = store.verify()[1]
    done = store.done_keys()
    todo = [s for s in specs if _key(s) not in done]
    chunks = _chunks(todo, max(1, sweep.chunk_size))
    computed = 0
    if chunks:
        owned = not isinstance(executor, Executor)
        ex = make_executor(executor)
        store.update_meta(executor=ex.describe())
        futures = [ex.submit(ep.run_chunk, episode, c) for c in chunks]
        bar = tqdm(total=len(todo), disable=not sweep.progress, unit="run", desc="episodes")
        try:
            for fut in ex.as_completed(futures):
                rows = fut.result()
                store.write_chunk(rows)
                computed += len(rows)
                bar.update(len(rows))
        finally:
            bar.close()
            ex.cancel(futures)
            if owned:
                ex.close()
    return _select(store.read(), specs), computed, len(specs), problems


def _key(s: ep.RunSpec) -> tuple:
    return (s.cell.protocol, s.cell.cell, s.cell.policy, s.run_index, s.seed, s.settings_hash)


def _select(table: pa.Table, specs: list[ep.RunSpec]) -> pa.Table:
    """The rows of the planned runs only (a directory may hold more)."""
    wanted = {_key(s) for s in specs}
    cols = [table[c].to_pylist() for c in ("protocol", "cell", "policy", "run_index", "seed", "settings_hash")]
    mask = pa.array([k in wanted for k in zip(*cols)], type=pa.bool_())
    return table.filter(mask)
