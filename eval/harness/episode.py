"""The episode hook: what the harness asks of a simulator, and a toy stand-in.

An *episode function* has the signature ``episode_fn(cell, seed) -> dict`` and
must be importable by name (worker processes and Dask workers look it up by
module and qualified name). The returned outcome dict has the keys of
:data:`OUTCOME_FIELDS`; ``outcome`` and ``success`` are required, the rest
default to NaN. Extra keys are kept in the row's ``extra`` JSON column.
"""
from __future__ import annotations

import importlib
import inspect
import json
import math
import time
import traceback
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .protocols import Cell

EpisodeFn = Callable[[Cell, int], dict]

#: Outcome keys an episode function may return, with their defaults.
OUTCOME_FIELDS = {
    "outcome": None,  # str: "success", "crash", "caught", "lost", "timeout", ...
    "success": None,  # bool: the thesis's per-run success
    "flight_time": math.nan,  # s flown before crash/catch (or the whole episode)
    "possible_time": math.nan,  # s the episode could have lasted
    "min_separation": math.nan,  # m, closest drone-person distance
    "compute_time_per_step": math.nan,  # s, mean policy compute time per step
    "fallbacks": None,  # int: steps the policy fell back to a safe command (None: it does not say)
}

#: Outcome label of an episode that raised; its success is null, not False.
ERROR = "error"


@dataclass(frozen=True)
class RunSpec:
    """Everything a worker needs for one run (picklable, no live objects)."""

    cell: Cell
    run_index: int
    seed: int
    settings_hash: str
    code_version: str
    tree: str = ""


def resolve(episode: str | EpisodeFn) -> EpisodeFn:
    """An episode function from ``"toy"``, ``"sim"``, ``"module:function"`` or a callable."""
    if callable(episode):
        return episode
    aliases = {"toy": f"{__name__}:toy_episode", "sim": "catchme.eval.harness.simhook:simulator_episode"}
    module, _, name = aliases.get(episode, episode).partition(":")
    fn = importlib.import_module(module)
    for part in name.split("."):
        fn = getattr(fn, part)
    return fn


def episode_name(fn: EpisodeFn) -> str:
    """``module:qualname`` of an episode function, for the manifest."""
    return f"{fn.__module__}:{getattr(fn, '__qualname__', repr(fn))}"


def dependencies(fn: EpisodeFn, cell: Cell) -> dict:
    """What the rows of ``cell`` depend on besides the cell itself.

    An episode function may carry ``fn.dependencies(cell) -> dict`` (the
    simulator's names its sources, scenario, calibration and policy
    settings). Without it, the source file of the function's module stands in:
    editing the episode redoes its rows.
    """
    own = getattr(fn, "dependencies", None)
    if callable(own):
        return dict(own(cell))
    from .provenance import source_digest

    try:
        path = inspect.getsourcefile(fn)
    except TypeError:
        path = None
    return {"episode_source": source_digest([path]) if path else episode_name(fn)}


def _normalise(raw: dict) -> dict:
    if not isinstance(raw, dict):
        raise TypeError(f"episode function returned {type(raw).__name__}, expected dict")
    out = {k: raw.get(k, d) for k, d in OUTCOME_FIELDS.items()}
    if out["outcome"] is None or out["success"] is None:
        raise ValueError("episode outcome must contain 'outcome' and 'success'")
    out["outcome"] = str(out["outcome"])
    out["success"] = bool(out["success"])
    for k in ("flight_time", "possible_time", "min_separation", "compute_time_per_step"):
        out[k] = math.nan if out[k] is None else float(out[k])
    out["fallbacks"] = None if out["fallbacks"] is None else int(out["fallbacks"])
    extra = {k: v for k, v in raw.items() if k not in OUTCOME_FIELDS}
    out["extra"] = json.dumps(extra, sort_keys=True, default=str) if extra else ""
    out["message"] = ""
    return out


def run_one(episode_fn: EpisodeFn, spec: RunSpec) -> dict:
    """Run one episode and return its result row; never raises for the episode.

    An exception inside the episode (or a malformed outcome) becomes a row with
    ``outcome == "error"``, null ``success`` and the message, so no run is lost.
    """
    t0 = time.perf_counter()
    try:
        out = _normalise(episode_fn(spec.cell, spec.seed))
    except Exception as exc:  # noqa: BLE001 - every failure must become a row
        out = {k: math.nan for k in OUTCOME_FIELDS}
        out["fallbacks"] = None
        last = traceback.extract_tb(exc.__traceback__)[-1:] or [None]
        # an error that names its own cause (a policy's bad command) needs no place in the harness
        where = f" at {last[0].filename}:{last[0].lineno}" if last[0] and getattr(exc, "show_location", True) else ""
        out.update(outcome=ERROR, success=None, extra="",
                   message=f"{type(exc).__name__}: {exc}{where}")
    c = spec.cell
    return {
        "protocol": c.protocol, "cell": c.cell, "policy": c.policy,
        "run_index": spec.run_index, "seed": spec.seed, **out,
        "params": json.dumps(c.params, sort_keys=True),
        "settings_hash": spec.settings_hash, "tree": spec.tree, "code_version": spec.code_version,
        "wall_time": time.perf_counter() - t0,
    }


def run_chunk(episode: str | EpisodeFn, specs: list[RunSpec]) -> list[dict]:
    """Worker entry point: run a list of specs, one row each, in order."""
    fn = resolve(episode)
    return [run_one(fn, s) for s in specs]


# --------------------------------------------------------------------------- toy

#: Per-protocol success model of the toy episode, loosely shaped like the thesis.
_TOY_V50 = {"avoid-stop": 2.35, "avoid-through": 2.35, "avoid-wall": 1.9,
            "chase-open-space": 1.8, "chase-maze": 1.2, "chase-cage": 1.0}
_TOY_FOCUS = {"r3.0": 0.1, "r2.0": 0.95, "r1.0": 0.95, "r0.5": 0.3}
_TOY_MEAN_LIFE = {"open-space": 2000.0, "maze": 120.0, "cage": 150.0}


def toy_episode(cell: Cell, seed: int) -> dict:
    """A fast stand-in for the simulator: outcomes drawn from the seed alone.

    The same seed gives the same uniform draws for every policy (common random
    numbers); ``policy == "mpc"`` is made slightly better so paired tests have
    something to find. For tests and for exercising the harness only.
    """
    rng = np.random.default_rng(seed)
    u, w = rng.random(), rng.random()
    boost = 0.1 if cell.policy == "mpc" else 0.0
    p = cell.protocol
    res = {"min_separation": 0.2 + 0.8 * w, "compute_time_per_step": 1e-4}
    if p == "detection":
        ok = u < 0.8 + boost
        return {**res, "outcome": "success" if ok else "caught", "success": ok}
    if p == "focus":
        ok = u < min(1.0, _TOY_FOCUS[cell.cell] + boost)
        return {**res, "outcome": "success" if ok else "lost", "success": ok}
    if p in _TOY_V50:
        v = cell.params.get("approach_speed", cell.params.get("pursuer_speed"))
        p_crash = 1.0 / (1.0 + math.exp(-(v - _TOY_V50[p] - 2 * boost) / 0.15))
        crash = u < p_crash
        return {**res, "outcome": "crash" if crash else "success", "success": not crash}
    if p in _TOY_MEAN_LIFE:
        possible = cell.params.get("duration", 120.0)
        life = -math.log1p(-u) * _TOY_MEAN_LIFE[p] * (1 + 3 * boost)
        flown = min(life, possible)
        return {**res, "outcome": "success" if flown >= possible else "crash",
                "success": flown >= possible, "flight_time": flown, "possible_time": possible}
    raise KeyError(f"toy episode has no model for protocol {p!r}")
