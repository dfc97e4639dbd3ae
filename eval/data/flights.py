"""The thesis's Vicon logs: one :class:`Flight` per run, cleaned of the log's pitfalls.

The logs (``shared/data/thesis-flights/vicon/NAMEvicon.csv``, see its README) are
long-format ``time_ms,channel,value`` rows, channels ``drone_lukas_{posx,...,qz}``
and ``helmet_lukas_{...}``. Each body is logged on its own clock, so a
:class:`Body` keeps its own sample times and nothing here assumes a sampling rate:
speeds are always differences by the logged times.

Cleaning, in order, per body (the README's pitfalls):

1. incomplete rows (a channel missing at a time stamp) are dropped;
2. stale first rows: leading rows from which the next sample is out of reach
   (faster than :data:`MAX_SPEED`) are dropped (the drone's first row is often
   its pose on the ground before a jump to the hover);
3. orientation glitches: a run of one or two samples whose rotation from the last
   kept sample exceeds :data:`GLITCH_DEG` while a sample right after it is back
   within :data:`GLITCH_DEG` / 2 is dropped (position and orientation together);
4. gaps: intervals between kept samples longer than ``max_gap`` (default
   :data:`MAX_GAP`, 0.2 s) are listed in :attr:`Body.gaps`; interpolation and
   speeds never bridge them.

A late helmet track is not a pitfall to repair: :attr:`Body.t` simply starts
later, and :meth:`Body.at` is NaN before it.
"""
from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from catchme.eval.data import shared_root
from catchme.eval.errors import UserError

#: Fastest plausible motion of either body between two samples (m/s); a jump
#: faster than this from the first row marks the row as stale.
MAX_SPEED = 8.0
#: Rotation between consecutive samples taken as an orientation glitch (degrees).
GLITCH_DEG = 20.0
#: Longest interval interpolated across (s); longer ones are gaps.
MAX_GAP = 0.2
#: Default span of the central difference for speeds (s).
SPEED_SPAN = 0.2
BODIES = ("drone", "helmet")
_CHANNELS = ("posx", "posy", "posz", "qw", "qx", "qy", "qz")

#: Run name -> group, the README's table.
GROUPS = {
    **{f"approach{i}": "avoid-stop" for i in range(1, 12)},
    **{f"approachThrough{i}": "avoid-through" for i in range(1, 11)},
    "maze1": "maze",
    "general1": "open-space",
    "test1": "chase",
    "test2": "chase",
    "yaw1": "focus",
    "yaw2": "focus",
}


class FlightLogError(UserError, ValueError):
    """A Vicon log that cannot be read (one line: the file and what is wrong)."""


def data_root() -> Path | None:
    """The thesis-flights folder (holding ``vicon/``), or None when absent.

    ``$CATCHME_FLIGHTS`` if set, else ``$CATCHME_SHARED/data/thesis-flights``,
    else ``<repo root>/../shared/data/thesis-flights``.
    """
    env = os.environ.get("CATCHME_FLIGHTS")
    if env:
        root = Path(env)
    else:
        root = shared_root() / "data" / "thesis-flights"
    return root if (root / "vicon").is_dir() else None


def _root(root) -> Path:
    r = Path(root) if root is not None else data_root()
    if r is None or not (r / "vicon").is_dir():
        raise FlightLogError("thesis flight logs not found: set CATCHME_SHARED (or CATCHME_FLIGHTS "
                             "to the folder holding vicon/)")
    return r


def list_runs(root=None) -> list[str]:
    """Names of the runs in ``root/vicon`` (``approach1``, ...), in the README's order."""
    names = [p.name[: -len("vicon.csv")] for p in _root(root).joinpath("vicon").glob("*vicon.csv")]
    order = list(GROUPS)
    return sorted(names, key=lambda n: (order.index(n) if n in order else len(order), n))


def group_of(name: str) -> str:
    """The experiment a run belongs to: avoid-stop, avoid-through, maze, open-space,
    chase (test1/test2, open-area chases) or focus."""
    try:
        return GROUPS[name]
    except KeyError:
        raise FlightLogError(f"unknown thesis run {name!r}; known: {', '.join(GROUPS)}") from None


def quat_angle_deg(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Rotation angle between unit quaternions (rows ``w, x, y, z``), in degrees."""
    d = np.abs(np.sum(np.atleast_2d(q1) * np.atleast_2d(q2), axis=1)).clip(0.0, 1.0)
    return np.degrees(2.0 * np.arccos(d))


@dataclass(frozen=True)
class Body:
    """One tracked body after cleaning.

    Attributes
    ----------
    t : ndarray (n,)
        Sample times (s, from the logged ms), strictly increasing.
    pos : ndarray (n, 3)
        Position (m), Vicon world frame, z up.
    quat : ndarray (n, 4)
        Unit quaternion ``w, x, y, z``.
    gaps : ndarray (k, 2)
        ``[start, end]`` times of intervals longer than ``max_gap``.
    dropped : dict
        How many samples each cleaning step removed.
    max_gap : float
        Longest interval interpolated across (s).
    """

    t: np.ndarray
    pos: np.ndarray
    quat: np.ndarray
    gaps: np.ndarray
    dropped: dict = field(default_factory=dict)
    max_gap: float = MAX_GAP

    def yaw(self) -> np.ndarray:
        """Vicon body yaw (rad, about z, from the world x axis) per sample."""
        w, x, y, z = self.quat.T
        return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

    def tilt_deg(self) -> np.ndarray:
        """Angle between the body's z axis and the vertical (degrees) per sample."""
        _, x, y, _ = self.quat.T
        return np.degrees(np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0)))

    def at(self, times) -> np.ndarray:
        """Positions (m, shape ``(len(times), 3)``) at ``times`` (s), linear between
        samples; NaN outside the track and inside gaps (never bridged)."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        out = np.full((times.size, 3), np.nan)
        if self.t.size < 2:
            return out
        j = np.searchsorted(self.t, times, side="right")
        ok = (j > 0) & (j < self.t.size)
        exact_end = times == self.t[-1]
        jj = np.clip(j, 1, self.t.size - 1)
        ok &= (self.t[jj] - self.t[jj - 1]) <= self.max_gap
        a = (times - self.t[jj - 1]) / (self.t[jj] - self.t[jj - 1])
        interp = self.pos[jj - 1] + a[:, None] * (self.pos[jj] - self.pos[jj - 1])
        out[ok] = interp[ok]
        out[exact_end] = self.pos[-1]
        return out

    def velocity(self, span: float = SPEED_SPAN) -> np.ndarray:
        """Velocity (m/s, ``(n, 3)``) per sample by a central difference over the
        logged times: ``(p(j) - p(k)) / (t(j) - t(k))`` with ``k`` the last sample at
        or before ``t - span/2`` and ``j`` the first at or after ``t + span/2``
        (a moving average over about ``span`` seconds). NaN where that window
        crosses a gap or leaves the track."""
        n = self.t.size
        v = np.full((n, 3), np.nan)
        if n < 2:
            return v
        k = np.searchsorted(self.t, self.t - span / 2, side="right") - 1
        j = np.searchsorted(self.t, self.t + span / 2, side="left")
        ok = (k >= 0) & (j < n)
        k, j = np.clip(k, 0, n - 1), np.clip(j, 0, n - 1)
        seg = np.concatenate([[0], np.cumsum(np.diff(self.t) > self.max_gap)])
        ok &= seg[k] == seg[j]
        dt = self.t[j] - self.t[k]
        ok &= dt > 0
        v[ok] = (self.pos[j[ok]] - self.pos[k[ok]]) / dt[ok, None]
        return v

    def horizontal_speed(self, span: float = SPEED_SPAN) -> np.ndarray:
        """Horizontal speed (m/s) per sample, :meth:`velocity` over ``span``."""
        return np.hypot(*self.velocity(span)[:, :2].T)


@dataclass(frozen=True)
class Flight:
    """One run: the drone and, if tracked, the person's helmet."""

    name: str
    group: str
    path: Path
    drone: Body
    helmet: Body | None

    def helmet_at(self, times) -> np.ndarray:
        """Helmet positions at ``times`` (see :meth:`Body.at`); NaN when untracked."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        if self.helmet is None:
            return np.full((times.size, 3), np.nan)
        return self.helmet.at(times)

    def drone_yaw(self, offset: float = 0.0) -> np.ndarray:
        """Drone heading per drone sample (rad): Vicon yaw plus ``offset`` (the
        front sensor's bearing in the Vicon body frame, see :data:`YAW_OFFSET`)."""
        return np.angle(np.exp(1j * (self.drone.yaw() + offset)))


def _read(path: Path) -> dict[str, dict[float, dict[str, float]]]:
    rows: dict[str, dict[float, dict[str, float]]] = {b: {} for b in BODIES}
    try:
        with open(path, newline="") as fh:
            for lineno, row in enumerate(csv.reader(fh), 1):
                if not row:
                    continue
                if len(row) != 3:
                    raise FlightLogError(f"{path}: line {lineno}: expected time_ms,channel,value, "
                                         f"got {len(row)} fields")
                body, _, chan = row[1].partition("_lukas_")
                if body not in rows or chan not in _CHANNELS:
                    continue  # other channels are not ours to read
                try:
                    t, v = float(row[0]), float(row[2])
                except ValueError:
                    raise FlightLogError(f"{path}: line {lineno}: time or value is not a number "
                                         f"({row[0]!r}, {row[2]!r})") from None
                rows[body].setdefault(t, {}).setdefault(chan, v)
    except (OSError, UnicodeDecodeError) as exc:
        raise FlightLogError(f"{path}: cannot read the Vicon log ({exc.__class__.__name__}: {exc})") from None
    return rows


def clean_body(t, pos, quat, max_gap: float = MAX_GAP) -> Body:
    """Apply the cleaning steps 2-4 of the module docstring to one body's samples
    (sorted by time; incomplete rows already dropped)."""
    t, pos, quat = np.asarray(t, float), np.asarray(pos, float), np.asarray(quat, float)
    dropped = {"stale": 0, "glitch": 0}
    # stale first rows: the next sample is out of reach
    while t.size >= 2 and np.linalg.norm(pos[1] - pos[0]) > MAX_SPEED * max(t[1] - t[0], 1e-3):
        t, pos, quat, dropped["stale"] = t[1:], pos[1:], quat[1:], dropped["stale"] + 1
    keep = np.ones(t.size, bool)
    last = 0
    i = 1
    while i < t.size:
        if quat_angle_deg(quat[last], quat[i])[0] > GLITCH_DEG and t[i] - t[last] <= max_gap:
            back = [j for j in (i + 1, i + 2) if j < t.size
                    and quat_angle_deg(quat[last], quat[j])[0] < GLITCH_DEG / 2
                    and t[j] - t[last] <= 2 * max_gap]
            if back:
                keep[i:back[0]] = False
                i = back[0]
                continue
        last = i
        i += 1
    dropped["glitch"] = int((~keep).sum())
    t, pos, quat = t[keep], pos[keep], quat[keep]
    big = np.flatnonzero(np.diff(t) > max_gap)
    gaps = np.column_stack([t[big], t[big + 1]]) if big.size else np.zeros((0, 2))
    return Body(t=t, pos=pos, quat=quat, gaps=gaps, dropped=dropped, max_gap=max_gap)


def parse(path, name: str | None = None, max_gap: float = MAX_GAP) -> Flight:
    """Read and clean one Vicon log file (any name; ``name`` defaults to the stem
    without ``vicon``)."""
    path = Path(path)
    name = name or path.name.removesuffix(".csv").removesuffix("vicon")
    raw = _read(path)
    bodies = {}
    for b in BODIES:
        times = sorted(t for t, ch in raw[b].items() if len(ch) == len(_CHANNELS))
        if len(times) < 2:
            bodies[b] = None
            continue
        vals = np.array([[raw[b][t][c] for c in _CHANNELS] for t in times])
        q = vals[:, 3:]
        norm = np.linalg.norm(q, axis=1)
        if not np.all(np.isfinite(vals)) or np.any(norm < 0.5):
            raise FlightLogError(f"{path}: {b} has non-finite values or non-unit quaternions")
        bodies[b] = clean_body(np.array(times) / 1000.0, vals[:, :3], q / norm[:, None], max_gap)
    if bodies["drone"] is None:
        raise FlightLogError(f"{path}: no drone_lukas_* samples (is this a thesis Vicon log?)")
    return Flight(name=name, group=GROUPS.get(name, "unknown"), path=path,
                  drone=bodies["drone"], helmet=bodies["helmet"])


def load_run(name: str, root=None, max_gap: float = MAX_GAP) -> Flight:
    """Load run ``name`` (e.g. ``approach3``) from ``root/vicon/NAMEvicon.csv``
    (``root`` default :func:`data_root`)."""
    path = _root(root) / "vicon" / f"{name}vicon.csv"
    if not path.is_file():
        raise FlightLogError(f"no Vicon log for run {name!r} ({path}); runs: {', '.join(list_runs(root))}")
    return parse(path, name=name, max_gap=max_gap)


#: Hover point window: the drone's median position over this long (s) before the
#: person first comes within :data:`NEAR` of it.
HOVER_WINDOW = 1.0
#: Distance (m, horizontal) at which the approach is taken to begin.
NEAR = 2.0
#: Drone displacement from its hover point that counts as its reaction (m).
REACTION_MOVE = 0.1


@dataclass(frozen=True)
class Reaction:
    """The drone's first reaction in an avoidance run (see :func:`reaction`)."""

    hover: np.ndarray      # (x, y, z) hover point
    t_near: float          # first time the helmet is within NEAR
    t: float               # reaction time
    index: int             # drone sample index of the reaction
    distance: float        # helmet horizontal distance at the reaction (m)
    bearing_deg: float     # helmet bearing in the Vicon body frame at the reaction


def reaction(flight: Flight, move: float = REACTION_MOVE, near: float = NEAR) -> Reaction | None:
    """The drone's reaction to the approaching person, or None if there is none.

    The hover point is the drone's median position over the :data:`HOVER_WINDOW`
    seconds (airborne samples, z > 0.5 m) before the helmet is first within
    ``near`` metres (horizontal); the reaction is the first later drone sample at
    least ``move`` metres (horizontal) from the hover point.
    """
    d = flight.drone
    hd = flight.helmet_at(d.t)
    dist = np.hypot(*(hd[:, :2] - d.pos[:, :2]).T)
    air = d.pos[:, 2] > 0.5
    close = np.flatnonzero(air & (dist < near))
    if close.size == 0:
        return None
    t_near = d.t[close[0]]
    w = air & (d.t <= t_near) & (d.t >= t_near - HOVER_WINDOW)
    hover = np.median(d.pos[w], axis=0)
    moved = np.flatnonzero((np.hypot(*(d.pos[:, :2] - hover[:2]).T) > move) & (d.t > t_near)
                           & np.isfinite(dist))
    if moved.size == 0:
        return None
    i = int(moved[0])
    rel = hd[i, :2] - d.pos[i, :2]
    bearing = math.degrees(math.atan2(rel[1], rel[0]) - d.yaw()[i])
    return Reaction(hover=hover, t_near=float(t_near), t=float(d.t[i]), index=i,
                    distance=float(dist[i]), bearing_deg=(bearing + 180.0) % 360.0 - 180.0)


#: The front sensor's bearing in the Vicon body frame (degrees, counter-clockwise
#: from the body's x axis), measured by :func:`estimate_yaw_offset` on the 21
#: avoid-stop and avoid-through logs: circular mean 45.6, circular std 9.0
#: (range 29.6 to 63.6). Add it to the Vicon yaw to get the sensor heading.
YAW_OFFSET_DEG = 45.6


def estimate_yaw_offset(root=None) -> dict:
    """Estimate :data:`YAW_OFFSET_DEG` from the avoidance runs.

    The person walks at the drone's front sensor (thesis, avoidance tests), so at
    the drone's first reaction (:func:`reaction`) the helmet's bearing in the Vicon
    body frame is the front sensor's bearing. Returns ``mean_deg`` (circular mean),
    ``std_deg`` (circular standard deviation), ``min_deg``, ``max_deg`` and
    ``per_run`` (name -> bearing).
    """
    from scipy.stats import circmean, circstd

    per_run = {}
    for name in list_runs(root):
        if group_of(name) in ("avoid-stop", "avoid-through"):
            r = reaction(load_run(name, root))
            if r is not None:
                per_run[name] = r.bearing_deg
    b = np.radians(list(per_run.values()))
    mean = math.degrees(circmean(b, high=math.pi, low=-math.pi))
    return {"mean_deg": mean, "std_deg": math.degrees(circstd(b, high=math.pi, low=-math.pi)),
            "min_deg": min(per_run.values()), "max_deg": max(per_run.values()), "per_run": per_run}


def wrap(a):
    """Angles (rad) wrapped to (-pi, pi]."""
    return np.angle(np.exp(1j * np.asarray(a)))





#: Helmet speed (m/s) taken as the start of the person's walk.
WALK_ONSET = 0.3
#: The thesis's Fig. 5.4 speeds, in file order for avoid-stop (approach1..11);
#: the avoid-through list's order does not match the files (README).
THESIS_STOP_SPEEDS = (1.42, 1.68, 1.01, 2.01, 2.78, 1.85, 2.52, 1.86, 1.92, 2.51, 2.18)
THESIS_STOP_CRASHED = (False, False, False, False, True, False, True, False, False, True, False)


def run_in(flight: Flight) -> tuple[int, int] | None:
    """Helmet sample indices ``(first, last)`` of the run-in: from the walk's onset
    (first sample faster than :data:`WALK_ONSET`, or the track's first sample if
    the person is already walking) to the last helmet sample at or before the
    drone's :func:`reaction`. None without a reaction."""
    r = reaction(flight)
    h = flight.helmet
    if r is None or h is None:
        return None
    fast = np.flatnonzero(h.horizontal_speed() > WALK_ONSET)
    a = int(fast[0]) if fast.size else 0
    b = int(np.searchsorted(h.t, r.t, side="right") - 1)
    return (a, b) if b > a else None


def thesis_speed(flight: Flight) -> dict | None:
    """The thesis's approach speed of one run, as ``plotter/main.py`` computes it and
    corrected.

    The script averages the helmet's step between successive samples (positions
    truncated to whole centimetres) and divides by an assumed 20 ms. Its window is
    not in the script (start/end indices set by hand); the run-in up to the drone's
    reaction (:func:`run_in`) reproduces the published avoid-stop speeds (see
    docs/thesis-flights.md). Returns ``thesis_metric`` (the script's number on that
    window), ``corrected`` (path length over the logged elapsed time, same samples,
    untruncated) and ``mean_dt`` (s).
    """
    w = run_in(flight)
    if w is None:
        return None
    a, b = w
    p = flight.helmet.pos[a:b + 1, :2]
    cm = np.trunc(p * 100.0)
    steps_cm = np.hypot(*np.diff(cm, axis=0).T)
    elapsed = flight.helmet.t[b] - flight.helmet.t[a]
    return {"thesis_metric": float(steps_cm.mean() * 0.5),
            "corrected": float(np.hypot(*np.diff(p, axis=0).T).sum() / elapsed),
            "mean_dt": float(elapsed / (b - a)), "window": (float(flight.helmet.t[a]), float(flight.helmet.t[b]))}


__all__ = ["Body", "Flight", "FlightLogError", "GROUPS", "data_root", "list_runs", "group_of",
           "load_run", "parse", "clean_body", "quat_angle_deg", "wrap", "Reaction", "reaction",
           "YAW_OFFSET_DEG", "estimate_yaw_offset", "run_in", "thesis_speed"]
