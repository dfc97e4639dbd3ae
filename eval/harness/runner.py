"""The Monte-Carlo runner: plan runs, skip finished ones, execute, store.

Runs are grouped into chunks (one task and one Parquet file each). Results
are written by this (driver) process only, so workers need no shared disk.
"""
from __future__ import annotations

import math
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
        Root of every run seed (see :mod:`catchme.eval.harness.seeds`); >= 0.
    runs : int, dict or None
        Runs per cell (>= 1); a dict maps protocol id to runs; ``None`` (or a
        protocol missing from the dict) uses the protocol's ``default_runs``.
    chunk_size : int
        Runs per task and per chunk file. Larger: less overhead; smaller: less
        work lost when a sweep is killed.
    settings : dict
        Further settings the outcomes depend on; part of each run's tree and
        ``settings_hash``, so changed settings never reuse old rows.
    progress : bool
        Show a tqdm progress bar.
    retry_errors : bool
        Redo runs stored as errors (default). False keeps them as they are.
    """

    master_seed: int = 20230601
    runs: int | dict | None = None
    chunk_size: int = 10
    settings: dict = field(default_factory=dict)
    progress: bool = True
    retry_errors: bool = True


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
        Chunks found bad and redone (:class:`catchme.eval.harness.store.Problem`).
    wall_time : float
        Seconds spent in :func:`run_sweep`.
    stale, retried : int
        Stored rows retired because what they depend on changed, and stored
        error rows retired to be run again (both moved to ``superseded/``).
    throughput : dict or None
        The runs executed now (None when none were): :func:`throughput`'s
        figures, also kept in the manifest (``throughput``) for the report.
    """

    table: pa.Table
    computed: int
    reused: int
    problems: list
    wall_time: float
    stale: int = 0
    retried: int = 0
    throughput: dict | None = None


def throughput(executor: str, workers: int, runs: int, wall: float, simulated: float) -> dict:
    """Throughput of executed runs, in all and per worker.

    Parameters
    ----------
    executor : str
        What ran them (``Executor.describe()``).
    workers : int
        Tasks the executor runs at once (``Executor.workers()``).
    runs : int
        Runs executed.
    wall : float
        Seconds from the first submission to the last result.
    simulated : float
        Sum of the runs' ``flight_time`` (s).
    """
    w, t = max(1, int(workers)), max(float(wall), 1e-9)
    return {"executor": executor, "workers": w, "runs": int(runs), "wall_s": float(wall),
            "runs_per_s": runs / t, "runs_per_s_per_worker": runs / t / w,
            "simulated_s_per_s_per_worker": simulated / t / w}


def cell_tree(cell: Cell, deps: dict, settings: dict, episode_name: str) -> str:
    """The digest of everything the rows of ``cell`` depend on except the
    cell's own parameters: sources, scenario, calibration, policy settings."""
    return settings_hash("tree", deps, settings, episode_name)


def cell_settings_hash(cell: Cell, tree: str) -> str:
    """The hash of everything a run depends on except its seed."""
    return settings_hash(cell.describe(), tree)


def _runs_for(cell: Cell, sweep: SweepSettings) -> int:
    n = sweep.runs.get(cell.protocol) if isinstance(sweep.runs, dict) else sweep.runs
    if n is None:
        n = PROTOCOLS[cell.protocol].default_runs if cell.protocol in PROTOCOLS else 100
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"runs per cell must be a whole number >= 1, got {n!r} for {cell.protocol}")
    return n


#: Most runs one sweep plans: every run is a planned spec in memory before the
#: first starts (and at 1 s a run, a million take 6 days on 2 cores).
MAX_SWEEP_RUNS = 1_000_000


class SweepTooLarge(ValueError):
    """A sweep asks for more than :data:`MAX_SWEEP_RUNS` runs."""


def sweep_size(cells: list[Cell], sweep: SweepSettings) -> int:
    """The number of runs ``cells`` plan under ``sweep``, counted without planning them.

    Parameters
    ----------
    cells : list of Cell
    sweep : SweepSettings
        Its ``runs`` (per cell, per protocol or the protocols' defaults).

    Returns
    -------
    int

    Raises
    ------
    SweepTooLarge
        Above :data:`MAX_SWEEP_RUNS`: one line with the count and what to give instead.
    """
    n = sum(_runs_for(c, sweep) for c in cells)
    if n > MAX_SWEEP_RUNS:
        raise SweepTooLarge(f"the sweep asks for {n} runs ({len(cells)} cells), above the limit of "
                            f"{MAX_SWEEP_RUNS}; give fewer --runs or fewer protocols and policies")
    return n


def plan(cells: list[Cell], sweep: SweepSettings, episode: str | Callable, version: str) -> list[ep.RunSpec]:
    """Every run of the sweep, in canonical order (at most :data:`MAX_SWEEP_RUNS`)."""
    sweep_size(cells, sweep)
    fn = ep.resolve(episode)
    name = ep.episode_name(fn)
    if isinstance(sweep.master_seed, bool) or not isinstance(sweep.master_seed, int) or sweep.master_seed < 0:
        raise ValueError(f"master seed must be a whole number >= 0, got {sweep.master_seed!r}")
    keys = [c.key for c in cells]
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise ValueError(f"cell {'/'.join(dup)} is planned twice; give each policy one label")
    specs = []
    for cell in sorted(cells, key=lambda c: c.key):
        n = _runs_for(cell, sweep)
        tree = cell_tree(cell, ep.dependencies(fn, cell), sweep.settings, name)
        h = cell_settings_hash(cell, tree)
        specs += [ep.RunSpec(cell, i, run_seed(sweep.master_seed, cell, i), h, version, tree) for i in range(n)]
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


#: Simulated seconds assumed for a run whose cell gives no ``duration`` (the
#: single approaches: their scenarios fly 8 s).
_SHORT_RUN_S = 8.0


def _longest_first(chunks: list[list[ep.RunSpec]]) -> list[list[ep.RunSpec]]:
    """The chunks in submission order: the cells with the longest runs first
    (stable: canonical order among equals), so the pool does not end on one
    worker flying a long cell's last chunk while the other idles. The order
    changes no row: every run has its own seed."""
    return sorted(chunks, key=lambda c: -float(c[0].cell.params.get("duration", _SHORT_RUN_S)))


def run_sweep(cells: list[Cell], episode: str | Callable, out_dir, sweep: SweepSettings = SweepSettings(),
              executor: Executor | str | None = None, command: list[str] | None = None,
              on_submitted: Callable[[], None] | None = None) -> SweepResult:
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
        See :func:`catchme.eval.harness.executors.make_executor` (default: local pool).
    command : list of str, optional
        Command line recorded in the manifest (default ``sys.argv``).
    on_submitted : callable, optional
        Called once the runs are submitted, when the driver has only to wait
        for them (``catchme reproduce`` imports its report's modules then).

    Returns
    -------
    SweepResult
    """
    t0 = time.perf_counter()
    with DirectoryLock(out_dir):
        table, computed, total, problems, stale, retried, tput = _sweep(cells, episode, out_dir, sweep, executor,
                                                                        command, on_submitted)
    return SweepResult(table, computed, total - computed, problems, time.perf_counter() - t0, stale, retried, tput)


def _sweep(cells, episode, out_dir, sweep, executor, command, on_submitted=None):
    fn = ep.resolve(episode)
    name = ep.episode_name(fn)
    version = code_version()
    specs = plan(cells, sweep, fn, version)
    store = ResultStore(out_dir, identity={"master_seed": sweep.master_seed}, meta={
        "episode": name, "code_version": version, "versions": library_versions(),
        "command": list(sys.argv if command is None else command), "settings": sweep.settings,
        "cells": [c.describe() for c in sorted(cells, key=lambda c: c.key)],
    })
    problems = store.verify()[1]
    stale, retried = _retire(store, specs, sweep.retry_errors)
    done = store.done_keys()
    todo = [s for s in specs if _key(s) not in done]
    chunks = _longest_first(_chunks(todo, max(1, sweep.chunk_size)))
    computed, simulated, tput = 0, 0.0, None
    if chunks:
        owned = not isinstance(executor, Executor)
        ex = make_executor(executor)
        store.update_meta(executor=ex.describe())
        workers = ex.workers()
        t_start = time.perf_counter()
        futures = [ex.submit(ep.run_chunk, episode, c) for c in chunks]
        if on_submitted is not None:
            on_submitted()
        bar = tqdm(total=len(todo), disable=not sweep.progress, unit="run", desc="episodes")
        finished = False
        try:
            for fut in ex.as_completed(futures):
                rows = fut.result()
                store.write_chunk(rows)
                computed += len(rows)
                simulated += sum(_seconds(r.get("flight_time")) for r in rows)
                bar.update(len(rows))
            finished = True
            tput = throughput(ex.describe(), workers, computed, time.perf_counter() - t_start, simulated)
            store.update_meta(throughput=tput)
        finally:
            bar.close()
            if finished:
                ex.cancel(futures)
                if owned:
                    ex.close()
            else:  # interrupted or failed: stop the workers now, not after their tasks
                (ex.abort if hasattr(ex, "abort") else ex.cancel)(futures)
                if owned:
                    ex.close()
    return _select(store.read(), specs), computed, len(specs), problems, stale, retried, tput


def _seconds(x) -> float:
    """A row's flight time, 0 when it has none (an error row)."""
    return float(x) if isinstance(x, (int, float)) and math.isfinite(x) else 0.0


def _retire(store: ResultStore, specs: list[ep.RunSpec], retry_errors: bool) -> tuple[int, int]:
    """Retire stored rows that must not be reused: those of a planned run with
    another settings hash, those of a planned (protocol, policy) from another
    tree (so one folder never mixes trees), and error rows when retried."""
    want = {(s.cell.protocol, s.cell.cell, s.cell.policy, s.run_index, s.seed): s.settings_hash for s in specs}
    trees = {(s.cell.protocol, s.cell.policy): s.tree for s in specs}
    counts = {"stale": 0, "retried": 0}

    def drop(r) -> bool:
        run = (r["protocol"], r["cell"], r["policy"], r["run_index"], r["seed"])
        tree = trees.get((r["protocol"], r["policy"]))
        if (run in want and r["settings_hash"] != want[run]) or (tree is not None and r["tree"] != tree):
            counts["stale"] += 1
            return True
        if retry_errors and run in want and r["outcome"] == ep.ERROR:
            counts["retried"] += 1
            return True
        return False

    store.retire(drop)
    return counts["stale"], counts["retried"]


def _key(s: ep.RunSpec) -> tuple:
    return (s.cell.protocol, s.cell.cell, s.cell.policy, s.run_index, s.seed, s.settings_hash)


def _select(table: pa.Table, specs: list[ep.RunSpec]) -> pa.Table:
    """The rows of the planned runs only (a directory may hold more)."""
    wanted = {_key(s) for s in specs}
    cols = [table[c].to_pylist() for c in ("protocol", "cell", "policy", "run_index", "seed", "settings_hash")]
    mask = pa.array([k in wanted for k in zip(*cols)], type=pa.bool_())
    return table.filter(mask)
