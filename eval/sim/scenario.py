"""Scenario files (TOML): room, drone, people, sensor and flight parameters.

Every field is checked; a bad one raises :class:`ScenarioError` naming it,
e.g. ``people[0].mean_speed: expected a number, got "fast"``. Unknown fields
are errors too (a typo must not silently fall back to a default). So is a
layout nobody can fly (:func:`check_placement`): a drone or person starting
on a wall, in a box, outside the room or on top of another, a track that
leaves the room. The format
is documented in docs/simulator.md; angles in files are in degrees (keys end
in ``_deg``), everything else SI.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from catchme.eval.registry import RegistryError, UnknownNameError
from catchme.eval.sources import source_files
from catchme.eval.sim import placement
from catchme.eval.sim.behaviours import BEHAVIOURS, behaviour_class, is_shipped
from catchme.eval.sim.flight import RANDOMISED, FlightParams
from catchme.eval.sim.people import PersonParams
from catchme.eval.sim.sensor import SensorParams
from catchme.eval.sim.world import World, box_faces

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"
DEFAULT_SCENARIO = "open-space"
#: ``[drone] start_state``: how the policy begins. ``focus`` is for flights whose
#: detection happened before the recording (the focus logs yaw1, yaw2).
START_STATES = ("search", "focus")


class ScenarioError(ValueError):
    """A scenario file is malformed; the message names the field."""


@dataclass(frozen=True)
class PersonSpec:
    """One person: behaviour as written (a registered name or ``module:Class``),
    its options (defaults filled in), body and limits.

    The behaviour stays a string so a scenario pickles to worker processes,
    which look the class up again (:func:`catchme.eval.sim.behaviours.behaviour_class`).
    """

    behaviour: str
    options: dict
    params: PersonParams


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario; see docs/simulator.md for the file format."""

    name: str
    world: World
    start: tuple
    yaw: float
    height: float
    duration: float
    people: tuple = ()
    velocity: tuple = (0.0, 0.0)  # m/s, world frame: the drone's velocity at time 0 (a replay window)
    lead_track: str | None = None  # a t,x,y,yaw_deg file: the drone led along it first (catchme.eval.sim.replay)
    description: str = ""
    variant: str = "full"
    drone_radius: float = 0.07  # m, CF2.1 motor axis 46 mm from centre + 23 mm prop
    capture_radius: float | None = None  # m; None: person radius + drone radius
    sensor: SensorParams = field(default_factory=SensorParams)
    flight: FlightParams = field(default_factory=FlightParams)
    randomise: dict = field(default_factory=lambda: dict(RANDOMISED))
    latency_range: tuple = (0.07, 0.10)  # s, frame latency per run: around the fitted 0.085 s
    yaw_range: tuple | None = None  # rad, drone start yaw drawn per run; None: ``yaw``
    source: str = ""
    hold: float = 0.0  # s of hover before the policy runs (the C app's START_TIME: 5 s)
    start_state: str = "search"  # "focus": the policy starts focused on the sensor facing the first person


def _show(v):
    return f'"{v}"' if isinstance(v, str) else repr(v)


class _Table:
    """Typed access to one TOML table that remembers its path."""

    def __init__(self, data, path):
        if not isinstance(data, dict):
            raise ScenarioError(f"{path or 'file'}: expected a table, got {_show(data)}")
        self.d, self.path, self.used = data, path, set()

    def _name(self, key):
        return f"{self.path}.{key}" if self.path else key

    def has(self, key):
        return key in self.d

    def get(self, key, default):
        self.used.add(key)
        if key not in self.d:
            if default is _REQUIRED:
                raise ScenarioError(f"{self._name(key)}: missing required field")
            return default
        return self.d[key]

    def num(self, key, default=None, lo=-math.inf, hi=math.inf, required=False):
        if not required and key not in self.d:
            self.used.add(key)
            return default
        v = self.get(key, _REQUIRED)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ScenarioError(f"{self._name(key)}: expected a number, got {_show(v)}")
        if not lo <= v <= hi or not math.isfinite(v):
            raise ScenarioError(f"{self._name(key)}: {v} is outside [{lo}, {hi}]")
        return float(v)

    def num_or_range(self, key, default, lo=-math.inf, hi=math.inf):
        """A number, or [low, high] drawn per run; returned as (low, high)."""
        v = self.get(key, default)
        if isinstance(v, list):
            if len(v) != 2:
                raise ScenarioError(f"{self._name(key)}: expected [low, high], got {_show(v)}")
            a = _Table({"low": v[0], "high": v[1]}, self._name(key))
            r = (a.num("low", required=True, lo=lo, hi=hi), a.num("high", required=True, lo=lo, hi=hi))
            if r[0] > r[1]:
                raise ScenarioError(f"{self._name(key)}: low {r[0]} above high {r[1]}")
            return r
        x = _Table({key: v}, self.path).num(key, required=True, lo=lo, hi=hi)
        return (x, x)

    def vec(self, key, n, default=None, required=False):
        if not required and key not in self.d:
            self.used.add(key)
            return default
        v = self.get(key, _REQUIRED)
        if not isinstance(v, list) or len(v) != n:
            raise ScenarioError(f"{self._name(key)}: expected a list of {n} numbers, got {_show(v)}")
        t = _Table({str(i): x for i, x in enumerate(v)}, self._name(key))
        return tuple(t.num(str(i), required=True) for i in range(n))

    def text(self, key, default=None, choices=None, required=False):
        v = self.get(key, _REQUIRED if required else default)
        if not isinstance(v, str):
            raise ScenarioError(f"{self._name(key)}: expected a string, got {_show(v)}")
        if choices and v not in choices:
            raise ScenarioError(f"{self._name(key)}: expected one of {', '.join(choices)}, got {_show(v)}")
        return v

    def table(self, key):
        return _Table(self.get(key, {}), self._name(key))

    def tables(self, key):
        v = self.get(key, [])
        if not isinstance(v, list):
            raise ScenarioError(f"{self._name(key)}: expected an array of tables, got {_show(v)}")
        return [_Table(x, f"{self._name(key)}[{i}]") for i, x in enumerate(v)]

    def done(self):
        extra = sorted(set(self.d) - self.used)
        if extra:
            raise ScenarioError(f"{self._name(extra[0])}: unknown field")


_REQUIRED = object()


def load(spec) -> Scenario:
    """Load a scenario from a path or a shipped name (``eval/scenarios/NAME.toml``).

    Parameters
    ----------
    spec : str or pathlib.Path
        File path, or the stem of a shipped scenario.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        When the file is missing, is not TOML, or a field is bad.
    """
    path = Path(spec)
    if not path.is_file():  # a folder named like a shipped scenario (an --out DIR) is not a scenario file
        shipped = SCENARIO_DIR / f"{spec}.toml"
        if not shipped.exists():
            names = ", ".join(sorted(p.stem for p in SCENARIO_DIR.glob("*.toml")))
            raise ScenarioError(f"{spec}: no such file or shipped scenario (shipped: {names})")
        path = shipped
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not valid TOML: {e}") from None
    return parse(data, source=str(path))


def parse(data: dict, source: str = "") -> Scenario:
    """Build a :class:`Scenario` from a parsed TOML document (see :func:`load`)."""
    top = _Table(data, "")
    name = top.text("name", default=Path(source).stem or "scenario")
    desc = top.text("description", default="")
    variant = top.text("variant", default="full", choices=("full", "search", "focus", "avoid"))
    duration = top.num("duration", required=True, lo=0.0, hi=3600.0)
    world, faces = _world(top.table("room"))
    dr = top.table("drone")
    start = dr.vec("start", 2, required=True)
    ylo, yhi = dr.num_or_range("yaw_deg", 0.0)
    yaw = math.radians(ylo)
    yaw_range = None if ylo == yhi else (math.radians(ylo), math.radians(yhi))
    height = dr.num("height", 1.0, lo=0.05, hi=10.0)
    radius = dr.num("radius", 0.07, lo=0.0, hi=1.0)
    hold = dr.num("hold", 0.0, lo=0.0, hi=3600.0)
    start_state = dr.text("start_state", default="search", choices=START_STATES)
    velocity = dr.vec("velocity", 2, (0.0, 0.0))
    if math.hypot(*velocity) > 5.0:
        raise ScenarioError(f"drone.velocity: {list(velocity)} is faster than 5 m/s")
    lead_track = None
    if dr.has("lead_track"):
        from catchme.eval.sim.replay import TrackError, read_lead
        lead_track = str((Path(source).parent if source else Path.cwd()) / dr.text("lead_track"))
        try:
            read_lead(lead_track)
        except TrackError as e:
            raise ScenarioError(f"drone.lead_track: {e}") from None
    dr.done()
    cap = top.num("capture_radius", None, lo=0.0, hi=5.0)
    base = Path(source).parent if source else Path.cwd()
    people = tuple(_person(t, base) for t in top.tables("people"))
    sensor = _params(top.table("sensor"), SensorParams, {"depth_mode": str, "incidence": str})
    for key, allowed in (("depth_mode", ("perpendicular", "slant")), ("incidence", ("lambert", "none"))):
        if getattr(sensor, key) not in allowed:
            raise ScenarioError(f"[sensor] {key}: expected one of {', '.join(allowed)}, "
                                f"got {getattr(sensor, key)!r}")
    flight = _params(top.table("flight"), FlightParams, {})
    rnd = top.table("randomise")
    randomise = dict(RANDOMISED)
    latency = (0.07, 0.10)
    for key in list(rnd.d):
        if key == "latency":
            latency = rnd.num_or_range(key, None, lo=0.0, hi=1.0)
        elif key in {f.name for f in fields(FlightParams)}:
            randomise[key] = rnd.num_or_range(key, None, *_BOUNDS.get(key, (0.0, math.inf)))
        else:
            rnd.get(key, None)
            raise ScenarioError(f"randomise.{key}: unknown field (flight parameters or latency)")
    rnd.done()
    top.done()
    if not world.bounds[0] <= start[0] <= world.bounds[2] or not world.bounds[1] <= start[1] <= world.bounds[3]:
        raise ScenarioError(f"drone.start: {list(start)} is outside the room {world.bounds}")
    sc = Scenario(name=name, world=world, start=start, yaw=yaw, height=height,
                  duration=duration, people=people, velocity=tuple(velocity), lead_track=lead_track,
                  description=desc, variant=variant,
                  drone_radius=radius, capture_radius=cap, sensor=sensor, flight=flight,
                  randomise=randomise, latency_range=latency, yaw_range=yaw_range, source=source,
                  hold=hold, start_state=start_state)
    if start_state == "focus" and not people:
        raise ScenarioError("drone.start_state: 'focus' needs a person to focus on; the room has none")
    check_placement(sc, faces)
    return sc


def _pt(xy) -> str:
    return f"[{xy[0]:g}, {xy[1]:g}]"


def _free(world, faces, xy, radius, what: str, fix: str) -> None:
    """Raise unless ``xy`` is in the room, outside every box and ``radius`` clear of every wall face."""
    ray = placement.open_direction(world, xy)
    x0, y0, x1, y1 = world.bounds
    if ray is not None or not (x0 <= xy[0] <= x1 and y0 <= xy[1] <= y1):
        why = f"no wall toward {ray:g} deg" if ray is not None else f"the room spans {world.bounds}"
        raise ScenarioError(f"{what}: {_pt(xy)} is outside the room ({why}); {fix}")
    box = placement.box_at(world, xy)
    if box is not None:
        raise ScenarioError(f"{what}: {_pt(xy)} is inside room.boxes[{box}]; {fix}")
    d, i = placement.wall_distance(world, xy)
    if d < radius:
        raise ScenarioError(f"{what}: {_pt(xy)} is {d:.2f} m from {faces[i]}, closer than its radius "
                            f"{radius:g} m; {fix}")


def _person_starts(spec: PersonSpec, sc: Scenario) -> tuple[list, str, list, str, str]:
    """(start points, the field they come from, path points, the field of the
    path, the fix when a start is bad) of one person: ``start``, a circler's
    start arc and circle, a replayed track (the first sample and every one)."""
    o = spec.options
    if "track" in o and spec.behaviour in ("replay", "catchme.eval.sim.replay:Replay"):
        from catchme.eval.sim.replay import read_track, transform

        tr = transform(read_track(o["track"]), o["t_offset"], o["rotate_deg"], o["translate"])
        return ([tuple(tr[0, 1:])], "track", [tuple(p) for p in tr[:, 1:]], "track",
                "move the track's first sample into free space (its translate / rotate_deg, or the file)")
    if "circle_radius" in o:
        c = o.get("centre") or sc.start
        r0 = o["circle_radius"] + o.get("start_offset", 0.0)
        lo, hi = o.get("angle_deg", (0.0, 360.0))
        arc = np.radians(np.linspace(lo, hi, 25))
        ring = np.radians(np.arange(0.0, 360.0, 5.0))
        return ([(c[0] + r0 * math.cos(a), c[1] + r0 * math.sin(a)) for a in arc], "circle_radius",
                [(c[0] + o["circle_radius"] * math.cos(a), c[1] + o["circle_radius"] * math.sin(a)) for a in ring],
                "circle_radius", "give a smaller circle_radius or start_offset, or another centre")
    start = o.get("start")
    if isinstance(start, (tuple, list)) and len(start) == 2:
        return [tuple(start)], "start", [], "", ""
    return [], "", [], "", ""


def check_placement(sc: Scenario, faces: list[str]) -> None:
    """Refuse a scenario whose drone or people cannot start where it puts them.

    The drone and every person start inside the room (enclosed by walls),
    outside every box and clear of every wall face by their radius; each
    person starts clear of the drone (the capture distance) and of the other
    people (their radii); a circler's circle and a replayed track stay in the
    room.

    Parameters
    ----------
    sc : Scenario
    faces : list of str
        The scenario field each face of ``sc.world.seg`` comes from
        (``room.rectangle``, ``room.walls[2]``, ``room.boxes[0]``).

    Raises
    ------
    ScenarioError
        One line naming the item and the fix.
    """
    w = sc.world
    _free(w, faces, sc.start, sc.drone_radius, "drone.start",
          f"move it into free space, at least {sc.drone_radius:g} m (drone.radius) from every wall and box")
    seen = []
    for i, spec in enumerate(sc.people):
        starts, key, path, pkey, fix = _person_starts(spec, sc)
        r = spec.params.radius
        what = f"people[{i}].{key}"
        for xy in starts:
            _free(w, faces, xy, r, what, fix or f"start the person in free space, at least {r:g} m (its radius) "
                                                "from every wall and box")
            catch = sc.capture_radius if sc.capture_radius is not None else r + sc.drone_radius
            d = math.dist(xy, sc.start)
            if d < catch:
                raise ScenarioError(f"{what}: {_pt(xy)} is {d:.2f} m from the drone's start, inside the capture "
                                    f"distance {catch:g} m; start the person farther from the drone")
            for j, (other, r2) in enumerate(seen):
                if math.dist(xy, other) < r + r2:
                    raise ScenarioError(f"{what}: {_pt(xy)} overlaps people[{j}] at {_pt(other)} (their radii "
                                        f"{r + r2:g} m); start them apart")
        if starts:
            seen.append((starts[0], r))
        out = placement.outside(w, path) if path else []
        if len(out):
            k = int(out[0])
            raise ScenarioError(f"people[{i}].{pkey}: its path leaves the room at {_pt(path[k])} "
                                f"(point {k + 1} of {len(path)}); " + (
                                    "fix the track or its translate / rotate_deg" if pkey == "track"
                                    else "give a smaller circle_radius or another centre"))


def _world(t: _Table) -> tuple[World, list[str]]:
    """The room, and the field each of its wall faces comes from."""
    segs, faces = [], []
    refl = []
    zlo, zhi = [], []
    floor = t.num("floor", 0.0)
    ceiling = t.num("ceiling", 3.0, lo=0.0)
    if t.has("ceiling") and t.d["ceiling"] == 0:
        ceiling = None  # 0: no ceiling (a hall far higher than the range)
    wall_r = t.num("wall_reflectance", 0.8, lo=0.0, hi=1.0)
    top = ceiling if ceiling is not None else floor + 3.0
    rect = t.vec("rectangle", 4, None)
    if rect is not None:
        x0, y0, x1, y1 = rect
        if x1 <= x0 or y1 <= y0:
            raise ScenarioError(f"room.rectangle: expected [xmin, ymin, xmax, ymax], got {list(rect)}")
        c = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        for i in range(4):
            segs.append((c[i], c[(i + 1) % 4]))
            refl.append(wall_r), zlo.append(floor), zhi.append(top)
            faces.append("room.rectangle")
    for i, w in enumerate(t.get("walls", [])):
        wt = _Table({f"walls[{i}]": w}, "room").vec(f"walls[{i}]", 4, required=True)
        segs.append(((wt[0], wt[1]), (wt[2], wt[3])))
        refl.append(wall_r), zlo.append(floor), zhi.append(top)
        faces.append(f"room.walls[{i}]")
    tops, top_r = [], []
    for k, b in enumerate(t.tables("boxes")):
        centre = b.vec("centre", 2, required=True)
        size = b.vec("size", 3, required=True)
        if min(size) <= 0:
            raise ScenarioError(f"{b.path}.size: expected positive sizes, got {list(size)}")
        r = b.num("reflectance", wall_r, lo=0.0, hi=1.0)
        s4, tp = box_faces(centre, size, math.radians(b.num("yaw_deg", 0.0)), floor)
        b.done()
        for s in s4:
            segs.append((tuple(s[0]), tuple(s[1])))
            refl.append(r), zlo.append(floor), zhi.append(floor + size[2])
            faces.append(f"room.boxes[{k}]")
        tops.append(tp), top_r.append(r)
    fr = t.num("floor_reflectance", 0.5, lo=0.0, hi=1.0)
    cr = t.num("ceiling_reflectance", 0.7, lo=0.0, hi=1.0)
    t.done()
    if not segs:
        raise ScenarioError("room: needs a rectangle or walls")
    seg = np.array(segs, float)
    pts = seg.reshape(-1, 2)
    bounds = (*pts.min(0), *pts.max(0))
    return World(seg=seg, zlo=np.array(zlo), zhi=np.array(zhi), reflectance=np.array(refl),
                 tops=np.array(tops).reshape(-1, 6), top_reflectance=np.array(top_r),
                 floor=floor, ceiling=ceiling, floor_reflectance=fr, ceiling_reflectance=cr,
                 bounds=tuple(float(b) for b in bounds)), faces


def _person(t: _Table, base: Path) -> PersonSpec:
    ref = t.text("behaviour", required=True)
    try:
        cls = behaviour_class(ref)
    except UnknownNameError:
        raise ScenarioError(f"{t.path}.behaviour: expected one of {', '.join(BEHAVIOURS.names())} "
                            f"or \"module:Class\", got {_show(ref)}") from None
    except RegistryError as e:
        raise ScenarioError(f"{t.path}.behaviour: {e}") from None
    opts = dict(cls.DEFAULTS)
    for key, kind in cls.OPTIONS.items():
        if not t.has(key):
            if key not in opts:
                raise ScenarioError(f"{t.path}.{key}: missing required field")
            continue
        if kind == "vec2":
            opts[key] = t.vec(key, 2)
        elif kind == "range":
            opts[key] = t.num_or_range(key, None)
        elif kind == "bool":
            v = t.get(key, None)
            if not isinstance(v, bool):
                raise ScenarioError(f"{t.path}.{key}: expected true or false, got {_show(v)}")
            opts[key] = v
        elif kind == "real":
            opts[key] = t.num(key)
        elif kind == "path":
            opts[key] = str((base / t.text(key)).resolve())  # an absolute one stays as it is
        elif kind == "text":
            opts[key] = t.text(key)
        else:
            opts[key] = t.num(key, lo=0.0)
    check = getattr(cls, "check_options", None)
    if callable(check):
        try:
            check(opts)
        except ValueError as e:
            raise ScenarioError(f"{t.path}: {e}") from None
    body = {}
    for f in fields(PersonParams):
        key = f.name + ("_deg" if f.name == "turn_rate" else "")
        if t.has(key):
            v = t.num(key, lo=0.0)
            body[f.name] = math.radians(v) if key.endswith("_deg") else v
    t.done()
    return PersonSpec(ref, opts, replace(PersonParams(), **body))


def behaviour_sources(scenario: Scenario) -> list:
    """Source files of the scenario's people's behaviours that are not shipped.

    The shipped behaviours live in eval/sim (hashed with it); a plug-in's are
    the ``.py`` files of its top-level package (see
    :func:`catchme.eval.registry.source_files`), so a changed plug-in redoes runs.

    Returns
    -------
    list of pathlib.Path
        Sorted, without duplicates; empty when only shipped behaviours are used.
    """
    files = set()
    for spec in scenario.people:
        cls = behaviour_class(spec.behaviour)
        if not is_shipped(cls):
            files.update(source_files(cls))
    return sorted(files)


#: Ranges of the parameters whose out-of-range values make no model (the others are free).
_BOUNDS = {"drift_sd": (0.0, 1.0), "drift_tau": (0.01, 1e4)}


def _params(t: _Table, cls, kinds):
    vals = {}
    names = {f.name: f for f in fields(cls)}
    for key in list(t.d):
        if key not in names:
            continue  # left unused: done() reports it
        if kinds.get(key) is str:
            vals[key] = t.text(key)
        elif key == "subrays":
            vals[key] = int(t.num(key, lo=1, hi=9))
        elif key in _BOUNDS:
            vals[key] = t.num(key, lo=_BOUNDS[key][0], hi=_BOUNDS[key][1])
        else:
            vals[key] = t.num(key)
    t.done()
    return replace(cls(), **vals)


# --- room files (catchme flights replay --room) --------------------------------------

def read_room(path) -> dict:
    """The ``[room]`` table of a room (or scenario) file, checked.

    Parameters
    ----------
    path : str or pathlib.Path
        A TOML file with a ``[room]`` table (rectangle, walls, boxes, heights,
        reflectances; see the scenario format).

    Returns
    -------
    dict
        The table as parsed (to pass to :func:`room_toml`).

    Raises
    ------
    ScenarioError
        Missing or unreadable file, not TOML, no ``[room]`` table, or a bad
        field; one line naming the file.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"room file {p}: cannot read it ({getattr(e, 'strerror', None) or e})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"room file {p}: not valid TOML: {e}") from None
    room = data.get("room")
    if not isinstance(room, dict):
        raise ScenarioError(f"room file {p}: no [room] table (give rectangle = [xmin, ymin, xmax, ymax] "
                            f"and/or walls = [[x0, y0, x1, y1], ...])")
    try:
        _world(_Table(room, "room"))
    except ScenarioError as e:
        raise ScenarioError(f"room file {p}: {e}") from None
    return room


def room_bounds(room: dict) -> tuple:
    """(xmin, ymin, xmax, ymax) of a checked ``[room]`` table's walls."""
    return _world(_Table(room, "room"))[0].bounds
