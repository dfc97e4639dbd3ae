"""The simulator hook: from a harness cell to ``eval.sim`` and back.

The simulator developer fills in :func:`scenario_for` and :func:`outcome_from`;
:func:`simulator_episode` (alias ``"sim"`` for the runner) then plugs the
simulator into the harness. Until then it raises ``NotImplementedError``, which
the runner records as an ``error`` outcome per run.
"""
from __future__ import annotations

import importlib

from .protocols import Cell


def scenario_for(cell: Cell):
    """The simulator scenario of a cell.

    To fill in: load ``eval/scenarios/<cell.protocol>.toml`` and apply
    ``cell.params`` (``radius``, ``approach_speed``, ``duration``, ...).
    """
    raise NotImplementedError("scenario_for(cell): the cell -> scenario mapping is not wired yet")


def outcome_from(trajectory, cell: Cell) -> dict:
    """Reduce a ``Trajectory`` to an outcome dict (see ``episode.OUTCOME_FIELDS``).

    To fill in per the thesis metric: detection = switched to FOCUS before
    contact; focus = never lost; avoid-* = no crash; long tests = flight time
    and possible time. Also ``min_separation`` and ``compute_time_per_step``.
    """
    raise NotImplementedError("outcome_from(trajectory, cell) is not wired yet")


def settings() -> dict:
    """Simulator settings the outcomes depend on (calibration file contents,
    model version, ...), hashed into every run's ``settings_hash`` so that
    changing them never reuses old rows. To fill in; ``{}`` until then."""
    return {}


def wired(cell: Cell) -> tuple[bool, str]:
    """Whether the hook can run ``cell`` yet, and why not."""
    try:
        importlib.import_module("eval.sim")
        scenario_for(cell)
    except (ImportError, NotImplementedError) as exc:
        return False, str(exc)
    return True, ""


def simulator_episode(cell: Cell, seed: int) -> dict:
    """Episode function running the simulator: ``eval.sim.run_episode``.

    Note: ``eval.sim.run_episode(scenario, policy, seed)`` takes a policy
    *object*; building it from ``cell.policy`` (a variant name) is part of the
    wiring, e.g. in :func:`scenario_for` or a ``policy_for(cell)`` beside it.
    """
    try:
        sim = importlib.import_module("eval.sim")
    except ImportError as exc:
        raise NotImplementedError("the simulator (eval.sim) is not available yet") from exc
    trajectory = sim.run_episode(scenario_for(cell), cell.policy, seed)
    return outcome_from(trajectory, cell)
