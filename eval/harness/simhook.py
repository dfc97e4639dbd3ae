"""The simulator hook: from a harness cell to ``eval.sim`` and back.

:func:`scenario_for` turns a cell into a scenario (the protocol's TOML, the
cell's parameters, the frozen calibration of :mod:`eval.calibration`),
:func:`policy_for` builds the controller named by ``cell.policy``, and
:func:`outcome_from` scores the trajectory with the thesis's metric:

detection
    success = the policy switched to FOCUS *with the person in the view of
    the moving-object sensor* before the person touched the drone. A switch
    with the person outside that sensor's 45 deg view is a false detection.
focus
    success = acquired (first FOCUS with the person in view) and never lost
    afterwards. *Lost* means: the policy back in SEARCH (it falls back itself
    only after ``lost_frames`` = 10 frames without the object; tolerance
    :data:`LOST_SEARCH_FRAMES`), or the person outside the
    moving-object sensor's view (its 45 deg plus the person's angular
    half-width) for more than :data:`LOST_VIEW_FRAMES` consecutive frames.
    Never acquiring (the thesis's 3 m case) or being touched is a failure.
avoid-stop, avoid-through, avoid-wall
    success = no crash: not caught, no wall contact, motors not stopped.
open-space, maze, cage
    flight time over possible time (the runner ends the episode at the crash).

Common random numbers: the scenario depends on the cell only and every random
draw of ``eval.sim.run_episode`` on the seed, so every policy meets the same
person and the same sensor noise on a given seed.
"""
from __future__ import annotations

import functools
import hashlib
import importlib
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from .protocols import Cell

#: Consecutive frames (15 Hz) back in SEARCH after acquisition that count as lost.
LOST_SEARCH_FRAMES = 0
#: Consecutive frames with the person outside the focused sensor's view that count as lost (1 s).
LOST_VIEW_FRAMES = 15
#: Half the sensor's field of view (rad).
HALF_FOV = math.radians(22.5)
#: Names the harness accepts for the MPC (mpc/), mapped to its variant.
MPC_POLICIES = {"mpc": "full", "mpc-full": "full", "mpc-avoid": "avoid", "mpc-focus": "focus"}

_SENSOR_ANGLES = np.deg2rad([0.0, 90.0, 180.0, 270.0])
_SIM_DIR = Path(__file__).resolve().parent.parent / "sim"


# ----------------------------------------------------------------- scenario


@functools.lru_cache(maxsize=None)
def _base(protocol: str):
    from eval.sim import load

    return load(protocol)


def _set_person(sc, i: int, options: dict | None = None, **body):
    people = list(sc.people)
    p = people[i]
    people[i] = replace(p, options={**p.options, **(options or {})},
                        params=replace(p.params, **body) if body else p.params)
    return replace(sc, people=tuple(people))


def scenario_for(cell: Cell, calibration: dict | None = None):
    """The simulator scenario of a cell.

    Parameters
    ----------
    cell : Cell
        Its ``params``: ``radius``/``speed`` (focus), ``approach_speed``
        (avoid-*), ``duration``, ``pursuer_speed``/``pursuer_peak_speed``
        (long tests); the rest (room size, yaw rate) is already in the TOML or
        a policy setting, and is checked against it.
    calibration : dict, optional
        Calibrated values (:func:`eval.calibration.values`); default the
        shipped file.

    Returns
    -------
    eval.sim.Scenario
    """
    from eval import calibration as cal

    sc = _base(cell.protocol)
    p = cell.params
    if "duration" in p:
        sc = replace(sc, duration=float(p["duration"]))
    if cell.protocol == "focus":
        sc = _set_person(sc, 0, {"circle_radius": float(p["radius"]),
                                 "speed": float(p.get("speed", sc.people[0].options["speed"]))})
    elif "approach_speed" in p:
        sc = _set_person(sc, 0, {"speed": float(p["approach_speed"])})
    if "pursuer_speed" in p:
        opts = {"mean_speed": float(p["pursuer_speed"])}
        if "pursuer_peak_speed" in p:
            opts["peak_speed"] = float(p["pursuer_peak_speed"])
        sc = _set_person(sc, 0, opts)
    if "room" in p:
        b = sc.world.bounds
        if not np.allclose((b[2] - b[0], b[3] - b[1]), p["room"]):
            raise ValueError(f"{cell.protocol}: room {p['room']} differs from the scenario's {b}")
    return cal.apply(sc, cal.values() if calibration is None else calibration)


# ------------------------------------------------------------------- policy


class TimedPolicy:
    """Wraps a policy to measure its mean compute time per step (s)."""

    def __init__(self, inner):
        self.inner, self.total, self.steps = inner, 0.0, 0
        if hasattr(inner, "diagnostics"):
            self.diagnostics = inner.diagnostics

    def reset(self):
        self.total, self.steps = 0.0, 0
        if hasattr(self.inner, "reset"):
            self.inner.reset()

    def step(self, frames, yaw, t):
        t0 = time.perf_counter()
        out = self.inner.step(frames, yaw, t)
        self.total += time.perf_counter() - t0
        self.steps += 1
        return out

    @property
    def mean_step(self) -> float:
        return self.total / self.steps if self.steps else math.nan


def policy_for(cell: Cell):
    """The controller named by ``cell.policy``.

    Heuristic variants ``search``, ``focus``, ``avoid``, ``full`` build
    ``policy.HeuristicPolicy``; ``mpc-full``, ``mpc-avoid``, ``mpc-focus``
    build ``mpc.MpcPolicy(variant=...)``, and ``mpc`` the variant matching
    the protocol's thesis policy (``avoid`` where the thesis ran avoidance
    only, ``focus`` for focus only, else ``full``) (imported lazily: the extension point for
    further controllers is :data:`MPC_POLICIES` and this function).
    Detection's ``yaw_rate_deg`` sets the SEARCH yaw rate.
    """
    from policy import HeuristicPolicy
    from policy.settings import HeuristicSettings
    from policy.types import Variant

    name = cell.policy
    if name in MPC_POLICIES:
        try:
            mpc = importlib.import_module("mpc")
        except ImportError as exc:
            raise NotImplementedError(f"policy {name!r} needs mpc.MpcPolicy: {exc}") from exc
        variant = MPC_POLICIES[name]
        if name == "mpc":  # the MPC's variant nearest the thesis's policy of the protocol
            from .protocols import PROTOCOLS

            thesis = PROTOCOLS[cell.protocol].policies if cell.protocol in PROTOCOLS else ()
            variant = {("avoid",): "avoid", ("focus",): "focus"}.get(thesis, "full")
        return mpc.MpcPolicy(variant=variant)
    try:
        variant = Variant(name)
    except ValueError:
        known = [v.value for v in Variant] + list(MPC_POLICIES)
        raise ValueError(f"unknown policy {name!r}; known: {known}") from None
    settings = HeuristicSettings()
    if "yaw_rate_deg" in cell.params:
        settings = replace(settings, search_yaw_rate=math.radians(float(cell.params["yaw_rate_deg"])))
    return HeuristicPolicy(settings, variant)


# ------------------------------------------------------------------ outcome


def _person_view(tr, sensor: int, k: int) -> tuple[float, float]:
    """(angle off the sensor axis, angular half-width) of person 0 at frame ``k`` (rad)."""
    i = int(np.clip(np.searchsorted(tr.t, tr.frame_t[k]), 0, len(tr.t) - 1))
    x, y, _, yaw = tr.pose[i, :4]
    px, py = tr.people[i, 0]
    d = math.hypot(px - x, py - y)
    off = math.atan2(py - y, px - x) - (yaw + _SENSOR_ANGLES[sensor])
    off = (off + math.pi) % (2 * math.pi) - math.pi
    half = math.asin(min(1.0, 0.21 / d)) if d > 0 else math.pi
    return abs(off), half


def _in_view(tr, diag: dict, k: int) -> bool:
    s = diag.get("moving_sensor")
    if s is None:
        return False
    off, half = _person_view(tr, int(s), k)
    return off <= HALF_FOV + half


def _detection(tr) -> dict:
    contact = tr.flight_time if tr.outcome != "survived" else math.inf
    for k, d in enumerate(tr.diagnostics):
        if d.get("state") == "focus":
            if tr.frame_t[k] >= contact:
                break
            ok = _in_view(tr, d, k)
            return {"outcome": "detected" if ok else "false_detection", "success": ok,
                    "detect_time": float(tr.frame_t[k]), "detect_sensor": d.get("moving_sensor")}
    return {"outcome": "caught" if math.isfinite(contact) else "missed", "success": False}


def _focus(tr) -> dict:
    diags = tr.diagnostics
    first = next((k for k, d in enumerate(diags) if d.get("state") == "focus" and _in_view(tr, d, k)), None)
    if first is None:
        return {"outcome": "never_detected", "success": False}
    search = view = 0
    for k in range(first + 1, len(diags)):
        d = diags[k]
        if d.get("state") != "focus":
            search, view = search + 1, 0
            if search > LOST_SEARCH_FRAMES:
                return {"outcome": "lost", "success": False, "acquire_time": float(tr.frame_t[first]),
                        "lost_time": float(tr.frame_t[k]), "lost_by": "search"}
            continue
        search = 0
        view = 0 if _in_view(tr, d, k) else view + 1
        if view > LOST_VIEW_FRAMES:
            return {"outcome": "lost", "success": False, "acquire_time": float(tr.frame_t[first]),
                    "lost_time": float(tr.frame_t[k]), "lost_by": "view"}
    if tr.outcome != "survived":
        return {"outcome": tr.outcome, "success": False, "acquire_time": float(tr.frame_t[first])}
    return {"outcome": "kept", "success": True, "acquire_time": float(tr.frame_t[first])}


def outcome_from(trajectory, cell: Cell) -> dict:
    """Reduce a ``Trajectory`` to an outcome dict (see ``episode.OUTCOME_FIELDS``).

    The per-protocol rules are in the module docstring. Always sets
    ``min_separation`` and ``flight_time``; long tests also ``possible_time``.
    """
    tr = trajectory
    sep = tr.min_separation if math.isfinite(tr.min_separation) else math.nan
    base = {"min_separation": sep, "flight_time": tr.flight_time, "sim_outcome": tr.outcome}
    if cell.protocol == "detection":
        return {**base, **_detection(tr)}
    if cell.protocol == "focus":
        return {**base, **_focus(tr)}
    ok = tr.outcome == "survived"
    out = {**base, "outcome": "success" if ok else tr.outcome, "success": ok}
    if cell.protocol in ("open-space", "maze", "cage"):
        out["possible_time"] = float(cell.params.get("duration", tr.flight_time if ok else math.nan))
    return out


# ----------------------------------------------------------------- settings


@functools.lru_cache(maxsize=1)
def _source_digest() -> str:
    h = hashlib.sha256()
    files = sorted(_SIM_DIR.glob("*.py")) + sorted((_SIM_DIR.parent / "scenarios").glob("*.toml"))
    for f in files + [Path(__file__)]:
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:16]


def settings() -> dict:
    """What the outcomes depend on besides the code version: the calibration
    values and a digest of the simulator sources, scenarios and this hook, so
    that a change to any of them redoes runs instead of reusing stale rows."""
    from eval import calibration as cal

    return {"calibration": cal.values(), "sim_digest": _source_digest()}


def wired(cell: Cell) -> tuple[bool, str]:
    """Whether the hook can run ``cell`` yet, and why not."""
    try:
        importlib.import_module("eval.sim")
        scenario_for(cell)
        policy_for(cell)
    except (ImportError, NotImplementedError, ValueError) as exc:
        return False, str(exc)
    return True, ""


def simulator_episode(cell: Cell, seed: int) -> dict:
    """Episode function running the simulator: ``eval.sim.run_episode``.

    The seed fixes the person, the flight-parameter draws and the sensor
    noise; the policy is built fresh per run (no shared state).
    """
    from eval.sim import run_episode

    pol = TimedPolicy(policy_for(cell))
    tr = run_episode(scenario_for(cell), pol, seed, log_frames=False)
    return {**outcome_from(tr, cell), "compute_time_per_step": pol.mean_step}
