"""The eight test protocols of the thesis (thesis-notes section 3) as cells.

A *protocol* is one of the thesis's experiments; a *cell* is one setting of it
(a focus radius, an approach speed) run with one policy variant. The thesis's
own numbers live beside each protocol so the report can put them next to the
simulated ones.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field, replace

import numpy as np

from catchme.eval.registry import Registry
from catchme.policy.types import Variant


class Metric(enum.Enum):
    """How the thesis scored a protocol."""

    BINARY = "binary"  # success / failure per run (detection, focus)
    CRASH_SPEED = "crash_speed"  # crash or not per approach speed -> threshold
    FLIGHT_TIME = "flight_time"  # total flight time over total possible time


@dataclass(frozen=True)
class Cell:
    """One setting of one protocol, run with one policy.

    A cell carries everything a worker needs to run it (workers may be other
    processes or machines that never saw the driver's registrations).

    Attributes
    ----------
    protocol : str
        Protocol id (``"detection"``, ``"focus"``, ...).
    cell : str
        Cell id within the protocol (``"r2.0"``, ``"v1.75"``, ``"default"``).
    policy : str
        Policy label: a registered policy name (``"avoid"``, ``"mpc"``) or a
        user's label for ``policy_ref``.
    params : dict
        Scenario parameters of the cell (``radius``, ``approach_speed``, ...).
    scenario : str
        The scenario: a shipped name or a file path (default: the protocol id).
    score : str
        The outcome rule (``catchme.eval.harness.simhook.SCORES``): ``detection``,
        ``focus``, ``survival`` or ``flight_time``.
    variant : str
        The heuristic variant the thesis ran in this protocol (policies that
        adapt to the protocol, such as ``mpc``, read it).
    policy_ref : str
        ``"module:Class"`` of a user's policy class; empty for registered names.
    """

    protocol: str
    cell: str
    policy: str
    params: dict = field(default_factory=dict, hash=False)
    scenario: str = field(default="", hash=False)
    score: str = field(default="", hash=False)
    variant: str = field(default="", hash=False)
    policy_ref: str = field(default="", hash=False)

    @property
    def key(self) -> tuple[str, str, str]:
        """Canonical sort and identity key ``(protocol, cell, policy)``."""
        return (self.protocol, self.cell, self.policy)

    def with_policy(self, policy: str, policy_ref: str = "") -> "Cell":
        """The same conditions run with another policy (paired comparisons)."""
        return replace(self, policy=policy, params=dict(self.params), policy_ref=policy_ref)

    def describe(self) -> dict:
        """JSON-ready description (manifest, hashes)."""
        return {"protocol": self.protocol, "cell": self.cell, "policy": self.policy, "params": self.params,
                "scenario": self.scenario or self.protocol, "score": self.score, "variant": self.variant,
                "policy_ref": self.policy_ref}


@dataclass(frozen=True)
class BinaryResult:
    """Thesis count of successes out of trials for one cell."""

    successes: int
    trials: int

    @property
    def rate(self) -> float:
        return self.successes / self.trials


@dataclass(frozen=True)
class CrashSpeedResult:
    """Thesis crash-speed finding, read off its Figure 5.4 (only drawn there).

    Attributes
    ----------
    safe_up_to : float
        Highest approach speed (m/s) with no crash at all.
    crashes_from : float
        Speed (m/s) from which crashes occur regularly.
    outliers : tuple of float
        Isolated crash speeds below ``safe_up_to`` (avoid-wall: 1.6 m/s).
    runs : tuple of (float, bool)
        The thesis's own runs behind the figure, ``(approach speed, crashed)``
        in the thesis's speed units (``plotter/main.py`` assumes 20 ms per Vicon
        sample; shared/data/thesis-flights/README.md), in the thesis's order.
    runs_corrected : tuple of (float, bool)
        The same runs on the corrected scale (m/s by the logged Vicon times,
        docs/thesis-flights.md, ``catchme flights atlas``): measured per run where
        the logs match the runs (avoid-stop), else ``runs`` times
        :attr:`speed_factor` (an assumption, see :attr:`corrected_note`).
    speed_factor : float or None
        Corrected / thesis speed, the median over the avoid-stop runs.
    corrected_note : str
        How :attr:`runs_corrected` was obtained.
    """

    safe_up_to: float
    crashes_from: float
    outliers: tuple[float, ...] = ()
    runs: tuple[tuple[float, bool], ...] = ()
    runs_corrected: tuple[tuple[float, bool], ...] = ()
    speed_factor: float | None = None
    corrected_note: str = ""

    @property
    def threshold_range(self) -> tuple[float, float]:
        """Speed range that contains the thesis's 50 % crash speed."""
        return (self.safe_up_to, self.crashes_from)

    @property
    def threshold_range_corrected(self) -> tuple[float, float] | None:
        """:attr:`threshold_range` on the corrected (logged-time) scale: times
        :attr:`speed_factor`, the figure's bands having no per-run mapping."""
        if self.speed_factor is None:
            return None
        return (round(self.safe_up_to * self.speed_factor, 3), round(self.crashes_from * self.speed_factor, 3))


@dataclass(frozen=True)
class FlightTimeResult:
    """Thesis per-flight times (s) and the possible time of each flight (s)."""

    times: tuple[float, ...]
    possible: float

    @property
    def ratio(self) -> float:
        return float(np.sum(self.times) / (self.possible * len(self.times)))


@dataclass(frozen=True)
class Protocol:
    """One thesis experiment.

    Attributes
    ----------
    id : str
        Protocol id, also the scenario family name.
    description : str
        The setup in one sentence.
    metric : Metric
        How the thesis scored it.
    policies : tuple of str
        Policy variants the thesis ran it with.
    cells : dict
        Cell id -> scenario parameters, in thesis order.
    thesis : dict
        Cell id -> thesis result (``BinaryResult``, ``FlightTimeResult``); for
        crash-speed protocols one ``CrashSpeedResult`` under ``"*"``.
    default_runs : int
        Monte-Carlo runs per cell for a full reproduction.
    extra_cells : dict
        Harder cells beyond the thesis's range (comparison with other
        controllers); not part of the reproduction by default.
    scenario : str
        Scenario the cells fly: a shipped name or a TOML path (default: ``id``).
    score : str
        Outcome rule (default: ``survival`` for binary and crash-speed
        protocols, ``flight_time`` for flight-time ones).
    speed_param : str
        Crash-speed protocols: the cell parameter that is the speed axis
        (``approach_speed`` for the single approaches, ``pursuer_speed`` for
        the chase-speed sweeps).
    reading : str
        The heuristic's reading the ``thesis`` label flies here, the one the
        flight logs support (docs/reproduction.md "Which code flew which
        test"): a key of :data:`READING_SUFFIX`.
    """

    id: str
    description: str
    metric: Metric
    policies: tuple[str, ...]
    cells: dict
    thesis: dict
    default_runs: int = 100
    extra_cells: dict = field(default_factory=dict)
    scenario: str = ""
    score: str = ""
    speed_param: str = "approach_speed"
    reading: str = "as_flown"

    @property
    def thesis_policies(self) -> tuple[str, ...]:
        """The registered names the ``thesis`` label flies: each variant in the protocol's reading."""
        return tuple(p + READING_SUFFIX[self.reading] for p in self.policies)

    def __post_init__(self):
        if self.reading not in READING_SUFFIX:
            raise ValueError(f"Protocol {self.id!r}: reading must be one of {', '.join(READING_SUFFIX)}, "
                             f"got {self.reading!r}")

    @property
    def score_rule(self) -> str:
        if self.score:
            return self.score
        return "flight_time" if self.metric is Metric.FLIGHT_TIME else "survival"

    def make_cells(self, policy: str | None = None, extended: bool = False,
                   policy_ref: str = "") -> list[Cell]:
        """The protocol's cells for one policy (default: each thesis policy,
        in the protocol's ``reading``: ``focus-python`` for focus)."""
        policies = self.thesis_policies if policy is None else (policy,)
        table = dict(self.cells)
        if extended:
            table.update(self.extra_cells)
        variant = self.policies[0] if self.policies else "full"
        # a cell may fly a scenario of its own (params "scenario": the walls protocol's rooms)
        return [Cell(self.id, c, p, dict(params), scenario=params.get("scenario") or self.scenario or self.id,
                     score=self.score_rule,
                     variant=variant, policy_ref=policy_ref)
                for p in policies for c, params in table.items()]


#: The suffix of a heuristic's registered policy names per reading
#: (``focus``, ``focus-python``, ``focus-written``).
READING_SUFFIX = {"as_flown": "", "as_python_controller": "-python", "as_written": "-written"}


def variant_of(policy: str) -> str:
    """The heuristic variant a registered name flies: its reading's suffix removed."""
    for suffix in READING_SUFFIX.values():
        if suffix and policy.endswith(suffix):
            return policy.removesuffix(suffix)
    return policy


def _speed_cells(lo: float, hi: float, step: float = 0.25) -> dict:
    speeds = np.round(np.arange(lo, hi + step / 2, step), 2)
    return {f"v{v:.2f}": {"approach_speed": float(v)} for v in speeds}


_SEARCH, _FOCUS = Variant.SEARCH_ONLY.value, Variant.FOCUS_ONLY.value
_AVOID, _FULL = Variant.AVOID_ONLY.value, Variant.FULL.value


def _runs(speeds, crashed) -> tuple[tuple[float, bool], ...]:
    return tuple((float(v), v in crashed) for v in speeds)


# Fig. 5.4's per-run points (shared/data/thesis-flights/README.md, from the
# author's plotter/main.py), thesis speed units.
_STOP_RUNS = _runs((1.42, 1.68, 1.01, 2.01, 2.78, 1.85, 2.52, 1.86, 1.92, 2.51, 2.18), (2.78, 2.52, 2.51))
_THROUGH_RUNS = _runs((1.4, 1.93, 0.8, 2.32, 1.75, 1.78, 1.7, 2.22, 2.03, 2.6), (2.32, 2.22, 2.6))
_WALL_RUNS = ((1.28, False), (1.63, True), (1.23, False), (1.63, False), (1.91, True), (1.41, False),
              (1.5, False), (1.69, False), (1.88, False), (1.89, False))

# The corrected scale (docs/thesis-flights.md; regenerate with `catchme flights
# atlas`, checked against the logs by tests/test_flights.py): committed numbers,
# so the harness runs without shared/. Avoid-stop: the author's speed window
# (walk onset to the drone's reaction) by logged time, approach1..11 in the
# thesis's order. Avoid-through (its logs do not match the thesis's list) and
# avoid-wall (no logs): the thesis's speeds times the avoid-stop median ratio.
SPEED_FACTOR = 0.793
#: The same script's bias over whole chase logs (general1, test1, test2, maze1:
#: logged-time / script-style mean helmet speed, median; `python -m
#: catchme.eval.studies.speed_scale`, checked against the logs by
#: tests/test_speed_scale.py): the samples come farther apart the longer a log runs.
CHASE_SPEED_FACTOR = 0.516
_STOP_CORRECTED = (1.154, 1.319, 0.804, 1.605, 1.947, 1.598, 1.544, 1.475, 1.429, 1.893, 1.750)


def _scaled(runs) -> tuple[tuple[float, bool], ...]:
    return tuple((round(v * SPEED_FACTOR, 3), c) for v, c in runs)


_MEASURED = "measured per run from the Vicon logs (logged time, the thesis's window)"
_ASSUMED = (f"thesis speeds x {SPEED_FACTOR} (the avoid-stop median corrected/thesis ratio; an assumption: "
            "these runs have no matching logs)")


#: The long chases' person speeds from the Vicon chase logs (general1, maze1):
#: helmet mean and 90th-percentile horizontal speed, catchme.eval.studies.people_fit.chase_speeds
#: (catchme fit-people --fit chase; tests/test_people_fit.py checks them against the logs).
_LOGGED = {"open-space": {"pursuer_speed": 0.47, "pursuer_peak_speed": 0.79},
           "maze": {"pursuer_speed": 0.67, "pursuer_peak_speed": 0.91}}


def _avoid(pid: str, description: str, thesis: CrashSpeedResult) -> Protocol:
    return Protocol(
        pid, description, Metric.CRASH_SPEED, (_AVOID,),
        cells=_speed_cells(1.0, 3.0), thesis={"*": thesis}, default_runs=20,
        extra_cells=_speed_cells(3.25, 4.0),
    )


class ProtocolRegistry(Registry):
    """The protocols by id: a :class:`catchme.eval.registry.Registry` that also reads
    like the dict it replaces (``PROTOCOLS[pid]``, ``.values()``)."""

    def __getitem__(self, pid: str) -> "Protocol":
        return self.get(pid)

    def values(self) -> list:
        return [p for _, p in self.items()]

    def keys(self) -> list:
        return self.names()


#: Every protocol a sweep can name: the thesis's eight, then plug-ins
#: (entry point group ``catchme.protocols``) and :func:`register_protocol` calls.
PROTOCOLS = ProtocolRegistry("protocol", "catchme.protocols")


def register_protocol(protocol: "Protocol", *, replace: bool = False) -> "Protocol":
    """Register ``protocol`` under its id (``catchme reproduce --protocol ID``).

    Its cells fly ``protocol.scenario`` (a shipped name or a TOML path) with
    the cell parameters applied by ``catchme.eval.harness.simhook.scenario_for``, and
    are scored by ``protocol.score_rule``.
    """
    if not isinstance(protocol, Protocol):
        raise TypeError(f"expected a Protocol, got {type(protocol).__name__}")
    return PROTOCOLS.register(protocol.id, protocol, replace=replace)


for _p in (
    Protocol(
        "detection", "Hover rotating at 25 deg/s; a person approaches at a random moment.",
        Metric.BINARY, (_SEARCH,),
        cells={"default": {"yaw_rate_deg": 25.0}},
        thesis={"default": BinaryResult(8, 10)}, score="detection",
    ),
    Protocol(
        "focus", "A person circles the drone at a fixed radius with sudden reversals (the thesis: ~2 m/s; "
                 "simulated at the focus logs' 0.78 m/s, slower where that would turn the walker harder than the "
                 "logs' walkers turned: 0.71 m/s at 1 m, 0.50 m/s at 0.5 m; docs/calibration.md).",
        Metric.BINARY, (_FOCUS,),
        cells={f"r{r:.1f}": {"radius": r, "speed": 2.0} for r in (3.0, 2.0, 1.0, 0.5)},
        thesis={"r3.0": BinaryResult(0, 5), "r2.0": BinaryResult(5, 5),
                "r1.0": BinaryResult(5, 5), "r0.5": BinaryResult(1, 5)},
        score="focus",
        # The focus logs yaw1, yaw2 hold FOCUS 27 s with the person at 1.6-2.0 m
        # and no avoidance; the C app's ABORT_COUNTER_LIMIT would return it to
        # SEARCH after 200 quiet frames (13 s). The Python controller's 0.7
        # threshold keeps it (docs/reproduction.md "Which code flew which test").
        reading="as_python_controller",
    ),
    _avoid("avoid-stop", "A person walks at the drone and stops at its start point.",
           CrashSpeedResult(safe_up_to=2.2, crashes_from=2.5, runs=_STOP_RUNS,
                            runs_corrected=tuple(zip(_STOP_CORRECTED, (c for _, c in _STOP_RUNS))),
                            speed_factor=SPEED_FACTOR, corrected_note=_MEASURED)),
    _avoid("avoid-through", "A person walks at the drone and on to a wall behind it.",
           CrashSpeedResult(safe_up_to=2.2, crashes_from=2.5, runs=_THROUGH_RUNS,
                            runs_corrected=_scaled(_THROUGH_RUNS), speed_factor=SPEED_FACTOR,
                            corrected_note=_ASSUMED)),
    _avoid("avoid-wall", "The drone hovers close in front of a wall; a person comes at it.",
           CrashSpeedResult(safe_up_to=1.6, crashes_from=1.9, outliers=(1.6,), runs=_WALL_RUNS,
                            runs_corrected=_scaled(_WALL_RUNS), speed_factor=SPEED_FACTOR,
                            corrected_note=_ASSUMED)),
    Protocol(
        "open-space", "7 x 7 m room, one person chases for 120 s (the thesis: ~1.5 m/s mean; simulated at "
                      "the Vicon log general1's 0.47 m/s mean, 0.79 m/s p90).",
        Metric.FLIGHT_TIME, (_FULL,),
        # The logs outrank the prose: the thesis writes "~1.5 m/s mean", its own chase
        # log general1 shows 0.47 m/s mean, 0.79 m/s 90th percentile (catchme fit-people
        # --fit chase, docs/calibration.md).
        cells={"default": {"room": (7.0, 7.0), "duration": 120.0, **_LOGGED["open-space"]}},
        thesis={"default": FlightTimeResult((120.0,) * 6 + (90.0,) + (120.0,) * 3, 120.0)},
        # slower chasers (the sensitivity probe in git: git show a3c6d39:docs/reproduction.md), peaks 0.5 m/s above the mean
        extra_cells={f"chaser-{v:.1f}": {"room": (7.0, 7.0), "duration": 120.0, "pursuer_speed": v,
                                         "pursuer_peak_speed": v + 0.5} for v in (1.0, 0.7)},
    ),
    Protocol(
        "maze", "Small maze, a person chases for 120 s (simulated at the Vicon log maze1's 0.67 m/s mean, "
                "0.91 m/s p90; the thesis gives no speed).",
        Metric.FLIGHT_TIME, (_AVOID,),
        cells={"default": {"duration": 120.0, **_LOGGED["maze"]}},
        thesis={"default": FlightTimeResult((51.0, 120.0, 90.0, 65.0, 50.0, 34.0, 95.0,
                                             54.0, 69.0, 28.0), 120.0)},
    ),
    Protocol(
        "cage", "3 x 3 m cardboard cage, 60 s (the thesis: 2.5 m/s mean and 3 m/s peaks on its speed "
                f"scale; simulated on the corrected scale, x {SPEED_FACTOR}: 1.98 and 2.38 m/s).",
        Metric.FLIGHT_TIME, (_AVOID,),
        # No log of the cage: the thesis's numbers (2.5 mean, 3.0 peak, measured with its
        # 20-ms-per-sample script) times the atlas's bias SPEED_FACTOR.
        cells={"default": {"room": (3.0, 3.0), "duration": 60.0, "pursuer_speed": round(2.5 * SPEED_FACTOR, 2),
                           "pursuer_peak_speed": round(3.0 * SPEED_FACTOR, 2)}},
        thesis={"default": FlightTimeResult((60.0, 60.0, 10.0, 34.0, 45.0, 60.0, 60.0,
                                             55.0, 45.0, 60.0), 60.0)},
        # a faster chaser (docs/history/comparison-third-round/cage-3ms.md); the id "v3.0" fixes its seeds;
        # "chase-scale": the thesis's 2.5 / 3.0 m/s on the script's bias over whole chase logs
        # (CHASE_SPEED_FACTOR) instead of the approach windows' (SPEED_FACTOR): the other reading
        extra_cells={"v3.0": {"room": (3.0, 3.0), "duration": 60.0, "pursuer_speed": 3.0,
                              "pursuer_peak_speed": 3.5},
                     "chase-scale": {"room": (3.0, 3.0), "duration": 60.0,
                                     "pursuer_speed": round(2.5 * CHASE_SPEED_FACTOR, 2),
                                     "pursuer_peak_speed": round(3.0 * CHASE_SPEED_FACTOR, 2)}},
    ),
):
    register_protocol(_p)


#: Chase-speed sweeps (issue 13 item 5): the long chases with the pursuer's mean
#: speed as the variable, 0.25 to 2.5 m/s, peaks above the mean by the room's
#: logged p90 - mean gap (open space 0.32, maze 0.24 m/s; the cage's corrected
#: thesis figures 2.38 - 1.98 = 0.40). A run "crashes" when it does not survive
#: the whole test, so the 50 % crash speed is the chase analogue of the single
#: approach's threshold: the pursuer speed at which half the flights end early.
#: The test is the chase's first CHASE_WINDOW s: over the whole 60-120 s even a
#: 0.5 m/s pursuer ends nearly every flight of both policies (a pilot of 2 runs
#: per cell: 2 of 108 full flights), which leaves no speed axis to read.
_CHASE_GAP = {"open-space": 0.32, "maze": 0.24, "cage": 0.40}
CHASE_WINDOW = 30.0


def _chase_speed(base: str) -> Protocol:
    p = PROTOCOLS[base]
    fixed = {k: v for k, v in p.cells["default"].items() if k not in ("pursuer_speed", "pursuer_peak_speed")}
    fixed["duration"] = CHASE_WINDOW
    speeds = np.round(np.arange(0.25, 2.5 + 0.125, 0.25), 2)
    cells = {f"v{v:.2f}": {**fixed, "pursuer_speed": float(v),
                           "pursuer_peak_speed": round(float(v) + _CHASE_GAP[base], 2)} for v in speeds}
    return Protocol(f"chase-{base}", f"{base} with the pursuer's mean speed swept 0.25-2.5 m/s (peaks + "
                    f"{_CHASE_GAP[base]} m/s); a run crashes when it ends before the test's "
                    f"{fixed['duration']:.0f} s.", Metric.CRASH_SPEED, p.policies, cells=cells, thesis={},
                    default_runs=20, scenario=base, score="survival", speed_param="pursuer_speed")


for _base in _CHASE_GAP:
    register_protocol(_chase_speed(_base))


#: Rooms beyond the thesis's (issue 13 item 1: the MPC's wall crashes), each
#: with three people, one per cell (``people``: which of the file's to keep):
#: the calibrated chaser at the maze log's speeds, a chaser that leads its aim
#: (eval/sim/lead.py) at the same speeds, and a walker on avoid-through's
#: fitted profile at 2 m/s (corrected scale) that pushes the drone at a wall.
WALL_ROOMS = ("l-room", "pillars", "dead-end", "doorway")
_WALL_PEOPLE = {"chase": {"people": [0], "duration": 40.0, **_LOGGED["maze"]},
                "lead": {"people": [1], "duration": 40.0, **_LOGGED["maze"]},
                "walk": {"people": [2], "duration": 10.0, "approach_speed": 2.0}}
register_protocol(Protocol(
    "walls", "Rooms beyond the thesis's (L with a pillar, pillars, dead end, doorway) x three people; "
             "flight time, wall crashes counted apart (outcome crash_wall).",
    Metric.FLIGHT_TIME, (_FULL,),
    cells={f"{room}-{who}": {"scenario": room, **params} for room in WALL_ROOMS
           for who, params in _WALL_PEOPLE.items()},
    thesis={}, default_runs=25, score="flight_time",
))


def scenario_protocol(path, description: str = "", name: str | None = None,
                      empty_room: bool = False) -> "Protocol":
    """A protocol for any scenario file: one cell (``default``), the
    scenario's heuristic variant as its "thesis" policy, flight time over the
    scenario's duration as its metric, and no thesis reference.

    The id is ``name``, default the scenario's ``name``; it must not be a
    registered protocol's (seeds and result rows are keyed by it). A room
    without people is refused unless ``empty_room``: flight time with nobody
    to escape measures nothing.
    """
    from pathlib import Path

    from catchme.eval.sim.scenario import ScenarioError, load

    sc = load(path)
    if not sc.people and not empty_room:
        raise ScenarioError(f"{path}: the room has no people, so every flight lasts its whole duration; "
                            "add a [[people]] table (behaviour = \"chase\", start = [x, y]; docs/simulator.md)")
    pid = name or sc.name
    if pid in PROTOCOLS:
        raise ValueError(f"scenario {path} is named {pid!r}, a registered protocol; "
                         "give it another name (name = \"...\") or use --protocol " + pid)
    return Protocol(pid, description or sc.description or f"scenario file {path}", Metric.FLIGHT_TIME,
                    (sc.variant,), cells={"default": {"duration": sc.duration}}, thesis={}, default_runs=100,
                    scenario=str(Path(path).resolve()), score="flight_time")


def thesis_protocols() -> list[str]:
    """Ids of the protocols with a thesis reference, in registration order:
    the reproduction's default set. Protocols beyond the thesis (chase-speed
    sweeps, new rooms) run when named (``--protocol ID`` or ``all``)."""
    return [pid for pid, p in PROTOCOLS.items() if p.thesis]


def all_cells(protocols=None, policy: str | None = None, extended: bool = False) -> list[Cell]:
    """Cells of the named protocols (default the thesis's eight,
    :func:`thesis_protocols`), each with its thesis policy or with ``policy``
    when given."""
    ids = thesis_protocols() if protocols is None else list(protocols)
    unknown = [p for p in ids if p not in PROTOCOLS]
    if unknown:
        raise KeyError(f"unknown protocol(s) {unknown}; known: {list(PROTOCOLS)}")
    return [c for pid in ids for c in PROTOCOLS[pid].make_cells(policy, extended)]


#: Blind gaps (issue 13 item 3): avoid-stop's single approach (its fitted walker)
#: with the person's bearing off the front sensor's axis as the cell parameter.
#: The four sensors see +-22.5 deg about 0, 90, 180, 270 deg, so 45 deg is the
#: middle of a blind wedge. avoid-stop, not avoid-through: both policies survive
#: avoid-stop head-on up to 2.75 m/s, so what falls with the angle is the wedge's
#: doing; in avoid-through the as-flown heuristic is caught head-on from 1.5 m/s.
#: A protocol runs one variant (``make_cells`` and the ``thesis`` label take
#: ``policies[0]``), so the avoid and full variants are two protocols.
BLIND_GAP_ANGLES = (0, 9, 18, 27, 36, 45)
BLIND_GAP_SPEEDS = (1.5, 2.5)


def _blind_gap(pid: str, variant: str) -> Protocol:
    cells = {f"v{v:.2f}-a{a:02d}": {"approach_speed": float(v), "approach_angle_deg": float(a)}
             for v in BLIND_GAP_SPEEDS for a in BLIND_GAP_ANGLES}
    return Protocol(pid, f"avoid-stop's approach {min(BLIND_GAP_ANGLES)}-{max(BLIND_GAP_ANGLES)} deg off the "
                    f"front sensor's axis (45: mid blind wedge), {variant} variant; survival.",
                    Metric.BINARY, (variant,), cells=cells, thesis={}, default_runs=30,
                    scenario="avoid-stop", score="survival")


for _pid, _variant in (("blind-gap", _AVOID), ("blind-gap-full", _FULL)):
    register_protocol(_blind_gap(_pid, _variant))
