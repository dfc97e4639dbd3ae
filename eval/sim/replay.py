"""The ``replay`` person: a recorded track played back exactly.

A track file is CSV with the header line ``t,x,y`` (seconds, metres). The
person stands at the first sample until its time, moves along the samples
with linear interpolation between them, and stands still after the last
one. The motion is kinematic (no acceleration or turn limits, no wall
handling): the recording is what happened. The optional ``t_offset`` (s) is
added to the track's times (simulation time = track time + ``t_offset``);
``rotate_deg`` (counter-clockwise about the track's origin) then
``translate`` (m) map the track's frame into the room's.

A bad file is refused when the scenario is loaded, in one line naming the
file and the line (:func:`read_track` raises :class:`TrackError`).
"""
from __future__ import annotations

import csv
import functools
import math
import os
from pathlib import Path

import numpy as np

from catchme.eval.sim.people import Person

HEADER = ("t", "x", "y")


class TrackError(ValueError):
    """A track file is missing or malformed; the message names the file (and line)."""


def read_track(path) -> np.ndarray:
    """Read a ``t,x,y`` track file.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.

    Returns
    -------
    numpy.ndarray
        Shape (N, 3), N >= 1: times strictly increasing, all values finite.

    Raises
    ------
    TrackError
        Missing or unreadable file, wrong header, a row that is not three
        finite numbers, or times that do not increase.
    """
    return _cached(path, "track", _read)


def _cached(path, what: str, read) -> np.ndarray:
    """``read(path, size, mtime)`` of a file, a copy: the readers cache on size
    and mtime, since every run of a batch builds the person again."""
    p = Path(path)
    try:
        st = os.stat(p)
    except OSError as e:
        raise TrackError(f"{what} {p}: cannot read it ({e.strerror})") from None
    return read(str(p), st.st_size, st.st_mtime_ns).copy()


_COUNT = {3: "three", 4: "four"}


@functools.lru_cache(maxsize=64)
def _read_rows(path, size, mtime, header: tuple, what: str) -> np.ndarray:
    """The rows of a headed CSV of finite numbers with increasing times, shape
    (N, len(header)); cached on size and mtime (every run of a batch reads it
    again). ``what`` names the file in the one-line errors."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as e:
        raise TrackError(f"{what} {path}: cannot read it ({e})") from None
    head = tuple(c.strip() for c in rows[0]) if rows else ()
    if head != header:
        raise TrackError(f"{what} {path}: line 1: expected the header {','.join(header)}, got {','.join(head)!r}")
    out = []
    for n, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue  # blank lines (e.g. a trailing one) carry nothing
        try:
            vals = [float(c) for c in row]
        except ValueError:
            vals = []
        if len(vals) != len(header) or not all(math.isfinite(v) for v in vals):
            raise TrackError(f"{what} {path}: line {n}: expected {_COUNT[len(header)]} finite numbers "
                             f"{','.join(header)}, got {','.join(row)!r}")
        if out and vals[0] <= out[-1][0]:
            raise TrackError(f"{what} {path}: line {n}: time {vals[0]} does not increase "
                             f"(previous {out[-1][0]})")
        out.append(vals)
    return np.array(out, float).reshape(-1, len(header))


def _read(path, size, mtime):
    out = _read_rows(path, size, mtime, HEADER, "track")
    if not len(out):
        raise TrackError(f"track {path}: no samples after the header")
    return out


def transform(track, t_offset=0.0, rotate_deg=0.0, translate=(0.0, 0.0)) -> np.ndarray:
    """The track in the room's frame and on the simulation clock (see the module docstring)."""
    a = math.radians(rotate_deg)
    c, s = math.cos(a), math.sin(a)
    x, y = track[:, 1], track[:, 2]
    return np.column_stack([track[:, 0] + t_offset, c * x - s * y + translate[0],
                            s * x + c * y + translate[1]])


class Replay(Person):
    """Play a recorded ``t,x,y`` track back (module docstring).

    Parameters
    ----------
    track : numpy.ndarray
        (t, x, y) rows in the room's frame and the simulation's clock, shape (N, 3).
    params : PersonParams
        Body (radius, height); the kinematic limits are not used.
    world : World
        The room (not used for the motion).
    """

    OPTIONS = {"track": "path", "t_offset": "real", "rotate_deg": "real", "translate": "vec2"}
    DEFAULTS = {"t_offset": 0.0, "rotate_deg": 0.0, "translate": (0.0, 0.0)}

    @classmethod
    def check_options(cls, options):
        """Read the track once at load time, so a bad file is refused before any run."""
        read_track(options["track"])

    @classmethod
    def build(cls, o, params, scenario, rng, shared):
        """One replayed person for a run (no random draws)."""
        tr = transform(read_track(o["track"]), o["t_offset"], o["rotate_deg"], o["translate"])
        return cls(tr, params, scenario.world)

    def __init__(self, track, params, world):
        self.track = np.asarray(track, float)
        super().__init__(self.position(0.0), 0.0, params, world)

    def position(self, t):
        """(x, y) at time ``t``: interpolated, held before the first and after the last sample."""
        tt = self.track[:, 0]
        return (float(np.interp(t, tt, self.track[:, 1])), float(np.interp(t, tt, self.track[:, 2])))

    def step(self, t, dt, drone_xy):
        """Move to where the track is at ``t + dt`` (the runner logs people there)."""
        nx, ny = self.position(t + dt)
        vx, vy = (nx - self.x) / dt, (ny - self.y) / dt
        self.speed = math.hypot(vx, vy)
        if self.speed > 0:
            self.heading = math.atan2(vy, vx)
        self.x, self.y = nx, ny


# --- rooms for replays ---------------------------------------------------------------
# A replayed flight needs the walls it was flown between. A room file is any TOML
# document with a ``[room]`` table as in a scenario file (a scenario file itself
# will do); :func:`catchme.eval.sim.scenario.read_room` checks it as the scenario
# loader does and :func:`room_toml` writes the table back into a generated scenario.

def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        import json
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _toml_key(k) -> str:
    import json
    import re
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def room_toml(room: dict) -> str:
    """A ``[room]`` table (as :func:`catchme.eval.sim.scenario.read_room` returns it) written as TOML text,
    ``[room]`` header included; tables inside it (boxes) become inline tables."""
    return "[room]\n" + "".join(f"{_toml_key(k)} = {_toml_value(v)}\n" for k, v in room.items())


# --- a drone led along a recorded path ---------------------------------------------------
# A replay window can start with a lead-in: for its first seconds the drone's pose
# is the recorded one (kinematic, as the replayed person) while the deck measures
# and the policy flies on those frames, so the policy enters the window with the
# history (state, tracked person, memory) the recorded situation gives it; then
# the flight model takes over from the recorded state. Scenario key:
# ``[drone] lead_track = "FILE"``, a CSV with the header ``t,x,y,yaw_deg``
# (simulation clock, from 0; metres, degrees).

LEAD_HEADER = ("t", "x", "y", "yaw_deg")
#: Half span (s) of the central difference giving the led drone's velocity.
LEAD_SPAN = 0.1


def read_lead(path) -> np.ndarray:
    """Read a ``t,x,y,yaw_deg`` lead track: (N, 4) rows, N >= 2, times strictly
    increasing from at most 0, yaw in radians and unwrapped.

    Raises
    ------
    TrackError
        As :func:`read_track`, naming the file and the line.
    """
    return _cached(path, "lead track", _read_lead)


def _read_lead(path, size, mtime):
    a = _read_rows(path, size, mtime, LEAD_HEADER, "lead track").copy()
    if len(a) < 2 or a[0, 0] > 0.0:
        raise TrackError(f"lead track {path}: needs at least two samples from time 0")
    a[:, 3] = np.unwrap(np.radians(a[:, 3]))
    return a


def led_state(s, lead: np.ndarray, t: float):
    """The flight state ``s`` moved onto the lead track at time ``t``: position,
    velocity (central difference over 2 x :data:`LEAD_SPAN` s, one-sided at the
    ends), heading and its rate; attitude, velocity integrals and yaw setpoint
    reset to hover at that pose. The setpoint's age is kept."""
    tt = lead[:, 0]

    def at(x):
        return np.interp(x, tt, lead[:, 1]), np.interp(x, tt, lead[:, 2]), np.interp(x, tt, lead[:, 3])

    a, b = max(t - LEAD_SPAN, tt[0]), min(t + LEAD_SPAN, tt[-1])
    x, y, yaw = at(t)
    if b > a:
        xa, ya, wa = at(a)
        xb, yb, wb = at(b)
        vx, vy, rate = (xb - xa) / (b - a), (yb - ya) / (b - a), (wb - wa) / (b - a)
    else:
        vx = vy = rate = 0.0
    return s._replace(x=float(x), y=float(y), vx=float(vx), vy=float(vy), tx=0.0, ty=0.0, ix=0.0, iy=0.0,
                      yaw=float(yaw), yaw_rate=float(rate), yaw_sp=float(yaw))
