"""The simulator hook: from a harness cell to ``catchme.eval.sim`` and back.

:func:`scenario_for` turns a cell into a scenario (the cell's scenario TOML,
the cell's parameters, the frozen calibration of :mod:`catchme.eval.sim.calibration`),
:func:`policy_for` builds the controller named by the cell
(:mod:`catchme.eval.harness.policies`), and :func:`outcome_from` scores the
trajectory with the cell's outcome rule (:data:`SCORES`; the thesis's
metrics below, ``survival`` and ``flight_time`` for any other scenario):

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
open-space, maze, cage (rule ``flight_time``)
    flight time over possible time (the runner ends the episode at the crash).

:func:`dependencies` names what a cell's rows depend on (the sources of
eval/sim, this hook, the policy's packages and plug-ins, the scenario file,
the calibration and the policy's settings); the runner puts it in each row's
tree, so a change to any of them redoes the rows.

Common random numbers: the scenario depends on the cell only and every random
draw of ``catchme.eval.sim.run_episode`` on the seed, so every policy meets the same
person and the same sensor noise on a given seed.
"""
from __future__ import annotations

import functools
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from catchme.eval.registry import Registry
from catchme.eval.sources import executed_files, module_file, source_files
from catchme.policy.frames import FRAME_RATE, HALF_FOV, SENSOR_ANGLES

from . import policies
from .policy_check import BadCommand, check_command
from .protocols import Cell
from .provenance import package_files, source_digest

#: Consecutive frames (15 Hz) back in SEARCH after acquisition that count as lost.
LOST_SEARCH_FRAMES = 0
#: Consecutive frames with the person outside the focused sensor's view that count as lost (1 s).
LOST_VIEW_FRAMES = round(FRAME_RATE)
#: Where every simulated run starts besides its policy: this hook (its import
#: closure holds the simulator, the registries and the frozen calibration).
HOOK_MODULES = (__name__,)


# ----------------------------------------------------------------- scenario


@functools.lru_cache(maxsize=None)
def _base(spec: str, digest: str):
    from catchme.eval.sim import load

    return load(spec)


def scenario_path(spec: str) -> Path:
    """The TOML file of a scenario given as a path or a shipped name."""
    from catchme.eval.sim.scenario import SCENARIO_DIR

    p = Path(spec)
    return p.resolve() if p.is_file() else SCENARIO_DIR / f"{spec}.toml"


def base_scenario(cell: Cell):
    """The cell's scenario file as written (cached while its bytes are unchanged)."""
    spec = cell.scenario or cell.protocol
    path = scenario_path(spec)
    return _base(spec, source_digest([path]) if path.is_file() else "")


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
        Its ``params``: ``people`` (indices of the file's people to keep;
        the ones below then apply to the first kept), ``radius``/``speed`` (focus), ``approach_speed``
        (avoid-*), ``approach_angle_deg`` (blind-gap: the drone's start yaw
        turned so the person's bearing is this far counter-clockwise off the
        front sensor's axis), ``duration``, ``pursuer_speed``/``pursuer_peak_speed``
        (long tests); the rest (room size, yaw rate) is already in the TOML or
        a policy setting, and is checked against it.
    calibration : dict, optional
        Calibrated values (:func:`catchme.eval.sim.calibration.values`); default the
        shipped file.

    Returns
    -------
    catchme.eval.sim.Scenario
    """
    from catchme.eval.sim import calibration as cal

    sc = base_scenario(cell)
    p = cell.params
    if "people" in p:  # keep these of the file's people, in this order (the walls protocol: one per cell)
        sc = replace(sc, people=tuple(sc.people[int(i)] for i in p["people"]))
    if "duration" in p:
        sc = replace(sc, duration=float(p["duration"]))
    if "radius" in p:
        sc = _set_person(sc, 0, {"circle_radius": float(p["radius"]),
                                 "speed": float(p.get("speed", sc.people[0].options["speed"]))})
    elif "approach_speed" in p:
        sc = _set_person(sc, 0, {"speed": float(p["approach_speed"])})
    if "pursuer_speed" in p:
        opts = {"mean_speed": float(p["pursuer_speed"])}
        if "pursuer_peak_speed" in p:
            opts["peak_speed"] = float(p["pursuer_peak_speed"])
        sc = _set_person(sc, 0, opts)
    if "approach_angle_deg" in p:  # blind-gap: turn the drone so the person comes in this far off its front axis
        a = math.radians(float(p["approach_angle_deg"]))
        yr = None if sc.yaw_range is None else tuple(y - a for y in sc.yaw_range)
        sc = replace(sc, yaw=sc.yaw - a, yaw_range=yr)
    if "room" in p:
        b = sc.world.bounds
        if not np.allclose((b[2] - b[0], b[3] - b[1]), p["room"]):
            raise ValueError(f"{cell.protocol}: room {p['room']} differs from the scenario's {b}")
    return cal.apply(sc, cal.values() if calibration is None else calibration)


# ------------------------------------------------------------------- policy


class TimedPolicy:
    """Wraps a policy to measure its mean compute time per step (s) and to
    check every command it returns (:func:`catchme.eval.harness.policy_check.check_command`:
    a non-finite or malformed command ends the run as an error with that
    reason, not as a silent motor stop)."""

    def __init__(self, inner):
        self.inner, self.total, self.steps = inner, 0.0, 0
        if hasattr(inner, "diagnostics"):
            self.diagnostics = inner.diagnostics
        if hasattr(inner, "start_focus"):  # [drone] start_state = "focus" reaches the policy
            self.start_focus = inner.start_focus

    def reset(self):
        self.total, self.steps = 0.0, 0
        if hasattr(self.inner, "reset"):
            self.inner.reset()

    def step(self, frames, yaw, t):
        t0 = time.perf_counter()
        out = self.inner.step(frames, yaw, t)
        self.total += time.perf_counter() - t0
        self.steps += 1
        try:
            check_command(out)
        except BadCommand as e:
            raise BadCommand(f"{e} (at t = {t:.2f} s)") from None
        return out

    @property
    def mean_step(self) -> float:
        return self.total / self.steps if self.steps else math.nan


def policy_for(cell: Cell):
    """A fresh controller for one run of ``cell`` (:func:`catchme.eval.harness.policies.build_policy`)."""
    return policies.build_policy(cell)


# ------------------------------------------------------------------ outcome


def _person_view(tr, sensor: int, k: int) -> tuple[float, float]:
    """(angle off the sensor axis, angular half-width) of person 0 at frame ``k`` (rad)."""
    i = int(np.clip(np.searchsorted(tr.t, tr.frame_t[k]), 0, len(tr.t) - 1))
    x, y, _, yaw = tr.pose[i, :4]
    px, py = tr.people[i, 0]
    d = math.hypot(px - x, py - y)
    from catchme.eval.sim.people import PERSON_RADIUS  # the trajectory does not keep the radius
    off = math.atan2(py - y, px - x) - (yaw + SENSOR_ANGLES[sensor])
    off = (off + math.pi) % (2 * math.pi) - math.pi
    half = math.asin(min(1.0, PERSON_RADIUS / d)) if d > 0 else math.pi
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


def _survival(tr, cell: Cell) -> dict:
    ok = tr.outcome == "survived"
    return {"outcome": "success" if ok else tr.outcome, "success": ok}


def _flight_time(tr, cell: Cell) -> dict:
    out = _survival(tr, cell)
    out["possible_time"] = float(cell.params.get("duration", tr.flight_time if out["success"] else math.nan))
    return out


#: Outcome rules by name: ``rule(trajectory, cell) -> dict`` with ``outcome``
#: and ``success`` (plug-ins: entry point group ``catchme.scores``).
SCORES = Registry("outcome rule", "catchme.scores")
SCORES.register("detection", lambda tr, cell: _detection(tr))
SCORES.register("focus", lambda tr, cell: _focus(tr))
SCORES.register("survival", _survival)
SCORES.register("flight_time", _flight_time)


def outcome_from(trajectory, cell: Cell) -> dict:
    """Reduce a ``Trajectory`` to an outcome dict (see ``episode.OUTCOME_FIELDS``).

    The rule is ``cell.score`` (see the module docstring). Always sets
    ``min_separation`` and ``flight_time``; flight-time rules also ``possible_time``.
    """
    tr = trajectory
    sep = tr.min_separation if math.isfinite(tr.min_separation) else math.nan
    base = {"min_separation": sep, "flight_time": tr.flight_time, "sim_outcome": tr.outcome}
    return {**base, **SCORES.resolve(score_of(cell))(tr, cell)}


def score_of(cell: Cell) -> str:
    """The cell's outcome rule; a cell built by hand without one gets its
    registered protocol's rule (else ``survival``)."""
    if cell.score:
        return cell.score
    from .protocols import PROTOCOLS

    return PROTOCOLS[cell.protocol].score_rule if cell.protocol in PROTOCOLS else "survival"


# ----------------------------------------------------------------- settings


def dependencies(cell: Cell) -> dict:
    """Everything the rows of ``cell`` depend on besides its parameters.

    ``sources``: a digest of what the run executes
    (:func:`catchme.eval.sources.executed_files` of this hook and of the
    policy's modules, the file that builds the policy, the policy's further
    sources and plug-in files), the scenario files and the behaviours they
    name, and the compiled flight loop's and chasers' sources
    (``flightloop.c``, ``peoplestep.c``: they fly the rows the Python steps
    fly, so only their text keys them);
    ``calibration``: the values applied; ``policy``: the policy's
    settings; ``sensor_cast``: which cast of the deck runs here, with the
    compiled one's source digest, compiler and flags
    (:func:`catchme.eval.sim.native.describe`), so rows of one path are never
    reused for the other.
    """
    from catchme.eval.sim import calibration as cal
    from catchme.eval.sim import native
    from catchme.eval.sim.scenario import behaviour_sources

    entry = policies.entry_for(cell)
    files = executed_files(HOOK_MODULES + tuple(entry.modules))
    files += [f for src in entry.sources for f in package_files(src)]
    build_module = getattr(entry.build, "__module__", "") or ""
    if module_file(build_module) is not None:
        files.append(module_file(build_module))  # the factory's own file, not all it may import
    else:
        files += source_files(entry.build)  # a user's PolicyEntry: the script or package that builds it
    path = scenario_path(cell.scenario or cell.protocol)
    files += [path, *behaviour_sources(base_scenario(cell)), *_protocol_scenarios(cell)]
    for src in (native.FLIGHT_SOURCE, native.PEOPLE_SOURCE):  # compiled loops: no Python module, the same rows either way
        files += [src, *native.local_headers(src)]
    score = SCORES.resolve(score_of(cell))
    if ":" in score_of(cell):
        files += source_files(score)
    return {"sources": source_digest(files), "calibration": cal.values(), "policy": entry.settings_for(cell),
            "score": score_of(cell), "sensor_cast": native.describe()}


def _protocol_scenarios(cell: Cell) -> list:
    """Every scenario file the cell's protocol names per cell (the walls
    protocol flies four rooms): part of each of its rows' tree, so that a
    protocol's rows share one tree per policy (``store.check_trees``)."""
    from .protocols import PROTOCOLS

    if cell.protocol not in PROTOCOLS:
        return []
    pr = PROTOCOLS[cell.protocol]
    specs = {p.get("scenario") for p in (*pr.cells.values(), *pr.extra_cells.values())} - {None, ""}
    return sorted(scenario_path(s) for s in specs)


def wired(cell: Cell) -> tuple[bool, str]:
    """Whether the hook can run ``cell``, and why not (scenario, policy name,
    outcome rule: checked before the first run; the policy is not built)."""
    from catchme.eval.registry import RegistryError
    from catchme.eval.sim.scenario import ScenarioError

    try:
        scenario_for(cell)
        policies.entry_for(cell)
        SCORES.resolve(score_of(cell))
    except (ImportError, RegistryError, ScenarioError, ValueError, TypeError, KeyError) as exc:
        return False, str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
    return True, ""


def simulator_episode(cell: Cell, seed: int) -> dict:
    """Episode function running the simulator: ``catchme.eval.sim.run_episode``.

    The seed fixes the person, the flight-parameter draws and the sensor
    noise; the policy is built fresh per run (no shared state).
    """
    from catchme.eval.sim import run_episode

    pol = TimedPolicy(policy_for(cell))
    tr = run_episode(scenario_for(cell), pol, seed, log_frames=False)
    return {**outcome_from(tr, cell), "compute_time_per_step": pol.mean_step, "fallbacks": fallbacks(tr),
            "sensor_cast": tr.sensor_cast}


def fallbacks(trajectory) -> int | None:
    """Steps on which the policy fell back to its safe command (its
    diagnostics' ``fallback`` flag, e.g. a failed MPC solve); None when the
    policy does not report one."""
    flags = [d["fallback"] for d in trajectory.diagnostics if "fallback" in d]
    return int(sum(bool(f) for f in flags)) if flags else None


simulator_episode.dependencies = dependencies
